"""Leave-one-garment-out folds: fold k tests garment k of every shape, trains on the rest.

scikit-learn splits them; a database keeps its folds beside its index's caches
(``ROOT/.garnet_viz/folds.json``, under the garments they were split from), so that a
start on a database already seen does not import scikit-learn.
"""

from __future__ import annotations

import json
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from garnet_viz.data.atomic import write_text_atomic
from garnet_viz.data.layout import split_garment_id
from garnet_viz.data.problems import DatabaseError
from garnet_viz.errors import UsageError


@dataclass(frozen=True)
class Fold:
    """One cross-validation fold, numbered like the garments it tests (from 1)."""

    number: int
    train: tuple[str, ...]
    test: tuple[str, ...]


def make_folds(garment_ids: Sequence[str]) -> list[Fold]:
    """One fold per garment number; the garment number is the scikit-learn group."""
    from sklearn.model_selection import LeaveOneGroupOut

    ids = np.array(sorted(garment_ids))
    if len(ids) == 0:
        raise DatabaseError("no garments to make folds from")
    groups = np.array([split_garment_id(g)[1] for g in ids])
    if len(set(groups)) < 2:
        raise DatabaseError(f"need at least two garments per shape for folds, got {sorted(ids)}")
    folds = []
    for train, test in LeaveOneGroupOut().split(ids, groups=groups):
        folds.append(
            Fold(int(groups[test[0]]), tuple(ids[train].tolist()), tuple(ids[test].tolist()))
        )
    return sorted(folds, key=lambda f: f.number)


FOLDS_CACHE = Path(".garnet_viz") / "folds.json"
FOLDS_RULE = "leave-one-garment-out, by garment number"  # what the kept folds were made by


def database_folds(root: str | Path, garment_ids: Sequence[str]) -> list[Fold]:
    """The folds of the database at ``root``: those it keeps for exactly these garments,
    else made (:func:`make_folds`) and kept; a root that cannot be written keeps none."""
    garments = sorted(garment_ids)
    path = Path(root) / FOLDS_CACHE
    try:
        kept = json.loads(path.read_text())
        if kept["rule"] == FOLDS_RULE and kept["garments"] == garments:
            folds = [Fold(f["number"], tuple(f["train"]), tuple(f["test"])) for f in kept["folds"]]
            if _partitions(folds, garments):
                return folds
    except (OSError, ValueError, KeyError, TypeError):
        pass  # missing or unreadable: made again
    folds = make_folds(garments)
    record = {"rule": FOLDS_RULE, "garments": garments, "folds": [asdict(f) for f in folds]}
    try:
        path.parent.mkdir(exist_ok=True)
        write_text_atomic(path, json.dumps(record, indent=1))
    except OSError:
        pass
    return folds


def _partitions(folds: list[Fold], garments: list[str]) -> bool:
    """Whether each fold, numbered in order, splits exactly ``garments`` in two (a kept
    file that does not is made again)."""
    numbers = [f.number for f in folds]
    return (
        bool(folds)
        and numbers == sorted(set(numbers))
        and all(
            isinstance(f.number, int)
            and not set(f.train) & set(f.test)
            and sorted([*f.train, *f.test]) == garments
            for f in folds
        )
    )


def get_fold(garment_ids: Sequence[str], number: int) -> Fold:
    """The fold with this number, or ValueError listing the ones that exist."""
    folds = make_folds(garment_ids)
    for fold in folds:
        if fold.number == number:
            return fold
    raise UsageError(f"no fold {number}: this database has folds {[f.number for f in folds]}")


def validation_fold(fold: Fold, label_of: Mapping[str, int]) -> Fold:
    """The fold's training garments split again: of each class with two training garments
    or more, the last (by id) is held out for validation; the rest train.

    Choosing a recipe by garments the network has never seen, not by other videos of its
    training garments, measures what the test folds measure: how it carries to a new
    garment. The fold's test garments stay out of both sides.
    """
    by_class: dict[int, list[str]] = {}
    for garment in sorted(fold.train):
        by_class.setdefault(label_of[garment], []).append(garment)
    held = sorted(members[-1] for members in by_class.values() if len(members) > 1)
    if not held:
        raise UsageError(f"fold {fold.number}: no class has two training garments to hold one out")
    return Fold(fold.number, tuple(g for g in fold.train if g not in held), tuple(held))
