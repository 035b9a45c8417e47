"""An annotation session: the database, embeddings and label store held in memory, so a
weight-bin edit made where the researcher looks is stored, recomputed and shown again in
well under a second (a ``relabel`` command re-indexes and reloads all of it each time).

The session is plain Python, driven by whatever page hosts it (``garnet_viz.web``): it
turns a viewer's selection into a garment, turns an edit into a new label version through
the same store as the CLI (atomic, versioned, compare-and-swap on HEAD), and re-logs the
weight maps into the open recording. Every method returns the panel's new state.
"""

from __future__ import annotations

import base64
import json
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from garnet_viz.analysis.decisions import decision_points
from garnet_viz.analysis.evaluation import (
    FoldDecisions,
    FoldMap,
    decide_fold,
    evaluate_maps,
    fold_map,
    relabel_fold_map,
)
from garnet_viz.analysis.label_quality import (
    bin_coverage,
    coverage_warnings,
    relabel_suggestions,
    shape_only_triplet_accuracy,
)
from garnet_viz.analysis.report import accuracy_with_intervals, interval_cells, interval_note
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.analysis.statistics import MIN_GARMENTS, paired_comparison
from garnet_viz.data.frames import load_frames
from garnet_viz.data.label_store import (
    LabelStore,
    StaleLabels,
    Version,
    with_overrides,
    with_thresholds,
)
from garnet_viz.data.labels import LabelSet, describe_bins
from garnet_viz.data.tasks import get_task, versioned_task
from garnet_viz.errors import GarnetVizError, MissingFile
from garnet_viz.pipeline.compare import paired_videos
from garnet_viz.pipeline.database import Database, data_kind, open_database
from garnet_viz.pipeline.models import load_embeddings, open_networks, seed_text
from garnet_viz.pipeline.relabel import commit_edit, open_store
from garnet_viz.viz import entities
from garnet_viz.viz.annotation import ANNOTATE_APP_ID, annotation_blueprint, log_highlight
from garnet_viz.viz.streams import release_closed_streams, send_blueprint

THUMBNAILS = 4  # frames of the selected garment shown in the panel


@dataclass
class TaskMaps:
    """One task's fold maps as shown, their test videos' decisions, and which garment
    each shown point is (entity path -> garment per instance), for picking."""

    maps: list[FoldMap]
    decided: list[FoldDecisions]
    garments_at: dict[str, np.ndarray]


def task_maps(
    embeddings: pd.DataFrame,
    db: Database,
    task: str,
    rules: DecisionRules,
    root: str = "",
    *,
    previous: TaskMaps | None = None,
) -> TaskMaps:
    """Every trained fold's map of ``task`` under ``db``'s labels (depth modality); from
    ``previous`` (the same task's maps under other labels) where given, reusing its rows."""
    label_of = lambda garment: db.labels.label(task, garment)  # noqa: E731
    if previous is not None:
        maps = [relabel_fold_map(m, label_of, rules) for m in previous.maps]
        return TaskMaps(maps, [decide_fold(m, rules) for m in maps], previous.garments_at)
    part = embeddings[(embeddings.task == task) & (embeddings.modality == "depth")]
    if part.empty:
        raise MissingFile(f"no depth {task} checkpoint: train one with --task {task}")
    classes = get_task(task).classes
    maps = [
        fold_map(group, classes, label_of, rules) for _, group in part.groupby("fold", sort=True)
    ]
    decided = [decide_fold(m, rules) for m in maps]
    garments_at = {}
    for m in maps:
        path = entities.fold_map(m.fold, task, root)
        garments_at[entities.map_train(path)] = m.train.garment_id.to_numpy()
        videos = m.test.groupby("sequence", sort=True).garment_id.first().to_numpy()
        garments_at[entities.fold_test_decisions(m.fold, task, root)] = videos
    return TaskMaps(maps, decided, garments_at)


