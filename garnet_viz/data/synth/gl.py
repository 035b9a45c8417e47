"""Which MuJoCo and which offscreen GL make the simulated frames, known without importing
MuJoCo: both change the rendered pixels, so a database records them and a reader compares."""

from __future__ import annotations

import ctypes.util
import os
from importlib.metadata import PackageNotFoundError, version


def offscreen_backend() -> str:
    """MuJoCo's offscreen GL: the user's MUJOCO_GL, else EGL where its library is found,
    else OSMesa (Debian's libosmesa6), software rendering with no display."""
    if os.environ.get("MUJOCO_GL"):
        return os.environ["MUJOCO_GL"]
    return "egl" if ctypes.util.find_library("EGL") else "osmesa"


def running_simulator() -> dict[str, str]:
    """The MuJoCo version installed and the GL backend a capture would use here."""
    try:
        mujoco = version("mujoco")
    except PackageNotFoundError:
        mujoco = "not installed"
    return {"mujoco": mujoco, "gl": offscreen_backend()}


def describe(made_with: dict[str, str]) -> str:
    """``MuJoCo 4.1.0 with egl`` for a record of :func:`running_simulator`."""
    return f"MuJoCo {made_with.get('mujoco', '?')} with {made_with.get('gl', '?')}"
