"""The workbench: the annotation session plus every test video of every fold, each
sequence's recording made on demand from the cached points, and the folds' recording.

The page asks for one sequence at a time and the viewer closes the one before, so the
browser holds one sequence however many a user visits; nothing is logged ahead.
"""

from __future__ import annotations

import functools
import threading

import pandas as pd

from garnet_viz.analysis.evaluation import evaluate_maps
from garnet_viz.data.tasks import task_names
from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.evaluation import map_notes, usable_checkpoint_metas
from garnet_viz.pipeline.views import folds_view, sequence_view_on, video_index
from garnet_viz.viz.blueprints import STILL, blueprint
from garnet_viz.viz.view import APP_ID, OVERVIEW_APP_ID, View, recording

FOLDS_RECORDING = "folds"


def recording_bytes(
    name: str, views: list[View], application: str = APP_ID, play_state: str | None = None
) -> bytes:
    """Views logged into one recording (tabs when several), as the bytes of an .rrd file
    that a viewer opens from a URL; ``play_state`` as ``blueprint`` takes it."""
    rec = recording(name, application)
    storage = rec.memory_recording()
    layout = blueprint(*(v.layout for v in views), play_state=play_state)
    rec.send_blueprint(layout, make_active=True, make_default=True)
    for view in views:
        view.log(rec)
    rec.flush()
    data = storage.drain_as_bytes()
    rec.disconnect()
    return data


class Workbench:
    """What the workbench page lists and opens, over one annotation session."""

    def __init__(self, session: AnnotationSession, checkpoints) -> None:
        self.session = session
        self.notes = map_notes(usable_checkpoint_metas(session.db, checkpoints))
        self._lock = threading.Lock()

    @functools.cached_property
    def shape_results(self) -> pd.DataFrame:
        """The shape decisions of every test video (the shape maps never change here)."""
        shape = self.session.shape.maps
        return evaluate_maps({(m.task, m.fold, m.modality): m for m in shape}, self.session.rules)

    def videos(self) -> list[dict]:
        """Every test video of every fold, one row each: per task truth, prediction, stop
        frame and winning share (decision points), wrong ones first."""
        results = pd.concat([self.shape_results, self.session.per_video], ignore_index=True)
        tasks = [t for t in task_names() if t in set(results.task)]
        rows = []
        for r in video_index(results, tasks).to_dict("records"):  # wrong ones first
            row = {"sequence": r["sequence"], "fold": int(r["fold"]), "wrong": bool(r["wrong"])}
            for t in tasks:
                stop, share = r[f"{t} stop"], r[f"{t} share"]
                row[t] = {
                    "truth": r[f"{t} truth"],
                    "prediction": r[f"{t} predicted"],
                    "correct": r[f"{t} predicted"] == r[f"{t} truth"],
                    "stop_frame": None if pd.isna(stop) else int(stop),
                    "share": None if pd.isna(share) else float(share),
                }
            rows.append(row)
        return rows

    def sequence_rrd(self, sequence: str) -> bytes:
        """The recording of one test sequence (frames, both maps with their regions, the
        points so far, the decision point and its trail, vote curves, info).

        It opens at its last frame, not playing: going from video to video, a user sees
        each one's whole trail and decision at once, and scrubs or plays from there. A
        playing sequence also kept a GPU-less browser busy drawing frames, so that the next
        click waited for seconds (docs/research/performance.md, 2026-12-19).
        """
        db = self.session.db
        if sequence not in db.index.sequences.index:
            raise KeyError(f"no sequence {sequence!r} in {db.index.root}")
        with self._lock:
            maps = {
                m.task: m
                for m in self.session.shape.maps + self.session.weight.maps
                if m.tests(sequence)
            }
            if not maps:
                raise KeyError(f"{sequence} is a test video of no fold with networks")
            view = sequence_view_on(db, sequence, maps, self.session.rules)
            return recording_bytes(sequence, [view], play_state=STILL)

    def folds_rrd(self) -> bytes:
        """The folds side by side, one tab per task, as the session holds the maps."""
        session = self.session
        with self._lock:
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
