"""import-map checks every file before it writes, and replaces a database of maps whole."""

import io
import json
import sys

import numpy as np
import pandas as pd
import pytest
from authors_files import PUBLISHED_HEADER, write_published_map

from garnet_viz.analysis.leave_one_video_out import decide_left_out, decide_left_out_videos
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.bench.maps import write_authors_shaped_file
from garnet_viz.cli import main
from garnet_viz.data.published_maps import read_published_map
from garnet_viz.pipeline.maps import MapDatabase, map_report, open_map_database, refit_pairs


def _files_of(folder):
    return {p.relative_to(folder): p.read_bytes() for p in sorted(folder.rglob("*"))}


def _write(path, rows):
    path.write_text("\n".join([PUBLISHED_HEADER, *rows]) + "\n")
    return path


@pytest.mark.parametrize(
    ("rows", "message"),
    [
        (["1,0.1,,1,1", "2,x,0.2,1,1"], "no row of its 2 is a point"),
        (["1,0.1,0.2,1,1", "2,0.3,0.1,1,1.5"], "line 3: video number '1.5' is not a whole"),
        (["1,0.1,0.2,1,1e20"], "line 2: video number '1e20' is not a whole"),
        (["1,0.1,0.2,1,0"], "line 2: video number '0' is not a whole"),
        (["1,0.1,0.2,1,1"], "fold 1: class 'jeans' has 1 training point(s)"),
        ([f"{i},0.5,0.5,1,1" for i in range(30)], "lie on one line or point"),
    ],
)
def test_a_file_that_cannot_be_a_map_is_refused_naming_it_and_nothing_is_written(
    tmp_path, capsys, rows, message
):
    bad = _write(tmp_path / "embeddings_no_01.csv", rows)
    out = tmp_path / "maps"
    assert main(["import-map", str(bad), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"{bad}: " in err and message in err
    assert not out.exists() and sorted(p.name for p in tmp_path.iterdir()) == [bad.name]


def test_a_fold_outside_one_to_four_is_refused_naming_the_file(tmp_path, capsys):
    bad = write_published_map(tmp_path / "embeddings_no_05.csv", 1)
    assert main(["import-map", str(bad), "--out", str(tmp_path / "maps")]) == 2
    assert f"{bad}: fold 5: the authors' maps are of folds 1-4" in capsys.readouterr().err
    assert not (tmp_path / "maps").exists()


def test_a_failed_reimport_leaves_the_old_database_byte_for_byte(tmp_path, capsys):
    good = write_published_map(tmp_path / "embeddings_no_01.csv", 1)
    out = tmp_path / "maps"
    assert main(["import-map", str(good), "--out", str(out)]) == 0
    before = _files_of(out)
    one_row = _write(tmp_path / "embeddings_no_02.csv", ["1,0.1,0.2,1,1"])
    assert main(["import-map", str(good), str(one_row), "--out", str(out)]) == 2
    assert _files_of(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([good.name, one_row.name, "maps"])


def test_a_reimport_replaces_the_whole_database(tmp_path):
    out = tmp_path / "maps"
    files = [write_published_map(tmp_path / f"embeddings_no_0{k}.csv", k) for k in (1, 2)]
    assert main(["import-map", str(files[0]), "--out", str(out)]) == 0
    assert main(["import-map", *map(str, files), "--out", str(out)]) == 0
    assert open_map_database(out).folds == [1, 2]
    assert (out / "map_report.csv").read_text().count("\n") == 3  # header and two folds
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([f.name for f in files] + ["maps"])


def test_a_folder_that_is_not_a_database_of_maps_is_not_replaced(tmp_path, capsys):
    good = write_published_map(tmp_path / "embeddings_no_01.csv", 1)
    out = tmp_path / "frames"
    out.mkdir()
    (out / "index.csv").write_text("mine\n")
    assert main(["import-map", str(good), "--out", str(out)]) == 2
    assert "not a database of maps" in capsys.readouterr().err
    assert _files_of(out) == {out.joinpath("index.csv").relative_to(out): b"mine\n"}


def _write_hard_map(path, fold):
    """A fold whose shape 5 overlaps shape 3 (some videos decided wrong), whose shape 2
    lies along a diagonal line (x and y correlated past 0.99: a kernel too narrow across
    it for tiles of the grid) and shape 4 along the other diagonal (past 0.9: tiles with a
    large cross term), in the published layout."""
    rng = np.random.default_rng(fold)
    lines = {2: (2.0, 1.0, 0.04), 4: (-2.0, -1.0, 0.2)}  # offset, slope, spread across
    centres = {1: (-2.0, 0.0), 3: (2.0, 0.0), 5: (1.6, 0.2)}
    rows = []
    for shape in range(1, 6):
        for _garment in range(3):
            for video in range(1, 4):
                if shape in lines:
                    offset, slope, across = lines[shape]
                    along = rng.normal(0.0, 0.8, 22)
                    points = np.c_[along, offset + slope * along]
                    points += rng.normal(0.0, across, (22, 2))
                else:
                    points = rng.normal(centres[shape], 0.35, (22, 2))
                rows += [f"{shape},{x:.10f},{y:.10f},{shape},{video}" for x, y in points]
    return _write(path, rows)


def _correlation(region):
    cov = region.kde.covariance
    return cov[0, 1] / np.sqrt(cov[0, 0] * cov[1, 1])


MAPS = {
    "apart": lambda path: write_published_map(path, 3, far=1.2),
    "overlapping and correlated": lambda path: _write_hard_map(path, 3),
}
RULES = {
    "paper": DecisionRules(mode="paper"),
    "exact": DecisionRules(mode="exact"),
    "kcnet": DecisionRules(mode="paper", mass=0.94, grid="authors-folds", stop_rule="first"),
    "final": DecisionRules(mode="paper", grid="authors", stop_rule="final"),
    "resample seed 3": DecisionRules(mode="paper", resample_seed=3),
}


@pytest.mark.parametrize("rules", RULES.values(), ids=RULES.keys())
@pytest.mark.parametrize("make", MAPS.values(), ids=MAPS.keys())
def test_the_fold_at_once_gives_each_video_the_decision_of_its_own_refit(tmp_path, make, rules):
    path = make(tmp_path / "embeddings_no_03.csv")
    assert main(["import-map", str(path), "--out", str(tmp_path / "maps")]) == 0
    fold = open_map_database(tmp_path / "maps").fold_map(3, rules)
    per_video, decisions = decide_left_out_videos(fold, rules)
    videos = sorted(fold.train.sequence.unique())
    assert per_video.sequence.tolist() == videos
    for i, sequence in enumerate(videos):
        frames = fold.train[fold.train.sequence == sequence]
        truth, one = decide_left_out(fold, sequence, frames, rules)
        row = per_video.iloc[i]
        assert row.truth == fold.classes[truth] and bool(row.correct) == (one.prediction == truth)
        assert (None if pd.isna(row.stop_frame) else row.stop_frame) == one.stop_frame
        np.testing.assert_array_equal(decisions.votes[:, i], one.votes[: len(decisions.votes)])
    if make is MAPS["overlapping and correlated"]:
        assert 0 < per_video.correct.sum() < len(per_video)  # right and wrong decisions alike
        regions = fold.regions.regions
        assert _correlation(regions[1]) > 0.99 and -0.99 < _correlation(regions[3]) < -0.9


def test_the_report_made_in_two_processes_equals_the_one_made_here(tmp_path):
    files = [
        write_published_map(tmp_path / "embeddings_no_01.csv", 1, far=1.2),
        _write_hard_map(tmp_path / "embeddings_no_02.csv", 2),
    ]
    assert main(["import-map", *map(str, files), "--out", str(tmp_path / "maps")]) == 0
    maps = open_map_database(tmp_path / "maps")
    here = map_report(maps, workers=1)
    pd.testing.assert_frame_equal(map_report(maps, workers=2), here)
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "maps" / "map_report.csv"), here)
    assert (here[["lovo_dp_paper", "lovo_dp_exact"]] < 100).any(axis=None)


def test_evaluate_gives_paper_modes_spread_over_resample_seeds_on_imported_maps(tmp_path):
    files = [write_published_map(tmp_path / f"embeddings_no_0{k}.csv", k) for k in (1, 2)]
    assert main(["import-map", *map(str, files), "--out", str(tmp_path / "maps")]) == 0
    maps = open_map_database(tmp_path / "maps")
    levels = [
        [
            r.level
            for r in maps.fold_map(1, DecisionRules(mode="paper", resample_seed=s)).regions.regions
        ]
        for s in (0, 1)
    ]
    assert levels[0] != levels[1]  # another resample draws other levels
    out = tmp_path / "results"
    argv = ["evaluate", str(tmp_path / "maps"), "--mode", "paper", "--out", str(out)]
    assert main([*argv, "--resample-seeds", "3"]) == 0
    spread = pd.read_csv(out / "resample_seeds.csv")
    assert sorted(spread.resample_seed.unique()) == [0, 1, 2]
    meta = json.loads((out / "evaluation.json").read_text())["meta"]
    assert meta["resample_seeds"] == [0, 1, 2] and meta["versions"]["numpy"] == np.__version__
    assert meta["machine"]["kernels"]  # what made the result, as for a database of frames
    assert sorted(spread.fold.astype(str).unique()) == ["1", "2", "all"]
    one = pd.read_csv(out / "accuracy_shape_lovo.csv", index_col=0)
    seed_0 = spread[spread.resample_seed == 0].set_index("fold").accuracy
    assert seed_0["1"] == one.loc["1", "average"] and seed_0["all"] == one.loc["mean", "average"]
    exact = ["evaluate", str(tmp_path / "maps"), "--out", str(out), "--resample-seeds", "2"]
    assert main(exact) == 2  # exact mode draws no resample


def test_a_folder_named_as_a_csv_is_refused_in_one_line_and_nothing_is_written(tmp_path, capsys):
    folder = tmp_path / "embeddings_no_01.csv"
    folder.mkdir()
    out = tmp_path / "maps"
    assert main(["import-map", str(folder), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{folder}: a folder, not a published map's CSV" in err
    assert not out.exists()


def test_refit_pairs_are_each_class_videos_times_its_points(tmp_path):
    path = write_published_map(tmp_path / "embeddings_no_01.csv", 1, videos=2, frames=22)
    points = read_published_map(path).points
    assert refit_pairs(points) == 5 * (3 * 2) * (3 * 2 * 22)  # 5 classes of 6 videos, 132 points


def test_a_million_rows_in_four_folds_are_refused_naming_the_size_and_the_reason(tmp_path, capsys):
    files = [
        write_authors_shaped_file(tmp_path / f"embeddings_no_0{k}.csv", k, 250_000)
        for k in range(1, 5)
    ]
    out = tmp_path / "maps"
    assert main(["import-map", *map(str, files), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"{files[0]}: fold 1: 4170 videos of 250000 points" in err
    assert "208 million (video, point) pairs, more than the 30 million an import" in err
    assert not out.exists()


class Terminal(io.StringIO):
    """A stderr that says it is a terminal, as a user's is."""

    def isatty(self) -> bool:
        return True


def test_the_report_shows_its_progress_on_a_terminal(tmp_path, monkeypatch):
    path = write_published_map(tmp_path / "embeddings_no_01.csv", 1)
    read = read_published_map(path)
    meta = {"files": [{"fold": 1, "file": str(path), "skipped_rows": []}]}
    terminal = Terminal()
    monkeypatch.setattr(sys, "stderr", terminal)
    map_report(MapDatabase(tmp_path, read.points, meta), workers=1)
    shown = terminal.getvalue()
    assert "leave-one-video-out report" in shown and "2/2" in shown
