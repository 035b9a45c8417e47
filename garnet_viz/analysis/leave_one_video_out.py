"""Decisions on a map of seen garments: each video decided by the regions of all the others.

A map that holds training points only (the authors' published maps) has no held-out
garment to test. What can be measured is the map itself: leave one video out, fit its
class's region again without it (the other classes' regions do not hold it anyway), and
decide it by the paper's rules. These are seen garments, not the paper's test protocol.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from garnet_viz.analysis.decisions import UNKNOWN, VideoDecision, decide_video
from garnet_viz.analysis.evaluation import FoldDecisions, FoldMap
from garnet_viz.analysis.kde_grid import kde_at, kde_on_grid
from garnet_viz.analysis.regions import (
    PAPER_SCALE,
    ClassRegion,
    _class_kde,
    _contours,
    _paper_grid,
    binned_kde_grid,
    confidence_regions,
    mass_level,
)
from garnet_viz.analysis.rules import DecisionRules


def decide_left_out_videos(
    fold: FoldMap, rules: DecisionRules
) -> tuple[pd.DataFrame, FoldDecisions]:
    """One row per video of a fold's training points (truth, prediction, stop frame), each
    decided by decision points against regions refitted without it, and the decisions of
    all of them frame by frame for the folds view. The same decisions as
    :func:`decide_left_out` video by video, with the table split into arrays once and each
    refit making only what membership reads (see :class:`LeftOut`)."""
    left_out = LeftOut(fold, rules)
    rows, decided, truths = [], [], []
    for video in left_out.videos:
        d = decide_video(left_out.regions_without(video), video.points, rules)
        rows.append(
            {
                "sequence": video.sequence,
                "garment_id": video.garment_id,
                "truth": fold.classes[video.label],
                "prediction": fold.classes[d.prediction] if d.prediction != UNKNOWN else "unknown",
                "correct": d.prediction == video.label,
                "stop_frame": d.stop_frame,
                "n_frames": len(d.votes),
            }
        )
        decided.append(d)
        truths.append(video.label)
    n = min(len(d.votes) for d in decided)
    decisions = FoldDecisions(
        np.array(truths),
        np.stack([d.points[:n] for d in decided], axis=1),
        np.stack([d.votes[:n] for d in decided], axis=1),
    )
    return pd.DataFrame(rows).assign(fold=fold.fold), decisions


@dataclasses.dataclass(frozen=True)
class LeftOutVideo:
    """One training video: its name, garment, class and points in frame order."""

    sequence: str
    garment_id: str
    label: int
    points: np.ndarray


class LeftOut:
    """A fold's training points as arrays per class, to refit one class without one video.

    A refit holds the points of its class but the video's, in the table's order (the
    paper mode's resample draws by position), and makes what membership reads: in paper
    mode the level and the contour polygon, from the KDE at the resampled points and on
    the grid by matrix products (``kde_grid``); in exact mode the binned density and its
    level, without the contour lines that only drawing uses.
    """

    def __init__(self, fold: FoldMap, rules: DecisionRules) -> None:
        self.fold, self.rules = fold, rules
        train = fold.train
        labels = train.label.to_numpy()
        sequences = train.sequence.to_numpy()
        points = train[["x", "y"]].to_numpy(np.float64)
        self.members = {k: (points[labels == k], sequences[labels == k]) for k in np.unique(labels)}
        order = train.sort_values(["sequence", "frame"], kind="stable")
        self.videos = [
            LeftOutVideo(
                str(name),
                str(rows.garment_id.iloc[0]),
                int(rows.label.iloc[0]),
                rows[["x", "y"]].to_numpy(np.float64),
            )
            for name, rows in order.groupby("sequence", sort=True)
        ]

    def regions_without(self, video: LeftOutVideo):
        """The fold's regions with the video's class fitted again without it."""
        points, sequences = self.members[video.label]
        rest = points[sequences != video.sequence]
        region = self._refit(rest, video.label)
        regions = list(self.fold.regions.regions)
        regions[video.label] = region
        return dataclasses.replace(self.fold.regions, regions=regions)

    def _refit(self, rest: np.ndarray, label: int) -> ClassRegion:
        name, rules = self.fold.classes[label], self.rules
        if len(rest) < 3:  # as the whole refit: nothing, or too few to draw
            return confidence_regions(
                rest, np.zeros(len(rest), int), (name,), rules.mode, rules.mass
            ).regions[0]
        if rules.mode == "paper":
            return _paper_membership(name, rest, rules, rules.resample_seed + label, self.fold.fold)
        kde = _class_kde(name, rest)
        grid = binned_kde_grid(rest, kde)
        return ClassRegion(name, rest.mean(0), mass_level(grid, rules.mass), [], kde, grid=grid)


def _paper_membership(
    name: str, points: np.ndarray, rules: DecisionRules, seed: int, fold: int
) -> ClassRegion:
    """The paper-mode region of ``confidence_regions`` (its seed the rules' resample seed
    plus the class index, as the whole map's) from the same KDE and resample, its density
    at the resampled points and on the grid by matrix products (``kde_grid``: scipy's
    values to ~1e-13, in a tenth of the time, which a region refitted for each of a fold's
    videos needs)."""
    scaled = points * PAPER_SCALE
    kde = _class_kde(name, scaled)
    sample = kde.resample(1000, seed=np.random.default_rng(seed))
    xs, ys = _paper_grid(scaled, rules.grid, fold)
    level = float(np.percentile(kde_at(kde, sample), 100 * (1 - rules.mass)))
    lines = _contours(xs, ys, kde_on_grid(kde, xs, ys), level)
    polygon = lines[0] if lines else np.zeros((0, 2))
    contours = [polygon / PAPER_SCALE] if lines else []
    return ClassRegion(name, points.mean(0), level, contours, kde, polygon=polygon)


def decide_left_out(
    fold: FoldMap, sequence: str, frames: pd.DataFrame, rules: DecisionRules
) -> tuple[int, VideoDecision]:
    """One video of the fold's training points (its rows ``frames``): its class, and its
    decision by decision points against the regions refitted without it."""
    truth = int(frames.label.iloc[0])
    points = frames.sort_values("frame")[["x", "y"]].to_numpy()
    return truth, decide_video(regions_without(fold, sequence, truth, rules), points, rules)


def regions_without(fold: FoldMap, sequence: str, label: int, rules: DecisionRules):
    """The fold's regions with the class ``label`` fitted again without one video."""
    train = fold.train
    rest = train[(train.label == label) & (train.sequence != sequence)]
    refit = confidence_regions(
        rest[["x", "y"]].to_numpy(),
        np.zeros(len(rest), int),
        (fold.classes[label],),
        rules.mode,
        rules.mass,
        seed=rules.resample_seed + label,  # the seed the whole map's region of this class had
        grid=rules.grid,
        fold=fold.fold,
    )
    regions = list(fold.regions.regions)
    regions[label] = refit.regions[0]
    return dataclasses.replace(fold.regions, regions=regions)


def lovo_accuracy(per_video: pd.DataFrame) -> float:
    """The share of videos decided right, in percent."""
    return float(100 * per_video.correct.mean()) if len(per_video) else float("nan")