def garment_of_selection(event: dict, garments_at: dict[str, np.ndarray]) -> str | None:
    """The garment a viewer ``selection_change`` event points at (its first item on a
    shown point), or None. A test decision point's instance is its video's index in the
    frame (the frame's points are the fold's test videos in name order)."""
    if event.get("type") != "selection_change":
        return None
    for item in event.get("items", []):
        if item.get("type") != "entity" or item.get("instance_id") is None:
            continue
        path = "/" + str(item.get("entity_path", "")).lstrip("/")
        garments = garments_at.get(path)
        index = int(item["instance_id"])
        if garments is not None and 0 <= index < len(garments):
            return str(garments[index])
    return None


@dataclass(frozen=True)
class MapPoint:
    """The frame one shown point stands for: a training frame, a test frame, or a test
    video's decision point at a frame (the running mean of its points up to it)."""

    map: FoldMap
    kind: str  # "train", "test" or "decision"
    sequence: str
    frame: int
    garment: str
    label: int  # the garment's class index on the map
    x: float
    y: float


def map_point(
    session: AnnotationSession, recording: str, path: str, instance: int, time: int | None
) -> MapPoint | None:
    """The point ``instance`` of entity ``path`` in the viewer's ``recording`` as a frame,
    or None. A folds grid (the Annotate tab's, or the workbench's folds) holds each fold's
    training points (instance = row of ``FoldMap.train``) and its test videos' decision
    points (instance = video in name order, at time ``time``); a sequence's recording
    holds the map of the fold testing it, and the sequence's own point and decision point
    at time ``time`` (frame ``time`` of the sequence)."""
    grids = [("", session.weight), (entities.READ_ONLY_MAPS, session.shape)]
    grids += [(f"/{t.maps[0].task}", t) for t in (session.shape, session.weight) if t.maps]
    for root, shown in grids:
        for m, decided in zip(shown.maps, shown.decided, strict=True):
            grid = entities.fold_map(m.fold, m.task, root)
            if path == entities.map_train(grid):
                return _train_point(m, instance)
            if path == entities.fold_test_decisions(m.fold, m.task, root):
                return _grid_decision(m, decided, instance, time)
    for m in session.shape.maps + session.weight.maps:
        if m.tests(recording):
            return _sequence_point(m, recording, path, instance, time)
    return None


def _train_point(m: FoldMap, row: int) -> MapPoint | None:
    if not 0 <= row < len(m.train):
        return None
    r = m.train.iloc[row]
    garment, label = str(r.garment_id), int(r.label)
    x, y = float(r.x), float(r.y)
    return MapPoint(m, "train", str(r.sequence), int(r.frame), garment, label, x, y)


def _test_frames(m: FoldMap, sequence: str) -> np.ndarray:
    """The frame numbers of a test sequence in frame order (time t is the t-th)."""
    return np.sort(m.test.frame[m.test.sequence == sequence].to_numpy())


def _grid_decision(m: FoldMap, decided: FoldDecisions, video: int, time: int | None):
    if time is None or not 0 <= video < len(m.test_videos):
        return None
    if not 1 <= time <= len(decided.decision_points):
        return None
    v = m.test_videos[video]
    x, y = decided.decision_points[time - 1, video]
    frame = int(_test_frames(m, v.sequence)[time - 1])
    return MapPoint(m, "decision", v.sequence, frame, v.garment_id, v.label, float(x), float(y))


def _sequence_point(m: FoldMap, sequence: str, path: str, instance: int, time: int | None):
    map_path = entities.task_map(m.task)
    if path == entities.map_train(map_path):
        return _train_point(m, instance)
    kinds = {"/points": "test", "/decision_point": "decision"}
    kind = kinds.get(path.removeprefix(entities.sequence_points(m.task)))
    points = m.test_points(sequence)
    if kind is None or time is None or not 1 <= time <= len(points) or instance != 0:
        return None
    x, y = (points if kind == "test" else decision_points(points))[time - 1]
    frame = int(_test_frames(m, sequence)[time - 1])
    garment = str(m.test.garment_id[m.test.sequence == sequence].iloc[0])
    label = m.test_label(sequence)
    return MapPoint(m, kind, sequence, frame, garment, label, float(x), float(y))


def weight_dp_mean(accuracy: pd.DataFrame) -> float | None:
    """The weight task's class-mean DP accuracy (%) from an accuracy table."""
    column = "depth DP"
    return float(accuracy.loc["average", column]) if column in accuracy else None


