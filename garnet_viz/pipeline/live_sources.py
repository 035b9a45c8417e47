"""What a live run decides: a recorded sequence, a watched folder or a recorded bag, and
the fold whose maps decide it."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from garnet_viz.data.bag_options import BagOptions
from garnet_viz.data.live_frames import frames_in_folder, frames_of_sequence
from garnet_viz.errors import UsageError
from garnet_viz.pipeline.database import fold_of_sequence


@dataclass(frozen=True)
class LiveSource:
    """Where frames come from: a recorded ``sequence`` replayed at ``rate`` frames per
    second (0: as fast as possible), PNGs written into ``watch``, or a recorded ``bag``
    (its paths) read as ``bag_options`` say and played at ``speed`` (1: real time, 0: as
    fast as possible)."""

    sequence: str | None = None
    watch: Path | None = None
    rate: float = 10.0
    timeout_s: float = 10.0
    bag: tuple[Path, ...] | None = None
    bag_options: BagOptions = BagOptions()
    speed: float = 1.0

    def __post_init__(self) -> None:
        if sum(x is not None for x in (self.sequence, self.watch, self.bag)) != 1:
            raise UsageError("live needs exactly one source: a sequence, a folder or a bag")

    def frames(self, db, fold: int | None, report) -> tuple[int, Iterator]:
        """The fold whose maps decide, and the frames; a missing folder or a bad bag is
        refused here, before any network is loaded."""
        if self.watch is not None:
            return fold or 1, frames_in_folder(self.watch, self.timeout_s)
        if self.bag is not None:
            from garnet_viz.data.bag_playback import play_bag

            return fold or 1, play_bag(self.bag, self.bag_options, speed=self.speed, report=report)
        paths = db.index.frame_paths(self.sequence)
        return fold or fold_of_sequence(db, self.sequence), frames_of_sequence(paths, self.rate)
