"""An annotation session: the database, embeddings and label store held in memory, so a
weight-bin edit made where the researcher looks is stored, recomputed and shown again in
well under a second (a ``relabel`` command re-indexes and reloads all of it each time).

The session is plain Python, driven by whatever page hosts it (``garnet_viz.web``). Its
parts each do one job: ``label_edits`` (the versions and the edits), ``annotation_maps``
(the maps made again under new labels), ``map_points`` (which garment or frame a click
is), ``annotation_panel`` (the panel's state, ``page_state``'s dataclasses) and
``viz.annotation`` (the recording kept open in the viewer). Every action returns the
panel's new state.
"""

from __future__ import annotations

import dataclasses
import json
import threading
import time
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import pandas as pd

from garnet_viz.analysis.evaluation import FoldMap
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.data.tasks import versioned_task
from garnet_viz.pipeline.annotation_maps import (
    SessionMaps,
    TaskMaps,
    change_line,
    highlight_points,
)
from garnet_viz.pipeline.annotation_panel import Shown, panel_state
from garnet_viz.pipeline.database import Database, data_kind, open_database
from garnet_viz.pipeline.label_edits import Edit, LabelEdits, bin_edit, thresholds_edit
from garnet_viz.pipeline.map_points import garment_of_selection, point_of_event, point_panel
from garnet_viz.pipeline.models import load_embeddings, open_networks, seed_text
from garnet_viz.pipeline.page_state import AnnotationState, Clicked, Message, PointPanel
from garnet_viz.pipeline.relabel import open_store
from garnet_viz.viz import entities
from garnet_viz.viz.annotation import AnnotationScene, connect_annotation, log_annotation

HINT = Message("info", "click a point on a map to select a garment")


class AnnotationSession:
    """One database's annotation state; thread-safe (a page's requests may overlap)."""

    def __init__(
        self, db: Database, embeddings: pd.DataFrame, edits: LabelEdits, maps: SessionMaps
    ) -> None:
        """A session on ``maps``, made from one seed's ``embeddings`` under ``edits``'
        current labels (``open`` reads and makes all of them)."""
        self.db, self.embeddings, self.edits, self.maps = db, embeddings, edits, maps
        self.rules, self.task = maps.rules, versioned_task()
        self.seed = int(embeddings.seed.iloc[0]) if "seed" in embeddings else None
        db.labels = edits.labels
        self.shown = Shown(None, HINT, "", None, False)
        self.log: Callable[[AnnotationSession, str], None] | None = None  # set by the host
        self._lock = threading.Lock()

    @classmethod
    def open(
        cls,
        root: str | Path,
        checkpoints: str | Path,
        rules: DecisionRules = DecisionRules(),
        *,
        db: Database | None = None,
        embeddings: pd.DataFrame | None = None,
        seed: int | None = None,
        made: Mapping[tuple[str, int, str], FoldMap] | None = None,
    ) -> AnnotationSession:
        """``root``'s label store and the embeddings of its usable checkpoints of one seed
        (``seed``: the config's own by default); ``db``, ``embeddings`` and the maps
        ``made`` of an evaluation where read already (used where under the same labels)."""
        edits = LabelEdits(open_store(root))
        same = db is not None and db.labels.fingerprint == edits.labels.fingerprint
        db = db or open_database(root, edits.labels)
        if embeddings is None:
            networks = open_networks(db, checkpoints, seed)
            embeddings = load_embeddings(db, networks, check_labels=False)
        task, made = versioned_task().name, made if same else None
        maps = SessionMaps.make(embeddings, edits.labels, task, rules, made=made)
        return cls(db, embeddings, edits, maps)

    @property
    def root(self) -> Path:
        return Path(self.db.index.root)

    @property
    def version(self):  # noqa: ANN201 (a label_store.Version)
        return self.edits.version

    @property
    def weight(self) -> TaskMaps:
        return self.maps.edited.shown

    @property
    def shape(self) -> TaskMaps:
        return self.maps.read_only

    def summary(self) -> str:
        """The labels the page edits, for the console."""
        return f"{self.version.note}, labels v{self.version.number}"

    def state(self) -> AnnotationState:
        """The panel's state (reloaded first if another writer moved the labels on)."""
        with self._lock:
            head = self.edits.store.head()  # another writer may have moved it on
            moved = f"the labels changed outside this session: now version {head}"
            return self._state() if head == self.version.number else self._reloaded(moved)

    def select_from_event(self, event: dict | str, frame: int | None = None) -> Clicked:
        """A viewer event (or its JSON text): a click on a point selects its garment and
        names its frame (``frame``: the time cursor then); others change nothing."""
        event = json.loads(event) if isinstance(event, str) else event
        point = clicked_point(self, event, frame)
        garments_at = {**self.weight.garments_at, **self.shape.garments_at}
        garment = garment_of_selection(event, garments_at)
        return Clicked(self.state() if garment is None else self.select(garment), point)

    def select(self, garment: str | None) -> AnnotationState:
        """Select a garment (None clears the selection) and highlight it on every map."""
        with self._lock:
            if garment is not None and garment not in self.edits.labels.weight:
                return self._said("error", f"unknown garment {garment!r}")
            self._show(selected=garment)
            return self._said("info", f"selected {garment}" if garment else "cleared", "selection")

    def show_test_decisions(self, show: bool) -> AnnotationState:
        """Draw the test videos' decision points on the maps, or not (the default)."""
        with self._lock:
            self._show(test_decisions=bool(show))
            shown = "shown" if show else "hidden"
            return self._said("info", f"test videos' decision points {shown}", "layout")

    def set_bin(self, garment: str, weight_bin: str, base: int | None = None) -> AnnotationState:
        """Move one garment to another bin: a new label version, then the maps again."""
        return self._edit(bin_edit(garment, weight_bin), base)

    def set_thresholds(self, thresholds: Sequence[float], base: int | None = None):  # noqa: ANN201
        """Bins from grams at new thresholds: a new label version, then the maps again."""
        return self._edit(thresholds_edit(thresholds), base)

    def undo(self, base: int | None = None) -> AnnotationState:
        """Back to the current version's parent, as a new version (nothing is lost)."""
        return self._edit(self.edits.undo_edit(), base)

    def revert(self, number: int, base: int | None = None) -> AnnotationState:
        """A new version equal to version ``number``."""
        return self._edit(self.edits.revert_edit(number), base)

    def _edit(self, edit: Edit, base: int | None) -> AnnotationState:
        make, note = edit
        with self._lock:
            old, before = self.version.number, self.maps.edited
            outcome = self.edits.commit(make, note, base)
            if outcome.stale:
                return self._reloaded(outcome.stale, "error")
            if outcome.refused:
                return self._said("error", outcome.refused)
            if outcome.new is None:
                return self._said("info", f"{note}: labels unchanged, no new version")
            self._recompute()
            self._show(change=change_line(old, outcome.new.number, note, before, self.maps.edited))
            return self._said("info", f"wrote label version {outcome.new.number}", "labels")

    def _reloaded(self, why: str, kind: str = "info") -> AnnotationState:
        """The store's current labels again (another writer moved them on), saying why."""
        self.edits.reload()
        self._recompute()
        return self._said(kind, f"{why}; reloaded version {self.version.number}", "labels")

    def _recompute(self) -> None:
        self.db.labels = self.edits.labels
        self.maps = self.maps.relabelled(self.edits.labels)

    def _show(self, **changes) -> None:  # noqa: ANN003 (fields of Shown)
        self.shown = dataclasses.replace(self.shown, **changes)

    def _said(self, kind: str, text: str, what: str = "") -> AnnotationState:
        """The panel's state after ``text``, the change ``what`` logged into the viewer."""
        self._show(message=Message(kind, text))
        if what and self.log is not None:
            start = time.perf_counter()
            self.log(self, what)
            self._show(relog_seconds=round(time.perf_counter() - start, 3))
        return self._state()

    def _state(self) -> AnnotationState:
        return panel_state(self.db, self.task, self.edits, self.maps.edited, self.shown)


