"""What the annotation page is sent, defined once: frozen dataclasses for each answer of its
API, turned into JSON in one place (``page_json``), with a schema of their fields
(``page_schema``) that the page's one reader checks every answer against (``web/page.js``).

The field names here are the names the page reads; no table's column reaches it unnamed.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from dataclasses import dataclass, field, fields, is_dataclass
from typing import Any

import numpy as np

from garnet_viz.analysis.statistics import PairedComparison

JSON_NAME = "json"  # a field's metadata key: its name on the page where it is not its own
MERGED = "merged"  # a field's metadata key: its fields are written beside the others'
OMITTED = "omitted"  # a field's metadata key: left out of the answer where it is None


@dataclass(frozen=True)
class Message:
    """The line under the panel's title: ``info`` or ``error``, and its text."""

    kind: str
    text: str


@dataclass(frozen=True)
class VersionEntry:
    """One label version as the version list shows it."""

    number: int
    parent: int | None
    time: str
    note: str
    head: bool


@dataclass(frozen=True)
class GarmentRow:
    """One garment of the garment list: its grams, weight bin and whether it is flagged."""

    garment: str
    grams: float | None
    bin: str
    flagged: bool


@dataclass(frozen=True)
class HeldOut:
    """A garment's held-out votes (``relabel_suggestions``): its own bin's share and the
    best other bin's, their difference, over how many test videos."""

    current: str
    current_share: float
    suggested: str
    suggested_share: float
    margin: float
    videos: int
    videos_predicting_other: int


@dataclass(frozen=True)
class Suggestion:
    """A flagged garment: another bin's held-out share beats its own."""

    garment: str
    votes: HeldOut = field(metadata={MERGED: True})


@dataclass(frozen=True)
class SelectedGarment:
    """The selected garment's panel: grams, bin, held-out votes and a few depth frames
    (PNG data URLs)."""

    garment: str
    grams: float | None
    bin: str
    held_out: HeldOut | None
    flagged: bool
    frames: tuple[str, ...]


@dataclass(frozen=True)
class Table:
    """A table as the page draws it: its header and rows, each cell text or a number."""

    columns: tuple[str, ...]
    rows: tuple[tuple[str | float | None, ...], ...]


@dataclass(frozen=True)
class AnnotationState:
    """The Annotate panel: the data, the label versions, the garments and their bins, the
    weight maps' accuracy, and what the last action did."""

    data: str
    root: str
    task: str
    bins: tuple[str, ...]
    version: VersionEntry
    versions: tuple[VersionEntry, ...]
    thresholds: tuple[float, ...] | None
    bins_from: str
    garments: tuple[GarmentRow, ...]
    suggestions: tuple[Suggestion, ...]
    coverage: tuple[str, ...]
    shape_alone: tuple[float | None, ...]
    selected: SelectedGarment | None
    accuracy: Table
    accuracy_note: str
    change: str
    message: Message
    relog_seconds: float | None
    folds: tuple[int, ...]
    test_decisions: bool


@dataclass(frozen=True)
class PointPanel:
    """The frame a clicked map point stands for, with its garment, class, weight bin, the
    classes whose regions hold it and (filled in by the server) its frames' addresses
    and the map's class colours."""

    task: str
    fold: int
    kind: str  # "train", "test" or "decision"
    sequence: str
    frame: int
    garment: str
    class_name: str = field(metadata={JSON_NAME: "class"})
    bin: str | None
    x: float
    y: float
    regions: tuple[str, ...]
    image: str | None = None
    grey: str | None = None
    colours: dict[str, str] | None = None


@dataclass(frozen=True)
class Clicked:
    """The answer to a viewer event: the panel's state and the clicked point (None for
    a click on no map point)."""

    state: AnnotationState = field(metadata={MERGED: True})
    point: PointPanel | None


@dataclass(frozen=True)
class VideoSelection:
    """A selected video of a database of maps and its left-out decision."""

    sequence: str
    garment: str
    fold: int
    truth: str
    prediction: str
    stop_frame: int | None


@dataclass(frozen=True)
class MapsState:
    """The panel of a database of maps (read-only): its record, the folds, the authors'
    report rows where the database has them, the selected video."""

    data: str
    root: str
    note: str
    rules: str
    folds: tuple[int, ...]
    report: tuple[dict[str, str | float | None], ...] | None
    selected: VideoSelection | None
    message: Message


@dataclass(frozen=True)
class NearFrame:
    """A training frame near a place on a map, nearest first; ``image`` and ``grey`` are
    its frames' addresses on the page's server."""

    sequence: str
    frame: int
    garment: str
    class_name: str = field(metadata={JSON_NAME: "class"})
    x: float
    y: float
    distance: float
    image: str | None = None
    grey: str | None = None


@dataclass(frozen=True)
class TaskPoints:
    """A test sequence's own point per frame on one task's map of the fold testing it
    (time t is the t-th), and the map's class colours."""

    fold: int
    points: tuple[tuple[float, float], ...]
    colours: dict[str, str]


@dataclass(frozen=True)
class SequencePoints:
    """A test sequence's points on each task's map, by task."""

    sequence: str
    tasks: dict[str, TaskPoints]


