"""The annotation session's recording: the editable task's folds, the read-only task's
folds, and the selected garment's points highlighted on every map."""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from garnet_viz.analysis.evaluation import FoldMap
from garnet_viz.viz import entities
from garnet_viz.viz.blueprints import STILL, blueprint, bounds, folds_layout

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
