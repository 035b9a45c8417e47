"""The annotation session's recording: the editable task's folds, the read-only task's
folds, and the selected garment's points highlighted on every map; kept open and logged
into again after each change of the session (``log_annotation``)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from garnet_viz.analysis.evaluation import FoldDecisions, FoldMap
from garnet_viz.viz import entities
from garnet_viz.viz.blueprints import STILL, blueprint, bounds, folds_layout
from garnet_viz.viz.recordings import log_fold_grid
from garnet_viz.viz.streams import release_closed_streams, send_blueprint
from garnet_viz.viz.view import recording

ANNOTATE_APP_ID = "garnet_viz_annotate"
HIGHLIGHT_COLOUR = (255, 255, 255)
HIGHLIGHT_RADIUS = -3.5  # screen pixels, around the training points' 1.5
HIGHLIGHT_ORDER = 29.0  # just under points' default 30: each point keeps its class colour


def annotation_blueprint(
    editable: Sequence[FoldMap],
    read_only: Sequence[FoldMap],
    read_only_root: str,
    test_decisions: bool = False,
) -> rrb.Blueprint:
    """The editable task's folds first, the read-only task's in a second tab; the test
    videos' decision points on the maps only with ``test_decisions`` (off, the training
    points a researcher relabels are not hidden under their trails). It opens at the
    last frame, still: the maps are in view whole and the viewer draws them once, not
    every frame of a playback, so a click on a point is answered at once."""
    layouts = [_layout(editable, "", "edit here", test_decisions)]
    if read_only:
        layouts.append(_layout(read_only, read_only_root, "read-only", test_decisions))
    return blueprint(*layouts, play_state=STILL)


def _layout(maps: Sequence[FoldMap], root: str, what: str, test_decisions: bool):
    """Each fold's map on its own scale, as in the folds view: each fold's network has its
    own coordinates, so a shared scale would shrink every map to a corner."""
    scales = [bounds(m.train[["x", "y"]].to_numpy()) for m in maps]
    task, folds = maps[0].task, [m.fold for m in maps]
    name = f"{task}: folds ({what})"
    return folds_layout(folds, task, scales, root, name, test_decisions=test_decisions)


def log_highlight(rec: rr.RecordingStream, points: Mapping[str, np.ndarray]) -> None:
    """Static: per map path, the selected garment's points ringed in white (a larger disc
    drawn under each point); an empty array clears a map's highlight."""
    for map_path, xy in points.items():
        path = entities.map_selected(map_path)
        if len(xy) == 0:
            rec.log(path, rr.Clear(recursive=False), static=True)
            continue
        rec.log(
            path,
            rr.Points2D(
                xy,
                colors=HIGHLIGHT_COLOUR,
                radii=HIGHLIGHT_RADIUS,
                show_labels=False,
                draw_order=HIGHLIGHT_ORDER,
            ),
            static=True,
        )


@dataclass(frozen=True, kw_only=True)
class AnnotationScene:
    """What the annotation recording shows at one moment: the edited task's maps and
    decisions, the read-only task's (under ``read_only_root``), the about text, the
    selected garment's points per map path, and whether test decision points are drawn."""

    edited: Sequence[FoldMap]
    edited_decided: Sequence[FoldDecisions]
    read_only: Sequence[FoldMap]
    read_only_decided: Sequence[FoldDecisions]
    read_only_root: str
    info: str
    highlights: Mapping[str, np.ndarray]
    test_decisions: bool


def scene_blueprint(scene: AnnotationScene) -> rrb.Blueprint:
    """The scene's layout: both tasks' folds, its test decision points as toggled."""
    return annotation_blueprint(
        scene.edited, scene.read_only, scene.read_only_root, scene.test_decisions
    )


READ_ONLY_INFO = "Shape maps, read-only: their labels are the garments' categories."


def log_annotation(rec: rr.RecordingStream, scene: AnnotationScene, what: str) -> None:
    """Log what changed: ``all`` at the start, ``labels`` after an edit (the edited maps,
    decisions and curves again), ``selection`` (the highlight), ``layout`` (the test
    decision points toggled: the layout again); then flush, so the viewer has it when
    this returns."""
    if what == "layout":
        send_blueprint(rec, scene_blueprint(scene))
        release_closed_streams()
        rec.flush()
        return
    if what in ("all", "labels"):
        log_fold_grid(rec, scene.edited, scene.edited_decided, scene.info)
    if what == "all" and scene.read_only:
        root = scene.read_only_root
        log_fold_grid(rec, scene.read_only, scene.read_only_decided, READ_ONLY_INFO, root)
    log_highlight(rec, scene.highlights)
    rec.flush()


def connect_annotation(
    url: str, scene: AnnotationScene, name: str = "annotate"
) -> rr.RecordingStream:
    """A recording of ``scene`` sent to the viewer server at ``url`` and kept open, for
    ``log_annotation`` to log each later change into."""
    rec = recording(name, ANNOTATE_APP_ID)
    rec.connect_grpc(url, default_blueprint=scene_blueprint(scene))
    log_annotation(rec, scene, "all")
    return rec
