"""The steps the commands and app.py share: open a database, train, embed, evaluate.

Plain functions over the data, model and analysis layers, so that the CLI, app.py and a
notebook run the same code and nothing is computed in two places.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from garnet_viz.analysis.evaluation import DecisionRules, FoldMap, evaluate, fold_map
from garnet_viz.data.folds import Fold, make_folds
from garnet_viz.data.index import DatabaseIndex, index_database
from garnet_viz.data.label_store import LabelStore
from garnet_viz.data.labels import LabelSet, class_names, default_label_set
from garnet_viz.data.synth.database import is_simulated
from garnet_viz.model.checkpoints import read_checkpoint
from garnet_viz.model.configs import get_config
from garnet_viz.model.embeddings import embed_database
from garnet_viz.model.training import TrainRequest, train
from garnet_viz.model.triplets import triplet_accuracy


@dataclass
class Database:
    """An indexed database with its current labels and folds."""

    index: DatabaseIndex
    labels: LabelSet
    folds: list[Fold]

    def fold(self, number: int) -> Fold:
        for fold in self.folds:
            if fold.number == number:
                return fold
        raise ValueError(f"no fold {number}: folds are {[f.number for f in self.folds]}")


def label_store(root: str | Path) -> LabelStore:
    """The versioned weight labels of a database (``ROOT/labels/``)."""
    return LabelStore(Path(root) / "labels")


def current_labels(root: str | Path, garment_ids: Sequence[str]) -> LabelSet:
    """The current stored version, else the database's own labels."""
    store = label_store(root)
    if store.head() is not None:
        return store.current().labels
    return default_label_set(root, garment_ids)


def open_database(root: str | Path, labels: LabelSet | None = None) -> Database:
    """Index ``root`` and attach its label set (or the one given) and its folds."""
    index = index_database(root)
    garment_ids = list(index.garments.index)
    return Database(index, labels or current_labels(root, garment_ids), make_folds(garment_ids))


def train_many(
    root,
    tasks: Sequence[str],
    folds: Sequence[int] | None,
    config: str = "cpu",
    modality: str = "depth",
    epochs: int | None = None,
    device: str = "cpu",
    out: Path = Path("checkpoints"),
    backbone_weights: Path | None = None,
    freeze: bool = False,
    progress: bool = True,
) -> list[Path]:
    """Train each task on each fold (None: all folds); returns the checkpoint paths."""
    db = open_database(root)
    out.mkdir(parents=True, exist_ok=True)
    numbers = folds or [f.number for f in db.folds]
    paths = []
    for task in tasks:
        for number in numbers:
            request = TrainRequest(
                task,
                db.fold(number),
                get_config(config, epochs),
                modality,
                device,
                Path(out),
                backbone_weights,
                freeze,
            )
            paths.append(train(db.index, db.labels, request, progress))
    return paths


def checkpoint_paths(folder: str | Path) -> list[Path]:
    """The finished checkpoints in a folder (not the ``.partial`` ones)."""
    folder = Path(folder)
    paths = sorted(p for p in folder.glob("*.pt") if not p.name.endswith(".partial.pt"))
    if not paths:
        raise FileNotFoundError(f"no checkpoint (*.pt) in {folder}: run garnet-viz train first")
    return paths


def usable_checkpoint_metas(db: Database, folder: str | Path) -> list[tuple[Path, dict]]:
    """(path, metadata) of the checkpoints in ``folder`` trained on this database (others
    are left alone); each file is read once."""
    found = [(p, read_checkpoint(p)["meta"]) for p in checkpoint_paths(folder)]
    return [(p, m) for p, m in found if m["database_fingerprint"] == db.index.fingerprint]


def usable_checkpoints(db: Database, folder: str | Path) -> list[Path]:
    """Checkpoints in ``folder`` trained on this database (others are left alone)."""
    return [p for p, _ in usable_checkpoint_metas(db, folder)]


