"""The workbench: every test video listed, each sequence's recording made on demand, and
the page's server handing recordings to the viewer only with the session's token."""

import re
import urllib.error
import urllib.request

import pytest
from page_config import page_config
from rrd_table import play_state, read_rrd, recording_names
from trained_fixture import workbench_of

from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.page_state import page_json
from garnet_viz.web.server import TOKEN_HEADER, AnnotationServer


@pytest.fixture(scope="module")
def workbench(trained):
    root, checkpoints = trained
    return workbench_of(AnnotationSession.open(root, checkpoints), checkpoints)


def test_every_test_video_of_every_fold_is_listed_wrong_ones_first(workbench):
    rows = page_json(workbench.videos())
    tests = workbench.session.maps.edited.per_video.query('method == "DP"')
    assert len(rows) == tests.sequence.nunique() == 18  # 2 folds x 3 garments x 3 videos
    assert {r["fold"] for r in rows} == {1, 2}
    wrong = [r["wrong"] for r in rows]
    assert wrong == sorted(wrong, reverse=True)  # every wrong one before every right one
    for row in rows:
        assert row["wrong"] == (not (row["shape"]["correct"] and row["weight"]["correct"]))
        assert set(row["shape"]) == {"truth", "prediction", "correct", "stop_frame", "share"}


def test_the_videos_tab_gives_each_task_its_accuracy_per_fold_with_its_interval(workbench):
    from garnet_viz.analysis.statistics import wilson

    table = page_json(workbench.accuracy())
    assert table["columns"] == ["task", "fold 1", "fold 2", "all", "garments"]
    assert [r[0] for r in table["rows"]] == ["shape", "weight"]
    results = workbench.shape_results
    fold = results[(results.fold == 1) & (results.method == "DP")]
    shape = dict(zip(table["columns"], table["rows"][0], strict=True))
    # fold 1's three shapes have three videos each: the class mean is the share of videos
    low, high = wilson(int(fold.correct.sum()), len(fold))
    assert shape["fold 1"] == f"{100 * fold.correct.mean():.1f} ({low:.1f}-{high:.1f})"
    assert "Wilson" in table["note"] and "garment bootstrap" in table["note"]
    # two test garments a class: over the folds the class mean alone, and the note says why
    assert re.fullmatch(r"\d+\.\d", shape["all"]) and shape["garments"] == "2 a class"
    assert "fewer than 4 test garments over the folds (shape: 2 a class; weight: " in table["note"]


def test_a_sequence_recording_is_made_on_demand_with_its_frames_and_maps(workbench, tmp_path):
    sequence = page_json(workbench.videos())[0]["sequence"]
    path = tmp_path / "one.rrd"
    path.write_bytes(workbench.sequence_rrd(sequence))
    assert recording_names(path) == [sequence]
    columns = set(read_rrd(path).columns)
    assert any(c.startswith("/camera/depth") for c in columns)
    for task in ("shape", "weight"):
        assert any(c.startswith(f"/{task}/map/regions/") for c in columns), task
    assert play_state(path) == "following"  # opens at its last frame: the whole trail
    folds = tmp_path / "folds.rrd"
    folds.write_bytes(workbench.folds_rrd())
    assert play_state(folds) is None  # the folds play their vote curves as before
    with pytest.raises(KeyError, match="no sequence"):
        workbench.sequence_rrd("nosuch_video_01")


def get(server, path, headers=None):
    request = urllib.request.Request(server.url.rstrip("/") + path, headers=headers or {})
    try:
        with urllib.request.urlopen(request, timeout=60) as response:
            return response.status, response.read()
    except urllib.error.HTTPError as err:
        return err.code, err.read()


def test_recordings_and_the_list_need_the_token(workbench):
    server = AnnotationServer(
        workbench.session, "rerun+http://127.0.0.1:1/proxy", workbench=workbench
    )
    server.start()
    try:
        sequence = page_json(workbench.videos())[0]["sequence"]
        token = {TOKEN_HEADER: server.token}
        assert get(server, f"/rrd/{sequence}.rrd")[0] == 403
        assert get(server, f"/rrd/{sequence}.rrd", {TOKEN_HEADER: "guess"})[0] == 403
        assert get(server, "/rrd/nosuch_video_01.rrd", token)[0] == 404
        status, data = get(server, f"/rrd/{sequence}.rrd", token)
        assert status == 200 and data.startswith(b"RRF2")
        status, data = get(server, "/rrd/folds.rrd", token)
        assert status == 200 and data.startswith(b"RRF2")
        assert get(server, "/api/videos")[0] == 403
        status, body = get(server, "/api/videos", token)
        assert status == 200 and sequence.encode() in body
        config = page_config(get(server, "/", token)[1])
        assert config["mode"] == "workbench"  # the page opens as the workbench
        # the viewer fetches with no cookie: the page's key opens the recordings, alone
        assert config["recordings"] == server.recordings
        status, data = get(server, f"/rrd/{server.recordings}/{sequence}.rrd")
        assert status == 200 and data.startswith(b"RRF2")
        assert get(server, f"/rrd/{'x' * len(server.recordings)}/{sequence}.rrd")[0] == 403
        assert get(server, f"/rrd/{server.recordings}/../api/state")[0] == 404
        assert get(server, f"/api/state?key={server.recordings}")[0] == 403
    finally:
        server.close()
