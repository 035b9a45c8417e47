"""The page's API: which calls the page may make, and their arguments read with their types
checked, so that a request of the wrong shape gets an answer naming the field and value
instead of reaching a session.

``ACTIONS`` maps each call's name to its fields, each with the reader that checks its type,
and to what it does with them. A refusal is a ``RequestError``, which carries the HTTP
status of its answer.
"""

from __future__ import annotations

import dataclasses
import json
import math
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from http import HTTPStatus
from typing import Any, Protocol

from garnet_viz.errors import UsageError
from garnet_viz.pipeline.map_session import MapSession
from garnet_viz.pipeline.page_state import Clicked, NearFrame, SequencePoints, TaskPoints
from garnet_viz.viz.style import class_colour
from garnet_viz.web.errors import RequestError, bad

NEAREST_K = 8  # training frames the panel shows beside a place


class Page(Protocol):
    """What an action reads of the server it runs on (``web.server.AnnotationServer``)."""

    session: Any  # an AnnotationSession, or a MapSession on a database of maps
    workbench: Any  # the Workbench, or None on the Annotate page alone
    frames: Any  # the session's NearestFrames, or None on a database of maps

    def videos(self) -> Any: ...

    def frame_url(self, modality: str, sequence: str, frame: int) -> str | None: ...


# A number sent as text (a query's field) is written as JSON writes one, in ASCII: no
# spaces, no other scripts' digits, no "inf" or "nan" (float() would take all of those).
NUMBER_TEXT = re.compile(r"-?(0|[1-9][0-9]{0,30})(\.[0-9]{1,30})?([eE][+-]?[0-9]{1,3})?")
COUNT_TEXT = re.compile(r"[0-9]{1,15}")
MAX_WHOLE = 2**53  # versions, bases, frames and folds: any larger one names nothing
MAX_COORDINATE = 1e9  # a place on a map: embeddings lie within a few units of the origin

Reader = Callable[[str, Any], Any]  # (field's name, its value) -> the value checked


def _shown(value: Any) -> str:
    """``value`` as a reason quotes it: its repr, cut short (a 400-digit number's too)."""
    text = repr(value)
    return text if len(text) <= 40 else f"{text[:30]}... ({len(text)} characters)"


def _finite(value: Any) -> float | None:
    """``value`` as a finite float (a JSON number, or the ASCII text of one), else None.
    Booleans are not numbers here; an integer too large for a float is None too."""
    if isinstance(value, bool):
        return None
    if isinstance(value, str):
        if not NUMBER_TEXT.fullmatch(value):
            return None
        value = float(value)
    if isinstance(value, int):
        if abs(value) > 2**1023:  # float() would raise OverflowError
            return None
        value = float(value)
    if isinstance(value, float) and math.isfinite(value):
        return value
    return None


def _whole(value: Any) -> int | None:
    """``value`` as a whole number within ``MAX_WHOLE`` (a JSON integer, or a float of a
    whole value), else None."""
    if isinstance(value, int) and not isinstance(value, bool):
        return value if abs(value) <= MAX_WHOLE else None
    number = None if isinstance(value, str) else _finite(value)
    if number is None or not number.is_integer() or abs(number) > MAX_WHOLE:
        return None
    return int(number)


def text(name: str, value: Any) -> str:
    """A string field."""
    if isinstance(value, str):
        return value
    raise bad(f"{name} {_shown(value)}: expected a name (a string)")


def optional_text(name: str, value: Any) -> str | None:
    """A string field, or null or absent (None)."""
    return None if value is None else text(name, value)


def whole(name: str, value: Any) -> int:
    """A whole-number field (not its text)."""
    number = _whole(value)
    if number is None:
        raise bad(f"{name} {_shown(value)}: expected a whole number")
    return number


def optional_whole(name: str, value: Any) -> int | None:
    """A whole-number field, or null or absent (None)."""
    return None if value is None else whole(name, value)


def count(default: int | None = None) -> Reader:
    """A whole number, or its ASCII digits (as a query sends it); absent: ``default``."""

    def read(name: str, value: Any) -> int:
        if value is None and default is not None:
            return default
        if isinstance(value, str):
            number = int(value) if COUNT_TEXT.fullmatch(value) else None
        else:
            number = _whole(value)
        if number is None:
            raise bad(f"{name} {_shown(value)}: expected a whole number")
        return number

    return read


def coordinate(name: str, value: Any) -> float:
    """A place on a map: a finite number (or its text) within ``MAX_COORDINATE``."""
    number = _finite(value)
    if number is None:
        raise bad(f"{name} {_shown(value)}: expected a finite number")
    if abs(number) > MAX_COORDINATE:
        raise bad(f"{name} {_shown(value)}: expected a map coordinate within ±{MAX_COORDINATE:g}")
    return number


def flag(name: str, value: Any) -> bool:
    """A true/false field; absent reads as false."""
    if value is None:
        return False
    if not isinstance(value, bool):
        raise bad(f"{name} {_shown(value)}: expected true or false")
    return value


def numbers(name: str, values: Any) -> list[float]:
    """A non-empty list of finite numbers (or their texts)."""
    if not isinstance(values, list) or not values:
        raise bad(f"{name} {_shown(values)}: expected a list of grams such as [150, 300]")
    found = [_finite(v) for v in values]
    if None in found:
        raise bad(f"{name} {_shown(values)}: every threshold must be a number")
    return found


