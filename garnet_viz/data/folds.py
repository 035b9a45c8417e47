"""Leave-one-garment-out folds: fold k tests garment k of every shape, trains on the rest."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.model_selection import LeaveOneGroupOut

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