class AnnotationSession:
    """One database's annotation state; thread-safe (a page's requests may overlap)."""

    def __init__(
        self,
        root: str | Path,
        checkpoints: str | Path,
        rules: DecisionRules = DecisionRules(),
        *,
        db: Database | None = None,
        embeddings: pd.DataFrame | None = None,
        seed: int | None = None,
    ) -> None:
        """Load (or take, from a caller that has them: ``app.py``) the database and the
        embeddings of every usable checkpoint of one training seed (``seed``, by default
        the config's own); the labels are the store's current ones."""
        self.root = Path(root)
        self.rules = rules
        self.task = versioned_task()
        self.store: LabelStore = open_store(root)
        self.version: Version = self.store.current()
        self.db = db or open_database(root, self.version.labels)
        self.db.labels = self.version.labels
        if embeddings is None:
            networks = open_networks(self.db, checkpoints, seed)
            embeddings = load_embeddings(self.db, networks, check_labels=False)
        self.embeddings = embeddings
        self.seed = int(embeddings.seed.iloc[0]) if "seed" in embeddings else seed
        self.shape = self._read_only_maps()
        self.selected: str | None = None
        self.message: dict = {"kind": "info", "text": "click a point on a map to select a garment"}
        self.change = ""
        self.relog_seconds: float | None = None
        self.test_decisions = False  # the test videos' decision points on the maps
        self.log = None  # set by the host: called with (session, what) after each change
        self._lock = threading.Lock()
        self._versions: dict[int, Version] = {}
        self._recompute()

    def summary(self) -> str:
        """The labels the page edits, for the console."""
        return f"{self.version.note}, labels v{self.version.number}"

    # ---- what the page shows -------------------------------------------------------
    def state(self) -> dict:
        """The panel's state as JSON-ready data (reloads first if another writer moved
        the labels on)."""
        with self._lock:
            head = self.store.head()
            if head != self.version.number:
                self._reload(f"the labels changed outside this session: now version {head}")
            return self._state()

    def _state(self) -> dict:
        labels = self.version.labels
        return {
            "data": data_kind(self.root),
            "root": str(self.root),
            "task": self.task.name,
            "bins": list(self.task.classes),
            "version": self._version_entry(self.version),
            "versions": [self._version_entry(self._read(n)) for n in self.store.numbers()],
            "thresholds": list(labels.thresholds) if labels.thresholds else None,
            "bins_from": describe_bins(labels),
            "garments": [
                {
                    "garment": g,
                    "grams": labels.grams.get(g),
                    "bin": labels.weight[g],
                    "flagged": g in self.flagged,
                }
                for g in sorted(labels.weight)
            ],
            "suggestions": self.doubtful.to_dict("records"),
            "coverage": coverage_warnings(
                bin_coverage(labels.weight, self.task.classes, folds=self.db.folds)
            ),
            "shape_alone": [
                None if np.isnan(v) else round(v, 3)
                for v in shape_only_triplet_accuracy(
                    labels.weight, self.task.classes, folds=self.db.folds
                ).values()
            ],
            "selected": self._selected_panel(),
            "accuracy": _table_json(interval_cells(self.accuracy)),
            "accuracy_note": interval_note(self.accuracy, self.task.name, paper=False),
            "change": self.change,
            "message": self.message,
            "relog_seconds": self.relog_seconds,
            "folds": [m.fold for m in self.weight.maps],
            "test_decisions": self.test_decisions,
        }

    def _version_entry(self, version: Version) -> dict:
        return {
            "number": version.number,
            "parent": version.parent,
            "time": version.time,
            "note": version.note,
            "head": version.number == self.version.number,
        }

    def _read(self, number: int) -> Version:
        """A stored version, read once: version files are never rewritten."""
        if number not in self._versions:
            self._versions[number] = self.store.read(number)
        return self._versions[number]

    def _selected_panel(self) -> dict | None:
        garment = self.selected
        if garment is None:
            return None
        labels = self.version.labels
        row = self.suggestions.set_index("garment")
        held_out = row.loc[garment].to_dict() if garment in row.index else {}
        return {
            "garment": garment,
            "grams": labels.grams.get(garment),
            "bin": labels.weight[garment],
            "held_out": held_out,
            "flagged": garment in self.flagged,
            "frames": self._thumbnails(garment),
        }

    def _thumbnails(self, garment: str) -> list[str]:
        """A few depth frames of the garment's first video, as PNG data URLs."""
        index = self.db.index
        sequences = index.sequences[index.sequences.garment_id == garment]
        if sequences.empty:
            return []
        row = sequences.iloc[0]
        try:
            paths = index.frame_paths(sequences.index[0])
        except KeyError:  # no depth frames
            return []
        picked = [paths[i] for i in np.linspace(0, len(paths) - 1, THUMBNAILS).round().astype(int)]
        images = load_frames(picked, (int(row.width), int(row.height)))
        urls = []
        for image in images:
            coloured = cv2.applyColorMap(image, cv2.COLORMAP_TURBO)
            coloured[image == 0] = 0
            ok, png = cv2.imencode(".png", coloured)
            urls.append("data:image/png;base64," + base64.b64encode(png.tobytes()).decode())
        return urls

    # ---- what the researcher does --------------------------------------------------
    def select_from_event(self, event: dict | str, frame: int | None = None) -> dict:
        """A viewer event: a click on a point selects its garment; others change nothing.
        ``point``: the frame the clicked point stands for (``point_of_event``), None for
        a click on no map point; ``frame`` is the time cursor's frame at the click."""
        if isinstance(event, str):
            event = json.loads(event)
        point = self.point_of_event(event, frame)
        garment = garment_of_selection(event, {**self.weight.garments_at, **self.shape.garments_at})
        state = self.state() if garment is None else self.select(garment)
        return {**state, "point": point}

    def point_of_event(self, event: dict, frame: int | None = None) -> dict | None:
        """The frame a ``selection_change`` event's first map point stands for, with its
        garment, class, weight bin and the classes whose regions hold it; None where it
        points at no map point (``frame`` is the time cursor, for points shown per frame)."""
        if event.get("type") != "selection_change":
            return None
        recording = str(event.get("recording_id", ""))
        for item in event.get("items", []):
            if item.get("type") != "entity" or item.get("instance_id") is None:
                continue
            path = "/" + str(item.get("entity_path", "")).lstrip("/")
            found = map_point(self, recording, path, int(item["instance_id"]), frame)
            if found is not None:
                return self._point_panel(found)
        return None

    def _point_panel(self, point: MapPoint) -> dict:
        m = point.map
        inside = m.regions.contains(np.array([[point.x, point.y]]))[0]
        labels = self.version.labels
        return {
            "task": m.task,
            "fold": m.fold,
            "kind": point.kind,
            "sequence": point.sequence,
            "frame": point.frame,
            "garment": point.garment,
            "class": m.classes[point.label],
            "bin": labels.weight.get(point.garment),
            "x": point.x,
            "y": point.y,
            "regions": [c for c, held in zip(m.classes, inside, strict=True) if held],
        }

    def select(self, garment: str | None) -> dict:
        """Select a garment (None clears the selection) and highlight it on every map."""
        with self._lock:
            if garment is not None and garment not in self.version.labels.weight:
                self.message = {"kind": "error", "text": f"unknown garment {garment!r}"}
                return self._state()
            self.selected = garment
            self.message = {"kind": "info", "text": f"selected {garment}" if garment else "cleared"}
            self._emit("selection")
            return self._state()

    def show_test_decisions(self, show: bool) -> dict:
        """Draw the test videos' decision points on the maps, or not (the default)."""
        with self._lock:
            self.test_decisions = bool(show)
            shown = "shown" if show else "hidden"
            self.message = {"kind": "info", "text": f"test videos' decision points {shown}"}
            self._emit("layout")
            return self._state()

    def set_bin(self, garment: str, weight_bin: str, base: int | None = None) -> dict:
        """Move one garment to another bin: a new label version, then the maps again."""
        return self._edit(
            lambda labels: with_overrides(labels, {garment: weight_bin}),
            f"{garment}={weight_bin}",
            base,
        )

    def set_thresholds(self, thresholds, base: int | None = None) -> dict:
        """Bins from grams at new thresholds: a new label version, then the maps again."""
        values = tuple(float(t) for t in thresholds)
        note = "thresholds " + ",".join(f"{v:g}" for v in values)
        return self._edit(lambda labels: with_thresholds(labels, values), note, base)

    def undo(self, base: int | None = None) -> dict:
        """Back to the current version's parent, as a new version (nothing is lost)."""
        parent = self.version.parent
        if parent is None:
            with self._lock:
                self.message = {"kind": "error", "text": "nothing to undo: this is version 1"}
                return self._state()
        return self.revert(parent, base)

    def revert(self, number: int, base: int | None = None) -> dict:
        """A new version equal to version ``number``."""

        def labels_of(_: LabelSet) -> LabelSet:
            return self._read(int(number)).labels

        return self._edit(labels_of, f"revert to version {number}", base)

    def _edit(self, make, note: str, base: int | None) -> dict:
        """Apply ``make`` to the current labels and commit on top of ``base`` (the version
        the page showed; default the session's), refusing if another writer moved on."""
        with self._lock:
            base = self.version.number if base is None else int(base)
            try:
                labels = make(self.version.labels)
                new = commit_edit(self.store, labels, f"annotate: {note}", expected_head=base)
            except StaleLabels as err:
                self._reload(str(err), kind="error")
                return self._state()
            except GarnetVizError as err:  # the edit is refused; any other error is a fault
                self.message = {"kind": "error", "text": str(err).strip("'\"")}
                return self._state()
            if new is None:
                self.message = {"kind": "info", "text": f"{note}: labels unchanged, no new version"}
                return self._state()
            before, old = weight_dp_mean(self.accuracy), self.version.number
            videos_before = self.per_video
            self.version = new
            self._recompute()
            after = weight_dp_mean(self.accuracy)
            self.change = (
                f"v{old} -> v{new.number} ({note}): {self.task.name} DP class mean "
                f"{_percent(before)} -> {_percent(after)}"
                f"{paired_text(videos_before, self.per_video)}"
            )
            self.message = {"kind": "info", "text": f"wrote label version {new.number}"}
            self._emit("labels")
            return self._state()

    # ---- internals -------------------------------------------------------------------
    def _reload(self, why: str, kind: str = "info") -> None:
        self.version = self.store.current()
        self._recompute()
        self.message = {"kind": kind, "text": f"{why}; reloaded version {self.version.number}"}
        self._emit("labels")

    def _recompute(self) -> None:
        """The weight maps, decisions, per-video results and accuracy for the labels."""
        self.db.labels = self.version.labels
        previous = getattr(self, "weight", None)
        self.weight = task_maps(
            self.embeddings, self.db, self.task.name, self.rules, previous=previous
        )
        maps = {(m.task, m.fold, m.modality): m for m in self.weight.maps}
        self.per_video = evaluate_maps(maps, self.rules)
        self.accuracy = accuracy_with_intervals(self.per_video, self.task.name, self.task.classes)
        self.suggestions = relabel_suggestions(
            self.per_video, self.version.labels.weight, self.task.classes
        )
        # flagged: another bin's held-out vote share beats the garment's own (the hint)
        self.doubtful = self.suggestions[self.suggestions.margin > 0]
        self.flagged = set(self.doubtful.garment)

    def _read_only_maps(self) -> TaskMaps:
        others = [t for t in self.embeddings.task.unique() if t != self.task.name]
        if not others:
            return TaskMaps([], [], {})
        return task_maps(
            self.embeddings, self.db, sorted(others)[0], self.rules, entities.READ_ONLY_MAPS
        )

    def _emit(self, what: str) -> None:
        if self.log is not None:
            start = time.perf_counter()
            self.log(self, what)
            self.relog_seconds = round(time.perf_counter() - start, 3)


