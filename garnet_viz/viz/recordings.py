"""The two views' logging: one sequence frame by frame, and the folds side by side.

Everything shown was decided by the analysis layer; this module only logs it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import rerun as rr

from garnet_viz.analysis.decisions import VideoDecision
from garnet_viz.analysis.evaluation import FoldDecisions, FoldMap
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.viz import entities
from garnet_viz.viz.logging import (
    POINT_RADIUS,
    TIMELINE,
    hide_labels,
    log_decisions,
    log_depth_frames,
    log_grey_pngs,
    log_map,
    log_series_styles,
    log_text,
    log_vote_curves,
)
from garnet_viz.viz.style import class_colours


@dataclass
class SequenceInput:
    """What the sequence view shows besides the maps: the 8-bit depth frames (T, H, W),
    the grey frames' stored PNGs and the info panel's text."""

    sequence: str
    depth: np.ndarray | None
    rgb_png: list[bytes] | None
    info: str


def log_sequence_view(
    rec: rr.RecordingStream,
    seq: SequenceInput,
    maps: dict[str, FoldMap],
    decisions: dict[str, VideoDecision],
    rules: DecisionRules,
    *,
    root: str = "",
) -> None:
    """Frames, each task's map with the sequence's points and decisions, vote curves, info;
    all but the frames under ``root`` (e.g. ``/a``), so that two runs' maps of one sequence
    share a recording and its frames."""
    if seq.depth is not None:
        log_depth_frames(rec, entities.CAMERA_DEPTH, seq.depth)
    if seq.rgb_png:
        log_grey_pngs(rec, entities.CAMERA_RGB, seq.rgb_png)
    for task, fold in maps.items():
        points = fold.test_points(seq.sequence)
        truth = fold.test_label(seq.sequence)
        log_map(rec, entities.task_map(task, root), fold)
        log_decisions(rec, entities.sequence_points(task, root), points, decisions[task], truth)
        log_vote_curves(rec, task, decisions[task], fold.classes, rules, root=root)
    log_text(rec, entities.sequence_info(root), seq.info)


def log_fold_grid(
    rec: rr.RecordingStream,
    maps: Sequence[FoldMap],
    decided: Sequence[FoldDecisions],
    info: str,
    root: str = "",
) -> None:
    """Per fold: its map, all its test videos' decision points per frame, and per class the
    share of that class's test videos whose decision point votes right at each frame.
    ``root`` prefixes every entity (e.g. ``/before``), so several grids share a recording."""
    for fold, decisions in zip(maps, decided, strict=True):
        log_map(rec, entities.fold_map(fold.fold, fold.task, root), fold)
        n, videos, _ = decisions.decision_points.shape
        path = entities.fold_test_decisions(fold.fold, fold.task, root)
        hide_labels(rec, path)
        rec.send_columns(
            path,
            [rr.TimeColumn(TIMELINE, sequence=np.arange(1, n + 1))],
            rr.Points2D.columns(
                positions=decisions.decision_points.reshape(-1, 2),
                class_ids=np.tile(decisions.truths, n),
                colors=class_colours(np.tile(decisions.truths, n)),
                radii=np.full(n * videos, POINT_RADIUS),
            ).partition(np.full(n, videos)),
        )
        correct = entities.fold_correct(fold.fold, fold.task, root)
        shown = [k for k in range(len(fold.classes)) if (decisions.truths == k).any()]
        log_series_styles(rec, correct, fold.classes, shown)
        for k in shown:
            rec.send_columns(
                f"{correct}/{fold.classes[k]}",
                [rr.TimeColumn(TIMELINE, sequence=np.arange(1, n + 1))],
                rr.Scalars.columns(scalars=decisions.correct_share(k)),
            )
    log_text(rec, entities.folds_info(root), info)
