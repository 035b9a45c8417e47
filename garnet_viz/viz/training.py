"""Watching a network learn: each epoch's map (the validation videos' points and a fixed
sample of training frames, in the class colours, with the sample's confidence contours) on
an ``epoch`` timeline, and the loss step by step and the validation triplet accuracy per
epoch as curves. Scrubbing the epoch timeline shows the clusters pull apart."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from garnet_viz.viz.logging import hide_labels
from garnet_viz.viz.style import annotation_context, class_colours

EPOCH = "epoch"
STEP = "step"
POINT_RADIUS = 0.02


def network_path(task: str, fold: int) -> str:
    """Where one network's training is logged."""
    return f"/training/{task}/fold{fold}"


def training_blueprint(networks: Sequence[tuple[str, int]]) -> rrb.Blueprint:
    """Per network (task, fold): its map above its loss and validation curves."""
    columns = [
        rrb.Vertical(
            rrb.Spatial2DView(origin=f"{network_path(t, k)}/map", name=f"{t} fold {k}: map"),
            rrb.TimeSeriesView(origin=f"{network_path(t, k)}/loss", name=f"{t} fold {k}: loss"),
            rrb.TimeSeriesView(
                origin=f"{network_path(t, k)}/val_triplet_accuracy",
                name=f"{t} fold {k}: validation triplet accuracy",
                axis_y=rrb.ScalarAxis(range=(0.0, 1.0)),
            ),
            row_shares=[4, 1, 1],
        )
        for t, k in networks
    ]
    root = columns[0] if len(columns) == 1 else rrb.Grid(*columns)
    return rrb.Blueprint(root, rrb.TimePanel(timeline=EPOCH, state="expanded"))


def log_epoch(
    rec: rr.RecordingStream,
    path: str,
    classes: tuple[str, ...],
    epoch: int,
    first_step: int,
    *,
    step_losses: Sequence[float],
    val_accuracy: float,
    points: dict[str, tuple[np.ndarray, np.ndarray]],
    contours: dict[str, list[np.ndarray]],
) -> None:
    """One epoch of one network: ``points`` by name ("validation", "training sample") as
    (points, class indices); ``contours`` per class name (may be empty)."""
    if epoch == 1:
        rec.log(f"{path}/map", annotation_context(classes), static=True)
        for name in points:
            hide_labels(rec, f"{path}/map/{name.replace(' ', '_')}")
    steps = np.arange(first_step, first_step + len(step_losses))
    rec.send_columns(
        f"{path}/loss",
        [rr.TimeColumn(STEP, sequence=steps)],
        rr.Scalars.columns(scalars=step_losses),
    )
    rec.set_time(EPOCH, sequence=epoch)
    rec.log(f"{path}/val_triplet_accuracy", rr.Scalars(val_accuracy))
    for name, (xy, labels) in points.items():
        entity = f"{path}/map/{name.replace(' ', '_')}"
        rec.log(
            entity,
            rr.Points2D(
                xy,
                class_ids=labels,
                colors=class_colours(labels),
                radii=POINT_RADIUS * (1.5 if name == "validation" else 1.0),
                show_labels=False,
            ),
        )
    for k, name in enumerate(classes):
        lines = contours.get(name, [])
        entity = f"{path}/map/regions/{name}"
        if lines:
            colours = class_colours([k] * len(lines))
            rec.log(entity, rr.LineStrips2D(lines, colors=colours, show_labels=False))
        else:
            rec.log(entity, rr.Clear(recursive=False))
    rec.reset_time()
