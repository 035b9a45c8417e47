"""Intervals beside the accuracies: Wilson over videos, the garment bootstrap, the paper's
counts."""

import numpy as np
import pandas as pd
import pytest
from scipy.stats import binomtest

from garnet_viz.analysis.evaluation import accuracy_table
from garnet_viz.analysis.paper_numbers import paper_table
from garnet_viz.analysis.report import PAPER_TEST_VIDEOS, evaluation_report, paper_intervals
from garnet_viz.analysis.statistics import (
    GarmentCounts,
    class_accuracies,
    garment_bootstrap,
    garment_bootstrap_draws,
    wilson,
)


def scipy_wilson(k: int, n: int) -> tuple[float, float]:
    ci = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
    return round(100 * ci.low, 1), round(100 * ci.high, 1)


def videos_of(garment: str, fold: int, truth: str, right: int, wrong: int) -> list[dict]:
    """Per-video rows of one garment: ``right`` videos right, then ``wrong`` wrong."""
    return [
        {
            "task": "shape",
            "modality": "depth",
            "method": "DP",
            "fold": fold,
            "sequence": f"{garment}_video_{i + 1:02d}",
            "garment_id": garment,
            "truth": truth,
            "correct": i < right,
        }
        for i in range(right + wrong)
    ]


def all_or_nothing_garments() -> pd.DataFrame:
    """Two classes whose garments are each all right or all wrong: jeans over two folds
    (10 right in fold 1, 10 wrong in fold 2), towels in one fold (4 right, 6 wrong)."""
    return pd.DataFrame(
        videos_of("jeans_1", 1, "jeans", 10, 0)
        + videos_of("jeans_2", 2, "jeans", 0, 10)
        + videos_of("towels_1", 1, "towels", 4, 0)
        + videos_of("towels_2", 1, "towels", 0, 6)
    )


def test_wilson_gives_percent_as_scipy_does():
    assert tuple(round(v, 1) for v in wilson(34, 50)) == (54.2, 79.2)
    assert tuple(round(v, 1) for v in wilson(32, 50)) == (50.1, 75.9)
    assert all(np.isnan(wilson(0, 0)))


def test_the_wilson_columns_equal_scipys_for_the_counts_in_per_video_csv(trained_copy, tmp_path):
    from garnet_viz.cli import main

    root, checkpoints = trained_copy
    assert (
        main(["evaluate", str(root), "--checkpoints", str(checkpoints), "--out", str(tmp_path)])
        == 0
    )
    per_video = pd.read_csv(tmp_path / "per_video.csv")
    for task in ("shape", "weight"):
        table = pd.read_csv(tmp_path / f"accuracy_{task}.csv", index_col="truth")
        dp = per_video[(per_video.task == task) & (per_video.method == "DP")]
        assert dp.fold.nunique() == 2  # over folds: Wilson is the videos column
        for row in table.index:
            videos = dp if row == "average" else dp[dp.truth == row]
            expected = scipy_wilson(int(videos.correct.sum()), len(videos))
            got = tuple(table.loc[row, ["depth DP videos low", "depth DP videos high"]])
            assert got == expected, (task, row)


def test_one_folds_interval_is_the_wilson_interval_of_its_test_videos(trained):
    from garnet_viz.pipeline.evaluation import label_functions, run_evaluation

    root, checkpoints = trained
    result = run_evaluation(root, checkpoints).only_folds([1])
    dp = result.per_video[(result.per_video.task == "shape") & (result.per_video.method == "DP")]
    tables = evaluation_report(
        result.per_video, result.embeddings, *label_functions(result.db), result.rules, ()
    )
    table = tables["accuracy_shape"]
    assert "depth DP videos low" not in table.columns
    for row in table.index:
        videos = dp if row == "average" else dp[dp.truth == row]
        expected = scipy_wilson(int(videos.correct.sum()), len(videos))
        assert tuple(table.loc[row, ["depth DP low", "depth DP high"]]) == expected


