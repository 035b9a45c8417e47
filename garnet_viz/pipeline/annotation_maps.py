"""The maps an annotation session shows, made again after each label edit: every fold's
map of a task under the current labels, its test videos' decisions, and for the edited
(weight) task the per-video results, accuracy and relabel hints that follow from them.

An edit moves no point: the maps under new labels reuse the old maps' rows
(``relabel_fold_map``), so recomputing after an edit costs the regions and votes alone.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd

from garnet_viz.analysis.evaluation import (
    FoldDecisions,
    FoldMap,
    decide_fold,
    evaluate_maps,
    fold_map,
    relabel_fold_map,
)
from garnet_viz.analysis.label_quality import relabel_suggestions
from garnet_viz.analysis.report import accuracy_with_intervals
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.analysis.statistics import MIN_GARMENTS, paired_comparison
from garnet_viz.data.labels import LabelSet
from garnet_viz.data.tasks import get_task
from garnet_viz.errors import MissingFile
from garnet_viz.pipeline.compare import paired_videos
from garnet_viz.viz import entities


@dataclass(frozen=True)
class TaskMaps:
    """One task's fold maps as shown, their test videos' decisions, and which garment
    each shown point is (entity path -> garment per instance), for picking."""

    maps: list[FoldMap]
    decided: list[FoldDecisions]
    garments_at: dict[str, np.ndarray]

    @property
    def task(self) -> str | None:
        """The maps' task (None where there are none)."""
        return self.maps[0].task if self.maps else None


NO_MAPS = TaskMaps([], [], {})


def task_maps(
    embeddings: pd.DataFrame,
    labels: LabelSet,
    task: str,
    rules: DecisionRules,
    root: str = "",
    *,
    made: Mapping[tuple[str, int, str], FoldMap] | None = None,
) -> TaskMaps:
    """Every trained fold's map of ``task`` under ``labels`` (depth modality), its entity
    paths under ``root`` (the read-only task's maps have their own); a fold's map taken
    from ``made`` where given (an evaluation's maps, made under the same labels and rules)."""
    part = embeddings[(embeddings.task == task) & (embeddings.modality == "depth")]
    if part.empty:
        raise MissingFile(f"no depth {task} checkpoint: train one with --task {task}")
    classes = get_task(task).classes
    label_of = lambda garment: labels.label(task, garment)  # noqa: E731
    made = made or {}
    maps = [
        made.get((task, int(fold), "depth")) or fold_map(group, classes, label_of, rules)
        for fold, group in part.groupby("fold", sort=True)
    ]
    garments_at = {}
    for m in maps:
        path = entities.fold_map(m.fold, task, root)
        garments_at[entities.map_train(path)] = m.train.garment_id.to_numpy()
        videos = m.test.groupby("sequence", sort=True).garment_id.first().to_numpy()
        garments_at[entities.fold_test_decisions(m.fold, task, root)] = videos
    return TaskMaps(maps, [decide_fold(m, rules) for m in maps], garments_at)


def relabelled(shown: TaskMaps, labels: LabelSet, rules: DecisionRules) -> TaskMaps:
    """The same maps under other labels: the rows (and so the picking) kept, the regions
    and decisions made again."""
    task = shown.task
    label_of = lambda garment: labels.label(task, garment)  # noqa: E731
    maps = [relabel_fold_map(m, label_of, rules) for m in shown.maps]
    return TaskMaps(maps, [decide_fold(m, rules) for m in maps], shown.garments_at)


@dataclass(frozen=True)
class EditedMaps:
    """The edited task's maps under one label version, and what follows from them: the
    per-video results, the accuracy table with its intervals, every garment's held-out
    votes, and the garments flagged (another bin's held-out share beats their own)."""

    shown: TaskMaps
    per_video: pd.DataFrame
    accuracy: pd.DataFrame
    suggestions: pd.DataFrame
    flagged: frozenset[str]

    @property
    def doubtful(self) -> pd.DataFrame:
        """The flagged garments' rows of ``suggestions``."""
        return self.suggestions[self.suggestions.margin > 0]

    @property
    def dp_mean(self) -> float | None:
        """The class-mean DP accuracy (%) of the depth maps, for the change line."""
        column = "depth DP"
        return float(self.accuracy.loc["average", column]) if column in self.accuracy else None


