"""The settings of regions and decisions, recorded with every result.

``paper`` and ``exact`` say how a class's region is made (see ``regions``); the stop rule
says when a video's prediction is taken: ``first`` is the paper's text (the first frame
from ``min_frame`` on where one class holds ``threshold`` of the votes), ``final`` is the
authors' published code (the class holding ``threshold`` at the video's last frame).
``grid`` matters in ``paper`` mode only: ``fitted`` sizes the contour grid to the points,
``authors`` is the fixed grid of the published code (``early_stop`` in GarNet's
Continuous_Perception.py), ``authors-folds`` the fixed grid of each fold in the authors'
KCNet-GarNet-ROS ``main.py`` (``confid_circs``); either can clip a region.
``resample_seed`` also matters in ``paper`` mode only: the seed of the 1,000 points the
level of each class's region is read from (class k draws with ``resample_seed + k``); the
authors' code draws them unseeded, so their level, and a fold's accuracy, vary with it.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

from garnet_viz.errors import UsageError

MODES: tuple[str, ...] = ("paper", "exact")
STOP_RULES: tuple[str, ...] = ("first", "final")
GRIDS: tuple[str, ...] = ("fitted", "authors", "authors-folds")
MIN_FRAME = 20
THRESHOLD = 0.8


@dataclass(frozen=True)
class DecisionRules:
    """How regions are made and how votes become a prediction; checked on construction."""

    mode: str = "exact"
    mass: float = 0.95
    min_frame: int = MIN_FRAME
    threshold: float = THRESHOLD
    stop_rule: str = "first"
    grid: str = "fitted"
    resample_seed: int = 0

    def __post_init__(self) -> None:
        choices = {"mode": MODES, "stop_rule": STOP_RULES, "grid": GRIDS}
        for name, allowed in choices.items():
            if getattr(self, name) not in allowed:
                raise UsageError(f"{name} {getattr(self, name)!r}: expected one of {allowed}")
        if not 0 < self.mass < 1:
            raise UsageError(f"mass {self.mass}: expected a share between 0 and 1 (e.g. 0.95)")
        if not 0 < self.threshold <= 1:
            raise UsageError(f"threshold {self.threshold}: expected a share in (0, 1]")
        if self.min_frame < 1:
            raise UsageError(f"min_frame {self.min_frame}: frames count from 1")
        if self.grid != "fitted" and self.mode != "paper":
            raise UsageError("the authors' fixed contour grid is a paper-mode option")
        if self.resample_seed < 0:
            raise UsageError(f"resample_seed {self.resample_seed}: expected 0 or more")
        if self.resample_seed and self.mode != "paper":
            raise UsageError("the resample seed is a paper-mode option: exact mode draws none")

    def as_dict(self) -> dict:
        """The rules as plain values, for results files."""
        return asdict(self)

    def describe(self) -> str:
        """One line for reports and info panels."""
        grid = {
            "authors": ", the authors' fixed grid",
            "authors-folds": ", the authors' grid of each fold",
        }.get(self.grid, "")
        if self.resample_seed:
            grid += f", resample seed {self.resample_seed}"
        return (
            f"{self.mode} regions at {self.mass:.0%}{grid}; stop rule {self.stop_rule} "
            f"({self.threshold:.0%} from frame {self.min_frame})"
        )
