"""The authors' published maps open as a database of maps: reported, viewed, evaluated."""

import json

import pandas as pd
import pytest
from authors_files import write_published_map
from page_config import page_config
from rrd_table import read_rrd, values
from test_page_state import conforms

from garnet_viz.cli import main
from garnet_viz.data.published_maps import read_published_map
from garnet_viz.pipeline.page_state import page_json

REPORT_COLUMNS = "fold,videos,points,skipped_rows,axis_ratio,lovo_dp_paper,lovo_dp_exact"


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    folder = tmp_path_factory.mktemp("published")
    files = [
        write_published_map(folder / f"embeddings_no_0{k}.csv", k, bad_rows=3 if k == 3 else 0)
        for k in (1, 2, 3, 4)
    ]
    out = folder / "maps"
    assert main(["import-map", *map(str, files), "--out", str(out)]) == 0
    return out


def test_the_four_files_import_with_a_report_row_per_fold(maps, capsys):
    lines = (maps / "map_report.csv").read_text().splitlines()
    assert lines[0] == REPORT_COLUMNS and len(lines) == 5
    report = pd.read_csv(maps / "map_report.csv")
    assert report.fold.tolist() == [1, 2, 3, 4]
    assert report.videos.tolist() == [30] * 4 and report.points.tolist() == [660] * 4
    assert report.skipped_rows.tolist() == [0, 0, 3, 0]
    assert (report.axis_ratio > 0.8).all()  # four clusters around a square
    assert (report.lovo_dp_paper >= 90).all() and (report.lovo_dp_exact >= 90).all()
    meta = json.loads((maps / "map.json").read_text())
    assert meta["simulated"] is False and "seen garments" in meta["note"]
    assert meta["files"][2]["skipped_rows"] == [662, 663, 664]  # line numbers, header line 1


def test_shape_numbers_and_garments_follow_the_authors_code(tmp_path):
    found = read_published_map(write_published_map(tmp_path / "embeddings_no_02.csv", 2))
    assert found.fold == 2 and found.skipped_rows == []
    first = found.points.groupby("garment_id", sort=False).size().index.tolist()[:4]
    assert first == ["jeans_1", "jeans_3", "jeans_4", "shirts_1"]  # fold 2 trains on 1, 3, 4
    assert set(found.points.garment_id.str.rsplit("_", n=1).str[0]) == {
        "jeans",
        "shirts",
        "sweaters",
        "towels",
        "t-shirts",
    }
    assert found.points.sequence.iloc[0] == "jeans_1_video_01"
    assert found.points.frame.iloc[:22].tolist() == list(range(1, 23))


def test_a_file_of_another_form_is_refused_naming_the_missing_columns(tmp_path, capsys):
    bad = tmp_path / "embeddings_no_01.csv"
    bad.write_text("no,x,y\n1,0.1,0.2\n")
    assert main(["import-map", str(bad), "--out", str(tmp_path / "out")]) == 2
    assert "missing column(s) shape_labels, video_labels" in capsys.readouterr().err


def test_the_folds_view_shows_each_fold_with_every_video_decided(maps, tmp_path):
    out = tmp_path / "folds.rrd"
    assert main(["folds", str(maps), "--save", str(out)]) == 0
    table = read_rrd(out)
    for k in (1, 2, 3, 4):
        positions = values(table, f"/fold{k}/shape/map/test_decision_points:Points2D:positions")
        assert len(positions) == 22 and positions[0].shape == (30, 2)
        assert any(c.startswith(f"/fold{k}/shape/map/regions/") for c in table.columns)


def test_evaluate_decides_each_video_by_the_others_and_warns_where_a_grid_clips(tmp_path, capsys):
    files = [write_published_map(tmp_path / f"embeddings_no_0{k}.csv", k, far=6.0) for k in (1, 2)]
    maps = tmp_path / "maps"
    assert main(["import-map", *map(str, files), "--out", str(maps)]) == 0
    out = tmp_path / "results"
    args = ["evaluate", str(maps), "--mode", "paper", "--paper-grid", "authors-folds"]
    assert main([*args, "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert "shape fold 1 (depth)" in captured.err and "'t-shirts' lie outside" in captured.err
    per_video = pd.read_csv(out / "per_video.csv")
    assert len(per_video) == 60 and set(per_video.fold) == {1, 2}
    meta = json.loads((out / "evaluation.json").read_text())["meta"]
    assert meta["grid"] == "authors-folds" and meta["warnings"]


def test_the_annotation_page_opens_the_maps_read_only_and_names_a_clicked_video(maps):
    import urllib.request

    from garnet_viz.data.layout import SHAPES
    from garnet_viz.pipeline.map_session import NOTHING_TO_EDIT, MapSession
    from garnet_viz.viz import entities
    from garnet_viz.web.server import TOKEN_HEADER, session_servers

    session = MapSession(maps)
    state = page_json(session.state())
    assert state["data"].startswith("REAL") and [r["fold"] for r in state["report"]] == [1, 2, 3, 4]
    assert conforms("MapsState", state) == []  # as the page's reader checks it
    fold = session.folds[1]
    row = fold.train.iloc[100]
    event = {
        "type": "selection_change",
        "items": [
            {
                "type": "entity",
                "entity_path": entities.map_train(entities.fold_map(2, "shape")),
                "instance_id": 100,
            }
        ],
    }
    clicked = page_json(session.select_from_event(event))
    assert conforms("MapsState", clicked) == []
    selected = clicked["selected"]
    assert selected["sequence"] == row.sequence and selected["fold"] == 2
    assert selected["truth"] == SHAPES[int(row.label)]
    assert page_json(session.set_bin("jeans_1", "heavy"))["message"] == {
        "kind": "error",
        "text": NOTHING_TO_EDIT,
    }
    assert not (maps / "labels").exists()  # nothing written
    with session_servers(session) as page:
        page.start()
        html = urllib.request.urlopen(page.link, timeout=30).read().decode()
        assert page_config(html)["mode"] == "maps"
        request = urllib.request.Request(
            page.url + "api/select_video",
            json.dumps({"sequence": row.sequence}).encode(),
            {TOKEN_HEADER: page.token, "Content-Type": "application/json"},
        )
        answer = json.loads(urllib.request.urlopen(request, timeout=30).read())
        assert answer["selected"]["sequence"] == row.sequence