def _percent(value: float | None) -> str:
    return "n/a" if value is None else f"{value:.1f}%"


def paired_text(before: pd.DataFrame, after: pd.DataFrame) -> str:
    """The same test videos under the labels before and after (depth decision points), in
    a few words: how many each gets right that the other does not, McNemar's p, and the
    difference with its paired garment interval, or why it has none
    (``garment_interval_shown``); "" where they share no video."""
    pairs = paired_videos(before, after)
    if pairs.empty:
        return ""
    c = paired_comparison(pairs)
    if not np.isnan(c.low):
        interval = f"({c.low:+.1f} to {c.high:+.1f})"
    elif c.fewest_garments < MIN_GARMENTS:
        interval = (
            f"(no garment interval: {c.fewest_class} {c.fewest_garments} test garments over "
            f"the folds, fewer than {MIN_GARMENTS})"
        )
    else:
        interval = "(no garment interval: the garments' gains agree, their videos' do not)"
    return (
        f"; paired over {c.videos} videos: {c.a_only} right only before, {c.b_only} only "
        f"after, McNemar p = {c.p_value:.3g}, after - before {c.difference:+.1f} points of "
        f"the videos {interval}"
    )


def _table_json(table: pd.DataFrame) -> dict:
    """A table for the page: its cells as text (``68.0 (54.2-79.2)``) or numbers."""
    return {
        "columns": ["class", *map(str, table.columns)],
        "rows": [[str(i), *(_cell(v) for v in row)] for i, row in table.iterrows()],
    }


