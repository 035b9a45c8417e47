"""scipy's 2-D Gaussian KDE evaluated with matrix products: the same values (to ~1e-13)
in a fraction of the time, for the paper mode's regions refitted once per video.

``gaussian_kde.__call__`` takes one exponential per point and kernel in a compiled loop:
a class of 5,000 points at its 1,000 resampled points and a contour grid of a few
thousand cells is ~2e7 of them, and a leave-one-video-out import refits a class for every
video. :func:`kde_at` forms the exponents of many points at once with a matrix product in
scipy's whitened coordinates. :func:`kde_on_grid` uses that a rectilinear grid
``(x_i, y_j)`` splits the exponent of each kernel ``p``:

    E(x, y) = E(x, 0) + E(0, y) - E(0, 0) - b x y

(coordinates about a centre, ``[[a, b], [b, c]]`` the kernel's inverse covariance), so the
grid is ``exp(-b x_i y_j) * (A @ B.T)[i, j]`` with ``A[i, p] = exp(E(x_i, 0) - s_p)`` and
``B[j, p] = exp(E(0, y_j) - E(0, 0) + s_p)``: (nx + ny) n exponentials instead of nx ny n.
The grid is cut into tiles, each with its coordinates about its own centre and reaching
at most ``h = TILE_REACH`` kernel standard deviations (conditional on the other axis) from
it, and each kernel's ``s_p`` is chosen so that ``A`` and ``B`` peak alike over the tile.
Then neither factor exceeds ``exp(h**2 / 2)`` nor ``exp(-b x y)`` ``exp(h**2)`` (as
``|b| < sqrt(a c)``), and a kernel adding at least ``exp(-708 + 1.5 h**2)`` to a cell has
both factors within the normal doubles: nothing scipy keeps there is lost to underflow.
In scipy's whitened coordinates ``E(x, 0)`` is a sum of squares and ``E(0, y) - E(0, 0)``
a product, so no terms cancel however narrow the kernel across a correlated class.
"""

from __future__ import annotations

import numpy as np
from scipy.stats import gaussian_kde

# A tile's half-width in conditional standard deviations of the kernel: with 6, a kernel
# adding exp(-654) (1e-284) or more to a cell has both factors above exp(-708) (1e-308).
TILE_REACH = 6.0
CHUNK = 32  # points per block of :func:`kde_at`: a block of exponents stays in cache


def _check_2d(kde: gaussian_kde) -> None:
    if kde.d != 2:
        raise ValueError(f"a KDE of {kde.d} dimensions: these evaluations are 2-D")


def _whiten(kde: gaussian_kde, points: np.ndarray) -> np.ndarray:
    """``L^-1 points`` for scipy's Cholesky factor ``L`` of the kernel covariance (2, m):
    the coordinates in which each kernel is the standard normal."""
    (l11, _), (l21, l22) = kde.cho_cov
    u = points[0] / l11
    return np.stack([u, (points[1] - l21 * u) / l22])


def _weights(kde: gaussian_kde) -> np.ndarray:
    """scipy's weight of each kernel times its normalisation ``1 / (2 pi |L|)``."""
    return kde.weights / (2 * np.pi * np.prod(np.diag(kde.cho_cov)))


def kde_at(kde: gaussian_kde, points: np.ndarray) -> np.ndarray:
    """``kde(points)`` for points (2, m) of a 2-D KDE: the squared whitened distance of
    every point and kernel from one matrix product per block of points (about the
    kernels' mean, so its terms stay small), then one exponential each."""
    _check_2d(kde)
    centre = kde.dataset.mean(axis=1, keepdims=True)
    kernels = _whiten(kde, kde.dataset - centre)
    at = _whiten(kde, np.asarray(points, np.float64).reshape(2, -1) - centre)
    # -|u - k|^2 / 2 = u.k - |k|^2 / 2 - |u|^2 / 2: the first two terms in one product.
    right = np.vstack([kernels, -0.5 * (kernels**2).sum(axis=0)])
    left = np.vstack([at, np.ones(at.shape[1])]).T.copy()
    own = -0.5 * (at**2).sum(axis=0)
    weights = _weights(kde)
    out = np.empty(at.shape[1])
    block = np.empty((CHUNK, kernels.shape[1]))
    for start in range(0, at.shape[1], CHUNK):
        stop = min(start + CHUNK, at.shape[1])
        exponent = block[: stop - start]
        np.matmul(left[start:stop], right, out=exponent)
        exponent += own[start:stop, None]
        np.exp(exponent, out=exponent)
        out[start:stop] = exponent @ weights
    return out


