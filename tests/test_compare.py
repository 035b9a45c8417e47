"""``garnet-viz compare``: two runs on the same test videos, paired."""

import pandas as pd
import pytest
from scipy.stats import binomtest

from garnet_viz.analysis.statistics import paired_comparison
from garnet_viz.cli import main
from garnet_viz.pipeline.compare import PAIR_COLUMNS, comparison_summary, paired_videos


def decided(flips: dict[str, bool]) -> pd.DataFrame:
    """Per-video rows (as evaluate's) of three garments of two classes, 10 videos each,
    each right unless ``flips`` names its sequence (then its value)."""
    rows = []
    for garment, truth, fold in (
        ("jeans_1", "jeans", 1),
        ("jeans_2", "jeans", 2),
        ("towels_1", "towels", 1),
    ):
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
    assert "+0.0 (+0.0 to +0.0)" in capsys.readouterr().out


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
    assert row.low <= row.difference <= row.high


def test_the_paired_interval_resamples_garments_not_videos():
    # B gains all 10 videos of jeans_1 and none elsewhere: drawing jeans_2 twice (a
    # chance of 1 in 4) shows no gain, so the interval reaches 0; resampling videos would not
    pairs = paired_videos(
        decided({f"jeans_1_video_{i:02d}": False for i in range(1, 11)}), decided({})
    )
    result = paired_comparison(pairs, resamples=2000, seed=3)
    assert (result.a_only, result.b_only) == (0, 10)
    assert result.low == 0.0
    assert result.high == pytest.approx(100 * 20 / 30)  # jeans_1 drawn twice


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
