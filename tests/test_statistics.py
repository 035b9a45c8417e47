"""Intervals beside the accuracies: Wilson over videos, the garment bootstrap, the paper's
counts."""

import json
import re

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
    from trained_fixture import opened

    from garnet_viz.pipeline.evaluation import label_functions, run_evaluation

    root, checkpoints = trained
    result = run_evaluation(*opened(root, checkpoints)).only_folds([1])
    dp = result.per_video[(result.per_video.task == "shape") & (result.per_video.method == "DP")]
    tables = evaluation_report(
        result.per_video, result.embeddings, *label_functions(result.db), result.rules, masses=()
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


def test_a_class_with_one_or_two_test_garments_has_no_bootstrap_interval():
    per_video = pd.DataFrame(
        videos_of("jeans_1", 1, "jeans", 10, 0)
        + videos_of("jeans_2", 2, "jeans", 0, 10)
        + videos_of("towels_1", 1, "towels", 3, 7)
    )
    intervals = garment_bootstrap(per_video, ["jeans", "towels"])
    assert intervals.loc["towels"].isna().all()
    # the two jeans' draws spread from 0 to 100, but two garments are too few to tell
    draws = garment_bootstrap_draws(per_video, ["jeans", "towels"])
    assert (draws[:, 0].min(), draws[:, 0].max()) == (0.0, 100.0)
    assert intervals.loc["jeans"].isna().all()
    assert intervals.loc["average"].isna().all()


def test_the_fold_summary_gives_each_fold_its_wilson_and_all_folds_the_bootstrap():
    from garnet_viz.analysis.report import fold_summary

    # five folds, each testing one jeans and one towel: five test garments a class
    right = {1: (7, 7), 2: (10, 2), 3: (4, 9), 4: (6, 5), 5: (8, 3)}
    per_video = pd.DataFrame(
        [
            row
            for fold, (jeans, towels) in right.items()
            for row in videos_of(f"jeans_{fold}", fold, "jeans", jeans, 10 - jeans)
            + videos_of(f"towels_{fold}", fold, "towels", towels, 10 - towels)
        ]
    )
    table = fold_summary(per_video, lambda task: ("jeans", "towels"))
    assert list(table.columns) == ["1", "2", "3", "4", "5", "all", "garments"]
    low, high = scipy_wilson(14, 20)
    assert table.at["shape", "1"] == f"70.0 ({low:.1f}-{high:.1f})"
    low, high = scipy_wilson(12, 20)
    assert table.at["shape", "2"] == f"60.0 ({low:.1f}-{high:.1f})"
    both = garment_bootstrap(per_video, ["jeans", "towels"])
    assert table.at["shape", "all"] == (
        f"61.0 ({both.low['average']:.1f}-{both.high['average']:.1f})"
    )
    assert table.at["shape", "garments"] == "5 a class"
    # the first two folds alone: two test garments a class, too few for an interval
    two = fold_summary(per_video[per_video.fold <= 2], lambda task: ("jeans", "towels"))
    assert two.at["shape", "all"] == "65.0"
    assert two.at["shape", "garments"] == "2 a class"


def weight_videos(right: dict[str, int], folds: int = 4) -> pd.DataFrame:
    """Per-video weight rows (with stop frames) of garments ``class_n`` with ``right[garment]``
    of 10 videos right, garment n tested in fold 1 + (n - 1) % ``folds``."""
    rows = []
    for garment, k in right.items():
        number = int(garment.rsplit("_", 1)[1])
        rows += videos_of(garment, 1 + (number - 1) % folds, garment.split("_")[0], k, 10 - k)
    table = pd.DataFrame(rows).assign(task="weight", stop_frame=20, n_frames=60)
    return table.assign(prediction=table.truth.where(table.correct, "unknown"))


def test_two_garments_of_one_accuracy_give_a_blank_interval_in_every_output(tmp_path):
    from garnet_viz.analysis.report import evaluation_report, format_report, write_report
    from garnet_viz.analysis.rules import DecisionRules

    # heavy as in a database with two heavy test garments, 7 of 10 right each; light has
    # five of different accuracies
    per_video = weight_videos(
        {"heavy_1": 7, "heavy_2": 7} | {f"light_{n}": k for n, k in enumerate([3, 5, 7, 9, 10], 1)}
    )
    classes = lambda task: ("light", "medium", "heavy")  # noqa: E731
    tables = evaluation_report(per_video, per_video, classes, None, DecisionRules(), masses=())
    table = tables["accuracy_weight"]
    assert table.at["heavy", "garments"] == 2 and table.at["light", "garments"] == 5
    assert table.at["average", "garments"] == 7
    assert table.loc["heavy", ["depth DP low", "depth DP high"]].isna().all()
    assert table.loc["average", ["depth DP low", "depth DP high"]].isna().all()  # draws on heavy
    wilson_heavy = tuple(table.loc["heavy", ["depth DP videos low", "depth DP videos high"]])
    assert wilson_heavy == scipy_wilson(14, 20) == (48.1, 85.5)
    text = format_report(tables, "")
    assert re.search(r"\nheavy +2 +70\.0 +\(48\.1-85\.5\)", text)
    assert "fewer than 4 test garments over the folds (heavy 2)" in text
    assert "'videos' interval beside it leaves out" in text
    out = write_report(tables, per_video, {}, tmp_path)
    csv = pd.read_csv(out / "accuracy_weight.csv", index_col="truth")
    assert csv.at["heavy", "garments"] == 2
    assert csv.loc["heavy", ["depth DP low", "depth DP high"]].isna().all()
    rows = json.loads((out / "evaluation.json").read_text())["tables"]["accuracy_weight"]
    heavy = next(r for r in rows if r["truth"] == "heavy")
    assert heavy["garments"] == 2 and heavy["depth DP low"] is None
    assert heavy["depth DP high"] is None


def test_four_garments_of_different_accuracies_give_the_bootstrap_interval():
    from garnet_viz.analysis.report import accuracy_with_intervals
    from garnet_viz.analysis.statistics import MIN_GARMENTS, percentile_interval

    right = {f"light_{n}": k for n, k in enumerate([3, 5, 7, 10], 1)}
    assert len(right) == MIN_GARMENTS
    per_video = weight_videos(right)
    table = accuracy_with_intervals(per_video, "weight", ("light", "medium", "heavy"))
    low, high = percentile_interval(garment_bootstrap_draws(per_video, ["light"]))
    assert table.at["light", "garments"] == 4
    shown = tuple(table.loc["light", ["depth DP low", "depth DP high"]])
    assert shown == (round(low[0], 1), round(high[0], 1))
    assert shown[0] < table.at["light", "depth DP"] < shown[1]
    # one garment fewer, and the class is too few to tell
    fewer = accuracy_with_intervals(
        per_video[per_video.garment_id != "light_4"], "weight", ("light", "medium", "heavy")
    )
    assert fewer.loc["light", ["depth DP low", "depth DP high"]].isna().all()


def random_tables(rng: np.random.Generator, count: int) -> list[pd.DataFrame]:
    """``count`` per-video tables of two classes with 1-7 garments each over 4 folds, of
    10 videos a garment; a garment's videos right drawn so that garments often agree."""
    tables = []
    for _ in range(count):
        right = {}
        for shape in ("jeans", "towels"):
            pool = rng.choice(11, size=2)  # few accuracies, so that garments agree
            for n in range(1, rng.integers(1, 8) + 1):
                right[f"{shape}_{n}"] = int(rng.choice(pool))
        tables.append(weight_videos(right).assign(task="shape"))
    return tables


def test_a_printed_interval_has_zero_width_only_for_unanimous_videos_of_enough_garments():
    from garnet_viz.analysis.report import accuracy_with_intervals, interval_cells
    from garnet_viz.analysis.statistics import MIN_GARMENTS

    agreeing = {f"jeans_{n}": 7 for n in range(1, 6)} | {f"towels_{n}": 10 for n in range(1, 6)}
    tables = [weight_videos(agreeing).assign(task="shape")]
    tables += random_tables(np.random.default_rng(5), 60)
    seen = {"zero width": 0, "wide": 0, "blank": 0}
    for per_video in tables:
        table = accuracy_with_intervals(per_video, "shape", ("jeans", "towels"))
        cells = interval_cells(table)
        for row in table.index:
            classes = ["jeans", "towels"] if row == "average" else [row]
            rows = per_video[per_video.truth.isin(classes)]
            if pd.isna(table.at[row, "depth DP low"]):
                seen["blank"] += 1
                assert re.fullmatch(r"\d+\.\d", cells.at[row, "depth DP"])
                continue
            low, high = table.loc[row, ["depth DP low", "depth DP high"]]
            if f"{low:.1f}" != f"{high:.1f}":
                seen["wide"] += 1
                continue
            seen["zero width"] += 1
            assert rows.groupby("truth").garment_id.nunique().min() >= MIN_GARMENTS
            assert (rows.groupby("truth").correct.nunique() == 1).all(), (row, table)
    # jeans of the first table (five at 70%) are blank; its towels (all right) shown at 100
    first = accuracy_with_intervals(tables[0], "shape", ("jeans", "towels"))
    assert first.loc["jeans", ["depth DP low", "depth DP high"]].isna().all()
    assert tuple(first.loc["towels", ["depth DP low", "depth DP high"]]) == (100.0, 100.0)
    assert min(seen.values()) > 0, seen
