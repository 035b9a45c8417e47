"""Regions, votes, early stop and evaluation on hand-made embeddings with known answers."""

import numpy as np
import pandas as pd
import pytest

from garnet_viz.analysis.decisions import (
    UNKNOWN,
    OnlineDecider,
    decide_video,
    decide_videos,
    decision_points,
    early_stop,
    vote_shares,
    votes_from_membership,
)
from garnet_viz.analysis.evaluation import (
    DecisionRules,
    accuracy_table,
    decide_test_videos,
    evaluate,
    fold_map,
    map_axis_ratio,
    relabel_fold_map,
)
from garnet_viz.analysis.regions import confidence_regions

RNG = np.random.default_rng(0)


def blobs(centres, n=400, spread=0.3, rng=RNG):
    points = np.concatenate([rng.normal(c, spread, (n, 2)) for c in centres])
    labels = np.repeat(np.arange(len(centres)), n)
    return points, labels


def test_overlap_goes_to_nearest_centre_and_unknown_counts_in_denominator():
    inside = np.array([[True, True], [False, False], [True, False]])
    points = np.array([[0.9, 0.0], [5.0, 5.0], [0.0, 0.0]])
    centres = np.array([[0.0, 0.0], [1.0, 0.0]])
    votes = votes_from_membership(inside, points, centres)
    assert list(votes) == [1, UNKNOWN, 0]
    shares = vote_shares(votes, 2)
    assert shares[-1].tolist() == pytest.approx([1 / 3, 1 / 3])  # unknown frame counted


def test_nothing_stops_before_the_minimum_frame():
    shares = np.tile([1.0, 0.0], (30, 1))
    assert early_stop(shares, min_frame=20) == (0, 20)
    shares[:25] = [0.5, 0.5]
    assert early_stop(shares, min_frame=20) == (0, 26)
    assert early_stop(np.full((19, 2), [1.0, 0.0]), min_frame=20) == (UNKNOWN, None)


def test_decision_points_are_running_means():
    points = np.array([[0.0, 0.0], [2.0, 2.0], [4.0, -2.0]])
    assert decision_points(points).tolist() == [[0, 0], [1, 1], [2, 0]]


def test_two_blob_region_kept_whole_in_exact_mode_and_split_in_paper_mode():
    rng = np.random.default_rng(1)
    two = np.concatenate([rng.normal((-3, 0), 0.3, (300, 2)), rng.normal((3, 0), 0.3, (300, 2))])
    labels = np.zeros(600, int)
    exact = confidence_regions(two, labels, ("a",), "exact")
    paper = confidence_regions(two, labels, ("a",), "paper")
    probes = np.array([[-3.0, 0.0], [3.0, 0.0]])
    assert exact.contains(probes)[:, 0].all()
    assert len(exact.regions[0].contours) == 2
    assert paper.contains(probes)[:, 0].sum() == 1  # the first contour path only


def test_exact_95_level_holds_95_percent_of_a_known_gaussian():
    rng = np.random.default_rng(2)
    train = rng.normal(0, 1, (2000, 2))
    regions = confidence_regions(train, np.zeros(2000, int), ("g",), "exact", mass=0.95)
    fresh = rng.normal(0, 1, (20000, 2))
    held = regions.contains(fresh)[:, 0].mean()
    assert held == pytest.approx(0.95, abs=0.02)
    kde_fresh = regions.regions[0].kde.resample(20000, seed=3).T
    assert regions.contains(kde_fresh)[:, 0].mean() == pytest.approx(0.95, abs=0.01)


@pytest.mark.parametrize("mode", ["exact", "paper"])
def test_a_class_mapped_to_one_line_is_refused_by_name(mode):
    points, labels = blobs([(-4, 0), (4, 0)])
    points[labels == 1, 1] = 0.5  # every point of "b" on one horizontal line
    with pytest.raises(ValueError, match="class 'b': its 400 training points lie on one line"):
        confidence_regions(points, labels, ("a", "b"), mode)
    points[labels == 1] = (4.0, 0.5)  # and on one point
    with pytest.raises(ValueError, match="class 'b'"):
        confidence_regions(points, labels, ("a", "b"), mode)


