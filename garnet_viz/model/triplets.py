"""The triplet loss of GarNet, and the two ways to choose triplets.

Loss: max(0, d(a,p) - d(a,n) + margin) with squared Euclidean distances, averaged.
``random_offline_triplets`` is the authors' sampling; ``batch_all_loss`` mines every valid
triplet of a balanced batch and averages over those still violating the margin.
"""

from __future__ import annotations

import numpy as np
import torch


def squared_distance(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """Row-wise squared Euclidean distance."""
    return (a - b).pow(2).sum(dim=1)


def triplet_loss(anchor, positive, negative, margin: float = 1.0) -> torch.Tensor:
    """The authors' loss, through torch's TripletMarginWithDistanceLoss."""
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
    d = torch.cdist(embeddings, embeddings).pow(2)
    same = labels[:, None] == labels[None, :]
    eye = torch.eye(len(labels), dtype=torch.bool, device=labels.device)
    valid = (same & ~eye)[:, :, None] & (~same)[:, None, :]
    losses = (d[:, :, None] - d[:, None, :] + margin).clamp(min=0)[valid]
    active = losses > 1e-12
    accuracy = (d[:, :, None] < d[:, None, :])[valid].float().mean()
    loss = losses[active].mean() if active.any() else losses.sum() * 0
    return loss, accuracy


def triplet_accuracy(points: np.ndarray, labels: np.ndarray, seed: int = 0, n: int = 20000):
    """Share of random triplets whose positive is nearer the anchor than the negative."""
    labels = np.asarray(labels)
    if len(np.unique(labels)) < 2:
        return float("nan")
    rng = np.random.default_rng(seed)
    order = np.argsort(labels, kind="stable")
    sorted_labels = labels[order]
    start = np.searchsorted(sorted_labels, labels, "left")
    count = np.searchsorted(sorted_labels, labels, "right") - start
    anchors = rng.integers(len(labels), size=n)
    positives = order[start[anchors] + rng.integers(0, count[anchors])]
    negatives = rng.integers(len(labels), size=n)
    keep = (positives != anchors) & (labels[negatives] != labels[anchors])
    a, p, q = anchors[keep], positives[keep], negatives[keep]
    d_ap = ((points[a] - points[p]) ** 2).sum(1)
    d_an = ((points[a] - points[q]) ** 2).sum(1)
    return float((d_ap < d_an).mean())
