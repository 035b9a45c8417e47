"""The GarNet database layout: class names, file names and sequence keys.

The authors keep two flat folders, ``depth/`` and ``rgb/``, with one PNG per frame named
``{shape}_{garment}_video_{VV}_{FFFF}.png``. A sequence is keyed by its stem
(``shirts_2_video_03``), never by the ``video_no`` column of ``explore.csv``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

from garnet_viz.errors import UsageError

# Where ``python app.py`` simulates the default database.
DEFAULT_ROOT = Path("datasets/garnet-sim")
SHAPES: tuple[str, ...] = ("jeans", "shirts", "sweaters", "towels", "t-shirts")
WEIGHT_BINS: tuple[str, ...] = ("light", "medium", "heavy")
MODALITIES: tuple[str, ...] = ("depth", "rgb")

# The authors' weight bins are a function of the shape category (see the reference notes).
PAPER_WEIGHT_BY_SHAPE: dict[str, str] = {
    "towels": "light",
    "shirts": "medium",
    "t-shirts": "medium",
    "jeans": "heavy",
    "sweaters": "heavy",
}

_SHAPE_RE = "|".join(re.escape(s) for s in sorted(SHAPES, key=len, reverse=True))
FRAME_NAME = re.compile(
    rf"^(?P<shape>{_SHAPE_RE})_(?P<garment>\d+)_video_(?P<video>\d+)_(?P<frame>\d+)\.png$"
)
EXTRA_NAME = re.compile(r"^robot_laundry_(?P<weight>light|medium|heavy)_(?P<frame>\d+)\.png$")


@dataclass(frozen=True)
class FrameName:
    """The parts of one frame's file name."""

    shape: str
    garment: int
    video: int
    frame: int

    @property
    def sequence(self) -> str:
        """The sequence key, the file-name stem without its frame number."""
        return sequence_id(self.shape, self.garment, self.video)

    @property
    def garment_id(self) -> str:
        return garment_id(self.shape, self.garment)


def parse_frame_name(name: str) -> FrameName | None:
    """Parse ``shirts_2_video_03_0017.png``; None when the name is not a labelled frame."""
    match = FRAME_NAME.match(name)
    if match is None:
        return None
    return FrameName(
        match["shape"], int(match["garment"]), int(match["video"]), int(match["frame"])
    )


def garment_id(shape: str, garment: int) -> str:
    """The key of one physical garment, e.g. ``shirts_2``."""
    return f"{shape}_{garment}"


def sequence_id(shape: str, garment: int, video: int) -> str:
    """The key of one capture, e.g. ``shirts_2_video_03``."""
    return f"{shape}_{garment}_video_{video:02d}"


def frame_file_name(shape: str, garment: int, video: int, frame: int) -> str:
    """The authors' file name of one frame (frames count from 1)."""
    return f"{sequence_id(shape, garment, video)}_{frame:04d}.png"


def split_garment_id(garment: str) -> tuple[str, int]:
    """``shirts_2`` -> ``("shirts", 2)``; raises ValueError naming the id when malformed."""
    shape, _, number = garment.rpartition("_")
    if shape not in SHAPES or not number.isdigit():
        raise UsageError(f"not a garment id: {garment!r} (expected e.g. 'shirts_2')")
    return shape, int(number)
