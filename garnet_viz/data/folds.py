"""Leave-one-garment-out folds: fold k tests garment k of every shape, trains on the rest."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from sklearn.model_selection import LeaveOneGroupOut

from garnet_viz.data.layout import split_garment_id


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
        raise ValueError("no garments to make folds from")
    groups = np.array([split_garment_id(g)[1] for g in ids])
    if len(set(groups)) < 2:
        raise ValueError(f"need at least two garments per shape for folds, got {sorted(ids)}")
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
    raise ValueError(f"no fold {number}: this database has folds {[f.number for f in folds]}")
