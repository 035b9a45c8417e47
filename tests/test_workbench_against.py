"""The workbench with two runs: both runs' decisions in the Videos tab, each video flagged
where they differ (as ``garnet-viz compare`` writes them), both runs' maps in a sequence's
recording, and the same rows in a real browser."""

import pandas as pd
import pytest
from rrd_table import read_rrd
from trained_fixture import copy_trained, workbench_of

from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.cli import main
from garnet_viz.data.label_store import with_overrides
from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.compare import Run
from garnet_viz.pipeline.database import open_database
from garnet_viz.pipeline.page_state import page_json
from garnet_viz.pipeline.paired_runs import PairedRuns
from garnet_viz.pipeline.relabel import open_store
from garnet_viz.viz.browser import chromium_path, launch, local_page

MOVES = {"towels_2": "light", "jeans_2": "heavy", "t-shirts_1": "medium"}


@pytest.fixture(scope="module")
def relabelled(trained, tmp_path_factory):
    """(root, checkpoints) of a copy of the tiny database with a second label version
    that moves three garments to other weight bins."""
    root, checkpoints = copy_trained(trained, tmp_path_factory.mktemp("against"))
    store = open_store(root)
    store.commit(with_overrides(store.current().labels, MOVES), "three garments move")
    return root, checkpoints


@pytest.fixture(scope="module")
def compared(relabelled):
    """The workbench comparing label versions 1 (A) and 2 (B) of one checkpoint folder."""
    root, checkpoints = relabelled
    a, b = Run(checkpoints, "v1"), Run(checkpoints, "v2")
    pair = PairedRuns.open(open_database(root), a, b, DecisionRules())
    return workbench_of(AnnotationSession.open(root, checkpoints), checkpoints, pair=pair)


@pytest.fixture(scope="module")
def compare_csv(relabelled, tmp_path_factory):
    """compare.csv of ``garnet-viz compare`` on the same two runs."""
    root, checkpoints = relabelled
    out = tmp_path_factory.mktemp("compare")
    args = ["compare", str(root), "--checkpoints", str(checkpoints), "--labels", "v1"]
    assert main([*args, "--against-labels", "v2", "--out", str(out)]) == 0
    return pd.read_csv(out / "compare.csv")


def flipped_in_csv(pairs: pd.DataFrame) -> dict[str, bool]:
    """Per sequence: whether A and B decide one of its tasks one right, one wrong."""
    return (pairs.a_correct != pairs.b_correct).groupby(pairs.sequence).any().to_dict()


def test_each_videos_flipped_flag_is_compare_csvs(compared, compare_csv):
    rows = page_json(compared.videos())
    expected = flipped_in_csv(compare_csv)
    assert {r["sequence"]: r["flipped"] for r in rows} == expected
    assert any(expected.values()) and not all(expected.values())  # both kinds of row
    by_key = compare_csv.set_index(["sequence", "task"])
    for row in rows:
        for task in ("shape", "weight"):
            pair = by_key.loc[(row["sequence"], task)]
            assert (row[task]["a_truth"], row[task]["b_truth"]) == (pair.truth, pair.b_truth)
            assert row[task]["a_prediction"] == pair.a_prediction
            assert row[task]["b_prediction"] == pair.b_prediction
            assert (row[task]["a_correct"], row[task]["b_correct"]) == (
                pair.a_correct,
                pair.b_correct,
            )
        a_right = {t: row[t]["a_correct"] for t in ("shape", "weight")}
        moved = {
            "right->wrong" if a_right[t] else "wrong->right"
            for t in a_right
            if row[t]["a_correct"] != row[t]["b_correct"]
        }
        assert row["flips"] == sorted(moved)


