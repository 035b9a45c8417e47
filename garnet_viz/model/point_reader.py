"""A map placed from another task's map: small heads that re-read a network's 2-D point.

A research option (``--set point_heads=K``, configs.RESEARCH_OPTIONS), kept to reproduce
docs/research/training.md. The weight bins of a new garment are carried mostly by its
shape: a weight head on the frozen backbone's features can tell each training garment
apart, and learns those garments rather than their bins. A head that sees only
the shape network's 2-D point can use nothing but the shape map. Each head maps the
standardised point through 2-32-C to a softmax over the C classes; the reader's map is
the mean of its heads' probabilities (the seed of one head moved a fold's held-out triplet
accuracy by up to 0.05), laid isometrically onto the plane of the probability simplex, so
that for three classes the map is 2-D with the simplex's distances. Fitting takes about a
second on a CPU, so a relabelled task can have its map placed again at once.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from garnet_viz.model.triplets import batch_all_loss

HIDDEN = 32
# the softmax's points lie within sqrt(2) of one another, so the networks' margin of 1
# would leave every triplet violated; 0.2 is the margin the probe measured best (the
# research record's training page)
MARGIN = 0.2
STEPS = 150
LEARNING_RATE = 3e-3


def simplex_plane(classes: int) -> torch.Tensor:
    """A (classes, 2) matrix with orthonormal columns orthogonal to (1, ..., 1): laid on it,
    three classes' probabilities keep their distances; more would need more dimensions."""
    if classes != 3:
        raise ValueError(
            f"a point reader's map is 2-D only for 3 classes (the weight bins), not {classes}"
        )
    return torch.tensor([[1.0, 1.0], [-1.0, 1.0], [0.0, -2.0]]) / torch.tensor([2.0**0.5, 6.0**0.5])


class PointReader(nn.Module):
    """Heads on another network's 2-D point, their mean softmax laid on the plane (N, 2)."""

    def __init__(self, heads: int, classes: int = 3) -> None:
        super().__init__()
        self.register_buffer("centre", torch.zeros(2))
        self.register_buffer("scale", torch.ones(2))
        self.register_buffer("plane", simplex_plane(classes))
        self.heads = nn.ModuleList(
            nn.Sequential(nn.Linear(2, HIDDEN), nn.PReLU(), nn.Linear(HIDDEN, classes))
            for _ in range(heads)
        )

    def probabilities(self, points: torch.Tensor) -> torch.Tensor:
        """The mean of the heads' class probabilities (N, classes)."""
        z = (points - self.centre) / self.scale
        return torch.stack([head(z).softmax(1) for head in self.heads]).mean(0)

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        return self.probabilities(points) @ self.plane


def fit_point_reader(
    points: np.ndarray,
    labels: np.ndarray,
    classes: int,
    heads: int,
    seed: int,
    *,
    batch: int = 16,
) -> tuple[PointReader, float]:
    """A reader fitted to the training frames' points (N, 2) and class labels (N, in
    0..classes-1): each head initialised and trained apart (seed, seed + 1, ...) by
    batch-all triplets on its own probabilities, in balanced batches of ``batch`` frames a
    class present. Returns the reader in eval mode and the mean of the heads' last losses."""
    if len(points) != len(labels) or not len(points):
        raise ValueError(f"{len(points)} points and {len(labels)} labels: expected as many, >0")
    reader = PointReader(heads, classes)
    x = torch.tensor(np.asarray(points, np.float32))
    reader.centre.copy_(x.mean(0))
    reader.scale.copy_(x.std(0).clamp_min(1e-6))
    z = (x - reader.centre) / reader.scale
    y = torch.tensor(np.asarray(labels, np.int64))
    members = [np.flatnonzero(labels == c) for c in np.unique(labels)]
    losses = []
    for k, head in enumerate(reader.heads):
        torch.manual_seed(seed + k)
        for layer in head:
            layer.reset_parameters()
        rng = np.random.default_rng(seed + k)
        optimiser = torch.optim.Adam(head.parameters(), LEARNING_RATE)
        for _ in range(STEPS):
            rows = np.concatenate([rng.choice(m, batch) for m in members])
            loss, _ = batch_all_loss(head(z[rows]).softmax(1), y[rows], MARGIN)
            optimiser.zero_grad()
            loss.backward()
            optimiser.step()
        losses.append(loss.item())
    return reader.eval(), float(np.mean(losses))
