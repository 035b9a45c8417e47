"""What made a result: the machine (its CPU, the vector instructions it has, the kernel
level torch runs at), the library versions, and the setting that pins torch's kernels.

torch picks its CPU kernels by the instructions the CPU has (AVX-512 where present, else
AVX2), and kernels of another width add in another order: a network trained on one kind
of CPU is not, weight for weight, the network trained on another. Results record what made
them, and ``kernels="avx2"`` makes a run that every CPU with AVX2 repeats.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import platform
import sys
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

from garnet_viz.data.atomic import write_text_atomic
from garnet_viz.errors import UsageError

# the settings of torch's CPU kernels: its own choice for this CPU, or AVX2 on any CPU
KERNELS = ("default", "avx2")
# the environment that pins a level, read when torch first runs a kernel: ATen's own
# kernels and oneDNN's (convolutions, matrix products)
_PINNED = {"avx2": {"ATEN_CPU_CAPABILITY": "avx2", "ONEDNN_MAX_CPU_ISA": "AVX2"}}
# each recorded instruction set and the /proc/cpuinfo flag that says the CPU has it
CPU_FLAGS = {"avx2": "avx2", "avx512f": "avx512f", "avx512_bf16": "avx512_bf16", "amx": "amx_tile"}
LIBRARIES = ("torch", "numpy", "scipy", "mujoco", "rerun-sdk")
CPUINFO = Path("/proc/cpuinfo")


def kernel_environment(kernels: str) -> dict[str, str]:
    """The environment variables that pin ``kernels`` (none for ``default``); a
    ValueError names an unknown setting."""
    if kernels not in KERNELS:
        raise UsageError(f"kernels {kernels!r}: expected one of {', '.join(KERNELS)}")
    return dict(_PINNED.get(kernels, {}))


def kernel_level() -> str:
    """The kernel level torch runs at in this process, lower case as ATEN_CPU_CAPABILITY
    spells it: ``avx512``, ``avx2``, or ``default`` (no vector kernels)."""
    import torch

    return torch.backends.cpu.get_cpu_capability().lower()


def _cpuinfo_fields(text: str) -> dict[str, str]:
    """The first processor's ``key: value`` lines of /proc/cpuinfo."""
    fields: dict[str, str] = {}
    for line in text.splitlines():
        if not line.strip():
            break
        key, sep, value = line.partition(":")
        if sep:
            fields.setdefault(key.strip(), value.strip())
    return fields


@functools.cache
def cpu_facts() -> dict:
    """The CPU's model name, family and model numbers, cores, and whether it has each
    instruction set of ``CPU_FLAGS`` (None for each where /proc/cpuinfo is not there to
    say: not Linux)."""
    try:
        fields = _cpuinfo_fields(CPUINFO.read_text())
    except OSError:
        fields = {}
    flags = set(fields["flags"].split()) if "flags" in fields else None
    return {
        "cpu": fields.get("model name") or platform.processor() or platform.machine(),
        "cpu_family": _integer(fields.get("cpu family")),
        "cpu_model": _integer(fields.get("model")),
        "cores": os.cpu_count(),
        **{name: None if flags is None else flag in flags for name, flag in CPU_FLAGS.items()},
    }


def _integer(text: str | None) -> int | None:
    return int(text) if text is not None and text.isdigit() else None


def machine(memo: Path | None = None) -> dict:
    """The CPU facts and the kernel level torch runs at here (remembered in ``memo``, where
    given: :func:`remembered_kernel_level`)."""
    level = kernel_level() if memo is None else remembered_kernel_level(memo)
    return {**cpu_facts(), "kernels": level}


def _kernel_key() -> str | None:
    """What torch's choice of kernels depends on, hashed: the CPU (its model and flags),
    torch's version and the environment that pins a level; None where /proc/cpuinfo or
    torch's version cannot be read."""
    try:
        fields = _cpuinfo_fields(CPUINFO.read_text())
        torch_version = version("torch")
    except (OSError, PackageNotFoundError):
        return None
    pinned = {k: os.environ.get(k) for k in sorted({k for v in _PINNED.values() for k in v})}
    parts = [fields.get("model name"), sorted(fields.get("flags", "").split()), torch_version]
    return hashlib.sha256(json.dumps([*parts, pinned]).encode()).hexdigest()[:16]


def remembered_kernel_level(memo: Path) -> str:
    """:func:`kernel_level`, remembered in ``memo`` (JSON) under what decides it
    (:func:`_kernel_key`): a process that runs no network (a start on cached points) then
    records the level without importing torch. Asked of torch where it is loaded already,
    or where the memo has no answer (kept then; a folder that cannot be written keeps none)."""
    key = _kernel_key()
    if key is None or "torch" in sys.modules:
        return kernel_level()
    try:
        known = json.loads(memo.read_text())
    except (OSError, ValueError):
        known = {}
    known = known if isinstance(known, dict) else {}
    if isinstance(known.get(key), str):
        return known[key]
    known[key] = kernel_level()
    try:
        memo.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(memo, json.dumps(known, indent=1))
    except OSError:
        pass
    return known[key]


@functools.cache
def library_versions() -> dict[str, str | None]:
    """Python's version and each library's installed version (None: not installed)."""
    versions: dict[str, str | None] = {"python": platform.python_version()}
    for name in LIBRARIES:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = None
    return versions
