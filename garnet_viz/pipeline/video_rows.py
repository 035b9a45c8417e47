"""The Videos tab's rows: every test video of every fold with each task's decision (decision
points), wrong ones first, and with two runs compared, both runs' decisions and which way
they flipped."""

from __future__ import annotations

from collections.abc import Mapping

import pandas as pd

from garnet_viz.data.tasks import task_names
from garnet_viz.pipeline.page_state import PairDecision, TaskDecision, VideoRow
from garnet_viz.pipeline.views import video_index

RIGHT_TO_WRONG, WRONG_TO_RIGHT = "right->wrong", "wrong->right"

Pairs = Mapping[tuple[str, int], Mapping[str, PairDecision]]  # (sequence, fold) -> task -> both


def video_rows(results: pd.DataFrame, pairs: Pairs | None = None) -> tuple[VideoRow, ...]:
    """One row per test video of ``results`` (per-video results of both tasks), wrong ones
    first; with ``pairs`` (two runs), per task both runs' decisions where both decide it,
    and per row which way they flipped (``flips``)."""
    tasks = [t for t in task_names() if t in set(results.task)]
    rows = []
    for r in video_index(results, tasks).to_dict("records"):  # its columns named by task
        sequence, fold = str(r["sequence"]), int(r["fold"])
        both = {t: p for t, p in (pairs or {}).get((sequence, fold), {}).items() if t in tasks}
        decided = {t: _decision(r, t, both.get(t)) for t in tasks}
        moved = None if pairs is None else tuple(flips(both))
        flipped = None if moved is None else bool(moved)
        rows.append(
            VideoRow(sequence, fold, bool(r["wrong"]), **decided, flips=moved, flipped=flipped)
        )
    return tuple(rows)


def _decision(row: dict, task: str, pair: PairDecision | None) -> TaskDecision:
    """One task's decision from a row of ``views.video_index``."""
    truth, predicted = row[f"{task} truth"], row[f"{task} predicted"]
    stop, share = row[f"{task} stop"], row[f"{task} share"]
    return TaskDecision(
        truth=truth,
        prediction=predicted,
        correct=predicted == truth,
        stop_frame=None if pd.isna(stop) else int(stop),
        share=None if pd.isna(share) else float(share),
        pair=pair,
    )


def flips(pairs: Mapping[str, PairDecision]) -> list[str]:
    """Which way a video's decisions moved from A to B, over its tasks (none, one, or
    both ways where two tasks moved differently)."""
    moved = {
        RIGHT_TO_WRONG if p.a_correct else WRONG_TO_RIGHT
        for p in pairs.values()
        if p.a_correct != p.b_correct
    }
    return sorted(moved)