def test_paper_and_exact_agree_on_well_separated_clusters():
    points, labels = blobs([(-4, 0), (0, 4), (4, 0)])
    probes, truth = blobs([(-4, 0), (0, 4), (4, 0)], n=100, rng=np.random.default_rng(5))
    modes = {}
    for mode in ("paper", "exact"):
        regions = confidence_regions(points, labels, ("a", "b", "c"), mode)
        inside = regions.contains(probes)
        modes[mode] = votes_from_membership(inside, probes, regions.centres)
    agree = (modes["paper"] == modes["exact"]).mean()
    assert agree > 0.97
    assert (modes["exact"] == truth).mean() > 0.9


def test_online_decider_matches_offline_decisions():
    points, labels = blobs([(-4, 0), (4, 0)])
    regions = confidence_regions(points, labels, ("a", "b"), "exact")
    video = np.random.default_rng(7).normal((4, 0), 0.5, (40, 2))
    offline = decide_video(regions, video)
    online = OnlineDecider(regions)
    steps = [online.step(p) for p in video]
    assert [v for _, v, _ in steps] == offline.votes.tolist()
    assert np.allclose(steps[-1][2], offline.shares[-1])
    assert (online.prediction, online.stop_frame) == (offline.prediction, offline.stop_frame)
    assert offline.prediction == 1 and offline.stop_frame == 20


def fake_embeddings():
    """Two folds of a 2-class task: garments 1 and 2 of classes a and b."""
    rng = np.random.default_rng(11)
    rows = []
    centre = {"a": (-3.0, 0.0), "b": (3.0, 0.0)}
    for fold in (1, 2):
        for cls in ("a", "b"):
            for garment in (1, 2):
                for video in (1, 2):
                    split = "test" if garment == fold else "train"
                    # fold 2's test garment b drifts into a's region: a known error
                    shift = (-6.0, 0.0) if (fold == 2 and cls == "b" and split == "test") else 0
                    for frame in range(1, 31):
                        x, y = np.add(centre[cls], shift) + rng.normal(0, 0.4, 2)
                        rows.append(
                            (
                                f"{cls}_{garment}_video_{video:02d}",
                                frame,
                                f"{cls}_{garment}",
                                fold,
                                "shape",
                                "depth",
                                x,
                                y,
                                split,
                            )
                        )
    return pd.DataFrame(
        rows,
        columns=["sequence", "frame", "garment_id", "fold", "task", "modality", "x", "y", "split"],
    )


@pytest.mark.parametrize("stop_rule", ["first", "final"])
def test_videos_decided_together_are_decided_as_one_by_one(stop_rule):
    points, labels = blobs([(-4, 0), (4, 0)])
    regions = confidence_regions(points, labels, ("a", "b"), "exact")
    rng = np.random.default_rng(3)
    videos = [rng.normal(c, 2.5, (n, 2)) for c, n in [((4, 0), 40), ((-4, 0), 25), ((0, 0), 60)]]
    rules = DecisionRules(stop_rule=stop_rule)
    for running_mean in (True, False):
        together = decide_videos(regions, videos, rules, running_mean=running_mean)
        for video, d in zip(videos, together, strict=True):
            alone = decide_video(regions, video, rules, running_mean=running_mean)
            assert d.votes.tolist() == alone.votes.tolist()
            assert np.allclose(d.shares, alone.shares) and np.allclose(d.points, alone.points)
            assert (d.prediction, d.stop_frame) == (alone.prediction, alone.stop_frame)


