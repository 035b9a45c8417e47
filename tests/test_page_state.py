"""What the page is sent: every answer's JSON has exactly the fields of the schema the page's
reader checks (``web/page.js`` ``read``), of the kinds it names; the session is built from
its parts and its rooms stay small."""

import ast
import json
from pathlib import Path

import pytest
from test_server import GRPC
from trained_fixture import workbench_of

from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.page_state import page_json, page_schema
from garnet_viz.viz import entities
from garnet_viz.web.server import AnnotationServer

SCHEMA = page_schema()
PLAIN = {"str": str, "number": (int, float), "bool": bool}


def conforms(kind: str, value, where: str = "") -> list[str]:
    """Where ``value`` breaks ``kind`` as the page's reader reads it (also: fields the
    schema does not name, which the reader would never check)."""
    where = where or kind
    if kind.endswith("?"):
        return [] if value is None else conforms(kind[:-1], value, where)
    if kind.startswith("list"):
        if not isinstance(value, list):
            return [f"{where}: not a list"]
        item = kind.partition(":")[2]
        return (
            [p for i, v in enumerate(value) for p in conforms(item, v, f"{where}[{i}]")]
            if item
            else []
        )
    if kind in PLAIN:
        ok = isinstance(value, PLAIN[kind]) and (kind == "bool") == isinstance(value, bool)
        return [] if ok else [f"{where}: {value!r} is not {kind}"]
    if kind == "any":
        return []
    if not isinstance(value, dict):
        return [f"{where}: not an object"]
    fields = SCHEMA.get(kind, {})
    extra = [f"{where}.{k}: not in the schema" for k in value if fields and k not in fields]
    return extra + [p for k, f in fields.items() for p in conforms(f, value.get(k), f"{where}.{k}")]


def click(path: str, instance: int, recording: str = "annotate") -> dict:
    item = {"type": "entity", "entity_path": path, "instance_id": instance}
    return {"type": "selection_change", "recording_id": recording, "items": [item]}


@pytest.fixture
def session(trained_copy):
    return AnnotationSession.open(*trained_copy)


def test_every_answer_of_the_session_is_the_json_its_schema_names(session):
    fold = session.weight.maps[0]
    path = entities.map_train(entities.fold_map(fold.fold, "weight"))
    clicked = page_json(session.select_from_event(click(path, 3)))
    assert clicked["selected"] is not None and clicked["point"]["class"] in fold.classes
    assert conforms("Clicked", clicked) == []
    edited = page_json(session.set_bin(clicked["selected"]["garment"], "heavy"))
    assert edited["version"]["number"] == 2 and conforms("AnnotationState", edited) == []
    json.dumps(edited, allow_nan=False)  # no NaN reaches the page: it is not JSON


def test_the_workbenchs_answers_are_the_json_their_schema_names(session, trained_copy):
    server = AnnotationServer(session, GRPC, workbench=workbench_of(session, trained_copy[1]))
    try:
        videos = server.act("videos", {})
        assert videos["videos"] and conforms("Videos", videos) == []
        sequence = videos["videos"][0]["sequence"]
        points = server.act("sequence_points", {"sequence": sequence})
        assert set(points["tasks"]) == {"shape", "weight"}
        assert conforms("SequencePoints", points) == []
        near = server.act("nearest", {"task": "weight", "fold": 1, "x": 0.0, "y": 0.0, "k": 3})
        assert len(near) == 3 and conforms("list:NearFrame", near) == []
    finally:
        server.close()


def test_the_reader_catches_an_answer_of_another_shape(session):
    state = page_json(session.state())
    state["version"] = {**state["version"], "number": "2"}
    del state["message"]
    assert conforms("AnnotationState", state) == [
        "AnnotationState.version.number: '2' is not number",
        "AnnotationState.message: not an object",
    ]


def test_merged_and_renamed_fields_are_in_the_schema_as_the_page_reads_them():
    assert set(SCHEMA["AnnotationState"]) < set(SCHEMA["Clicked"])  # the state, and the point
    assert SCHEMA["Clicked"]["point"] == "PointPanel?"
    assert "class" in SCHEMA["PointPanel"] and "class_name" not in SCHEMA["PointPanel"]
    assert SCHEMA["Suggestion"]["margin"] == "number?"  # held-out votes beside the name; NaN null
    assert SCHEMA["Suggestion"]["videos"] == "number"
    assert SCHEMA["TaskDecision"]["a_truth"] == "str?"  # both runs' decisions, where two are
    assert SCHEMA["Videos"]["videos"] == "list:VideoRow"
    assert SCHEMA["AnnotationState"]["garments"] == "list:GarmentRow"


def class_lengths(path: Path) -> dict[str, int]:
    tree = ast.parse(path.read_text())
    return {
        n.name: n.end_lineno - n.lineno + 1 for n in ast.walk(tree) if isinstance(n, ast.ClassDef)
    }


def test_no_class_of_the_package_is_over_150_lines():
    package = Path(__file__).parents[1] / "garnet_viz"
    long = {
        f"{path.relative_to(package)}:{name}": lines
        for path in package.rglob("*.py")
        for name, lines in class_lengths(path).items()
        if lines > 150
    }
    assert long == {}
