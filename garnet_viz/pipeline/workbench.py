"""The workbench: the annotation session plus every test video of every fold, each
sequence's recording made on demand from the cached points, and the folds' recording.

The page asks for one sequence at a time and the viewer closes the one before, so the
browser holds one sequence however many a user visits; nothing is logged ahead. The last
few sequences' recordings are kept (``RecentRecordings``): going back to a video is
answered at once, until the labels change.

A served workbench makes hundreds of recordings in one process, so each is made without
leaving anything behind: rerun 0.41 keeps every recording stream (two threads each, and
its buffers) until it is released explicitly, and its ``send_blueprint`` keeps the
blueprint's own stream open besides (``viz.streams``).
"""

from __future__ import annotations

import functools
import threading
from collections import OrderedDict
from collections.abc import Callable

import pandas as pd

from garnet_viz.analysis.evaluation import evaluate_maps
from garnet_viz.analysis.report import few_garments_note, fold_summary
from garnet_viz.analysis.statistics import LEVEL
from garnet_viz.data.tasks import get_task
from garnet_viz.errors import UnknownName
from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.evaluation import map_notes
from garnet_viz.pipeline.models import Networks
from garnet_viz.pipeline.page_state import (
    Comparison,
    NotedTable,
    PairDecision,
    Table,
    VideoRow,
)
from garnet_viz.pipeline.paired_runs import PairedRuns
from garnet_viz.pipeline.video_rows import video_rows
from garnet_viz.pipeline.views import folds_view, sequence_view_on
from garnet_viz.viz.blueprints import STILL, blueprint
from garnet_viz.viz.streams import release_closed_streams, send_blueprint
from garnet_viz.viz.view import APP_ID, OVERVIEW_APP_ID, View, recording

FOLDS_RECORDING = "folds"


RECENT_RECORDINGS = 8  # the sequences opened last whose recordings are kept


def recording_bytes(
    name: str, views: list[View], application: str = APP_ID, play_state: str | None = None
) -> bytes:
    """Views logged into one recording (tabs when several), as the bytes of an .rrd file
    that a viewer opens from a URL; ``play_state`` as ``blueprint`` takes it. Its streams
    are closed and released before this returns (after an error in a view's logging,
    which holds them a while, with the next recording made)."""
    try:
        return _logged_bytes(name, views, application, play_state)
    finally:
        release_closed_streams()  # the streams of _logged_bytes are unreferenced by now


def _logged_bytes(name: str, views: list[View], application: str, play_state: str | None):
    rec = recording(name, application)
    try:
        storage = rec.memory_recording()
        layout = blueprint(*(v.layout for v in views), play_state=play_state)
        send_blueprint(rec, layout)
        for view in views:
            view.log(rec)
        rec.flush()
        return storage.drain_as_bytes()
    finally:
        rec.disconnect()  # the memory sink refers back to its stream: this ends the cycle


class RecentRecordings:
    """The last ``size`` recordings made (bytes by name, least recently opened first),
    for the labels they were made under: opening one again returns it as it was made;
    under other labels, every one is made again."""

    def __init__(self, size: int = RECENT_RECORDINGS) -> None:
        self.size = size
        self.builds = 0  # recordings made (the opens that none kept answered)
        self._kept: OrderedDict[str, bytes] = OrderedDict()
        self._version: int | None = None
        self._maps: object = None

    def get(self, name: str, version: int, maps: object, make: Callable[[], bytes]) -> bytes:
        """``name``'s recording under label ``version`` and the ``maps`` made from it
        (the same object, not equal ones), kept or made now by ``make``."""
        if version != self._version or maps is not self._maps:
            self._kept.clear()
            self._version, self._maps = version, maps
        if name in self._kept:
            self._kept.move_to_end(name)
            return self._kept[name]
        data = make()
        self.builds += 1
        self._kept[name] = data
        while len(self._kept) > self.size:
            self._kept.popitem(last=False)
        return data


