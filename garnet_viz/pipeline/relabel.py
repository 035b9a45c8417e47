"""Relabel the versioned task (weight bins) and recompute its clusters on the existing
embeddings.

No network runs: the weight networks' points stay as they are, and the regions, centres,
contours, decisions and evaluation are recomputed for the new labels in about a second.
"""

from __future__ import annotations

import contextlib
import dataclasses
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from garnet_viz.analysis.evaluation import evaluate
from garnet_viz.analysis.report import accuracy_with_intervals
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.data.label_store import (
    ANY_HEAD,
    LabelStore,
    StaleLabels,
    Version,
    parse_overrides,
    with_overrides,
    with_thresholds,
)
from garnet_viz.data.labels import LabelSet, class_names, label_set_from_table, read_garments_table
from garnet_viz.data.tasks import versioned_task
from garnet_viz.errors import MissingFile, UsageError
from garnet_viz.model.checkpoint_meta import CheckpointMeta
from garnet_viz.model.configs import TrainConfig, get_config
from garnet_viz.model.configs import with_overrides as with_settings
from garnet_viz.pipeline.database import Database, label_store, own_labels
from garnet_viz.pipeline.models import Networks, TrainJob, train_many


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
    """The database's store for an edit, holding its own labels as version 1 if it was
    empty (no HEAD and no version); a damaged store is refused (LabelError naming the
    file) before anything is written."""
    store = label_store(root)
    if store.head() is None:
        labels = own_labels(root)
        # expected empty: where another writer stored its first version meanwhile, it stays
        with contextlib.suppress(StaleLabels):
            store.commit(labels, f"initial labels ({labels.source})", expected_head=None)
    return store


def current_or_own(root: str | Path) -> tuple[Version | None, LabelSet]:
    """The current version and its labels, or (None, the database's own labels) where
    the store is empty: what a command that only reads works on (it writes nothing)."""
    store = label_store(root)
    if store.head() is None:
        return None, own_labels(root)
    current = store.current()
    return current, current.labels


def edited_labels(current: LabelSet, edit: LabelEdit) -> LabelSet:
    """The label set an edit makes from the current one (LabelError naming a bad value)."""
    if edit.thresholds:
        return with_thresholds(current, edit.thresholds)
    if edit.overrides:
        return with_overrides(current, parse_overrides(list(edit.overrides)))
    if edit.table is not None:
        return label_set_from_table(read_garments_table(edit.table))
    raise UsageError("an edit needs thresholds, bins by hand, or a garments table")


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
    accuracy: pd.DataFrame  # accuracy per class before and after, each with its interval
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
        raise MissingFile(f"no {task} checkpoint: train one with --task {task}")
    return evaluate(part, class_names, lambda t: lambda garment: labels.label(t, garment), rules)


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
        accuracy_with_intervals(before, task.name, task.classes)
        .add_prefix("before ")
        .join(accuracy_with_intervals(after, task.name, task.classes).add_prefix("after "))
    )
    keys = ["task", "modality", "fold", "method", "sequence"]
    both = before.merge(after, on=keys, suffixes=("_before", "_after"))
    changed = both[
        (both.prediction_before != both.prediction_after) | (both.truth_before != both.truth_after)
    ]
    columns = keys + ["truth_before", "truth_after", "prediction_before", "prediction_after"]
    return RelabelReport(moved, accuracy, changed[columns].reset_index(drop=True), before, after)


def _as_text(value) -> str:
    """A setting's value as ``--set`` takes it (``with_settings`` parses it back)."""
    if value is None:
        return "none"
    if isinstance(value, bool):
        return str(value).lower()
    return repr(value) if isinstance(value, float) else str(value)


def recorded_recipe(meta: CheckpointMeta) -> dict:
    """Every setting a network was trained with, as its checkpoint records them; a setting
    the checkpoint predates at its default, which is what training did before it existed.
    A setting this version does not know is refused, naming it: it could not be honoured."""
    fields = dataclasses.fields(TrainConfig)
    known = {f.name for f in fields}
    recorded = meta.train_config
    unknown = sorted(set(recorded) - known)
    if unknown:
        raise UsageError(
            f"{meta.task} fold {meta.fold} was trained with settings this version does "
            f"not know ({', '.join(unknown)}): retrain it with the version that wrote it"
        )
    defaults = {f.name: f.default for f in fields if f.default is not dataclasses.MISSING}
    return {**defaults, **recorded}


def retrain_job(meta: CheckpointMeta, folder: Path) -> TrainJob:
    """The job that trains a network again as it was trained, for the current labels: its
    named config with every setting it was trained with (``--set`` overrides included),
    its modality, validation and backbone, into the folder it is in. ValueError where the
    recipe cannot be rebuilt exactly."""
    recipe = recorded_recipe(meta)
    base = get_config(meta.config)
    overrides = {k: _as_text(v) for k, v in recipe.items() if k != "name" and v != getattr(base, k)}
    rebuilt = with_settings(base, overrides).as_dict()
    if rebuilt != recipe:
        changed = sorted(k for k in recipe if rebuilt.get(k) != recipe[k])
        raise UsageError(
            f"{meta.task} fold {meta.fold}: its recipe cannot be rebuilt ({', '.join(changed)})"
        )
    weights = meta.backbone_weights or ""
    return TrainJob(
        [meta.task],
        [meta.fold],
        config=meta.config,
        modality=meta.modality,
        epochs=None,
        out=Path(folder),
        backbone_weights=Path(weights) if weights else None,
        freeze=bool(meta.frozen) and not meta.backbone_from,
        validation=meta.validation,
        overrides=overrides,
    )


@dataclass(frozen=True)
class Retraining:
    """The versioned task's networks of a checkpoint folder to train again for new labels."""

    jobs: list[tuple[Path, TrainJob]]  # (checkpoint, the job that trains it again)
    imported: list[Path]  # imported networks: trained on no labels of this database


def retraining(db: Database, networks: Networks) -> Retraining:
    """Each of the versioned task's ``networks`` (of the open database) whose labels are
    not ``db``'s, with the job that trains it again with its own recipe; checked
    before anything trains (a job that would write another file is refused)."""
    task = versioned_task().name
    jobs, imported = [], []
    for path, meta in networks.checkpoints:
        if meta.task != task:
            continue
        if meta.label_fingerprint is None:
            imported.append(path)
            continue
        if meta.label_fingerprint == db.labels.fingerprint:
            continue
        job = retrain_job(meta, path.parent)
        target = job.requests(db)[-1].path
        if target != path:
            raise UsageError(f"{path}: training it again would write {target.name} instead")
        jobs.append((path, job))
    return Retraining(jobs, imported)


def retrain(db: Database, networks: Networks, report=print) -> list[Path]:
    """Train the versioned task's ``networks`` again for the open database's labels,
    each with the recipe it was trained with (a shared map saved again in seconds, a
    weight network of its own trained for minutes); returns the checkpoints written."""
    plan = retraining(db, networks)
    for path in plan.imported:
        report(f"kept {path}: imported, trained on no labels of this database")
    written = []
    for path, job in plan.jobs:
        settings = "".join(f", {k}={v}" for k, v in job.overrides.items())
        report(f"making {path.name} again with its recipe ({job.config} config{settings}) ...")
        written += train_many(db, job)
    return written