def test_the_garment_bootstrap_draws_only_what_resampling_garments_can_give():
    per_video = all_or_nothing_garments()
    draws = garment_bootstrap_draws(per_video, ["jeans", "towels"], resamples=2000, seed=1)
    assert draws.shape == (2000, 3)
    # jeans: both garments drawn (50), or one of them twice (100 or 0); resampling videos
    # would give every share of 20; towels pool one fold's draws: 4 of 10 or all or none
    assert set(np.round(draws[:, 0], 6)) == {0.0, 50.0, 100.0}
    assert set(np.round(draws[:, 1], 6)) == {0.0, 40.0, 100.0}
    assert set(np.round(draws[:, 2], 6)) <= {
        (j + t) / 2 for j in (0, 50, 100) for t in (0, 40, 100)
    }


def test_the_bootstrap_statistic_unresampled_is_the_tables_accuracy():
    per_video = pd.DataFrame(
        videos_of("jeans_1", 1, "jeans", 7, 3)
        + videos_of("jeans_2", 2, "jeans", 2, 8)
        + videos_of("towels_1", 1, "towels", 5, 5)
        + videos_of("towels_2", 2, "towels", 9, 1)
        + videos_of("towels_3", 2, "towels", 1, 3)
    )
    counts = GarmentCounts.of(per_video)
    once = class_accuracies(counts, ["jeans", "towels"], np.ones((1, len(counts.garments))))
    table = accuracy_table(per_video, "shape", ("jeans", "towels"))
    assert once[0] == pytest.approx(table["depth DP"].to_numpy(), abs=0.05)


def test_the_paper_counts_are_whole_videos_and_give_its_intervals():
    for task, sizes in PAPER_TEST_VIDEOS.items():
        table = paper_table(task)
        for column in ("depth DP", "depth GSP", "rgb DP", "rgb GSP"):
            right = table[column] * pd.Series(sizes) / 100
            assert np.allclose(right, right.round()), (task, column)
    shape = paper_intervals("shape", ["depth DP"])
    assert tuple(shape.loc["average", ["depth DP low", "depth DP high"]]) == (87.4, 95.0)
    weight = paper_intervals("weight", ["depth DP"])
    assert tuple(weight.loc["medium", ["depth DP low", "depth DP high"]]) == scipy_wilson(75, 80)


def test_a_class_with_one_test_garment_has_no_bootstrap_interval():
    per_video = pd.DataFrame(
        videos_of("jeans_1", 1, "jeans", 10, 0)
        + videos_of("jeans_2", 2, "jeans", 0, 10)
        + videos_of("towels_1", 1, "towels", 3, 7)
    )
    intervals = garment_bootstrap(per_video, ["jeans", "towels"])
    assert intervals.loc["towels"].isna().all()
    assert tuple(intervals.loc["jeans"]) == (0.0, 100.0)


def test_the_fold_summary_gives_each_fold_its_wilson_and_all_folds_the_bootstrap():
    from garnet_viz.analysis.report import fold_summary

    per_video = pd.DataFrame(
        videos_of("jeans_1", 1, "jeans", 7, 3)
        + videos_of("towels_1", 1, "towels", 7, 3)
        + videos_of("jeans_2", 2, "jeans", 10, 0)
        + videos_of("towels_2", 2, "towels", 2, 8)
    )
    table = fold_summary(per_video, lambda task: ("jeans", "towels"))
    assert list(table.columns) == ["1", "2", "all"]
    low, high = scipy_wilson(14, 20)
    assert table.at["shape", "1"] == f"70.0 ({low:.1f}-{high:.1f})"
    low, high = scipy_wilson(12, 20)
    assert table.at["shape", "2"] == f"60.0 ({low:.1f}-{high:.1f})"
    both = garment_bootstrap(per_video, ["jeans", "towels"])
    assert table.at["shape", "all"] == (
        f"65.0 ({both.low['average']:.1f}-{both.high['average']:.1f})"
    )
