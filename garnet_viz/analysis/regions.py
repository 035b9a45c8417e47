"""Per-class confidence regions on the garment similarity map.

Each class gets scipy's Gaussian KDE (Scott bandwidth) of its training points, its centre
(the mean point) and a density level: the region is where the density is at least that
level, a highest-density region holding a chosen mass (the paper's "bandwidth 95%").

``paper`` mode is the authors': points x10, level = 5th percentile of the density at 1,000
points resampled from the KDE, contour on an integer grid, membership by the first contour
path only (a region in two parts loses one), strictly inside it (shapely's
``Polygon.contains`` in the authors' code: a point on the boundary is outside). The grid is
sized to the points, or (``grid="authors"``) the fixed one of the authors' code, which clips
a region reaching past it. ``exact`` mode: the level that truly holds the
mass, from the KDE on a fine grid (an FFT-binned KDE with scipy's own bandwidth, because
evaluating scipy's KDE on tens of thousands of grid points would take seconds per fold),
membership as density(point) >= level (a closed set: the boundary is inside), every
component kept.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import contourpy
import cv2
import numpy as np
from scipy import ndimage, signal
from scipy.stats import gaussian_kde

from garnet_viz.analysis.rules import GRIDS, MODES
from garnet_viz.errors import UsageError

PAPER_SCALE = 10.0
GRID = 256
# The integer grid (x10 units) of ``early_stop`` in the authors' Continuous_Perception.py.
AUTHORS_GRID = (np.arange(-40, 60), np.arange(-10, 50))
# The grid of each fold in the authors' KCNet-GarNet-ROS src/kcnet_garnet_project/src/main.py
# (``confid_circs``: x from, x to, y from, y to), for their published maps of those folds.
AUTHORS_FOLD_GRIDS = {
    1: (np.arange(-30, 50), np.arange(-30, 30)),
    2: (np.arange(-30, 30), np.arange(-30, 40)),
    3: (np.arange(-20, 30), np.arange(-20, 30)),
    4: (np.arange(-40, 30), np.arange(-50, 20)),
}


@dataclass
class DensityGrid:
    """A density sampled on a regular grid (cell centres ``xs`` x ``ys``), ``z[iy, ix]``."""

    xs: np.ndarray
    ys: np.ndarray
    z: np.ndarray

    def at(self, points: np.ndarray) -> np.ndarray:
        """Bilinear density at points (N, 2); 0 outside the grid."""
        fx = (points[:, 0] - self.xs[0]) / (self.xs[1] - self.xs[0])
        fy = (points[:, 1] - self.ys[0]) / (self.ys[1] - self.ys[0])
        return ndimage.map_coordinates(self.z, [fy, fx], order=1, mode="constant", cval=0.0)


@dataclass
class ClassRegion:
    """One class's region: its KDE, centre, level and contours (in embedding units)."""

    name: str
    centre: np.ndarray
    level: float
    contours: list[np.ndarray]
    kde: gaussian_kde | None = field(repr=False)
    grid: DensityGrid | None = field(default=None, repr=False)  # exact mode
    polygon: np.ndarray | None = field(default=None, repr=False)  # paper mode, x10 units
    outside_grid: int = 0  # training points beyond the contour grid (authors' grid)

    @classmethod
    def empty(cls, name: str) -> ClassRegion:
        """The region of a class with no training points: it holds nothing."""
        return cls(name, np.full(2, np.nan), np.inf, [], None, polygon=np.zeros((0, 2)))

    @property
    def is_empty(self) -> bool:
        return self.kde is None

    def contains(self, points: np.ndarray) -> np.ndarray:
        """Whether each point (N, 2) lies in the region."""
        points = np.atleast_2d(points)
        if self.polygon is None:
            return self.grid.at(points) >= self.level
        if len(self.polygon) < 3:
            return np.zeros(len(points), bool)
        contour = self.polygon.astype(np.float32).reshape(-1, 1, 2)
        scaled = points * PAPER_SCALE
        return np.array(
            [cv2.pointPolygonTest(contour, (float(x), float(y)), False) > 0 for x, y in scaled]
        )