def _cell(value) -> str | float | None:
    if isinstance(value, str):
        return value
    return None if pd.isna(value) else float(value)


def highlight_points(session: AnnotationSession) -> dict[str, np.ndarray]:
    """Per map path (every fold of both tasks), the selected garment's points there."""
    out = {}
    for shown, root in ((session.weight, ""), (session.shape, entities.READ_ONLY_MAPS)):
        for m in shown.maps:
            rows = pd.concat([m.train, m.test])
            rows = rows[rows.garment_id == session.selected] if session.selected else rows[:0]
            out[entities.fold_map(m.fold, m.task, root)] = rows[["x", "y"]].to_numpy()
    return out


def session_info(session: AnnotationSession) -> str:
    """The about panel of the editable maps: data kind, label version, the last change."""
    version = session.version
    return (
        f"**Annotation session** on **{data_kind(session.root)}** data ({session.root}); "
        f"{session.rules.describe()}; labels v{version.number} ({version.note})"
        + (f"; {seed_text(session.embeddings)}. " if seed_text(session.embeddings) else ". ")
        + f"{session.change or 'No edit yet.'} Click a point to select its garment."
    )


def session_blueprint(session: AnnotationSession):
    """The session's layout: both tasks' folds, its test decision points as toggled."""
    shape = session.shape.maps
    return annotation_blueprint(
        session.weight.maps, shape, entities.READ_ONLY_MAPS, session.test_decisions
    )


