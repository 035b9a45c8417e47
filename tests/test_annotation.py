"""The annotation session: picking a garment from viewer events, edits as label versions,
bad input, concurrent writers, and the page's API with its token."""

import json
import multiprocessing
import re
import urllib.error
import urllib.request

import numpy as np
import pytest

from garnet_viz.data.label_store import LabelStore, StaleLabels
from garnet_viz.data.labels import LabelSet
from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.database import label_store
from garnet_viz.pipeline.map_points import garment_of_selection
from garnet_viz.pipeline.page_state import page_json
from garnet_viz.viz import entities
from garnet_viz.web.server import TOKEN_HEADER, AnnotationServer

GARMENTS_AT = {
    "/fold1/weight/map/train": np.array(["jeans_1", "jeans_1", "towels_2"]),
    "/fold1/weight/map/test_decision_points": np.array(["t-shirts_1", "towels_1"]),
}


def selection(path, instance, kind="selection_change"):
    item = {"type": "entity", "entity_path": path}
    if instance is not None:
        item["instance_id"] = instance
    return {"type": kind, "application_id": "a", "recording_id": "r", "items": [item]}


def test_a_click_on_a_point_names_its_garment():
    assert garment_of_selection(selection("/fold1/weight/map/train", 2), GARMENTS_AT) == "towels_2"
    # the viewer may send paths without the leading slash
    assert garment_of_selection(selection("fold1/weight/map/train", 0), GARMENTS_AT) == "jeans_1"
    # a test decision point: its instance is the video's index within the frame
    path = "/fold1/weight/map/test_decision_points"
    assert garment_of_selection(selection(path, 1), GARMENTS_AT) == "towels_1"


def test_clicks_that_name_no_garment_select_nothing():
    assert garment_of_selection(selection("/fold1/weight/map/train", None), GARMENTS_AT) is None
    assert garment_of_selection(selection("/fold1/weight/map/train", 9), GARMENTS_AT) is None
    assert (
        garment_of_selection(selection("/fold1/weight/map/regions/light", 0), GARMENTS_AT) is None
    )
    assert (
        garment_of_selection(selection("/fold1/weight/map/train", 0, "play"), GARMENTS_AT) is None
    )
    view = {"type": "selection_change", "items": [{"type": "view", "view_id": "x"}]}
    assert garment_of_selection(view, GARMENTS_AT) is None


@pytest.fixture
def session(trained_copy):
    root, checkpoints = trained_copy
    return AnnotationSession.open(root, checkpoints)


def test_a_selection_event_selects_the_garment_of_that_training_point(session):
    fold = session.weight.maps[0]
    path = entities.map_train(entities.fold_map(fold.fold, "weight"))
    state = page_json(session.select_from_event(json.dumps(selection(path, 5))))
    expected = fold.train.garment_id.iloc[5]
    assert state["selected"]["garment"] == expected
    assert state["selected"]["bin"] == session.version.labels.weight[expected]
    assert len(state["selected"]["frames"]) == 4
    assert state["selected"]["frames"][0].startswith("data:image/png;base64,")


def test_moving_a_garment_writes_a_version_and_recomputes_the_maps(session):
    store = label_store(session.root)
    before = session.weight.maps[0].train.label.copy()
    lone = "fold 2: heavy is trained on jeans alone (1 garment), so towels_2 (heavy, tested)"
    first = page_json(session.state())
    assert any(w.startswith(lone) for w in first["coverage"])
    # in each of the 2 folds two test garments of different bins sit at one shape's mix
    # (fold 2: towels_2, heavy, and t-shirts_2, medium, both where all training is light),
    # so 2 of the 6 garment triplets come out right
    assert first["shape_alone"] == [0.333, 0.333]
    state = page_json(session.set_bin("towels_1", "heavy"))
    assert not any(w.startswith(lone) for w in state["coverage"])  # now jeans and towels
    assert store.head() == 2 and store.current().labels.weight["towels_1"] == "heavy"
    assert store.current().parent == 1
    assert state["version"]["number"] == 2 and "v1 -> v2 (towels_1=heavy)" in state["change"]
    assert re.search(
        r"paired over 18 videos: \d+ right only before, \d+ only after, "
        r"McNemar p = [\d.e-]+, after - before [+-]\d+\.\d points of the videos \(",
        state["change"],
    )
    average = dict(zip(state["accuracy"]["columns"], state["accuracy"]["rows"][-1], strict=True))
    assert average["class"] == "average"
    # two test garments a bin at most: no garment interval, its videos' beside it
    assert average["garments"] == "6" and re.fullmatch(r"\d+\.\d", average["depth DP"])
    assert re.fullmatch(r"\(\d+\.\d-\d+\.\d\)", average["depth DP videos"])
    assert "garment bootstrap" in state["accuracy_note"]
    assert "fewer than 4 test garments over the folds" in state["accuracy_note"]
    assert "(no garment interval: " in state["change"]
    assert state["bins_from"] == "edited by hand: no thresholds give these bins"
    rows = session.weight.maps[0].train.garment_id == "towels_1"
    if rows.any():  # towels_1 trains this fold: its points moved class
        assert (session.weight.maps[0].train.label[rows] == 2).all()
        assert (before[rows] != 2).all()
    undone = page_json(session.undo())
    assert store.head() == 3 and store.current().labels.weight["towels_1"] == "light"
    assert undone["version"]["parent"] == 2


