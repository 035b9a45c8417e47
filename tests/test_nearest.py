"""The nearest training frames of a place on a map, against a brute-force search."""

import numpy as np
import pytest

from garnet_viz.analysis.nearest import MAX_K, MapNeighbours


def brute_force(points, x, y, k):
    distances = np.hypot(points[:, 0] - x, points[:, 1] - y)
    order = np.lexsort((np.arange(len(points)), distances))[:k]
    return distances[order], order


def test_the_tree_gives_the_brute_force_nearest_points_in_order():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(5_000, 2))
    neighbours = MapNeighbours(points)
    for x, y in rng.normal(size=(20, 2)):
        distances, rows = neighbours.nearest(x, y, 8)
        want_d, want_rows = brute_force(points, x, y, 8)
        np.testing.assert_allclose(distances, want_d)
        assert rows.tolist() == want_rows.tolist()


def test_frames_mapped_to_one_place_come_in_row_order_and_k_is_capped_by_the_map():
    points = np.array([[1.0, 1.0], [0.0, 0.0], [1.0, 1.0], [1.0, 1.0]])
    distances, rows = MapNeighbours(points).nearest(1.0, 1.0, 10)
    assert rows.tolist() == [0, 2, 3, 1] and distances[:3].tolist() == [0.0, 0.0, 0.0]


@pytest.mark.parametrize(
    ("x", "y", "k", "named"),
    [
        (np.nan, 0.0, 8, "x=nan"),
        (0.0, np.inf, 8, "y=inf"),
        (0.0, 0.0, 0, "k=0"),
        (0.0, 0.0, MAX_K + 1, f"k={MAX_K + 1}"),
    ],
)
def test_a_place_that_is_not_a_point_or_a_bad_count_is_refused_by_name(x, y, k, named):
    with pytest.raises(ValueError, match=named):
        MapNeighbours(np.zeros((3, 2))).nearest(x, y, k)