@dataclass
class ConfidenceRegions:
    """The regions of every class of one task and fold."""

    classes: tuple[str, ...]
    regions: list[ClassRegion]
    mode: str
    mass: float

    @property
    def centres(self) -> np.ndarray:
        return np.stack([r.centre for r in self.regions])

    def contains(self, points: np.ndarray) -> np.ndarray:
        """(N, C) membership of each point in each class's region."""
        points = np.atleast_2d(np.asarray(points, np.float64))
        return np.stack([r.contains(points) for r in self.regions], axis=1)

    def clipped(self) -> dict[str, int]:
        """Per class, the training points outside a fixed contour grid (none: no clipping)."""
        return {r.name: r.outside_grid for r in self.regions if r.outside_grid}


def _grid_axes(points: np.ndarray, kde: gaussian_kde, size: int = GRID):
    pad = 4 * np.sqrt(np.diag(kde.covariance))
    low, high = points.min(0) - pad, points.max(0) + pad
    return [np.linspace(low[d], high[d], size) for d in (0, 1)]


def binned_kde_grid(points: np.ndarray, kde: gaussian_kde, size: int = GRID) -> DensityGrid:
    """The KDE with scipy's bandwidth on a size x size grid: histogram, then FFT convolution
    with the kernel (exact up to the binning of points to cells far finer than the kernel)."""
    xs, ys = _grid_axes(points, kde, size)
    dx, dy = xs[1] - xs[0], ys[1] - ys[0]
    edges = [np.append(a - d / 2, a[-1] + d / 2) for a, d in ((xs, dx), (ys, dy))]
    counts, _, _ = np.histogram2d(points[:, 1], points[:, 0], bins=[edges[1], edges[0]])
    cov = kde.covariance
    half = np.ceil(4 * np.sqrt(np.diag(cov)) / (dx, dy)).astype(int)
    kx, ky = np.meshgrid(
        np.arange(-half[0], half[0] + 1) * dx, np.arange(-half[1], half[1] + 1) * dy
    )
    offsets = np.stack([kx.ravel(), ky.ravel()], axis=1)
    inv = np.linalg.inv(cov)
    kernel = np.exp(-0.5 * np.einsum("ni,ij,nj->n", offsets, inv, offsets)).reshape(kx.shape)
    kernel /= 2 * np.pi * np.sqrt(np.linalg.det(cov))
    z = signal.fftconvolve(counts / len(points), kernel, mode="same").clip(min=0)
    return DensityGrid(xs, ys, z)


def mass_level(grid: DensityGrid, mass: float) -> float:
    """The density level whose superlevel set holds ``mass`` of the grid's probability."""
    cell = (grid.xs[1] - grid.xs[0]) * (grid.ys[1] - grid.ys[0])
    values = np.sort(grid.z.ravel())[::-1]
    cumulative = np.cumsum(values) * cell
    return float(values[min(np.searchsorted(cumulative, mass * cumulative[-1]), len(values) - 1)])


def _contours(xs, ys, z, level: float) -> list[np.ndarray]:
    # mpl2014 is matplotlib's algorithm, so "the first path" is the one the authors drew.
    generator = contourpy.contour_generator(xs, ys, z, name="mpl2014")
    lines, _codes = generator.lines(level)
    return [line for line in lines if len(line) >= 2]


def _paper_grid(scaled: np.ndarray, grid: str, fold: int | None) -> tuple[np.ndarray, np.ndarray]:
    if grid == "authors":
        return AUTHORS_GRID
    if grid == "authors-folds":
        if fold not in AUTHORS_FOLD_GRIDS:
            raise UsageError(f"fold {fold}: the authors' grids are for folds 1-4")
        return AUTHORS_FOLD_GRIDS[fold]
    low, high = np.floor(scaled.min(0)) - 5, np.ceil(scaled.max(0)) + 5
    return np.arange(low[0], high[0] + 1), np.arange(low[1], high[1] + 1)


