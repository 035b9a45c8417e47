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
from garnet_viz.analysis.regions import confidence_regions
from garnet_viz.analysis.rules import DecisionRules


def decide_left_out_videos(
    fold: FoldMap, rules: DecisionRules
) -> tuple[pd.DataFrame, FoldDecisions]:
    """One row per video of a fold's training points (truth, prediction, stop frame), each
    decided by decision points against regions refitted without it, and the decisions of
    all of them frame by frame for the folds view."""
    rows, decided, truths = [], [], []
    for sequence, frames in fold.train.groupby("sequence", sort=True):
        truth, d = decide_left_out(fold, sequence, frames, rules)
        rows.append(
            {
                "sequence": sequence,
                "garment_id": frames.garment_id.iloc[0],
                "truth": fold.classes[truth],
                "prediction": fold.classes[d.prediction] if d.prediction != UNKNOWN else "unknown",
                "correct": d.prediction == truth,
                "stop_frame": d.stop_frame,
                "n_frames": len(d.votes),
            }
        )
        decided.append(d)
        truths.append(truth)
    n = min(len(d.votes) for d in decided)
    decisions = FoldDecisions(
        np.array(truths),
        np.stack([d.points[:n] for d in decided], axis=1),
        np.stack([d.votes[:n] for d in decided], axis=1),
    )
    return pd.DataFrame(rows).assign(fold=fold.fold), decisions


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
        seed=label,  # the seed the whole map's region of this class had
        grid=rules.grid,
        fold=fold.fold,
    )
    regions = list(fold.regions.regions)
    regions[label] = refit.regions[0]
    return dataclasses.replace(fold.regions, regions=regions)


def lovo_accuracy(per_video: pd.DataFrame) -> float:
    """The share of videos decided right, in percent."""
    return float(100 * per_video.correct.mean()) if len(per_video) else float("nan")