@dataclass(frozen=True)
class PairDecision:
    """Both runs' decision of one task of a video: each run's prediction and truth (a
    label version may move a garment) and whether each is right."""

    a_prediction: str
    b_prediction: str
    a_truth: str
    b_truth: str
    a_correct: bool
    b_correct: bool


@dataclass(frozen=True)
class TaskDecision:
    """One task's decision of a test video (decision points): truth, prediction, whether
    it is right, the stop frame (null: no stop) and the winning share; with two runs
    compared, both runs' decisions beside them."""

    truth: str
    prediction: str
    correct: bool
    stop_frame: int | None
    share: float | None
    pair: PairDecision | None = field(default=None, metadata={MERGED: True})


@dataclass(frozen=True)
class VideoRow:
    """One test video of the Videos tab, per task its decision (a task without networks
    left out); with two runs, which way its decisions flipped from A to B."""

    sequence: str
    fold: int
    wrong: bool
    shape: TaskDecision | None = field(default=None, metadata={OMITTED: True})
    weight: TaskDecision | None = field(default=None, metadata={OMITTED: True})
    flips: tuple[str, ...] | None = field(default=None, metadata={OMITTED: True})
    flipped: bool | None = field(default=None, metadata={OMITTED: True})


@dataclass(frozen=True)
class TaskPairing:
    """One task's paired comparison of two runs (``analysis.statistics``)."""

    task: str
    comparison: PairedComparison = field(metadata={MERGED: True})


@dataclass(frozen=True)
class Comparison:
    """Two runs compared: their titles, each task's paired comparison, and why an
    interval is blank (or "")."""

    a: str
    b: str
    summary: tuple[TaskPairing, ...]
    note: str


@dataclass(frozen=True)
class NotedTable:
    """A table and the note under it."""

    table: Table = field(metadata={MERGED: True})
    note: str


@dataclass(frozen=True)
class Videos:
    """The Videos tab: every test video, wrong ones first; the folds and classes to
    filter by; the two runs' comparison (or null); each task's accuracy per fold."""

    videos: tuple[VideoRow, ...]
    folds: tuple[int, ...]
    classes: tuple[str, ...]
    comparison: Comparison | None
    accuracy: NotedTable


ANSWERS = (AnnotationState, Clicked, MapsState, NearFrame, SequencePoints, Videos)


def page_json(value: Any) -> Any:
    """``value`` (an answer above, or a list of them) as JSON-ready data: a dataclass as an
    object of its fields (under their page names; merged ones beside the others), tuples
    as lists, numpy scalars as numbers, NaN as null."""
    if is_dataclass(value) and not isinstance(value, type):
        out: dict[str, Any] = {}
        for f in fields(value):
            item = page_json(getattr(value, f.name))
            if item is None and f.metadata.get(OMITTED):
                continue
            if f.metadata.get(MERGED):
                out.update(item or {})
            else:
                out[f.metadata.get(JSON_NAME, f.name)] = item
        return out
    if isinstance(value, (list, tuple)):
        return [page_json(v) for v in value]
    if isinstance(value, dict):
        return {str(k): page_json(v) for k, v in value.items()}
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def page_schema() -> dict[str, dict[str, str]]:
    """Per answer dataclass (by name), its fields' page names and kinds, as the page's
    reader checks them: ``str``, ``number``, ``bool``, ``list``, ``object``, or another
    answer's name; a trailing ``?`` where null is allowed."""
    schema: dict[str, dict[str, str]] = {}

    def add(cls: type) -> None:
        if cls.__name__ in schema:
            return
        schema[cls.__name__] = {}
        hints = typing.get_type_hints(cls)
        for f in fields(cls):
            kind, nested = _kind(hints[f.name])
            if nested is not None:
                add(nested)
            if f.metadata.get(MERGED):
                optional = "?" if kind.endswith("?") else ""
                for name, inner in schema[nested.__name__].items():
                    schema[cls.__name__][name] = inner + ("" if inner.endswith("?") else optional)
            else:
                schema[cls.__name__][f.metadata.get(JSON_NAME, f.name)] = kind

    for answer in ANSWERS:
        add(answer)
    return schema


def _kind(hint: Any) -> tuple[str, type | None]:
    """A type hint's kind for the schema, and the dataclass it names (else None)."""
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        options = [a for a in args if a is not type(None)]
        kind, nested = _kind(options[0]) if len(options) == 1 else ("any", None)
        nullable = len(options) < len(args) and not kind.endswith("?")
        return kind + ("?" if nullable else ""), nested
    if dataclasses.is_dataclass(hint):
        return hint.__name__, hint
    origin = typing.get_origin(hint) or hint
    if origin in (tuple, list):
        inner = [a for a in args if a is not Ellipsis]
        nested = inner[0] if len(inner) == 1 and dataclasses.is_dataclass(inner[0]) else None
        return ("list:" + nested.__name__ if nested else "list"), nested
    # a float may be NaN, which the page gets as null
    kinds = {str: "str", int: "number", float: "number?", bool: "bool", dict: "object"}
    return kinds.get(origin, "any"), None