def kde_on_grid(kde: gaussian_kde, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """``kde`` at every cell of the grid ``xs`` x ``ys`` as ``z[iy, ix]`` (the layout of
    ``np.meshgrid(xs, ys)``): per tile a matrix product of one factor per column and one
    per row (see the module's docstring); by :func:`kde_at` where a kernel narrow across
    a strongly correlated class would need more tiles than that saves."""
    _check_2d(kde)
    xs, ys = np.asarray(xs, np.float64), np.asarray(ys, np.float64)
    inv = kde.inv_cov
    cols, rows = _tiles(xs, np.sqrt(inv[0, 0])), _tiles(ys, np.sqrt(inv[1, 1]))
    if 2 * (len(rows) * len(xs) + len(cols) * len(ys)) > len(xs) * len(ys):
        gx, gy = np.meshgrid(xs, ys)
        return kde_at(kde, np.stack([gx.ravel(), gy.ravel()])).reshape(gx.shape)
    weights = _weights(kde)
    z = np.empty((len(ys), len(xs)))
    for col in cols:
        for row in rows:
            z[row, col] = _tile(kde, weights, xs[col], ys[row]).T
    return z


def _tiles(axis: np.ndarray, precision: float) -> list[slice]:
    """Runs of consecutive cells, each spanning at most ``2 * TILE_REACH`` conditional
    standard deviations (``1 / precision``) of the kernel along the axis."""
    width = 2 * TILE_REACH / precision
    runs, start, low, high = [], 0, np.inf, -np.inf
    for i, value in enumerate(axis):
        low, high = min(low, value), max(high, value)
        if high - low > width:
            runs.append(slice(start, i))
            start, low, high = i, value, value
    return [*runs, slice(start, len(axis))] if len(axis) else []


def _tile(kde: gaussian_kde, weights: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """The density at the tile's cells as ``(len(xs), len(ys))``, about the tile's centre.
    In scipy's whitened coordinates (``u = dx / l11``, ``v = (dy - beta dx) / l22``, ``L``
    its Cholesky factor) ``E(x, 0)`` is a sum of squares and ``E(0, y) - E(0, 0)`` is
    ``-Y**2 / 2 - Y q`` (``Y = y / l22``, ``q`` the kernel's ``v`` at the centre), so no
    terms cancel, however narrow the kernel across a correlated class. Each kernel's
    share is split between the two factors so that both peak equally over the tile."""
    (l11, _), (l21, l22) = kde.cho_cov
    beta = l21 / l11
    cx, cy = (xs.min() + xs.max()) / 2, (ys.min() + ys.max()) / 2
    x, y = xs - cx, ys - cy
    px, py = kde.dataset[0] - cx, kde.dataset[1] - cy
    p_u, p_v = px / l11, (beta * px - py) / l22  # at the centre u = -p_u, v = p_v
    col_u, col_v, row_v = x / l11, -beta * x / l22, y / l22
    along_x = np.subtract.outer(col_u, p_u)
    along_x *= along_x
    v = np.add.outer(col_v, p_v)
    v *= v
    along_x += v
    along_x *= -0.5  # E(x, 0)
    along_y = np.multiply.outer(-row_v, p_v)
    along_y -= 0.5 * row_v[:, None] ** 2  # E(0, y) - E(0, 0)
    shift = 0.5 * (along_x.max(axis=0) - along_y.max(axis=0))
    along_x -= shift
    along_y += shift
    np.exp(along_x, out=along_x)
    np.exp(along_y, out=along_y)
    cross = beta / l22**2  # -b: E(x, y) = E(x, 0) + E(0, y) - E(0, 0) - b x y
    return np.exp(cross * np.outer(x, y)) * ((along_x * weights) @ along_y.T)
