"""The page's API: which calls the page may make, and their arguments read with their types
checked, so that a request of the wrong shape gets an answer naming the field and value
instead of reaching a session.

``ACTIONS`` maps each call's name to what it does; ``Body`` reads the JSON object a call
came with. Both raise ``RequestError``, which carries the HTTP status of its answer.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable
from dataclasses import dataclass
from http import HTTPStatus
from typing import Any, Protocol

from garnet_viz.errors import GarnetVizError, UsageError
from garnet_viz.pipeline.map_session import MapSession
from garnet_viz.viz.style import class_colour

NEAREST_K = 8  # training frames the panel shows beside a place


class Page(Protocol):
    """What an action reads of the server it runs on (``web.server.AnnotationServer``)."""

    session: Any  # an AnnotationSession, or a MapSession on a database of maps
    workbench: Any  # the Workbench, or None on the Annotate page alone
    frames: Any  # the session's NearestFrames, or None on a database of maps

    def videos(self) -> dict: ...

    def frame_url(self, modality: str, sequence: str, frame: int) -> str | None: ...


class RequestError(GarnetVizError, ValueError):
    """A request the server cannot read or will not serve; ``status`` is its HTTP answer
    and the message says why."""

    def __init__(self, status: HTTPStatus, reason: str) -> None:
        super().__init__(reason)
        self.status = status


def bad(reason: str) -> RequestError:
    """A 400 answer saying ``reason``."""
    return RequestError(HTTPStatus.BAD_REQUEST, reason)


def _number(value: Any) -> float | None:
    """``value`` as a finite number (JSON numbers, or the text of one, as form fields send
    it), else None. Booleans are not numbers here."""
    if isinstance(value, bool):
        return None
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            return None
    if isinstance(value, int | float) and math.isfinite(value):
        return float(value)
    return None


class Body:
    """The JSON object a call came with; each reader returns one field with its type
    checked, or raises ``RequestError`` naming the field and the value it had."""

    def __init__(self, data: Any) -> None:
        if not isinstance(data, dict):
            raise bad(f"the request's body must be a JSON object, not {type(data).__name__}")
        self.data = data

    def text(self, name: str, *, optional: bool = False) -> str | None:
        """A string field (``optional``: also null or absent, read as None)."""
        value = self.data.get(name)
        if isinstance(value, str) or (optional and value is None):
            return value
        raise bad(f"{name} {value!r}: expected a name (a string)")

    def whole(self, name: str, *, optional: bool = False) -> int | None:
        """A whole-number field (``optional``: also null or absent, read as None)."""
        value = self.data.get(name)
        if optional and value is None:
            return None
        number = None if isinstance(value, str) else _number(value)
        if number is None or not number.is_integer():
            raise bad(f"{name} {value!r}: expected a whole number")
        return int(number)

    def count(self, name: str, *, default: int | None = None) -> int:
        """A whole number, or the text of one (as a query sends it); absent: ``default``."""
        value = self.data.get(name)
        if value is None and default is not None:
            return default
        number = _number(value)
        if number is None or not number.is_integer():
            raise bad(f"{name} {value!r}: expected a whole number")
        return int(number)

    def number(self, name: str) -> float:
        """A finite number, or the text of one (as a query sends it)."""
        value = self.data.get(name)
        number = _number(value)
        if number is None:
            raise bad(f"{name} {value!r}: expected a finite number")
        return number

    def flag(self, name: str) -> bool:
        """A true/false field; absent reads as false."""
        value = self.data.get(name, False)
        if not isinstance(value, bool):
            raise bad(f"{name} {value!r}: expected true or false")
        return value

    def numbers(self, name: str) -> list[float]:
        """A non-empty list of finite numbers (or their texts)."""
        values = self.data.get(name)
        if not isinstance(values, list) or not values:
            raise bad(f"{name} {values!r}: expected a list of grams such as [150, 300]")
        numbers = [_number(v) for v in values]
        if None in numbers:
            raise bad(f"{name} {values!r}: every threshold must be a number")
        return numbers

    def event(self, name: str) -> dict:
        """A viewer event: an object (or its JSON text) whose ``items``, if any, are objects
        with a string ``entity_path`` and a whole-number or null ``instance_id``."""
        value = self.data.get(name, "{}")
        if isinstance(value, str):
            try:
                value = json.loads(value)
            except (ValueError, RecursionError):
                raise bad(f"{name}: not JSON") from None
        if not isinstance(value, dict):
            raise bad(f"{name} {value!r}: expected a viewer event (an object)")
        items = value.get("items", [])
        if not isinstance(value.get("type", ""), str) or not isinstance(items, list):
            raise bad(f"{name}: its type must be a string and its items a list")
        for item in items:
            if not _event_item_ok(item):
                raise bad(f"{name}: item {item!r} is not an entity with a whole-number instance")
        return value


def _event_item_ok(item: Any) -> bool:
    if not isinstance(item, dict):
        return False
    instance = item.get("instance_id")
    whole = isinstance(instance, int) and not isinstance(instance, bool)
    return (
        (instance is None or whole)
        and isinstance(item.get("type", ""), str)
        and isinstance(item.get("entity_path", ""), str)
    )


@dataclass(frozen=True)
class Action:
    """One call of the page: what it does, and whether this server offers it."""

    call: Callable[[Page, Body], dict | list]
    offered: Callable[[Page], bool] = lambda page: True


def _has_workbench(page: Page) -> bool:
    return page.workbench is not None


def _shows_maps(page: Page) -> bool:
    return isinstance(page.session, MapSession)


def _shows_frames(page: Page) -> bool:
    return page.frames is not None


def _cursor(page: Page, frame: int | None) -> dict:
    """The time cursor's frame, for a session that places points by it."""
    return {} if page.frames is None else {"frame": frame}


