"""The nearest training frames over HTTP (``GET /api/nearest``) and the frames' PNGs it
links to: every field against a brute-force search over the session's cached points, the
image bytes the database's own, bad questions 400 with the reason, no token 403; and the
frame a clicked point stands for."""

import json
from pathlib import Path
from urllib.parse import urlencode

import numpy as np
import pytest
from test_server import GRPC, get, host, post, raw
from trained_fixture import workbench_of

from garnet_viz.pipeline.annotation import AnnotationSession, clicked_point
from garnet_viz.pipeline.page_state import page_json
from garnet_viz.viz import entities
from garnet_viz.web.server import TOKEN_HEADER, AnnotationServer


@pytest.fixture(scope="module")
def session(trained):
    return AnnotationSession.open(*trained)


@pytest.fixture(scope="module")
def page(session, trained):
    server = AnnotationServer(session, GRPC, workbench=workbench_of(session, trained[1]))
    server.start()
    yield server
    server.close()


def nearest(server, **query) -> tuple[int, object]:
    status, body = get(server, f"/api/nearest?{urlencode(query)}", {TOKEN_HEADER: server.token})
    return status, json.loads(body)


def brute_force(train, x: float, y: float, k: int) -> np.ndarray:
    distances = np.hypot(train.x - x, train.y - y).to_numpy()
    return np.lexsort((np.arange(len(train)), distances))[:k], distances


@pytest.mark.parametrize("task", ["shape", "weight"])
def test_the_nearest_frames_are_the_brute_force_nearest_with_every_field(page, session, task):
    m = page.frames.fold_map(task, 2)
    train = m.train.reset_index(drop=True)
    x, y = float(train.x.quantile(0.3)), float(train.y.quantile(0.7))
    status, answer = nearest(page, task=task, fold=2, x=x, y=y, k=5)
    assert status == 200
    order, distances = brute_force(train, x, y, 5)
    assert [a["sequence"] for a in answer] == list(train.sequence[order])
    for a, i in zip(answer, order, strict=True):
        assert a["frame"] == int(train.frame[i]) and a["garment"] == train.garment_id[i]
        assert a["class"] == m.classes[int(train.label[i])]
        assert (a["x"], a["y"]) == (train.x[i], train.y[i])
        assert a["distance"] == pytest.approx(distances[i])
        assert a["image"].startswith("/frame/depth/")


def test_k_defaults_to_eight_frames(page):
    status, answer = nearest(page, task="shape", fold=1, x=0, y=0)
    assert status == 200 and len(answer) == 8


def test_a_nearest_frames_image_is_the_databases_png_byte_for_byte(page, session):
    _, answer = nearest(page, task="weight", fold=1, x=0.5, y=-0.5, k=3)
    index = session.db.index.frames
    for a in answer:
        status, body = get(page, a["image"], {TOKEN_HEADER: page.token})
        row = index[
            (index.modality == "depth")
            & (index.sequence == a["sequence"])
            & (index.frame == a["frame"])
        ]
        assert status == 200 and body == Path(row.path.iloc[0]).read_bytes()


BAD = {  # query -> a piece of the reason
    "a task of no map": ({"task": "colour", "fold": 1, "x": 0, "y": 0}, "task='colour'"),
    "a fold of no map": ({"task": "shape", "fold": 9, "x": 0, "y": 0}, "fold=9"),
    "a fold that is no number": ({"task": "shape", "fold": "one", "x": 0, "y": 0}, "fold"),
    "a place that is not a number": ({"task": "shape", "fold": 1, "x": "nan", "y": 0}, "x"),
    "no place": ({"task": "shape", "fold": 1, "x": 0}, "y None"),
    "k of none": ({"task": "shape", "fold": 1, "x": 0, "y": 0, "k": 0}, "k=0"),
    "k too many": ({"task": "shape", "fold": 1, "x": 0, "y": 0, "k": 1000}, "k=1000"),
    "k not whole": ({"task": "shape", "fold": 1, "x": 0, "y": 0, "k": 2.5}, "k '2.5'"),
    "a fold past any number": ({"task": "shape", "fold": 10**400, "x": 0, "y": 0}, "fold '1000"),
    "a place past any number": ({"task": "shape", "fold": 1, "x": 10**400, "y": 0}, "x '1000"),
    "k past any number": ({"task": "shape", "fold": 1, "x": 0, "y": 0, "k": 10**400}, "k '1000"),
    "a place far off the map": ({"task": "shape", "fold": 1, "x": 1e200, "y": 0}, "x '1e+200'"),
    "a fold in spaces": ({"task": "shape", "fold": " 1 ", "x": 0, "y": 0}, "fold ' 1 '"),
    "a fold in Arabic-Indic digits": ({"task": "shape", "fold": "\u0661", "x": 0, "y": 0}, "fold"),
    "a place in Arabic-Indic digits": ({"task": "shape", "fold": 1, "x": "\u0660", "y": 0}, "x"),
    "a place that is infinite": ({"task": "shape", "fold": 1, "x": "inf", "y": 0}, "x 'inf'"),
}