def test_the_comparison_summary_counts_the_flips_of_each_task(compared, compare_csv):
    state = page_json(compared.comparison())
    assert state["a"].startswith("A: ") and "labels v1" in state["a"]
    assert "labels v2" in state["b"]
    summary = {r["task"]: r for r in state["summary"]}
    for task, part in compare_csv.groupby("task"):
        a_only = int((part.a_correct & ~part.b_correct).sum())
        b_only = int((~part.a_correct & part.b_correct).sum())
        assert (summary[task]["a_only"], summary[task]["b_only"]) == (a_only, b_only)
        assert 0.0 <= summary[task]["p_value"] <= 1.0
        # two test garments a class (one light garment under v2): too few for an interval
        assert summary[task]["low"] is None and summary[task]["high"] is None
        assert summary[task]["fewest_garments"] < 5
    assert "no interval for a class of fewer than 4 test garments (shape: " in state["note"]


def test_a_paired_sequence_recording_holds_both_runs_maps_on_one_time_line(compared, tmp_path):
    moved = next(
        r for r in page_json(compared.videos()) if r["weight"]["a_truth"] != r["weight"]["b_truth"]
    )
    path = tmp_path / "pair.rrd"
    path.write_bytes(compared.sequence_rrd(moved["sequence"]))
    table = read_rrd(path)
    columns = set(table.columns)
    for run in ("/a", "/b"):
        for task in ("shape", "weight"):
            assert any(c.startswith(f"{run}/{task}/map/train:") for c in columns)
            assert any(c.startswith(f"{run}/{task}/map/sequence") for c in columns)
            assert any(c.startswith(f"{run}/{task}/votes/") for c in columns)
    assert any(c.startswith("/camera/depth") for c in columns)  # the frames, once
    assert not any(c.startswith(("/a/camera", "/b/camera")) for c in columns)
    texts = {
        run: table[f"/{run}/info/sequence:TextDocument:text"].dropna().iloc[-1][0]
        for run in ("a", "b")
    }
    garment = moved["sequence"].rsplit("_video", 1)[0]
    assert texts["a"].startswith("**A: ") and texts["b"].startswith("**B: ")
    assert f"weight bin {MOVES[garment]}" in texts["b"]
    assert f"weight bin {MOVES[garment]}" not in texts["a"]


def test_the_folds_recording_holds_each_runs_folds_under_its_root(compared, tmp_path):
    path = tmp_path / "folds.rrd"
    path.write_bytes(compared.folds_rrd())
    columns = set(read_rrd(path).columns)
    for run in ("/a", "/b"):
        for fold in (1, 2):
            assert any(c.startswith(f"{run}/weight/fold{fold}/weight/map/train:") for c in columns)


def test_labels_without_another_run_is_refused_naming_the_option(relabelled, capsys):
    root, checkpoints = relabelled
    code = main(["workbench", str(root), "--checkpoints", str(checkpoints), "--labels", "v1"])
    assert code != 0
    assert "--labels v1" in capsys.readouterr().err


@pytest.mark.slow
@pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed")
def test_the_pages_flipped_rows_and_filter_are_compare_csvs_flipped_videos(compared, compare_csv):
    pytest.importorskip("playwright")
    from playwright.sync_api import sync_playwright

    from garnet_viz.web.server import session_servers

    flipped = sorted(s for s, f in flipped_in_csv(compare_csv).items() if f)
    a_lost = sorted(set(compare_csv[compare_csv.a_correct & ~compare_csv.b_correct].sequence))
    with session_servers(compared.session, workbench=compared) as server, sync_playwright() as p:
        server.start()
        browser = launch(p)
        page = local_page(browser, (1600, 900))
        page.goto(server.link)
        page.wait_for_selector("body[data-videos]", timeout=90_000)
        rows = "rows => rows.map(r => r.dataset.sequence).sort()"
        assert page.eval_on_selector_all("tr[data-flipped=true]", rows) == flipped
        assert page.locator("#comparison tr[data-task]").count() == 2
        shown = page.inner_text("#comparison")  # too few garments: no interval, and why
        assert "n/a" not in shown and "no interval for a class of fewer than 4" in shown
        page.select_option("#filter-flip", "right->wrong")
        page.wait_for_function(
            "n => document.querySelectorAll('tr[data-sequence]').length === n",
            arg=len(a_lost),
            timeout=10_000,
        )
        assert page.eval_on_selector_all("tr[data-sequence]", rows) == a_lost
        browser.close()
