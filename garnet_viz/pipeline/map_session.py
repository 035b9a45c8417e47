"""The annotation page on a database of maps (``import-map``): the authors' published shape
maps of every fold, read-only, in the page's viewer; a click on a point names its garment
and video, that video's decision against the regions of all the others, and rings the
garment's points on every fold. The published files hold shapes only, so there are no
weight bins here to edit: the page's edits are refused, saying why.
"""

from __future__ import annotations

import threading
from pathlib import Path

import numpy as np
import pandas as pd

from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.pipeline.map_points import garment_of_selection
from garnet_viz.pipeline.maps import REPORT_FILE, left_out_decisions, open_map_database
from garnet_viz.pipeline.page_state import MapsState, Message, VideoSelection
from garnet_viz.viz import entities

NOTHING_TO_EDIT = (
    "a database of maps holds the authors' published shape points only: there are no "
    "weight bins to edit here (annotate a database of frames with its networks)"
)


class MapSession:
    """A database of maps as the annotation page shows it; thread-safe."""

    def __init__(self, root: str | Path, rules: DecisionRules = DecisionRules()) -> None:
        """Open the maps and decide every video by the regions of all the others."""
        self.root, self.rules = Path(root), rules
        self.maps = open_map_database(root)
        decided = left_out_decisions(self.maps, rules)
        self.folds = [decided[k][0] for k in sorted(decided)]
        self.decided = [decided[k][2] for k in sorted(decided)]
        self.per_video = pd.concat(
            [decided[k][1].assign(fold=k) for k in sorted(decided)], ignore_index=True
        )
        self.videos_at = _videos_at(self.folds)
        self.selected: VideoSelection | None = None
        self.message = Message("info", "click a point on a map to name its video")
        self.log = None  # set by the host: called with (session, what) after a change
        self._lock = threading.Lock()

    def summary(self) -> str:
        """What the page serves, for the console."""
        return f"{self.maps.record['kind']}, read-only"

    def state(self) -> MapsState:
        """The panel's state."""
        with self._lock:
            return self._state()

    def _state(self) -> MapsState:
        path = self.root / REPORT_FILE
        report = pd.read_csv(path) if path.is_file() else None
        return MapsState(
            data=f"REAL: {self.maps.record['kind']}",
            root=str(self.root),
            note=self.maps.record["note"],
            rules=self.rules.describe(),
            folds=tuple(m.fold for m in self.folds),
            report=None if report is None else tuple(report.to_dict("records")),
            selected=self.selected,
            message=self.message,
        )

    def select_from_event(self, event: dict | str) -> MapsState:
        """A viewer event: a click on a point selects its video; others change nothing."""
        import json

        event = json.loads(event) if isinstance(event, str) else event
        picked = garment_of_selection(event, self.videos_at)
        if picked is None:
            return self.state()
        fold, sequence = picked.split("/", 1)
        return self.select_video(sequence, int(fold))

    def select_video(self, sequence: str, fold: int | None = None) -> MapsState:
        """Select one video of a fold (default: the first fold that has it): its garment,
        shape and left-out decision (a garment trains several folds' maps)."""
        with self._lock:
            rows = self.per_video[self.per_video.sequence == sequence]
            if fold is not None:
                rows = rows[rows.fold == fold]
            if rows.empty:
                self.message = Message("error", f"no video {sequence!r} in these maps")
                return self._state()
            row = rows.iloc[0]
            self.selected = VideoSelection(
                sequence=sequence,
                garment=str(row.garment_id),
                fold=int(row.fold),
                truth=str(row.truth),
                prediction=str(row.prediction),
                stop_frame=None if pd.isna(row.stop_frame) else int(row.stop_frame),
            )
            self.message = Message("info", f"selected {sequence}")
            self._emit("selection")
            return self._state()

    def select(self, garment: str | None) -> MapsState:
        """Clear the selection (a page's garment list does not exist here)."""
        with self._lock:
            self.selected = None
            self.message = Message("info", "cleared")
            self._emit("selection")
            return self._state()

    def refuse(self, *_args, **_kwargs) -> MapsState:
        """Any edit: refused, saying why; nothing is written."""
        with self._lock:
            self.message = Message("error", NOTHING_TO_EDIT)
            return self._state()

    set_bin = set_thresholds = undo = revert = show_test_decisions = refuse

    def highlight(self) -> dict[str, np.ndarray]:
        """Per fold map, the selected garment's points there."""
        garment = self.selected.garment if self.selected else None
        out = {}
        for m in self.folds:
            rows = m.train[m.train.garment_id == garment] if garment else m.train[:0]
            out[entities.fold_map(m.fold, m.task)] = rows[["x", "y"]].to_numpy()
        return out

    def _emit(self, what: str) -> None:
        if self.log is not None:
            self.log(self, what)


def _videos_at(folds) -> dict[str, np.ndarray]:
    """Per shown entity, the fold and video (``K/NAME``) of each instance: a training
    point's row's, a decision point's (the fold's videos in name order, as logged)."""
    videos = {}
    for m in folds:
        train = entities.map_train(entities.fold_map(m.fold, m.task))
        videos[train] = (f"{m.fold}/" + m.train.sequence.astype(str)).to_numpy()
        names = [f"{m.fold}/{name}" for name in sorted(m.train.sequence.unique())]
        videos[entities.fold_test_decisions(m.fold, m.task)] = np.array(names)
    return videos


def connect_map_session(session: MapSession, url: str):
    """The maps' recording sent to the viewer server at ``url``, kept open: a selection
    rings the garment's points on every fold."""
    from garnet_viz.viz.annotation import ANNOTATE_APP_ID, log_highlight
    from garnet_viz.viz.blueprints import STILL, blueprint, bounds, folds_layout
    from garnet_viz.viz.recordings import log_fold_grid
    from garnet_viz.viz.view import recording

    rec = recording("annotate", ANNOTATE_APP_ID)
    scales = [bounds(m.train[["x", "y"]].to_numpy()) for m in session.folds]
    layout = folds_layout([m.fold for m in session.folds], "shape", scales, "", "shape: folds")
    rec.connect_grpc(url, default_blueprint=blueprint(layout, play_state=STILL))
    info = (
        f"**{session.maps.record['kind']}** (real data): {session.maps.record['note']}. "
        f"{session.rules.describe()}. Click a point to name its video."
    )
    log_fold_grid(rec, session.folds, session.decided, info)
    rec.flush()

    def log(s: MapSession, what: str) -> None:
        log_highlight(rec, s.highlight())
        rec.flush()

    session.log = log
    return rec