def test_the_test_decision_points_are_off_the_maps_until_toggled_on(session):
    import rerun.blueprint as rrb

    from garnet_viz.pipeline.annotation import session_scene
    from garnet_viz.viz.annotation import scene_blueprint

    def session_blueprint(s):
        return scene_blueprint(session_scene(s))

    def hidden(blueprint) -> set[str]:
        """The entities the blueprint's 2-D views leave out."""
        found, stack = set(), [blueprint.root_container]
        while stack:
            item = stack.pop()
            if isinstance(item, rrb.Container):
                stack += list(item.contents)
            elif isinstance(item, rrb.Spatial2DView):
                found |= {c[2:] for c in item.contents if c.startswith("- ")}
        return found

    decision_paths = {
        entities.fold_test_decisions(m.fold, m.task, root)
        for shown, root in ((session.weight, ""), (session.shape, entities.READ_ONLY_MAPS))
        for m in shown.maps
    }
    logged = []
    session.log = lambda s, what: logged.append((what, hidden(session_blueprint(s))))
    assert page_json(session.state())["test_decisions"] is False
    assert hidden(session_blueprint(session)) == decision_paths
    state = page_json(session.show_test_decisions(True))
    assert state["test_decisions"] is True and logged == [("layout", set())]
    page_json(session.show_test_decisions(False))
    assert logged[-1] == ("layout", decision_paths)


def test_bad_input_shows_a_message_and_writes_nothing(session):
    store = label_store(session.root)
    for state in (
        page_json(session.set_bin("nosuch_9", "heavy")),
        page_json(session.set_bin("towels_1", "enormous")),
        page_json(session.set_thresholds([300, 100])),
        page_json(session.set_bin("towels_1", "light")),  # its bin already: no new version
    ):
        assert state["message"]["kind"] in ("error", "info")
        assert store.numbers() == [1]
    assert (
        "unknown garment 'nosuch_9'"
        in page_json(session.set_bin("nosuch_9", "heavy"))["message"]["text"]
    )
    assert "not increasing" in page_json(session.set_thresholds([300, 100]))["message"]["text"]
    assert page_json(session.undo())["message"]["kind"] == "error"  # version 1 has no parent


def test_an_edit_on_a_stale_version_is_refused_and_the_session_reloads(session):
    store = label_store(session.root)
    # the command line moves the labels on while the page shows version 1
    current = store.current().labels
    store.commit(LabelSet({**current.weight, "jeans_2": "light"}, "edited"), "cli edit")
    state = page_json(session.set_bin("towels_1", "heavy", base=1))
    assert state["message"]["kind"] == "error" and "now version 2" in state["message"]["text"]
    assert store.numbers() == [1, 2]
    assert state["version"]["number"] == 2  # reloaded
    assert page_json(session.set_bin("towels_1", "heavy", base=2))["version"]["number"] == 3


def test_the_panel_follows_an_edit_made_outside_the_session(session):
    store = label_store(session.root)
    current = store.current().labels
    store.commit(LabelSet({**current.weight, "jeans_2": "light"}, "edited"), "cli edit")
    state = page_json(session.state())
    assert state["version"]["number"] == 2
    assert "changed outside this session" in state["message"]["text"]


def _commit_many(folder: str, writer: int, count: int, start) -> None:
    store = LabelStore(folder)
    start.wait(timeout=120)  # both writers begin together
    for i in range(count):
        labels = store.current().labels
        weight = {**labels.weight, "jeans_1": ("light", "medium", "heavy")[(writer + i) % 3]}
        store.commit(LabelSet(weight, "edited"), f"writer {writer} edit {i}")


