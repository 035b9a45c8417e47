"""Tiny recorded grasps as ROS bags, written by rosbags' writers in tens of milliseconds (no
ROS installed), and the ways a real bag goes bad: truncated, unindexed, damaged, stripped
of its type definitions."""

from __future__ import annotations

import sqlite3
import struct
from pathlib import Path

import numpy as np

from garnet_viz.data.bag_writer import write_bag

SIZE = (40, 30)  # width, height
START_NS = 1_700_000_000 * 1_000_000_000  # a wall-clock stamp, as a camera driver gives


def depth_frames(count: int, seed: int = 0) -> list[np.ndarray]:
    """Depth frames in millimetres: a blob on a table 700-760 mm away, background 0, that
    moves from frame to frame (so every frame differs)."""
    rng = np.random.default_rng(seed)
    width, height = SIZE
    yy, xx = np.mgrid[0:height, 0:width]
    frames = []
    for k in range(count):
        blob = (xx - 10 - k % 15) ** 2 + (yy - 15) ** 2 <= 40
        depth = (700 + rng.integers(0, 60, (height, width))).astype(np.uint16)
        depth[blob] = 500 + k
        depth[:2] = 0  # no return along the top
        frames.append(depth)
    return frames


def colour_frames(count: int, seed: int = 1) -> list[np.ndarray]:
    """bgr8 frames of the same size."""
    rng = np.random.default_rng(seed)
    width, height = SIZE
    return [rng.integers(0, 256, (height, width, 3), dtype=np.uint8) for _ in range(count)]


def stamps(count: int, rate: float, start_ns: int = START_NS) -> list[int]:
    return [start_ns + round(k * 1e9 / rate) for k in range(count)]


def grasp_bag(
    path: Path,
    *,
    count: int = 12,
    rate: float = 10.0,
    storage: str = "ros1",
    rgb_offset_s: float | None = 0.003,
    depth: list[np.ndarray] | None = None,
    encoding: str = "16UC1",
    compressed: bool = False,
    metres: bool = False,
) -> Path:
    """A bag at ``path`` (``.bag`` for ROS 1, else a folder) of ``count`` depth frames at
    ``rate`` Hz (millimetres; with ``metres``, float32 metres and NaN for no return), each
    with a colour frame stamped ``rgb_offset_s`` later (None: no colour topic)."""
    depth = depth if depth is not None else depth_frames(count)
    if metres:
        depth = [np.where(d > 0, d / 1000.0, np.nan).astype(np.float32) for d in depth]
    times = stamps(len(depth), rate)
    rgb = []
    if rgb_offset_s is not None:
        offset = round(rgb_offset_s * 1e9)
        rgb = list(zip([t + offset for t in times], colour_frames(len(depth)), strict=True))
    return write_bag(
        path,
        list(zip(times, depth, strict=True)),
        rgb,
        storage=storage,
        depth_encoding=encoding,
        compressed=compressed,
    )


def truncate(path: Path, keep: float = 0.5) -> Path:
    """Cut a file to ``keep`` of its length, as a copy stopped half-way leaves it."""
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    return path


def unindex(path: Path) -> Path:
    """Set a ROS 1 bag's index position to 0, as ``rosbag record`` leaves a bag it is still
    writing (or one it was killed in)."""
    data = bytearray(path.read_bytes())
    at = data.index(b"index_pos=") + len(b"index_pos=")
    data[at : at + 8] = struct.pack("<Q", 0)
    path.write_bytes(bytes(data))
    return path


def damage(path: Path, at: float = 0.5, length: int = 4096) -> Path:
    """Overwrite ``length`` bytes at ``at`` of a file's length with 0xff."""
    data = bytearray(path.read_bytes())
    start = int(len(data) * at)
    data[start : start + length] = b"\xff" * min(length, len(data) - start)
    path.write_bytes(bytes(data))
    return path


def overflow_mcap(mcap: Path) -> Path:
    """Make an MCAP file's first record (its header, after the 8-byte magic) claim 2**64 - 1
    bytes, a length that no reader can hold."""
    data = bytearray(mcap.read_bytes())
    data[9:17] = b"\xff" * 8  # the record's opcode at 8, its uint64 length after it
    mcap.write_bytes(bytes(data))
    return mcap


def strip_definitions(db3: Path) -> Path:
    """Delete a ``.db3``'s message definitions, as a ROS 2 bag written before Iron has none."""
    with sqlite3.connect(db3) as connection:
        connection.execute("DELETE FROM message_definitions")
    return db3


def storage_file(bag: Path) -> Path:
    """The ``.db3`` or ``.mcap`` inside a ROS 2 bag folder."""
    return next(p for p in bag.iterdir() if p.suffix in (".db3", ".mcap"))
