"""The KDE by matrix products gives scipy's values, on a grid and at scattered points."""

import numpy as np
import pytest
from scipy.stats import gaussian_kde

from garnet_viz.analysis.kde_grid import kde_at, kde_on_grid

# Below this a cell's kernels may underflow in one factor (see kde_grid's docstring).
SMALLEST = 1e-280


def _kde(scale, correlation, n=400, seed=0):
    cov = scale**2 * np.array([[1.0, correlation], [correlation, 1.0]])
    points = np.random.default_rng(seed).multivariate_normal([3.0, -1.0], cov, n)
    return gaussian_kde(points.T), points


def _around(points, margin, cells):
    low, high = points.min(0) - margin, points.max(0) + margin
    return np.linspace(low[0], high[0], cells), np.linspace(low[1], high[1], cells + 7)


@pytest.mark.parametrize(
    ("scale", "correlation", "margin"),  # margin: in class SDs past its points
    [
        (3.5, 0.0, 1.5),  # the paper mode's units and fitted grid
        (3.5, 0.0, 17.0),  # a fixed grid reaching far past the class: tails to 1e-280
        (1e-3, 0.3, 1.5),  # a narrow class
        (1e3, -0.5, 2.0),  # a wide one
        (3.5, 0.99, 1.5),  # strongly correlated x and y: large b, 16 x 14 tiles
        (3.5, 0.95, 6.0),  # correlated, with tails far past the class
        (3.5, -0.9999, 1.5),  # so narrow across the class that the tiles would not pay
    ],
)
def test_the_grid_density_equals_scipys_kde_on_the_grid(scale, correlation, margin):
    kde, points = _kde(scale, correlation)
    xs, ys = _around(points, margin * scale, 61)
    gx, gy = np.meshgrid(xs, ys)
    expected = kde(np.stack([gx.ravel(), gy.ravel()])).reshape(gx.shape)
    found = kde_on_grid(kde, xs, ys)
    assert found.shape == expected.shape
    kept = expected > SMALLEST
    assert kept.mean() > 0.02  # the comparison holds where the density is
    np.testing.assert_allclose(found[kept], expected[kept], rtol=1e-10, atol=0)
    assert np.all(found[~kept] <= 2 * SMALLEST)


def test_the_grid_density_holds_for_an_axis_in_any_order():
    kde, points = _kde(2.0, 0.6)
    xs, ys = _around(points, 4.0, 40)
    xs = np.random.default_rng(1).permutation(np.r_[xs, xs[:5] + 0.01])
    gx, gy = np.meshgrid(xs, ys[::-1])
    expected = kde(np.stack([gx.ravel(), gy.ravel()])).reshape(gx.shape)
    np.testing.assert_allclose(kde_on_grid(kde, xs, ys[::-1]), expected, rtol=1e-10, atol=0)


@pytest.mark.parametrize(("scale", "correlation"), [(3.5, 0.0), (1e-3, 0.95), (1e3, -0.9999)])
def test_the_density_at_resampled_points_equals_scipys(scale, correlation):
    kde, _ = _kde(scale, correlation, n=1500)
    sample = kde.resample(1000, seed=np.random.default_rng(2))
    np.testing.assert_allclose(kde_at(kde, sample), kde(sample), rtol=1e-10, atol=0)


def test_a_kde_of_other_than_two_dimensions_is_refused():
    kde = gaussian_kde(np.random.default_rng(0).normal(size=50))
    with pytest.raises(ValueError, match="1 dimensions"):
        kde_at(kde, np.zeros((1, 3)))
