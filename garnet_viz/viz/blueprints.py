"""Default layouts: everything visible at once, one time cursor driving every view."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun.blueprint as rrb

from garnet_viz.viz import entities
from garnet_viz.viz.logging import TIMELINE

# Show every frame's point up to the cursor: a cumulative scatter.
UP_TO_CURSOR = rrb.VisibleTimeRange(
    TIMELINE, start=rrb.TimeRangeBoundary.infinite(), end=rrb.TimeRangeBoundary.cursor_relative()
)


STILL = "following"  # a recording opens at its last frame and stays there (see blueprint)


def bounds(points: np.ndarray, pad: float = 0.1) -> rrb.VisualBounds2D:
    """A shared 2-D scale around these points."""
    low, high = points.min(0), points.max(0)
    margin = (high - low) * pad + 1e-6
    return rrb.VisualBounds2D(
        x_range=(low[0] - margin[0], high[0] + margin[0]),
        y_range=(low[1] - margin[1], high[1] + margin[1]),
    )


def map_view(
    origin: str,
    name: str,
    view_bounds: rrb.VisualBounds2D | None = None,
    hidden: Sequence[str] = (),
):
    """The similarity map of one task: training points, contours, the sequence so far;
    less the entities ``hidden``."""
    contents = ["+ $origin/**", *(f"- {path}" for path in hidden)]
    return rrb.Spatial2DView(
        origin=origin,
        name=name,
        visual_bounds=view_bounds,
        time_ranges=[UP_TO_CURSOR],
        contents=contents,
    )


def sequence_layout(
    tasks: Sequence[str],
    has_rgb: bool,
    *,
    root: str = "",
    title: str = "",
    frames: bool = True,
) -> rrb.Horizontal:
    """Frames and info on the left; per task a map above its vote curves. ``root``: the
    entities' prefix (the frames stay unprefixed); ``title`` begins every view's name (a
    run's description, where two runs share a recording); ``frames=False`` leaves the
    frames out (the other run's layout shows them)."""
    named = (lambda name: f"{title}: {name}") if title else (lambda name: name)
    shown = [rrb.Spatial2DView(origin=entities.CAMERA_DEPTH, name="depth")] if frames else []
    if frames and has_rgb:
        shown.append(rrb.Spatial2DView(origin=entities.CAMERA_RGB, name="rgb (grey)"))
    left = rrb.Vertical(
        *shown,
        rrb.TextDocumentView(origin=entities.sequence_info(root), name=named("sequence")),
        row_shares=[2] * len(shown) + [2],
    )
    columns = [_task_column(task, root, named) for task in tasks]
    return rrb.Horizontal(
        left, *columns, column_shares=[2] + [3] * len(tasks), name=title or "sequence"
    )


def _task_column(task: str, root: str, named) -> rrb.Vertical:
    return rrb.Vertical(
        map_view(entities.task_map(task, root), named(f"{task} similarity map")),
        share_view(entities.votes(task, root), named(f"{task} vote shares")),
        rrb.TextLogView(
            origin=entities.leading_class(task, root), name=named(f"{task} leading class")
        ),
        row_shares=[4, 2, 1],
    )


def side_by_side(*layouts, name: str) -> rrb.Horizontal:
    """Layouts in one row, sharing the recording's time line (two runs of one sequence)."""
    return rrb.Horizontal(*layouts, name=name)


def share_view(origin: str, name: str) -> rrb.TimeSeriesView:
    """Shares between 0 and 1 over the frames; the legend in the right bottom corner, away
    from the first frames, where the decision forms."""
    return rrb.TimeSeriesView(
        origin=origin,
        name=name,
        axis_y=rrb.ScalarAxis(range=(0.0, 1.0)),
        plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.RightBottom),
    )


def live_layout(tasks: Sequence[str]) -> rrb.Horizontal:
    """Per task, the map with the live point above its vote shares and frame latency."""
    columns = [
        rrb.Vertical(
            map_view(entities.task_map(task), f"{task} similarity map (live)"),
            share_view(entities.votes(task), f"{task} vote shares"),
            rrb.TimeSeriesView(origin=entities.latency(task), name=f"{task} latency (ms)"),
            row_shares=[4, 2, 1],
        )
        for task in tasks
    ]
    return rrb.Horizontal(*columns, name="live")


def folds_layout(
    folds: Sequence[int],
    task: str,
    view_bounds: rrb.VisualBounds2D | Sequence[rrb.VisualBounds2D],
    root: str = "",
    name: str | None = None,
    *,
    test_decisions: bool = True,
):
    """One column per fold: its map above its per-class accuracy curves; ``view_bounds``
    one scale shared by every map, or one per fold. ``test_decisions=False`` leaves the
    test videos' decision points off the maps (drawn up to the cursor they make thick
    trails over the training points)."""
    each = view_bounds if isinstance(view_bounds, Sequence) else [view_bounds] * len(folds)
    columns = [
        rrb.Vertical(
            map_view(
                entities.fold_map(k, task, root),
                f"fold {k} {task} map",
                scale,
                () if test_decisions else [entities.fold_test_decisions(k, task, root)],
            ),
            share_view(entities.fold_correct(k, task, root), f"fold {k} correct votes"),
            row_shares=[3, 2],
        )
        for k, scale in zip(folds, each, strict=True)
    ]
    return rrb.Vertical(
        rrb.Horizontal(*columns),
        rrb.TextDocumentView(origin=entities.folds_info(root), name="about"),
        row_shares=[8, 1],
        name=name or f"{task}: folds side by side",
    )


def index_layout() -> rrb.TextDocumentView:
    """The per-video table of the overview recording."""
    return rrb.TextDocumentView(origin=entities.VIDEO_INDEX, name="test videos")


def blueprint(*layouts, play_state: str | None = None) -> rrb.Blueprint:
    """Layouts as tabs (or one layout), with the time panel on the 10 Hz frame timeline.

    ``play_state``: the viewer's default when None (a file plays from its first frame);
    ``"following"`` opens a recording at its last frame, still, so a whole sequence is in
    view at once and the viewer draws it once instead of every frame of a playback.
    """
    root = layouts[0] if len(layouts) == 1 else rrb.Tabs(*layouts)
    played = {} if play_state is None else {"play_state": play_state}
    return rrb.Blueprint(
        root,
        rrb.TimePanel(timeline=TIMELINE, fps=10.0, state="collapsed", **played),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )
