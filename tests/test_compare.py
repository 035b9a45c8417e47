"""``garnet-viz compare``: two runs on the same test videos, paired."""

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binomtest

from garnet_viz.analysis.statistics import paired_comparison
from garnet_viz.cli import main
from garnet_viz.pipeline.compare import (
    PAIR_COLUMNS,
    comparison_summary,
    format_comparison,
    paired_videos,
)

THREE_GARMENTS = (("jeans_1", "jeans", 1), ("jeans_2", "jeans", 2), ("towels_1", "towels", 1))
# five folds, each testing one jeans and one towel: five test garments a class
TEN_GARMENTS = tuple(
    (f"{shape}_{k}", shape, k) for k in range(1, 6) for shape in ("jeans", "towels")
)


def decided(flips: dict[str, bool], garments=THREE_GARMENTS) -> pd.DataFrame:
    """Per-video rows (as evaluate's) of ``garments`` (garment, class, fold; by default
    three of two classes), 10 videos each, each right unless ``flips`` names its
    sequence (then its value)."""
    rows = []
    for garment, truth, fold in garments:
        for i in range(10):
            sequence = f"{garment}_video_{i + 1:02d}"
            right = flips.get(sequence, True)
            for method in ("DP", "GSP"):
                rows.append(
                    {
                        "task": "shape",
                        "modality": "depth",
                        "fold": fold,
                        "method": method,
                        "sequence": sequence,
                        "garment_id": garment,
                        "truth": truth,
                        "prediction": truth if right else "unknown",
                        "correct": right,
                    }
                )
    return pd.DataFrame(rows)


def test_a_run_compared_with_itself_differs_in_no_video(trained_copy, tmp_path, capsys):
    root, checkpoints = trained_copy
    args = ["compare", str(root), "--checkpoints", str(checkpoints), "--against", str(checkpoints)]
    assert main([*args, "--out", str(tmp_path)]) == 0
    pairs = pd.read_csv(tmp_path / "compare.csv")
    assert list(pairs.columns) == PAIR_COLUMNS
    assert not pairs.duplicated(["task", "sequence"]).any()
    assert len(pairs) == 2 * 18  # both tasks, every test video of folds 1 and 2
    assert (pairs.a_prediction == pairs.b_prediction).all()
    summary = comparison_summary(pairs)
    assert list(summary.a_only) == [0, 0] and list(summary.b_only) == [0, 0]
    assert list(summary.p_value) == [1.0, 1.0]
    # every class of the tiny database has two test garments: too few for an interval
    assert summary.low.isna().all() and summary.high.isna().all()
    out = capsys.readouterr().out
    assert "+0.0 (" not in out
    assert "no interval for a class of fewer than 4 test garments (shape: " in out


def test_constructed_flips_give_their_counts_and_scipys_p_value():
    a = decided({f"jeans_1_video_{i:02d}": False for i in (1, 2)})
    b = decided(
        {f"jeans_2_video_{i:02d}": False for i in range(1, 8)} | {"towels_1_video_03": False}
    )
    # A: wrong on 2 videos that B gets right; B: wrong on 8 that A gets right
    pairs = paired_videos(a, b)
    assert len(pairs) == 30
    row = comparison_summary(pairs).loc["shape"]
    assert (row.a_only, row.b_only) == (8, 2)
    assert row.p_value == pytest.approx(binomtest(2, 10, 0.5).pvalue)
    assert row.difference == pytest.approx(100 * (2 - 8) / 30)
    # one towel and two jeans are too few for a garment interval
    assert np.isnan(row.low) and np.isnan(row.high)
    assert (row.garments, row.fewest_class, row.fewest_garments) == (3, "towels", 1)


def test_the_paired_interval_resamples_garments_not_videos():
    # B gains all 10 videos of jeans_1 and none elsewhere, of 100 videos: each draw of the
    # five jeans holds jeans_1 n times (binomial, 5 and 1/5), a gain of 10 n points; n = 0
    # has a chance of 0.33, so the interval reaches 0; n <= 3 has 0.993, n <= 2 has 0.942,
    # so it ends at 30; resampling videos would reach neither
    pairs = paired_videos(
        decided({f"jeans_1_video_{i:02d}": False for i in range(1, 11)}, TEN_GARMENTS),
        decided({}, TEN_GARMENTS),
    )
    result = paired_comparison(pairs, resamples=2000, seed=3)
    assert (result.a_only, result.b_only) == (0, 10)
    assert result.low == 0.0
    assert result.high == pytest.approx(30.0)


def test_the_paired_interval_is_blank_for_a_class_of_too_few_garments():
    # the same gain with two jeans and one towel: the interval would be 0 to 66.7 points
    pairs = paired_videos(
        decided({f"jeans_1_video_{i:02d}": False for i in range(1, 11)}), decided({})
    )
    result = paired_comparison(pairs, resamples=2000, seed=3)
    assert result.difference == pytest.approx(100 * 10 / 30)
    assert np.isnan(result.low) and np.isnan(result.high)
    summary = comparison_summary(pairs)
    text = format_comparison(summary, "a", "b")
    assert "+33.3\n" in text + "\n" and "+33.3 (" not in text
    assert "fewer than 4 test garments (shape: towels 1)" in text


def test_a_paired_interval_of_zero_width_is_shown_only_where_no_video_differs():
    same = decided({}, TEN_GARMENTS)
    alike = paired_comparison(paired_videos(same, same))
    assert (alike.difference, alike.low, alike.high) == (0.0, 0.0, 0.0)  # certain: none moved
    # B gains three videos of every garment: each garment's gain is 30%, the videos' differ
    gains = {f"{g}_video_{i:02d}": False for g, _, _ in TEN_GARMENTS for i in (1, 2, 3)}
    result = paired_comparison(paired_videos(decided(gains, TEN_GARMENTS), same))
    assert result.difference == pytest.approx(30.0)
    assert np.isnan(result.low) and np.isnan(result.high)
    summary = comparison_summary(paired_videos(decided(gains, TEN_GARMENTS), same))
    assert "garments whose gains agree while their videos' do not" in format_comparison(
        summary, "a", "b"
    )


def test_two_label_versions_are_compared_on_the_same_videos(trained_copy, tmp_path, capsys):
    from garnet_viz.data.label_store import with_overrides
    from garnet_viz.pipeline.relabel import open_store

    root, checkpoints = trained_copy
    store = open_store(root)
    old = store.current()
    moves = {"towels_2": "light", "jeans_2": "heavy", "t-shirts_1": "medium"}
    store.commit(with_overrides(old.labels, moves), "three garments move")
    args = ["compare", str(root), "--checkpoints", str(checkpoints), "--labels", "v1"]
    assert main([*args, "--against-labels", "v2", "--out", str(tmp_path)]) == 0
    pairs = pd.read_csv(tmp_path / "compare.csv")
    weight = pairs[pairs.task == "weight"]
    moved = weight[weight.truth != weight.b_truth]
    assert set(moved.garment_id) == set(moves)
    assert dict(zip(moved.garment_id, moved.b_truth, strict=True)) == moves
    shape = comparison_summary(pairs).loc["shape"]
    assert (shape.a_only, shape.b_only, shape.p_value) == (0, 0, 1.0)
    summary = comparison_summary(pairs).loc["weight"]
    flips = weight.a_correct != weight.b_correct
    assert summary.a_only + summary.b_only == flips.sum()
    assert "labels v2" in capsys.readouterr().out