def log_session(rec, session: AnnotationSession, what: str) -> None:
    """Log what changed: ``all`` at the start, ``labels`` after an edit (the weight maps,
    decisions and curves again), ``selection`` (the highlight), ``layout`` (the test
    decision points toggled: the layout again); then flush, so the viewer has it when
    this returns."""
    from garnet_viz.viz.recordings import log_fold_grid

    if what == "layout":
        send_blueprint(rec, session_blueprint(session))
        release_closed_streams()
        rec.flush()
        return
    if what in ("all", "labels"):
        log_fold_grid(rec, session.weight.maps, session.weight.decided, session_info(session))
    if what == "all" and session.shape.maps:
        info = "Shape maps, read-only: their labels are the garments' categories."
        shape = session.shape
        log_fold_grid(rec, shape.maps, shape.decided, info, entities.READ_ONLY_MAPS)
    log_highlight(rec, highlight_points(session))
    rec.flush()


def connect_session(session: AnnotationSession, url: str, name: str = "annotate"):
    """A recording of the session sent to the viewer server at ``url``, kept open: every
    later change of the session is logged into it."""
    from garnet_viz.viz.view import recording

    rec = recording(name, ANNOTATE_APP_ID)
    rec.connect_grpc(url, default_blueprint=session_blueprint(session))
    log_session(rec, session, "all")
    session.log = lambda s, what: log_session(rec, s, what)
    return rec