def event(name: str, value: Any) -> dict:
    """A viewer event: an object (or its JSON text) whose ``items``, if any, are objects
    with a string ``entity_path`` and a whole-number or null ``instance_id``."""
    if value is None:
        value = {}
    if isinstance(value, str):
        try:
            value = json.loads(value)
        except (ValueError, RecursionError):
            raise bad(f"{name}: not JSON") from None
    if not isinstance(value, dict):
        raise bad(f"{name} {_shown(value)}: expected a viewer event (an object)")
    items = value.get("items", [])
    if not isinstance(value.get("type", ""), str) or not isinstance(items, list):
        raise bad(f"{name}: its type must be a string and its items a list")
    for item in items:
        if not _event_item_ok(item):
            raise bad(f"{name}: item {_shown(item)} is not an entity with a whole-number instance")
    return value


def _event_item_ok(item: Any) -> bool:
    if not isinstance(item, dict):
        return False
    instance = item.get("instance_id")
    return (
        (instance is None or _whole(instance) is not None and isinstance(instance, int))
        and isinstance(item.get("type", ""), str)
        and isinstance(item.get("entity_path", ""), str)
    )


@dataclass(frozen=True)
class Action:
    """One call of the page: its fields, each with the reader that checks its type (the
    one place a call's arguments are declared), what it does with them, and whether this
    server offers it."""

    call: Callable[..., Any]  # (page, **fields read) -> the answer (page_state's)
    fields: Mapping[str, Reader] = field(default_factory=dict)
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


def _with_point_images(page: Page, answer: Any) -> Any:
    """The clicked point's panel with its depth and grey frames' addresses and the map's
    class colours (a database of maps answers a click with its state alone)."""
    point = answer.point if isinstance(answer, Clicked) else None
    if point is None:
        return answer
    point = dataclasses.replace(
        point,
        image=page.frame_url("depth", point.sequence, point.frame),
        grey=page.frame_url("rgb", point.sequence, point.frame),
        colours=class_colours(page.frames.fold_map(point.task, point.fold)),
    )
    return dataclasses.replace(answer, point=point)


def class_colours(m) -> dict[str, str]:
    """Each class of a map with its colour on the maps (#rrggbb), for the panel."""
    return {c: "#" + bytes(class_colour(k)).hex() for k, c in enumerate(m.classes)}


def nearest_frames(
    page: Page, *, task: str, fold: int, x: float, y: float, k: int
) -> list[NearFrame]:
    """``k`` (default 8) training frames nearest (x, y) on the map of ``task`` on
    ``fold``, nearest first, each with its depth PNG's address (and its grey one's)."""
    try:
        found = page.frames.nearest(task, fold, x, y, k)
    except UsageError as err:
        raise bad(str(err)) from None
    return [  # no path of this machine: the page gets the frames' addresses instead
        NearFrame(
            sequence=f["sequence"],
            frame=f["frame"],
            garment=f["garment"],
            class_name=f["class"],
            x=f["x"],
            y=f["y"],
            distance=f["distance"],
            image=page.frame_url("depth", f["sequence"], f["frame"]),
            grey=page.frame_url("rgb", f["sequence"], f["frame"]),
        )
        for f in found
    ]


def sequence_points(page: Page, *, sequence: str) -> SequencePoints:
    """A test sequence's own point per frame on each task's map of the fold testing it
    (time t is the t-th), for the nearest frames at the time cursor."""
    session = page.session
    maps = [m for m in session.shape.maps + session.weight.maps if m.tests(sequence)]
    if not maps:
        raise bad(f"sequence {sequence!r} is a test video of no fold with networks")
    return SequencePoints(
        sequence,
        {
            m.task: TaskPoints(
                m.fold, tuple(map(tuple, m.test_points(sequence).tolist())), class_colours(m)
            )
            for m in maps
        },
    )


BASE = {"base": optional_whole}  # the label version the page's edit was made on

ACTIONS: dict[str, Action] = {
    "state": Action(lambda page: page.session.state()),
    "videos": Action(lambda page: page.videos(), offered=_has_workbench),
    "event": Action(
        lambda page, event, frame: _with_point_images(
            page, page.session.select_from_event(event, **_cursor(page, frame))
        ),
        {"event": event, "frame": optional_whole},
    ),
    "nearest": Action(
        nearest_frames,
        {
            "task": text,
            "fold": count(),
            "x": coordinate,
            "y": coordinate,
            "k": count(default=NEAREST_K),
        },
        _shows_frames,
    ),
    "sequence_points": Action(sequence_points, {"sequence": text}, _shows_frames),
    "select": Action(
        lambda page, garment: page.session.select(garment), {"garment": optional_text}
    ),
    "select_video": Action(
        lambda page, sequence, fold: page.session.select_video(sequence, fold),
        {"sequence": text, "fold": optional_whole},
        _shows_maps,
    ),
    "set_bin": Action(
        lambda page, garment, bin, base: page.session.set_bin(garment, bin, base),
        {"garment": text, "bin": text, **BASE},
    ),
    "thresholds": Action(
        lambda page, thresholds, base: page.session.set_thresholds(thresholds, base),
        {"thresholds": numbers, **BASE},
    ),
    "test_decisions": Action(
        lambda page, show: page.session.show_test_decisions(show), {"show": flag}
    ),
    "undo": Action(lambda page, base: page.session.undo(base), BASE),
    "revert": Action(
        lambda page, version, base: page.session.revert(version, base),
        {"version": whole, **BASE},
    ),
}


def act(page: Page, name: str, data: Any) -> Any:
    """Run the call ``name`` with the request's JSON ``data`` (an object; a query's fields
    as text): an unknown call is 404, and a field of the wrong type 400, before the
    session sees it. Fields a call does not declare are ignored."""
    action = ACTIONS.get(name)
    if action is None or not action.offered(page):
        raise RequestError(HTTPStatus.NOT_FOUND, f"no action {name!r}")
    if not isinstance(data, dict):
        raise bad(f"the request's body must be a JSON object, not {type(data).__name__}")
    fields = {key: read(key, data.get(key)) for key, read in action.fields.items()}
    return action.call(page, **fields)