@pytest.mark.parametrize("mode", ["exact", "paper"])
def test_a_relabelled_map_is_the_map_made_afresh_under_the_new_labels(mode):
    part = fake_embeddings()
    part = part[part.fold == 1]
    classes, rules = ("a", "b"), DecisionRules(mode=mode)
    by_name = lambda gid: classes.index(gid.split("_")[0])  # noqa: E731
    moved = lambda gid: 0 if gid == "b_2" else by_name(gid)  # noqa: E731
    before = fold_map(part, classes, by_name, rules)
    again = relabel_fold_map(before, moved, rules)
    fresh = fold_map(part, classes, moved, rules)
    for a, b in zip(again.regions.regions, fresh.regions.regions, strict=True):
        assert a.level == b.level and np.allclose(a.centre, b.centre, equal_nan=True)
    assert again.regions.regions[0] is not before.regions.regions[0]  # class a was redrawn
    pd.testing.assert_frame_equal(
        decide_test_videos(again, rules), decide_test_videos(fresh, rules)
    )
    same = relabel_fold_map(before, by_name, rules)  # nothing moved: every region kept
    assert all(a is b for a, b in zip(same.regions.regions, before.regions.regions, strict=True))


def test_evaluation_tables_on_a_known_answer():
    table = fake_embeddings()
    classes = ("a", "b")
    per_video = evaluate(
        table,
        lambda task: classes,
        lambda task: lambda gid: classes.index(gid.split("_")[0]),
        DecisionRules(),
    )
    assert len(per_video) == 2 * 2 * 2 * 2  # folds x classes x videos x methods
    dp = per_video[per_video.method == "DP"]
    wrong = dp[~dp.correct]
    assert set(wrong.sequence) == {"b_2_video_01", "b_2_video_02"}
    assert set(wrong.prediction) == {"a"}
    assert dp.stop_frame.min() >= 20
    acc = accuracy_table(per_video, "shape", classes)
    assert acc.loc["a", "depth DP"] == 100.0
    assert acc.loc["b", "depth DP"] == 50.0
    assert acc.loc["average", "depth DP"] == 75.0


def test_relabel_suggestions_rank_the_garment_the_votes_disagree_with():
    from garnet_viz.analysis.label_quality import relabel_suggestions

    rows = []
    for gid, shares in (
        ("towels_1", (0.9, 0.1, 0.0)),
        ("jeans_1", (0.1, 0.1, 0.8)),
        ("shirts_1", (0.2, 0.7, 0.1)),
    ):
        for video in range(3):
            rows.append(
                {
                    "task": "weight",
                    "method": "DP",
                    "garment_id": gid,
                    "sequence": f"{gid}_video_0{video}",
                    "prediction": "light",
                    **{
                        f"share_{c}": s
                        for c, s in zip(("light", "medium", "heavy"), shares, strict=True)
                    },
                }
            )
    bins = {"towels_1": "light", "jeans_1": "heavy", "shirts_1": "heavy"}  # shirts_1 doubtful
    table = relabel_suggestions(pd.DataFrame(rows), bins, ("light", "medium", "heavy"))
    assert table.garment.iloc[0] == "shirts_1" and table.suggested.iloc[0] == "medium"
    assert table.margin.iloc[0] == pytest.approx(0.6)
    assert table.margin.iloc[-1] < 0  # labels the votes agree with come last


def test_bin_coverage_names_a_fold_that_trains_a_bin_on_one_shape():
    from garnet_viz.analysis.label_quality import bin_coverage, coverage_warnings

    # the default simulated database's bins: fold 1 holds out the only heavy jeans and
    # towel, so its heavy training garments are the two other heavy sweaters
    heavy = {"jeans_1", "sweaters_1", "sweaters_3", "sweaters_4", "towels_1"}
    medium = {"jeans_2", "jeans_3", "jeans_4", "shirts_2", "sweaters_2"}
    shapes = ("jeans", "shirts", "sweaters", "towels", "t-shirts")
    bins = {f"{s}_{k}": "light" for s in shapes for k in range(1, 5)}
    bins |= {g: "heavy" for g in heavy} | {g: "medium" for g in medium}
    coverage = bin_coverage(bins, ("light", "medium", "heavy"))
    assert len(coverage) == 4 * 3
    fold1 = coverage.set_index(["fold", "bin"]).loc[(1, "heavy")]
    assert fold1.train_garments == 2 and fold1.train_shapes == ("sweaters",)
    assert fold1.test == ("jeans_1", "sweaters_1", "towels_1")
    warnings = coverage_warnings(coverage)
    assert warnings == [
        "fold 1: heavy is trained on sweaters alone (2 garments), so jeans_1, towels_1 "
        "(heavy, tested) can be called heavy only by looking like sweaters",
        "fold 2: medium is trained on jeans alone (2 garments), so shirts_2, sweaters_2 "
        "(medium, tested) can be called medium only by looking like jeans",
    ]
    # one more heavy jeans gives both folds a bin of two shapes; no training garment of a
    # bin at all is named too
    assert (
        coverage_warnings(
            bin_coverage(
                bins | {"jeans_4": "heavy", "shirts_3": "medium"}, ("light", "medium", "heavy")
            )
        )
        == []
    )
    lone = {g: ("heavy" if g == "towels_1" else "light") for g in bins}
    lone_warnings = coverage_warnings(bin_coverage(lone, ("light", "medium", "heavy")))
    assert lone_warnings[:2] == [
        "fold 1: no training garment is medium",
        "fold 1: no training garment is heavy, so towels_1 (heavy, tested) cannot be called heavy",
    ]
    assert "fold 2: heavy is trained on towels alone (1 garment)" in lone_warnings