def load_embeddings(
    root, checkpoints: str | Path, db: Database | None = None, check_labels: bool = True
) -> pd.DataFrame:
    """Points of every frame for every usable checkpoint, cached beside the checkpoints.

    ``check_labels=False`` accepts weight networks trained on other labels (relabelling).
    """
    db = db or open_database(root)
    paths = usable_checkpoints(db, checkpoints)
    if not paths:
        raise FileNotFoundError(f"no checkpoint in {checkpoints} was trained on {db.index.root}")
    fingerprint = db.labels.fingerprint if check_labels else None
    return embed_database(db.index, paths, fingerprint, Path(checkpoints) / "embeddings")


def label_functions(db: Database):
    """(classes_of(task), label_of(task)(garment_id)) for the database's current labels."""

    def label_of(task: str):
        return lambda gid: db.labels.label(task, gid)

    return class_names, label_of


def run_evaluation(
    root,
    checkpoints: str | Path,
    rules: DecisionRules = DecisionRules(),
    db: Database | None = None,
) -> tuple[Database, pd.DataFrame, pd.DataFrame]:
    """(database, embeddings, per-video results) for every usable checkpoint."""
    db = db or open_database(root)
    embeddings = load_embeddings(root, checkpoints, db)
    classes_of, label_of = label_functions(db)
    return db, embeddings, evaluate(embeddings, classes_of, label_of, rules)


def training_table(db: Database, checkpoints: str | Path, embeddings: pd.DataFrame) -> pd.DataFrame:
    """Per task, modality and fold: training seconds and epochs, and triplet accuracy on
    the training frames, on the validation videos (last epoch) and on the held-out
    garments (0.5 is chance): how well each network generalises, beside its cost."""
    _, label_of = label_functions(db)
    rows = []
    for _, meta in usable_checkpoint_metas(db, checkpoints):
        part = embeddings[
            (embeddings.task == meta["task"])
            & (embeddings.fold == meta["fold"])
            & (embeddings.modality == meta["modality"])
        ]
        label = part.garment_id.map(label_of(meta["task"]))
        accuracy = {
            split: triplet_accuracy(
                part.loc[part.split == split, ["x", "y"]].to_numpy(),
                label[part.split == split].to_numpy(),
            )
            for split in ("train", "test")
        }
        rows.append(
            {
                "task": meta["task"],
                "modality": meta["modality"],
                "fold": meta["fold"],
                "config": meta["config"],
                "input_size": meta["input_size"],
                "epochs": meta["epochs"],
                "train_seconds": round(meta["train_seconds"], 1),
                "train_triplet_accuracy": round(accuracy["train"], 3),
                "val_triplet_accuracy": round(meta["history"][-1]["val_triplet_accuracy"], 3),
                "held_out_triplet_accuracy": round(accuracy["test"], 3),
            }
        )
    return pd.DataFrame(rows).set_index(["task", "modality", "fold"]).sort_index()


def evaluation_meta(db: Database, rules: DecisionRules) -> dict:
    """What a set of results was computed from: data, labels, rules."""
    return {
        "root": str(db.index.root),
        "simulated": is_simulated(db.index.root),
        "database_fingerprint": db.index.fingerprint,
        "labels": db.labels.source,
        "label_fingerprint": db.labels.fingerprint,
        **rules.__dict__,
    }


def fold_of_sequence(db: Database, sequence: str) -> int:
    """The fold that tests this sequence's garment (its out-of-fold map)."""
    if sequence not in db.index.sequences.index:
        raise KeyError(f"no sequence {sequence!r} in {db.index.root}")
    garment = db.index.sequences.loc[sequence, "garment_id"]
    return next(f.number for f in db.folds if garment in f.test)


def view_maps(
    db: Database,
    embeddings: pd.DataFrame,
    tasks: Sequence[str],
    fold: int,
    modality: str,
    rules: DecisionRules,
) -> dict[str, FoldMap]:
    """Each task's map on one fold, refusing tasks or folds that were not trained."""
    classes_of, label_of = label_functions(db)
    maps = {}
    for task in tasks:
        part = embeddings[
            (embeddings.task == task)
            & (embeddings.fold == fold)
            & (embeddings.modality == modality)
        ]
        if part.empty:
            raise FileNotFoundError(
                f"no {modality} checkpoint for {task}, fold {fold}: "
                f"train it with garnet-viz train --task {task} --fold {fold}"
            )
        maps[task] = fold_map(part, classes_of(task), label_of(task), rules)
    return maps