class Workbench:
    """What the workbench page lists and opens, over one annotation session and its
    ``networks`` (each view says what its task's map is); with ``pair``, two runs
    compared: both runs' decisions in the list, both runs' maps in each sequence's
    recording and in the folds'."""

    def __init__(
        self, session: AnnotationSession, networks: Networks, *, pair: PairedRuns | None = None
    ) -> None:
        self.session = session
        self.pair = pair
        self.notes = map_notes(networks.checkpoints)
        self.recent = RecentRecordings()
        self._lock = threading.Lock()

    @functools.cached_property
    def shape_results(self) -> pd.DataFrame:
        """The shape decisions of every test video (the shape maps never change here)."""
        shape = self.session.shape.maps
        return evaluate_maps({(m.task, m.fold, m.modality): m for m in shape}, self.session.rules)

    def results(self) -> pd.DataFrame:
        """Per-video results of both tasks: the fixed shape decisions and the session's
        weight decisions under its current labels."""
        return pd.concat(
            [self.shape_results, self.session.maps.edited.per_video], ignore_index=True
        )

    def accuracy(self) -> NotedTable:
        """Each task's decision-point accuracy per fold and over the folds, each with its
        95% interval (over the folds none where ``garment_interval_shown`` says no, and the
        note says why), and its test garments per class, as a table for the Videos tab
        (cells ``70.0 (56.2-80.9)``)."""
        results = self.results()
        modality = str(results.modality.iloc[0]) if len(results) else "depth"
        table = fold_summary(results, lambda t: get_task(t).classes, modality, "DP")
        table.columns = [c if c in ("all", "garments") else f"fold {c}" for c in table.columns]
        chosen = results[(results.modality == modality) & (results.method == "DP")]
        few = few_garments_note(chosen, "a fold's Wilson interval")
        rows = tuple((str(t), *row) for t, row in zip(table.index, table.values, strict=True))
        return NotedTable(
            Table(("task", *table.columns), rows),
            (
                f"{modality} decision points, class mean (%); a fold: {LEVEL:.0%} Wilson "
                "interval over its test videos (one garment per class: the spread from "
                f"garment to garment is not in it); all: {LEVEL:.0%} garment bootstrap; "
                f"garments: each class's test garments over the folds{'; ' + few if few else ''}"
            ),
        )

    def videos(self) -> tuple[VideoRow, ...]:
        """Every test video of every fold, one row each, wrong ones first (``video_rows``);
        with two runs, both runs' decisions and which way they flipped."""
        pairs = None if self.pair is None else self._video_pairs
        return video_rows(self.results(), pairs)

    @functools.cached_property
    def _video_pairs(self) -> dict[tuple[str, int], dict[str, PairDecision]]:
        return self.pair.video_pairs()

    def comparison(self) -> Comparison | None:
        """The two runs and their paired summary, or None with one run."""
        return None if self.pair is None else self.pair.state()

    def sequence_rrd(self, sequence: str) -> bytes:
        """The recording of one test sequence (frames, both maps with their regions, the
        points so far, the decision point and its trail, vote curves, info).

        It opens at its last frame, not playing: going from video to video, a user sees
        each one's whole trail and decision at once, and scrubs or plays from there. A
        playing sequence also keeps a GPU-less browser busy drawing frames, so that the next
        click waits for seconds (docs/research/performance.md).

        The last few are kept: opened again under the same labels, one is returned as it
        was made. A label edit, undo or reload gives the session a new version and new
        weight maps, and the recordings are made again from those.
        """
        session = self.session
        db = session.db
        if sequence not in db.index.sequences.index:
            raise UnknownName(f"no sequence {sequence!r} in {db.index.root}")
        with self._lock:
            weight = session.weight  # read once: an edit replaces it whole
            maps = {m.task: m for m in session.shape.maps + weight.maps if m.tests(sequence)}
            if not maps:
                raise UnknownName(f"{sequence} is a test video of no fold with networks")

            def make() -> bytes:
                if self.pair is not None:
                    view = self.pair.sequence_view(sequence)
                else:
                    view = sequence_view_on(db, sequence, maps, session.rules)
                return recording_bytes(sequence, [view], play_state=STILL)

            return self.recent.get(sequence, session.version.number, weight, make)

    def folds_rrd(self) -> bytes:
        """The folds side by side, one tab per task, as the session holds the maps; with
        two runs, one tab per run and task, each run's entities under its root."""
        session = self.session
        with self._lock:
            if self.pair is not None:
                return recording_bytes(FOLDS_RECORDING, self.pair.folds_views(), OVERVIEW_APP_ID)
            views = []
            for task_maps in (session.shape, session.weight):
                if not task_maps.maps:
                    continue
                task = task_maps.maps[0].task
                made = {(m.task, m.fold, m.modality): m for m in task_maps.maps}
                views.append(
                    folds_view(
                        session.db,
                        session.embeddings,
                        task,
                        rules=session.rules,
                        made=made,
                        name=f"{task}: folds",
                        root=f"/{task}",
                        note=self.notes.get(task, ""),
                    )
                )
            return recording_bytes(FOLDS_RECORDING, views, OVERVIEW_APP_ID)