def _paper_region(
    name: str, points: np.ndarray, mass: float, seed: int, grid: str, *, fold: int | None
) -> ClassRegion:
    scaled = points * PAPER_SCALE
    kde = _class_kde(name, scaled)
    sample = kde.resample(1000, seed=np.random.default_rng(seed))
    level = float(np.percentile(kde(sample), 100 * (1 - mass)))
    xs, ys = _paper_grid(scaled, grid, fold)
    outside = (
        (scaled[:, 0] < xs[0])
        | (scaled[:, 0] > xs[-1])
        | (scaled[:, 1] < ys[0])
        | (scaled[:, 1] > ys[-1])
    )
    gx, gy = np.meshgrid(xs, ys)
    z = kde(np.stack([gx.ravel(), gy.ravel()])).reshape(gx.shape)
    lines = _contours(xs, ys, z, level)
    polygon = lines[0] if lines else np.zeros((0, 2))
    contours = [polygon / PAPER_SCALE] if lines else []
    return ClassRegion(
        name, points.mean(0), level, contours, kde, polygon=polygon, outside_grid=int(outside.sum())
    )


def _class_kde(name: str, points: np.ndarray) -> gaussian_kde:
    """scipy's KDE of one class's points (N, 2); a clear error, naming the class, where
    they lie on one line or point (a network that maps a class's frames alike): scipy
    fails there with a singular covariance, or draws a region of zero width."""
    spreads = np.linalg.eigvalsh(np.cov(points.T))  # variances along the principal axes
    if spreads[0] > 1e-12 * max(spreads[1], np.finfo(float).tiny):
        try:
            return gaussian_kde(points.T)
        except np.linalg.LinAlgError:
            pass
    raise UsageError(
        f"class {name!r}: its {len(points)} training points lie on one line or point, "
        "so no density region can be drawn around them (the network maps its frames "
        "alike: train it longer or on more varied frames)"
    )


def _exact_region(name: str, points: np.ndarray, mass: float) -> ClassRegion:
    kde = _class_kde(name, points)
    grid = binned_kde_grid(points, kde)
    level = mass_level(grid, mass)
    return ClassRegion(
        name, points.mean(0), level, _contours(grid.xs, grid.ys, grid.z, level), kde, grid=grid
    )


def confidence_regions(
    points: np.ndarray,
    labels: np.ndarray,
    classes: tuple[str, ...],
    mode: str = "exact",
    mass: float = 0.95,
    *,
    seed: int = 0,
    grid: str = "fitted",
    fold: int | None = None,
    keep: dict[int, ClassRegion] | None = None,
) -> ConfidenceRegions:
    """Regions of every class from training points (N, 2) and class indices (N,);
    ``grid`` is the paper mode's contour grid (``fitted``, ``authors``, or
    ``authors-folds``: that of ``fold``); ``seed``, paper mode's: class k's level is read
    from 1,000 points resampled with seed ``seed + k``. ``keep``: regions already made, by
    class index, from the same members and settings (a relabel redraws only the classes it
    changed)."""
    if mode not in MODES:
        raise UsageError(f"unknown mode {mode!r}: expected one of {MODES}")
    if grid not in GRIDS or (grid != "fitted" and mode != "paper"):
        raise UsageError(f"grid {grid!r}: expected one of {GRIDS} (the authors' in paper mode)")
    if not 0 < mass < 1:
        raise UsageError(f"mass {mass}: expected a share between 0 and 1 (e.g. 0.95)")
    points = np.asarray(points, np.float64)
    regions = []
    for k, name in enumerate(classes):
        members = points[labels == k]
        if keep and k in keep:
            regions.append(keep[k])
        elif len(members) == 0:
            regions.append(ClassRegion.empty(name))  # a class this database does not have
        elif len(members) < 3:
            raise UsageError(f"class {name!r} has {len(members)} training point(s): need 3")
        elif mode == "paper":
            regions.append(_paper_region(name, members, mass, seed + k, grid, fold=fold))
        else:
            regions.append(_exact_region(name, members, mass))
    return ConfidenceRegions(tuple(classes), regions, mode, mass)
