"""Relabel the versioned task (weight bins) and recompute its clusters on the existing
embeddings.

No network runs: the weight networks' points stay as they are, and the regions, centres,
contours, decisions and evaluation are recomputed for the new labels in about a second.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from garnet_viz.analysis.evaluation import accuracy_table, evaluate
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.data.label_store import (
    ANY_HEAD,
    LabelStore,
    Version,
    parse_overrides,
    with_overrides,
    with_thresholds,
)
from garnet_viz.data.labels import LabelSet, class_names, label_set_from_table, read_garments_table
from garnet_viz.data.tasks import versioned_task
from garnet_viz.pipeline.database import label_store, open_database
from garnet_viz.pipeline.models import load_embeddings


@dataclass(frozen=True)
class LabelEdit:
    """One edit: new gram thresholds, bins by hand, or a whole garments table."""

    thresholds: tuple[float, ...] | None = None
    overrides: tuple[str, ...] | None = None  # "towels_3=medium"
    table: Path | None = None
    note: str = ""

    def describe(self) -> str:
        """The edit as its command-line options, the default note."""
        parts = {"thresholds": self.thresholds, "set": self.overrides, "from": self.table}
        return self.note or " ".join(
            f"--{k} {','.join(map(str, v)) if isinstance(v, tuple) else v}"
            for k, v in parts.items()
            if v
        )


def open_store(root: str | Path) -> LabelStore:
    """The database's store, holding its own labels as version 1 if it was empty."""
    store = label_store(root)
    if store.head() is None:
        labels = open_database(root).labels
        store.commit(labels, f"initial labels ({labels.source})")
    return store


def edited_labels(current: LabelSet, edit: LabelEdit) -> LabelSet:
    """The label set an edit makes from the current one (LabelError naming a bad value)."""
    if edit.thresholds:
        return with_thresholds(current, edit.thresholds)
    if edit.overrides:
        return with_overrides(current, parse_overrides(list(edit.overrides)))
    if edit.table is not None:
        return label_set_from_table(read_garments_table(edit.table))
    raise ValueError("an edit needs thresholds, bins by hand, or a garments table")


def commit_edit(
    store: LabelStore, labels: LabelSet, note: str, expected_head: int | None = ANY_HEAD
) -> Version | None:
    """Store ``labels`` as a new version; None (and nothing written) when they are the
    current version's already. ``expected_head``: the version the edit was made on
    (``StaleLabels`` if another writer moved on since)."""
    if store.unchanged(labels):
        return None
    return store.commit(labels, note, expected_head)


@dataclass
class RelabelReport:
    """What changed between two label sets, on the same embeddings."""

    moved: pd.DataFrame  # garment, before, after
    accuracy: pd.DataFrame  # accuracy per class, before and after
    changed_videos: pd.DataFrame  # videos whose prediction changed
    before: pd.DataFrame  # per-video results, old labels
    after: pd.DataFrame  # per-video results, new labels


def relabelled_results(
    embeddings: pd.DataFrame, labels: LabelSet, rules: DecisionRules
) -> pd.DataFrame:
    """Per-video results of the versioned task under these labels on these embeddings."""
    task = versioned_task().name
    part = embeddings[embeddings.task == task]
    if part.empty:
        raise FileNotFoundError(f"no {task} checkpoint: train one with --task {task}")
    return evaluate(part, class_names, lambda t: lambda gid: labels.label(t, gid), rules)


def compare(
    embeddings: pd.DataFrame, old: LabelSet, new: LabelSet, rules: DecisionRules
) -> RelabelReport:
    """Recompute the results for both label sets and say what changed."""
    moved = pd.DataFrame(
        [
            (g, old.weight.get(g), new.weight.get(g))
            for g in sorted(set(old.weight) | set(new.weight))
            if old.weight.get(g) != new.weight.get(g)
        ],
        columns=["garment", "before", "after"],
    )
    before = relabelled_results(embeddings, old, rules)
    after = relabelled_results(embeddings, new, rules)
    task = versioned_task()
    accuracy = (
        accuracy_table(before, task.name, task.classes)
        .add_suffix(" before")
        .join(accuracy_table(after, task.name, task.classes).add_suffix(" after"))
    )
    keys = ["task", "modality", "fold", "method", "sequence"]
    both = before.merge(after, on=keys, suffixes=("_before", "_after"))
    changed = both[
        (both.prediction_before != both.prediction_after) | (both.truth_before != both.truth_after)
    ]
    columns = keys + ["truth_before", "truth_after", "prediction_before", "prediction_after"]
    return RelabelReport(moved, accuracy, changed[columns].reset_index(drop=True), before, after)


def recompute(
    root: str | Path, checkpoints: str | Path, old: Version, new: Version, rules: DecisionRules
) -> RelabelReport:
    """The report of moving from version ``old`` to ``new`` on the cached embeddings."""
    db = open_database(root, new.labels)
    embeddings = load_embeddings(root, checkpoints, db, check_labels=False)
    return compare(embeddings, old.labels, new.labels, rules)