@pytest.mark.parametrize("case", BAD)
def test_a_bad_question_gets_400_with_its_reason(page, case):
    query, reason = BAD[case]
    status, answer = nearest(page, **query)
    assert status == 400 and reason in answer["error"]


def test_without_the_token_nearest_and_its_images_get_403(page):
    path = f"/api/nearest?{urlencode({'task': 'shape', 'fold': 1, 'x': 0, 'y': 0})}"
    request = f"GET {path} HTTP/1.1\r\nHost: {host(page)}\r\n\r\n".encode()
    assert raw(page, request)[0] == 403
    _, answer = nearest(page, task="shape", fold=1, x=0, y=0, k=1)
    assert get(page, answer[0]["image"])[0] == 403
    assert get(page, answer[0]["image"], {TOKEN_HEADER: "x" * len(page.token)})[0] == 403


def test_a_frame_the_index_lacks_or_a_path_gets_404(page):
    for name in ("nosuch_1/3.png", "..%2F..%2Fsimulation.json/1.png", "jeans_1_1/x.png"):
        assert get(page, f"/frame/depth/{name}", {TOKEN_HEADER: page.token})[0] == 404


def selection(recording: str, path: str, instance: int) -> dict:
    item = {"type": "entity", "entity_path": path, "instance_id": instance}
    return {"type": "selection_change", "recording_id": recording, "items": [item]}


def test_a_clicked_training_point_is_its_frame_with_class_bin_regions_and_images(page, session):
    m = session.weight.maps[1]
    row = 7
    path = entities.map_train(entities.fold_map(m.fold, "weight"))
    event = json.dumps({"event": json.dumps(selection("annotate", path, row)), "frame": 3})
    status, body = raw(page, post(page, "event", event.encode()))
    assert status == 200
    point = json.loads(body)["point"]
    r = m.train.iloc[row]
    assert (point["sequence"], point["frame"], point["garment"]) == (
        r.sequence,
        int(r.frame),
        r.garment_id,
    )
    assert point["class"] == m.classes[int(r.label)] == point["bin"]
    inside = m.regions.contains(np.array([[r.x, r.y]]))[0]
    assert point["regions"] == [c for c, held in zip(m.classes, inside, strict=True) if held]
    file = session.db.index.frame_paths(r.sequence)[int(r.frame) - 1]
    assert get(page, point["image"], {TOKEN_HEADER: page.token}) == (200, file.read_bytes())
    grey = session.db.index.frame_paths(r.sequence, "rgb")[int(r.frame) - 1]
    assert get(page, point["grey"], {TOKEN_HEADER: page.token}) == (200, grey.read_bytes())


@pytest.mark.parametrize(
    ("task", "entity", "kind", "time", "video"),
    [("shape", "decision_point", "decision", 12, 1), ("weight", "points", "test", 3, 0)],
)
def test_a_sequences_own_point_at_time_t_is_its_frame_t_on_each_tasks_map(
    session, task, entity, kind, time, video
):
    m = {"shape": session.shape, "weight": session.weight}[task].maps[0]
    sequence = m.test_videos[video].sequence
    path = f"{entities.sequence_points(task)}/{entity}"
    point = page_json(clicked_point(session, selection(sequence, path, 0), frame=time))
    frames = np.sort(m.test.frame[m.test.sequence == sequence].to_numpy())
    assert (point["task"], point["sequence"], point["frame"], point["kind"]) == (
        task,
        sequence,
        int(frames[time - 1]),
        kind,
    )
    points = m.test_points(sequence).astype(float)
    expected = points[:time].mean(axis=0) if kind == "decision" else points[time - 1]
    assert (point["x"], point["y"]) == pytest.approx(tuple(expected))


def test_a_folds_test_decision_point_is_its_video_at_the_cursor(session):
    m, decided = session.shape.maps[1], session.shape.decided[1]
    path = entities.fold_test_decisions(m.fold, "shape", entities.READ_ONLY_MAPS)
    point = page_json(clicked_point(session, selection("annotate", path, 2), frame=5))
    assert point["sequence"] == m.test_videos[2].sequence
    assert (point["x"], point["y"]) == tuple(decided.decision_points[4, 2])
