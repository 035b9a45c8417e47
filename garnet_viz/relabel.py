"""Relabel weight bins and recompute the weight clusters on the existing embeddings.

No network runs: the weight networks' points stay as they are, and the regions, centres,
contours, decisions and evaluation are recomputed for the new labels in about a second.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from garnet_viz.analysis.evaluation import DecisionRules, accuracy_table, evaluate
from garnet_viz.data.label_store import Version
from garnet_viz.data.labels import LabelSet, class_names
from garnet_viz.workflow import load_embeddings, open_database


@dataclass
class RelabelReport:
    """What changed between two label sets, on the same embeddings."""

    moved: pd.DataFrame  # garment, before, after
    accuracy: pd.DataFrame  # weight accuracy per bin, before and after
    changed_videos: pd.DataFrame  # videos whose prediction changed
    before: pd.DataFrame  # per-video results, old labels
    after: pd.DataFrame  # per-video results, new labels


def weight_results(
    embeddings: pd.DataFrame, labels: LabelSet, rules: DecisionRules
) -> pd.DataFrame:
    """Per-video weight results of these labels on these embeddings."""
    weight = embeddings[embeddings.task == "weight"]
    if weight.empty:
        raise FileNotFoundError("no weight checkpoint: train one with --task weight")
    return evaluate(weight, class_names, lambda task: lambda gid: labels.label(task, gid), rules)


def compare(
    embeddings: pd.DataFrame, old: LabelSet, new: LabelSet, rules: DecisionRules
) -> RelabelReport:
    """Recompute the weight results for both label sets and say what changed."""
    moved = pd.DataFrame(
        [
            (g, old.weight.get(g), new.weight.get(g))
            for g in sorted(set(old.weight) | set(new.weight))
            if old.weight.get(g) != new.weight.get(g)
        ],
        columns=["garment", "before", "after"],
    )
    before = weight_results(embeddings, old, rules)
    after = weight_results(embeddings, new, rules)
    classes = class_names("weight")
    accuracy = (
        accuracy_table(before, "weight", classes)
        .add_suffix(" before")
        .join(accuracy_table(after, "weight", classes).add_suffix(" after"))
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