def test_shape_only_triplet_accuracy_is_what_shape_alone_leaves_each_fold():
    from garnet_viz.analysis.label_quality import (
        garment_triplet_accuracy,
        shape_only_triplet_accuracy,
    )

    assert garment_triplet_accuracy(np.array([[0.0], [0.1], [5.0]]), ["a", "a", "b"]) == 1
    assert garment_triplet_accuracy(np.zeros((3, 2)), ["a", "a", "b"]) == 0  # ties fail
    shapes = ("jeans", "shirts", "sweaters", "towels", "t-shirts")
    bins = {f"{s}_{k}": "light" for s in shapes for k in range(1, 5)}
    bins |= {g: "heavy" for g in ("jeans_1", "sweaters_1", "sweaters_3", "sweaters_4", "towels_1")}
    bins |= {g: "medium" for g in ("jeans_2", "jeans_3", "jeans_4", "shirts_2", "sweaters_2")}
    scores = shape_only_triplet_accuracy(bins, ("light", "medium", "heavy"))
    # fold 1, by hand: jeans at (0,1,0), shirts (2/3,1/3,0), sweaters (0,1/3,2/3), towels
    # and t-shirts both (1,0,0), so the heavy towels_1 sits on the light t-shirts_1: 16 of
    # the 30 garment triplets come out right
    assert scores[1] == pytest.approx(16 / 30)
    assert scores[3] == scores[4] == 1.0
    by_shape = {"jeans": "heavy", "sweaters": "heavy", "towels": "light"}
    paper = {g: by_shape.get(g.split("_")[0], "medium") for g in bins}
    assert set(shape_only_triplet_accuracy(paper, ("light", "medium", "heavy")).values()) == {1.0}
    # a shape with one garment trains on none in the fold that tests it: that garment sits
    # at the fold's whole mix of bins instead of failing. Fold 1 trains jeans_2 (light) and
    # towels_2 (heavy): jeans_1 (heavy) at (1,0,0), towels_1 (light) at (0,0,1), shirts_1
    # (light) at (1/2,0,1/2), equally far from both: 5 of the 6 garment triplets right
    lone = {"jeans_1": "heavy", "jeans_2": "light", "towels_1": "light", "towels_2": "heavy"}
    lone |= {"shirts_1": "light"}
    assert shape_only_triplet_accuracy(lone, ("light", "medium", "heavy"))[1] == pytest.approx(
        5 / 6
    )


def test_map_axis_ratio_tells_a_streak_from_a_spread_map():
    rng = np.random.default_rng(0)
    along = rng.normal(size=2000)
    streak = np.c_[along, 0.05 * rng.normal(size=2000)] @ np.array([[0.6, 0.8], [-0.8, 0.6]])
    assert map_axis_ratio(streak) == pytest.approx(0.05, abs=0.01)  # turned: axes, not x/y
    assert map_axis_ratio(rng.normal(size=(2000, 2))) == pytest.approx(1.0, abs=0.1)
    assert np.isnan(map_axis_ratio(np.zeros((2, 2))))
