"""The two stop rules (the paper's text and the authors' code), the authors' fixed contour
grid and strict boundaries in paper mode, on hand-made votes and points."""

import numpy as np
import pytest

from garnet_viz.analysis.decisions import (
    UNKNOWN,
    OnlineDecider,
    decide_video,
    early_stop,
    vote_shares,
)
from garnet_viz.analysis.regions import AUTHORS_GRID, confidence_regions
from garnet_viz.analysis.rules import DecisionRules


def shares_of(votes: list[int], classes: int = 2) -> np.ndarray:
    return vote_shares(np.array(votes), classes)


def test_a_class_that_reaches_80_percent_and_falls_back_splits_the_rules():
    # class 0 reaches 80% at frame 25 (20 of 25 votes) and ends at 70% (42 of 60)
    votes = [1] * 5 + [0] * 20 + [1] * 13 + [0] * 22
    shares = shares_of(votes)
    assert shares[23, 0] < 0.8 <= shares[24, 0] and shares[-1, 0] == pytest.approx(0.7)
    assert early_stop(shares, stop_rule="first") == (0, 25)
    assert early_stop(shares, stop_rule="final") == (UNKNOWN, None)


def test_a_class_that_reaches_80_percent_only_at_the_last_frame_is_the_same_under_both():
    votes = [UNKNOWN] * 12 + [1] * 48  # share of class 1: 48 / 60 = 80% at frame 60 only
    shares = shares_of(votes)
    assert shares[-2, 1] < 0.8 <= shares[-1, 1]
    assert early_stop(shares, stop_rule="first") == (1, 60)
    assert early_stop(shares, stop_rule="final") == (1, 60)


def test_the_final_rule_takes_the_last_frame_even_when_another_class_stopped_first():
    votes = [0] * 20 + [1] * 80  # class 0 stops the paper's rule at 20; class 1 ends at 80%
    shares = shares_of(votes)
    assert early_stop(shares, stop_rule="first") == (0, 20)
    assert early_stop(shares, stop_rule="final") == (1, 100)


def two_class_regions(mode="exact", grid="fitted"):
    rng = np.random.default_rng(0)
    points = np.concatenate([rng.normal((-1, 0), 0.2, (300, 2)), rng.normal((1, 0), 0.2, (300, 2))])
    labels = np.repeat([0, 1], 300)
    return confidence_regions(points, labels, ("a", "b"), mode, 0.95, grid=grid)


@pytest.mark.parametrize("stop_rule", ["first", "final"])
def test_the_live_decider_ends_where_the_offline_decision_does(stop_rule):
    regions = two_class_regions()
    rng = np.random.default_rng(3)
    # a video that wanders from class a's blob into class b's
    video = np.concatenate([rng.normal((-1, 0), 0.1, (25, 2)), rng.normal((3, 0), 0.1, (35, 2))])
    rules = DecisionRules(stop_rule=stop_rule)
    offline = decide_video(regions, video, rules)
    online = OnlineDecider(regions, rules)
    for point in video:
        online.step(point)
    assert (online.prediction, online.stop_frame) == (offline.prediction, offline.stop_frame)
    assert online.settled == (stop_rule == "first")


def test_the_authors_grid_clips_a_region_reaching_past_it_and_says_so():
    rng = np.random.default_rng(2)
    # x10 units: class a centred at x = 55, beyond the grid's right edge (59) in part
    points = np.concatenate(
        [rng.normal((5.5, 2.0), 0.3, (400, 2)), rng.normal((0, 2), 0.3, (400, 2))]
    )
    labels = np.repeat([0, 1], 400)
    fitted = confidence_regions(points, labels, ("a", "b"), "paper", grid="fitted")
    authors = confidence_regions(points, labels, ("a", "b"), "paper", grid="authors")
    assert fitted.clipped() == {}
    assert authors.clipped()["a"] > 0 and "b" not in authors.clipped()
    xs = authors.regions[0].contours[0][:, 0] * 10
    assert xs.max() <= AUTHORS_GRID[0][-1]  # the clipped contour stops at the grid's edge
    beyond = np.array([[6.05, 2.0]])  # inside the fitted region, past the fixed grid
    assert fitted.contains(beyond)[0, 0] and not authors.contains(beyond)[0, 0]


def test_paper_mode_counts_a_point_on_the_boundary_as_outside_and_exact_as_inside():
    paper = two_class_regions("paper")
    vertex = paper.regions[0].polygon[len(paper.regions[0].polygon) // 3] / 10
    assert not paper.regions[0].contains(vertex[None])[0]
    nudged = vertex + (paper.regions[0].centre - vertex) * 1e-3
    assert paper.regions[0].contains(nudged[None])[0]
    exact = two_class_regions("exact").regions[0]
    on_level = exact.grid.at(exact.contours[0]) >= exact.level * (1 - 1e-9)
    assert on_level.mean() > 0.5  # density >= level: the boundary belongs to the region


def test_rules_refuse_the_authors_grid_outside_paper_mode_and_unknown_rules():
    with pytest.raises(ValueError, match="paper-mode"):
        DecisionRules(mode="exact", grid="authors")
    with pytest.raises(ValueError, match="stop_rule"):
        DecisionRules(stop_rule="last")
    assert DecisionRules(mode="paper", grid="authors", stop_rule="final").as_dict()["grid"] == (
        "authors"
    )
