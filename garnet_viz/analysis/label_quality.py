"""How far a set of weight bins can be trusted and learnt: which garments' labels the
tool's own out-of-fold votes disagree with most, and which folds train a bin on one shape.

In the spirit of cleanlab's self-confidence ranking: for each garment, the mean vote share
its current bin got at the decision of its held-out videos, against the best other bin.
A large margin for another bin marks a label worth a look, not a verdict.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import pandas as pd

from garnet_viz.data.folds import Fold, make_folds
from garnet_viz.data.layout import split_garment_id
from garnet_viz.data.tasks import versioned_task
from garnet_viz.errors import UsageError


def relabel_suggestions(
    per_video: pd.DataFrame,
    bins: Mapping[str, str],
    classes: Sequence[str],
    method: str = "DP",
) -> pd.DataFrame:
    """One row per garment with held-out results, most doubtful first."""
    task = versioned_task().name
    part = per_video[(per_video.task == task) & (per_video.method == method)]
    if part.empty:
        raise UsageError(f"no {task} results to suggest from: train and evaluate {task} first")
    shares = part.groupby("garment_id")[[f"share_{c}" for c in classes]].mean()
    values = shares.to_numpy()
    index = {c: k for k, c in enumerate(classes)}
    current = np.array([index[bins[g]] for g in shares.index])
    own = values[np.arange(len(values)), current]
    others = values.copy()
    others[np.arange(len(values)), current] = -np.inf
    best = others.argmax(axis=1)
    bin_of = part.garment_id.map(bins)
    other_prediction = (part.prediction != bin_of) & (part.prediction != "unknown")
    grouped = other_prediction.groupby(part.garment_id)
    table = pd.DataFrame(
        {
            "garment": shares.index,
            "current": np.asarray(classes)[current],
            "current_share": own,
            "suggested": np.asarray(classes)[best],
            "suggested_share": others.max(axis=1),
            "margin": others.max(axis=1) - own,
            "videos": grouped.size().reindex(shares.index).to_numpy(),
            "videos_predicting_other": grouped.sum().reindex(shares.index).to_numpy().astype(int),
        }
    )
    table = table.sort_values("margin", ascending=False, kind="stable")
    return table.reset_index(drop=True).round(3)


def _folds_of(weight: Mapping[str, str], folds: Sequence[Fold] | None) -> list[Fold]:
    """The folds of the garments of ``weight``: ``folds`` where they split exactly those
    garments (the database's, already made), else made."""
    garments = sorted(weight)
    if folds and all(sorted([*f.train, *f.test]) == garments for f in folds):
        return list(folds)
    return make_folds(garments)


def bin_coverage(
    weight: Mapping[str, str], classes: Sequence[str], *, folds: Sequence[Fold] | None = None
) -> pd.DataFrame:
    """One row per fold and bin: how many training garments the bin has, the shapes they
    have and its test garments (both as sorted tuples).

    A network that sees one frame at a time can only learn a bin as the look of the
    garments it trains on: a bin trained on one shape alone is learnt as that shape, and
    its test garments of other shapes cannot be recognised. This table says, before any
    training, where a set of bins leaves a fold in that state. ``folds``: the database's,
    where the caller has them.
    """
    rows = []
    for fold in _folds_of(weight, folds):
        for weight_bin in classes:
            train = sorted(g for g in fold.train if weight[g] == weight_bin)
            test = sorted(g for g in fold.test if weight[g] == weight_bin)
            rows.append(
                {
                    "fold": fold.number,
                    "bin": weight_bin,
                    "train_garments": len(train),
                    "train_shapes": tuple(sorted({split_garment_id(g)[0] for g in train})),
                    "test": tuple(test),
                }
            )
    return pd.DataFrame(rows)


def garment_triplet_accuracy(points: np.ndarray, bins: Sequence[str]) -> float:
    """The held-out triplet accuracy of a map on which every frame of a garment sits at its
    garment's point (one row per garment, each with as many frames): the share of (anchor,
    positive of its bin, negative of another bin) garment triplets, the anchor among its
    own positives, whose positive is strictly nearer than the negative."""
    bins = np.asarray(bins)
    points = np.asarray(points, float)
    d = ((points[:, None] - points[None]) ** 2).sum(-1)
    same = bins[:, None] == bins[None, :]
    valid = same[:, :, None] & ~same[:, None, :]
    if not valid.any():
        return float("nan")
    return float((d[:, :, None] < d[:, None, :])[valid].mean())


def shape_only_triplet_accuracy(
    weight: Mapping[str, str], classes: Sequence[str], *, folds: Sequence[Fold] | None = None
) -> dict[int, float]:
    """Per fold, the held-out weight triplet accuracy of a map that knows each garment's
    shape and nothing else: every test garment at its shape's mix of bins among the fold's
    training garments (a shape the fold trains on no garment of, at the mix of all its
    training garments: knowing that shape says nothing then).

    A one-frame network can score well above this only by reading what tells garments of
    one shape apart (their size); bins that follow shape (the authors') leave it near 1, and
    gram bins that a fold trains on one shape leave it low (docs/explanation/training.md).
    ``folds``: the database's, where the caller has them.
    """
    scores = {}
    for fold in _folds_of(weight, folds):
        mix: dict[str, np.ndarray] = {}
        for garment in fold.train:
            counts = mix.setdefault(split_garment_id(garment)[0], np.zeros(len(classes)))
            counts[list(classes).index(weight[garment])] += 1
        every = sum(mix.values())
        test = sorted(fold.test)
        counts = [mix.get(split_garment_id(g)[0], every) for g in test]
        points = [c / c.sum() for c in counts]
        scores[fold.number] = garment_triplet_accuracy(np.array(points), [weight[g] for g in test])
    return scores


def coverage_warnings(coverage: pd.DataFrame) -> list[str]:
    """A sentence for each fold and bin whose training garments are of one shape or none,
    naming its test garments that the fold cannot then learn to recognise."""
    warnings = []
    for row in coverage.itertuples(index=False):
        shapes = row.train_shapes
        if len(shapes) > 1:
            continue
        if not shapes:
            what = f"no training garment is {row.bin}"
        else:
            count = f"{row.train_garments} garment{'s' if row.train_garments > 1 else ''}"
            what = f"{row.bin} is trained on {shapes[0]} alone ({count})"
        others = [g for g in row.test if split_garment_id(g)[0] not in shapes]
        cost = ""
        if others and shapes:
            cost = (
                f", so {', '.join(others)} ({row.bin}, tested) can be called {row.bin} only "
                f"by looking like {shapes[0]}"
            )
        elif others:
            cost = f", so {', '.join(others)} ({row.bin}, tested) cannot be called {row.bin}"
        warnings.append(f"fold {row.fold}: {what}{cost}")
    return warnings
