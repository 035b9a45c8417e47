"""The triplet loss of GarNet, and the two ways to choose triplets.

Loss: max(0, d(a,p) - d(a,n) + margin) with squared Euclidean distances, averaged.
``random_offline_triplets`` is the authors' sampling; ``batch_all_loss`` mines every valid
triplet of a balanced batch and averages over those still violating the margin.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np
from scipy.spatial.distance import cdist

if TYPE_CHECKING:
    import torch  # imported where a loss is computed: triplet_accuracy runs without it


def squared_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Row-wise squared Euclidean distance."""
    return (a - b).pow(2).sum(dim=1)


def triplet_loss(anchor, positive, negative, margin: float = 1.0) -> torch.Tensor:
    """The authors' loss, through torch's TripletMarginWithDistanceLoss."""
    import torch

    loss = torch.nn.TripletMarginWithDistanceLoss(distance_function=squared_distance, margin=margin)
    return loss(anchor, positive, negative)


def random_offline_triplets(labels: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(anchor, positive, negative) indices: every sample an anchor, a random other sample
    of its label as positive, a random sample of a uniformly chosen other label as negative."""
    classes = np.unique(labels)
    members = {c: np.flatnonzero(labels == c) for c in classes}
    out = np.empty((len(labels), 3), np.int64)
    for i, label in enumerate(labels):
        same = members[label]
        positive = same[rng.integers(len(same) - 1)]
        positive = positive if positive != i else same[-1]
        other = rng.choice(classes[classes != label])
        out[i] = i, positive, rng.choice(members[other])
    return out


def batch_all_loss(embeddings: torch.Tensor, labels: torch.Tensor, margin: float = 1.0):
    """Mean loss over the valid triplets of a batch that violate the margin, and the share of
    triplets already satisfied (triplet accuracy). No normalisation: the map stays 2-D."""
    import torch

    d = torch.cdist(embeddings, embeddings).pow(2)
    same = labels[:, None] == labels[None, :]
    eye = torch.eye(len(labels), dtype=torch.bool, device=labels.device)
    valid = (same & ~eye)[:, :, None] & (~same)[:, None, :]
    losses = (d[:, :, None] - d[:, None, :] + margin).clamp(min=0)[valid]
    active = losses > 1e-12
    accuracy = (d[:, :, None] < d[:, None, :])[valid].float().mean()
    loss = losses[active].mean() if active.any() else losses.sum() * 0
    return loss, accuracy


def triplet_accuracy(points: np.ndarray, labels: np.ndarray, chunk: int = 256) -> float:
    """Share of triplets (an anchor frame, a positive of its label, a negative of another)
    whose positive is strictly nearer the anchor than the negative: how well a map keeps
    classes apart, 0.5 being chance. NaN for fewer than two labels.

    Exact, over every triplet, each weighted as this project's earlier 20,000-triplet
    sample drew it (anchor a uniform frame; positive a uniform frame of its label, dropped
    when it is the anchor; negative a uniform frame, dropped when of the anchor's label),
    so the figure is that sample's expected value, without the sample's own wander (the
    research record's training page has how far it went). No library counts these; each
    anchor's negatives are sorted once and its positives looked up in them.
    """
    points = np.asarray(points, np.float64).reshape(len(points), -1)
    labels = np.asarray(labels)
    classes = np.unique(labels)
    if len(classes) < 2:
        return float("nan")
    total = weights = 0.0
    for label in classes:
        positives, negatives = points[labels == label], points[labels != label]
        if len(positives) < 2:
            continue
        hits = 0
        for start in range(0, len(positives), chunk):
            anchors = positives[start : start + chunk]
            to_negatives = np.sort(cdist(anchors, negatives, "sqeuclidean"), axis=1)
            to_positives = cdist(anchors, positives, "sqeuclidean")
            rows = np.arange(len(anchors))
            to_positives[rows, start + rows] = np.inf  # the anchor is not its own positive
            for near, far in zip(to_positives, to_negatives, strict=True):
                hits += len(negatives) * len(near) - np.searchsorted(far, near, "right").sum()
        # an anchor's weight is (kept draws) n_neg (n_pos - 1) / n_pos, its accuracy
        # hits / (n_neg (n_pos - 1)): their product is hits / n_pos
        total += hits / len(positives)
        weights += len(negatives) * (len(positives) - 1)
    return float(total / weights) if weights else float("nan")
