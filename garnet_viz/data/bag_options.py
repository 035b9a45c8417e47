"""What to read from a recorded bag and how to store it: the options ``import-bag`` and
``live --bag`` share, checked once (kept apart from the reading, so that the command line
is built without rosbags)."""

from __future__ import annotations

from dataclasses import dataclass

from garnet_viz.data.depth_formats import DEPTH_FORMATS
from garnet_viz.errors import UsageError

# The topics of the authors' capture node (a ROS openni/astra camera driver's names).
DEPTH_TOPIC = "/camera/depth/image_raw"
RGB_TOPIC = "/camera/rgb/image_raw"


@dataclass(frozen=True)
class BagOptions:
    """What to read from a bag and how: its topics (``rgb_topic`` None: depth alone), the
    pairing's ``slop_s``, the database's ``rate`` and ``frames`` from ``start_s`` after the
    first depth message, and how depth is stored (``depth_format``)."""

    depth_topic: str = DEPTH_TOPIC
    rgb_topic: str | None = RGB_TOPIC
    slop_s: float = 0.01
    rate: float = 10.0
    frames: int = 60
    start_s: float = 0.0
    depth_format: str = "mm16"

    def __post_init__(self) -> None:
        checks = [
            (self.rate > 0, f"--rate {self.rate:g}: frames a second must be above 0"),
            (self.frames >= 1, f"--frames {self.frames}: at least 1"),
            (self.slop_s >= 0, f"--slop {self.slop_s:g}: seconds, 0 or more"),
            (self.start_s >= 0, f"--start {self.start_s:g}: seconds after the first frame"),
            (self.depth_topic != self.rgb_topic, f"depth and rgb topics are both {self.rgb_topic}"),
            (
                self.depth_format in DEPTH_FORMATS,
                f"--depth-format {self.depth_format!r}: one of {', '.join(DEPTH_FORMATS)}",
            ),
        ]
        for ok, message in checks:
            if not ok:
                raise UsageError(message)
