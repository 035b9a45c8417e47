"""The training frames nearest a place on a map: one KD-tree per map (scipy's ``cKDTree``),
built once, so that a lab's map of a million frames answers in milliseconds."""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from garnet_viz.errors import UsageError

MAX_K = 100  # frames one question may ask for: thumbnails for a panel, not a dump of the map


class MapNeighbours:
    """The points of one map, held in a KD-tree; ``nearest`` answers in O(k log n)."""

    def __init__(self, points: np.ndarray) -> None:
        points = np.asarray(points, dtype=float)
        if points.ndim != 2 or points.shape[1] != 2 or not len(points):
            raise ValueError(f"a map's points must be an (n, 2) array, not {points.shape}")
        self.tree = cKDTree(points)

    def __len__(self) -> int:
        return self.tree.n

    def nearest(self, x: float, y: float, k: int) -> tuple[np.ndarray, np.ndarray]:
        """Distances and row indices of the ``k`` points nearest (x, y), nearest first (ties
        in row order); fewer where the map has fewer."""
        check_query(x, y, k)
        k = min(k, self.tree.n)
        farthest = np.atleast_1d(self.tree.query([x, y], k=k)[0])[-1]
        # every point as near as the k-th, so that ties at the edge go by row order too
        rows = np.array(self.tree.query_ball_point([x, y], farthest * (1 + 1e-12) + 1e-300))
        distances = np.hypot(*(self.tree.data[rows] - (x, y)).T)
        order = np.lexsort((rows, distances))[:k]
        return distances[order], rows[order]


def check_query(x: float, y: float, k: int) -> None:
    """Refuse a place that is not a finite point or a count outside 1..MAX_K, naming it."""
    for name, value in (("x", x), ("y", y)):
        if not np.isfinite(value):
            raise UsageError(f"{name}={value!r}: expected a finite number")
    if not 1 <= k <= MAX_K:
        raise UsageError(f"k={k!r}: expected a count from 1 to {MAX_K}")
