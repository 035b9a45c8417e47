"""A database as the commands use it: its index, its current labels and its folds."""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from garnet_viz.data.folds import Fold, database_folds
from garnet_viz.data.index import DatabaseIndex, index_database
from garnet_viz.data.label_store import LabelStore
from garnet_viz.data.labels import GARMENTS_FILE, LabelSet, default_label_set
from garnet_viz.data.layout import DEFAULT_ROOT
from garnet_viz.data.synth.database import (
    SynthConfig,
    is_simulated,
    pending_captures,
    synthesise_database,
)
from garnet_viz.errors import UnknownName, UsageError


@dataclass
class Database:
    """An indexed database with its current labels and folds."""

    index: DatabaseIndex
    labels: LabelSet
    folds: list[Fold]

    def fold(self, number: int) -> Fold:
        """The fold of that number; ValueError naming the folds there are."""
        for fold in self.folds:
            if fold.number == number:
                return fold
        raise UsageError(f"no fold {number}: folds are {[f.number for f in self.folds]}")

    @property
    def fold_numbers(self) -> list[int]:
        return [f.number for f in self.folds]


def label_store(root: str | Path) -> LabelStore:
    """The versioned weight labels of a database (``ROOT/labels/``)."""
    return LabelStore(Path(root) / "labels")


def current_labels(root: str | Path, garment_ids: Sequence[str]) -> LabelSet:
    """The current stored version, else the database's own labels."""
    store = label_store(root)
    if store.head() is not None:
        return store.current().labels
    return default_label_set(root, garment_ids)


def own_labels(root: str | Path) -> LabelSet:
    """The database's own labels, what an empty label store starts from: its
    ``garments.csv``, or where it has none the authors' rule on its garments (the one
    case that indexes it)."""
    if (Path(root) / GARMENTS_FILE).is_file():
        return default_label_set(root, ())
    return default_label_set(root, list(index_database(root).garments.index))


def open_database(root: str | Path, labels: LabelSet | None = None) -> Database:
    """Index ``root`` and attach its label set (or the one given) and its folds."""
    index = index_database(root)
    garment_ids = list(index.garments.index)
    folds = database_folds(root, garment_ids)
    return Database(index, labels or current_labels(root, garment_ids), folds)


def data_kind(root: str | Path) -> str:
    """What the data is, said the same way everywhere: simulated or real."""
    return "SIMULATED (MuJoCo cloth)" if is_simulated(root) else "real (not simulated)"


def label_version(db: Database) -> str:
    """Which labels a result was computed with: the stored version, source, fingerprint."""
    head = label_store(db.index.root).head()
    stored = f"version v{head}" if head is not None else "not versioned yet"
    return f"{db.labels.source}, {stored}, fingerprint {db.labels.fingerprint}"


def fold_of_sequence(db: Database, sequence: str) -> int:
    """The fold that tests this sequence's garment (its out-of-fold map)."""
    if sequence not in db.index.sequences.index:
        raise UnknownName(f"no sequence {sequence!r} in {db.index.root}")
    garment = db.index.sequences.loc[sequence, "garment_id"]
    return next(f.number for f in db.folds if garment in f.test)


def ensure_default_database(
    root: Path, workers: int | None = None, report=print, on_capture=None
) -> None:
    """Make the simulated default database when it is missing or unfinished (``on_capture``:
    as ``synthesise_database`` takes it, to show each capture as it is written)."""
    if root != DEFAULT_ROOT or pending_captures(root, SynthConfig()) == 0:
        return
    report(
        f"[1/4] simulating the default database into {root} (MuJoCo cloth; about 3 minutes on "
        "2 cores; resumes if interrupted) ..."
    )
    start = time.perf_counter()
    synthesise_database(root, SynthConfig(), workers, on_capture=on_capture)
    report(f"      database ready in {time.perf_counter() - start:.0f} s")