def clicked_point(
    session: AnnotationSession, event: dict, frame: int | None = None
) -> PointPanel | None:
    """The panel of the frame a viewer event's first map point stands for, or None
    (``frame``: the time cursor at the click, for points shown per frame)."""
    found = point_of_event(click_grids(session), event, frame)
    bins = session.edits.labels.weight
    return None if found is None else point_panel(found, bins.get(found.garment))


def annotate_grids(session: AnnotationSession) -> list[tuple[TaskMaps, str]]:
    """The Annotate tab's folds grids, each task's maps with its entity root: the edited
    weight maps, and the read-only shape maps."""
    return [(session.weight, ""), (session.shape, entities.READ_ONLY_MAPS)]


def click_grids(session: AnnotationSession) -> list[tuple[TaskMaps, str]]:
    """Every folds grid a click may land on: the Annotate tab's, and the workbench's
    folds recording (each task under its own root)."""
    folds = [(t, f"/{t.task}") for t in (session.shape, session.weight) if t.maps]
    return annotate_grids(session) + folds


def session_scene(session: AnnotationSession) -> AnnotationScene:
    """What the annotation recording shows now."""
    return AnnotationScene(
        edited=session.weight.maps,
        edited_decided=session.weight.decided,
        read_only=session.shape.maps,
        read_only_decided=session.shape.decided,
        read_only_root=entities.READ_ONLY_MAPS,
        info=session_info(session),
        highlights=highlight_points(annotate_grids(session), session.shown.selected),
        test_decisions=session.shown.test_decisions,
    )


def session_info(session: AnnotationSession) -> str:
    """The about panel of the editable maps: data kind, label version, the last change."""
    version, seeds = session.version, seed_text(session.embeddings)
    return (
        f"**Annotation session** on **{data_kind(session.root)}** data ({session.root}); "
        f"{session.rules.describe()}; labels v{version.number} ({version.note})"
        + (f"; {seeds}. " if seeds else ". ")
        + f"{session.shown.change or 'No edit yet.'} Click a point to select its garment."
    )


def connect_session(session: AnnotationSession, url: str, name: str = "annotate"):  # noqa: ANN201
    """A recording of the session sent to the viewer server at ``url``, kept open: every
    later change of the session is logged into it."""
    rec = connect_annotation(url, session_scene(session), name)
    session.log = lambda s, what: log_annotation(rec, session_scene(s), what)
    return rec