def _with_point_images(page: Page, state: dict) -> dict:
    """The clicked point's panel with its depth and grey frames' addresses."""
    point = state.get("point")
    if point is not None:
        for key, modality in (("image", "depth"), ("grey", "rgb")):
            point[key] = page.frame_url(modality, point["sequence"], point["frame"])
        point["colours"] = class_colours(page.frames.fold_map(point["task"], point["fold"]))
    return state


def class_colours(m) -> dict[str, str]:
    """Each class of a map with its colour on the maps (#rrggbb), for the panel."""
    return {c: "#" + bytes(class_colour(k)).hex() for k, c in enumerate(m.classes)}


def nearest_frames(page: Page, body: Body) -> list[dict]:
    """``k`` (default 8) training frames nearest (x, y) on the map of ``task`` on
    ``fold``, nearest first, each with its depth PNG's address (and its grey one's)."""
    task, fold = body.text("task"), body.count("fold")
    x, y, k = body.number("x"), body.number("y"), body.count("k", default=NEAREST_K)
    try:
        found = page.frames.nearest(task, fold, x, y, k)
    except UsageError as err:
        raise bad(str(err)) from None
    for f in found:
        del f["file"]  # a path of this machine: the page gets its address instead
        f["image"] = page.frame_url("depth", f["sequence"], f["frame"])
        f["grey"] = page.frame_url("rgb", f["sequence"], f["frame"])
    return found


def sequence_points(page: Page, sequence: str) -> dict:
    """A test sequence's own point per frame on each task's map of the fold testing it
    (time t is the t-th), for the nearest frames at the time cursor."""
    session = page.session
    maps = [m for m in session.shape.maps + session.weight.maps if m.tests(sequence)]
    if not maps:
        raise bad(f"sequence {sequence!r} is a test video of no fold with networks")
    return {
        "sequence": sequence,
        "tasks": {
            m.task: {
                "fold": m.fold,
                "points": m.test_points(sequence).tolist(),
                "colours": class_colours(m),
            }
            for m in maps
        },
    }


ACTIONS: dict[str, Action] = {
    "state": Action(lambda page, body: page.session.state()),
    "videos": Action(lambda page, body: page.videos(), _has_workbench),
    "event": Action(
        lambda page, body: _with_point_images(
            page,
            page.session.select_from_event(
                body.event("event"), **_cursor(page, body.whole("frame", optional=True))
            ),
        )
    ),
    "nearest": Action(lambda page, body: nearest_frames(page, body), _shows_frames),
    "sequence_points": Action(
        lambda page, body: sequence_points(page, body.text("sequence")), _shows_frames
    ),
    "select": Action(lambda page, body: page.session.select(body.text("garment", optional=True))),
    "select_video": Action(
        lambda page, body: page.session.select_video(
            body.text("sequence"), body.whole("fold", optional=True)
        ),
        _shows_maps,
    ),
    "set_bin": Action(
        lambda page, body: page.session.set_bin(
            body.text("garment"), body.text("bin"), body.whole("base", optional=True)
        )
    ),
    "thresholds": Action(
        lambda page, body: page.session.set_thresholds(
            body.numbers("thresholds"), body.whole("base", optional=True)
        )
    ),
    "test_decisions": Action(
        lambda page, body: page.session.show_test_decisions(body.flag("show"))
    ),
    "undo": Action(lambda page, body: page.session.undo(body.whole("base", optional=True))),
    "revert": Action(
        lambda page, body: page.session.revert(
            body.whole("version"), body.whole("base", optional=True)
        )
    ),
}


def act(page: Page, name: str, data: Any) -> dict | list:
    """Run the call ``name`` with the request's JSON ``data``; an unknown call is 404, and
    arguments of the wrong type are 400, before the session sees them."""
    action = ACTIONS.get(name)
    if action is None or not action.offered(page):
        raise RequestError(HTTPStatus.NOT_FOUND, f"no action {name!r}")
    return action.call(page, Body(data))
