"""Where a live run's frames come from: a recorded sequence replayed at the capture rate,
PNGs a capture process writes into a folder, or a recorded bag (``bag_playback``).

A source yields a :class:`LiveFrame`, or a PNG's path (a file is read when it is decided).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from garnet_viz.errors import MissingFile


@dataclass(frozen=True)
class LiveFrame:
    """One frame of a live stream: its pixels (``image``, as a depth PNG of the layout
    would hold them) or its file (``path``); its name in errors; its time in the stream in
    seconds (``stamp_s``); and ``due``, the ``time.perf_counter()`` at which it was due,
    from which its latency counts (None: from when it is read)."""

    name: str
    stamp_s: float
    path: Path | None = None
    image: np.ndarray | None = None
    due: float | None = None


def as_live_frame(item: Path | LiveFrame, origin: float) -> LiveFrame:
    """A source's item as a LiveFrame: a path becomes one stamped with its arrival, in
    seconds after ``origin`` (a ``time.perf_counter()``)."""
    if isinstance(item, LiveFrame):
        return item
    return LiveFrame(str(item), time.perf_counter() - origin, path=Path(item))


def frames_of_sequence(paths: list[Path], rate: float) -> Iterator[Path]:
    """The recorded frames, paced at ``rate`` frames per second (0: as fast as possible)."""
    start = time.perf_counter()
    for i, path in enumerate(paths):
        if rate > 0:
            time.sleep(max(0.0, start + i / rate - time.perf_counter()))
        yield path


def frames_in_folder(folder: Path, timeout_s: float, poll_s: float = 0.02) -> Iterator[Path]:
    """New ``*.png`` files in name order as they appear; hidden and temporary names are
    skipped (a writer renames a finished file into place). Stops after ``timeout_s`` with
    no new frame. A missing folder is refused at the call, not at the first frame."""
    if not folder.is_dir():
        raise MissingFile(f"--watch {folder}: no such folder")
    return _poll_folder(folder, timeout_s, poll_s)


def _poll_folder(folder: Path, timeout_s: float, poll_s: float) -> Iterator[Path]:
    seen: set[str] = set()
    last = time.perf_counter()
    while time.perf_counter() - last < timeout_s:
        new = sorted(
            p for p in folder.glob("*.png") if p.name not in seen and not p.name.startswith(".")
        )
        for path in new:
            seen.add(path.name)
            last = time.perf_counter()
            yield path
        time.sleep(poll_s)