def test_two_writers_at_once_lose_no_version(tmp_path):
    store = LabelStore(tmp_path / "labels")
    weight = {"jeans_1": "light", "jeans_2": "light", "towels_1": "medium", "towels_2": "heavy"}
    store.commit(LabelSet(weight, "paper"), "initial")
    context = multiprocessing.get_context("spawn")
    start = context.Barrier(2)
    writers = [
        context.Process(target=_commit_many, args=(str(store.folder), w, 40, start)) for w in (0, 1)
    ]
    for p in writers:
        p.start()
    for p in writers:
        p.join(120)
        if p.exitcode is None:  # still running: killed, not awaited
            p.kill()
        assert p.exitcode == 0
    assert store.numbers() == list(range(1, 82))
    notes = {store.read(n).note for n in store.numbers()}
    assert len(notes) == 81  # every edit of both writers is there
    parents = [store.read(n).parent for n in store.numbers()[1:]]
    assert parents == list(range(1, 81))  # one unbroken history
    with pytest.raises(StaleLabels):
        store.commit(LabelSet(weight, "paper"), "late", expected_head=5)
    assert store.head() == 81


@pytest.fixture
def page(session):
    server = AnnotationServer(session, "rerun+http://127.0.0.1:1/proxy")
    server.start()
    yield server
    server.close()


def request(server, path, body=None, headers=None):
    data = None if body is None else json.dumps(body).encode()
    req = urllib.request.Request(server.url.rstrip("/") + path, data=data, headers=headers or {})
    try:
        with urllib.request.urlopen(req, timeout=30) as response:
            return response.status, response.read()
    except urllib.error.HTTPError as err:
        return err.code, err.read()


def test_the_page_opens_from_its_link_without_its_token_and_serves_the_viewer_bundle(page):
    assert request(page, "/")[0] == 403
    status, html = request(page, "/?token=" + page.token)
    assert status == 200 and page.token.encode() not in html
    assert request(page, "/widget.js")[0] == 403
    status, js = request(page, "/widget.js", headers={TOKEN_HEADER: page.token})
    assert status == 200 and b"_on_raw_event" in js  # the viewer sends its events


def test_writes_need_the_session_token_and_this_origin(page):
    store = label_store(page.session.root)
    edit = {"garment": "towels_1", "bin": "heavy", "base": 1}
    assert request(page, "/api/set_bin", edit)[0] == 403
    wrong = {TOKEN_HEADER: "guess"}
    assert request(page, "/api/set_bin", edit, wrong)[0] == 403
    other_origin = {TOKEN_HEADER: page.token, "Origin": "http://evil.example"}
    assert request(page, "/api/set_bin", edit, other_origin)[0] == 403
    assert store.numbers() == [1]
    status, body = request(page, "/api/set_bin", edit, {TOKEN_HEADER: page.token})
    assert status == 200 and json.loads(body)["version"]["number"] == 2
    assert store.current().labels.weight["towels_1"] == "heavy"


def test_bad_requests_are_refused_with_a_reason(page):
    token = {TOKEN_HEADER: page.token}
    status, body = request(page, "/api/thresholds", {"thresholds": ["a", 2]}, token)
    assert status == 400 and b"must be a number" in body
    assert request(page, "/api/nosuch", {}, token)[0] == 404
    assert label_store(page.session.root).numbers() == [1]


def raw_request(server, head: str, timeout: float = 10.0) -> bytes:
    """Send a request's bytes as written, return what the server answered."""
    import socket

    host, port = server.server_address[:2]
    with socket.create_connection((host, port), timeout=timeout) as sock:
        sock.sendall(head.encode())
        chunks = []
        while chunk := sock.recv(65536):
            chunks.append(chunk)
    return b"".join(chunks)


@pytest.mark.parametrize("length", ["abc", "-5", "1.5"])
def test_a_content_length_that_is_not_a_count_gets_400(page, length):
    host = f"127.0.0.1:{page.server_address[1]}"
    answer = raw_request(
        page, f"POST /api/state HTTP/1.1\r\nHost: {host}\r\nContent-Length: {length}\r\n\r\n"
    )
    assert answer.startswith(b"HTTP/1.1 400") and b"Invalid HTTP request" in answer


def test_a_body_that_never_arrives_times_out(session):
    import time

    from garnet_viz.web.server import Limits

    server = AnnotationServer(session, "rerun+http://127.0.0.1:1/proxy", limits=Limits(body_s=0.5))
    server.start()
    try:
        host = f"127.0.0.1:{server.server_address[1]}"
        start = time.perf_counter()
        head = f"POST /api/state HTTP/1.1\r\nHost: {host}\r\nContent-Length: 10\r\n"
        answer = raw_request(server, f"{head}{TOKEN_HEADER}: {server.token}\r\n\r\n")
        assert answer.startswith(b"HTTP/1.1 408") and time.perf_counter() - start < 5
    finally:
        server.close()
