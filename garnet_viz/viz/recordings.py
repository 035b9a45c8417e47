"""The two views: one sequence frame by frame, and the folds side by side."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import rerun as rr

from garnet_viz.analysis.decisions import decide_video, vote
from garnet_viz.analysis.evaluation import DecisionRules, FoldMap
from garnet_viz.viz.logging import (
    POINT_RADIUS,
    TIMELINE,
    hide_labels,
    log_decisions,
    log_depth_frames,
    log_grey_frames,
    log_map,
    log_text,
    log_vote_curves,
)
from garnet_viz.viz.style import class_colour


@dataclass
class SequenceInput:
    """What the sequence view shows besides the maps: frames and the info panel's text."""

    sequence: str
    depth: np.ndarray | None
    rgb: np.ndarray | None
    info: str


def log_sequence_view(
    rec: rr.RecordingStream, seq: SequenceInput, maps: dict[str, FoldMap], rules: DecisionRules
) -> dict[str, object]:
    """Frames, each task's map with the sequence's points and decisions, vote curves, info.

    Returns each task's decision, so callers can report what was shown.
    """
    if seq.depth is not None:
        log_depth_frames(rec, "/camera/depth", seq.depth)
    if seq.rgb is not None:
        log_grey_frames(rec, "/camera/rgb", seq.rgb)
    decisions = {}
    for task, fold in maps.items():
        points = fold.test_points(seq.sequence)
        truth = int(fold.test[fold.test.sequence == seq.sequence].label.iloc[0])
        decision = decide_video(fold.regions, points, True, rules.min_frame, rules.threshold)
        log_map(rec, f"/{task}/map", fold)
        log_decisions(rec, f"/{task}/map/sequence", points, decision, fold.classes, truth)
        log_vote_curves(rec, f"/{task}/votes", decision, fold.classes, rules.threshold)
        decisions[task] = decision
    log_text(rec, "/info/sequence", seq.info)
    return decisions


def log_fold_grid(
    rec: rr.RecordingStream,
    maps: Sequence[FoldMap],
    rules: DecisionRules,
    info: str,
    root: str = "",
) -> None:
    """Per fold: its map, all its test videos' decision points per frame, and per class the
    share of that class's test videos whose decision point votes right at each frame.
    ``root`` prefixes every entity (e.g. ``/before``), so several grids share a recording."""
    for fold in maps:
        prefix = f"{root}/fold{fold.fold}/{fold.task}"
        log_map(rec, f"{prefix}/map", fold)
        groups = [g for _, g in fold.test.groupby("sequence", sort=True)]
        n = min(len(g) for g in groups)
        dps = np.stack(
            [
                np.cumsum(g[["x", "y"]].to_numpy()[:n], 0) / np.arange(1, n + 1)[:, None]
                for g in groups
            ],
            axis=1,
        )  # (T, V, 2)
        truths = np.array([int(g.label.iloc[0]) for g in groups])
        votes = vote(fold.regions, dps.reshape(-1, 2)).reshape(n, len(groups))
        hide_labels(rec, f"{prefix}/map/test_decision_points")
        rec.send_columns(
            f"{prefix}/map/test_decision_points",
            [rr.TimeColumn(TIMELINE, sequence=np.arange(1, n + 1))],
            rr.Points2D.columns(
                positions=dps.reshape(-1, 2),
                class_ids=np.tile(truths, n),
                radii=np.full(dps.size // 2, POINT_RADIUS),
            ).partition(np.full(n, len(groups))),
        )
        for k, name in enumerate(fold.classes):
            if not (truths == k).any():
                continue
            correct = (votes[:, truths == k] == k).mean(axis=1)
            rec.log(
                f"{prefix}/correct/{name}",
                rr.SeriesLines(colors=[class_colour(k)], names=[name]),
                static=True,
            )
            rec.send_columns(
                f"{prefix}/correct/{name}",
                [rr.TimeColumn(TIMELINE, sequence=np.arange(1, n + 1))],
                rr.Scalars.columns(scalars=correct),
            )
    log_text(rec, f"{root}/info/folds", info)