def edited_maps(shown: TaskMaps, labels: LabelSet, rules: DecisionRules) -> EditedMaps:
    """The results of the edited task's maps ``shown`` (made under ``labels``)."""
    task = get_task(shown.task)
    maps = {(m.task, m.fold, m.modality): m for m in shown.maps}
    per_video = evaluate_maps(maps, rules)
    accuracy = accuracy_with_intervals(per_video, task.name, task.classes)
    suggestions = relabel_suggestions(per_video, labels.weight, task.classes)
    flagged = frozenset(suggestions.garment[suggestions.margin > 0])
    return EditedMaps(shown, per_video, accuracy, suggestions, flagged)


@dataclass(frozen=True)
class SessionMaps:
    """Both tasks' maps as a session shows them under one label version and the rules
    they were decided by: the edited task's with its results, and the first other
    task's, read-only (their labels never change here). An edit replaces the whole
    value, so a reader holding one sees one version's maps throughout."""

    edited: EditedMaps
    read_only: TaskMaps
    rules: DecisionRules

    @classmethod
    def make(
        cls,
        embeddings: pd.DataFrame,
        labels: LabelSet,
        task: str,
        rules: DecisionRules,
        *,
        made: Mapping[tuple[str, int, str], FoldMap] | None = None,
    ) -> SessionMaps:
        """Every fold's maps of ``task`` (edited) and of another task in ``embeddings``;
        those in ``made`` (made under ``labels`` and ``rules``) taken as they are."""
        shown = task_maps(embeddings, labels, task, rules, made=made)
        edited = edited_maps(shown, labels, rules)
        return cls(edited, read_only_maps(embeddings, labels, task, rules, made=made), rules)

    def relabelled(self, labels: LabelSet) -> SessionMaps:
        """The same maps with the edited task's under ``labels``."""
        shown = relabelled(self.edited.shown, labels, self.rules)
        return SessionMaps(edited_maps(shown, labels, self.rules), self.read_only, self.rules)


def read_only_maps(
    embeddings: pd.DataFrame,
    labels: LabelSet,
    edited: str,
    rules: DecisionRules,
    *,
    made: Mapping[tuple[str, int, str], FoldMap] | None = None,
) -> TaskMaps:
    """The first other task's maps (shape, beside weight), shown read-only; none where
    the embeddings hold no other task."""
    others = sorted(t for t in embeddings.task.unique() if t != edited)
    if not others:
        return NO_MAPS
    root = entities.READ_ONLY_MAPS
    return task_maps(embeddings, labels, others[0], rules, root, made=made)


def highlight_points(
    grids: Sequence[tuple[TaskMaps, str]], garment: str | None
) -> dict[str, np.ndarray]:
    """Per map path (every fold of each of ``grids``: maps and their entity root), the
    points of ``garment`` there (none where no garment is selected)."""
    out = {}
    for shown, root in grids:
        for m in shown.maps:
            rows = pd.concat([m.train, m.test])
            rows = rows[rows.garment_id == garment] if garment else rows[:0]
            out[entities.fold_map(m.fold, m.task, root)] = rows[["x", "y"]].to_numpy()
    return out


def percent(value: float | None) -> str:
    """An accuracy in the change line."""
    return "n/a" if value is None else f"{value:.1f}%"


def paired_text(before: pd.DataFrame, after: pd.DataFrame) -> str:
    """The same test videos under the labels before and after (depth decision points), in
    a few words: how many each gets right that the other does not, McNemar's p, and the
    difference with its paired garment interval, or why it has none
    (``garment_interval_shown``); "" where they share no video."""
    pairs = paired_videos(before, after)
    if pairs.empty:
        return ""
    c = paired_comparison(pairs)
    if not np.isnan(c.low):
        interval = f"({c.low:+.1f} to {c.high:+.1f})"
    elif c.fewest_garments < MIN_GARMENTS:
        interval = (
            f"(no garment interval: {c.fewest_class} {c.fewest_garments} test garments over "
            f"the folds, fewer than {MIN_GARMENTS})"
        )
    else:
        interval = "(no garment interval: the garments' gains agree, their videos' do not)"
    return (
        f"; paired over {c.videos} videos: {c.a_only} right only before, {c.b_only} only "
        f"after, McNemar p = {c.p_value:.3g}, after - before {c.difference:+.1f} points of "
        f"the videos {interval}"
    )


def change_line(old: int, new: int, note: str, before: EditedMaps, after: EditedMaps) -> str:
    """What an edit changed, for the panel: the versions, the DP class mean before and
    after, and the paired comparison of the same videos."""
    return (
        f"v{old} -> v{new} ({note}): {get_task(after.shown.task).name} DP class mean "
        f"{percent(before.dp_mean)} -> {percent(after.dp_mean)}"
        f"{paired_text(before.per_video, after.per_video)}"
    )
