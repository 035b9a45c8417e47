"""The Annotate panel's state (``page_state.AnnotationState``) built from a session's parts:
the label versions, the garments with their bins and flags, the edited maps' accuracy
and hints, the selected garment with a few of its depth frames.
"""

from __future__ import annotations

import base64
from dataclasses import dataclass

import cv2
import numpy as np
import pandas as pd

from garnet_viz.analysis.label_quality import (
    bin_coverage,
    coverage_warnings,
    shape_only_triplet_accuracy,
)
from garnet_viz.analysis.report import interval_cells, interval_note
from garnet_viz.data.frames import load_frames
from garnet_viz.data.labels import describe_bins
from garnet_viz.data.tasks import Task
from garnet_viz.pipeline.annotation_maps import EditedMaps
from garnet_viz.pipeline.database import Database, data_kind
from garnet_viz.pipeline.label_edits import LabelEdits
from garnet_viz.pipeline.page_state import (
    AnnotationState,
    GarmentRow,
    HeldOut,
    Message,
    SelectedGarment,
    Suggestion,
    Table,
)

THUMBNAILS = 4  # frames of the selected garment shown in the panel
HELD_OUT = tuple(f for f in HeldOut.__dataclass_fields__)


@dataclass(frozen=True)
class Shown:
    """What the panel shows besides the labels and maps: the selected garment, the last
    action's message and change line, how long the last re-logging took, and whether the
    test decision points are drawn."""

    selected: str | None
    message: Message
    change: str
    relog_seconds: float | None
    test_decisions: bool


def panel_state(
    db: Database, task: Task, edits: LabelEdits, edited: EditedMaps, shown: Shown
) -> AnnotationState:
    """The panel's state for the current labels and maps."""
    labels = edits.labels
    return AnnotationState(
        data=data_kind(db.index.root),
        root=str(db.index.root),
        task=task.name,
        bins=tuple(task.classes),
        version=edits.entry(edits.version),
        versions=edits.entries(),
        thresholds=tuple(labels.thresholds) if labels.thresholds else None,
        bins_from=describe_bins(labels),
        garments=tuple(
            GarmentRow(g, labels.grams.get(g), labels.weight[g], g in edited.flagged)
            for g in sorted(labels.weight)
        ),
        suggestions=tuple(
            Suggestion(str(r.garment), held_out(r)) for r in edited.doubtful.itertuples()
        ),
        coverage=tuple(
            coverage_warnings(bin_coverage(labels.weight, task.classes, folds=db.folds))
        ),
        shape_alone=_shape_alone(labels.weight, task, db),
        selected=_selected(db, edits, edited, shown.selected),
        accuracy=table(interval_cells(edited.accuracy)),
        accuracy_note=interval_note(edited.accuracy, task.name, paper=False),
        change=shown.change,
        message=shown.message,
        relog_seconds=shown.relog_seconds,
        folds=tuple(m.fold for m in edited.shown.maps),
        test_decisions=shown.test_decisions,
    )


def held_out(row) -> HeldOut:  # noqa: ANN001 (a row of relabel_suggestions' table)
    """A garment's held-out votes from its row of ``relabel_suggestions``."""
    return HeldOut(**{f: getattr(row, f) for f in HELD_OUT})


def _shape_alone(weight, task: Task, db: Database) -> tuple[float | None, ...]:
    accuracy = shape_only_triplet_accuracy(weight, task.classes, folds=db.folds)
    return tuple(None if np.isnan(v) else round(v, 3) for v in accuracy.values())


def _selected(
    db: Database, edits: LabelEdits, edited: EditedMaps, garment: str | None
) -> SelectedGarment | None:
    if garment is None:
        return None
    labels = edits.labels
    rows = edited.suggestions[edited.suggestions.garment == garment]
    votes = held_out(next(rows.itertuples())) if len(rows) else None
    return SelectedGarment(
        garment=garment,
        grams=labels.grams.get(garment),
        bin=labels.weight[garment],
        held_out=votes,
        flagged=garment in edited.flagged,
        frames=thumbnails(db, garment),
    )


def thumbnails(db: Database, garment: str) -> tuple[str, ...]:
    """A few depth frames of the garment's first video, as PNG data URLs."""
    index = db.index
    sequences = index.sequences[index.sequences.garment_id == garment]
    if sequences.empty:
        return ()
    row = sequences.iloc[0]
    try:
        paths = index.frame_paths(sequences.index[0])
    except KeyError:  # no depth frames
        return ()
    picked = [paths[i] for i in np.linspace(0, len(paths) - 1, THUMBNAILS).round().astype(int)]
    images = load_frames(picked, (int(row.width), int(row.height)))
    urls = []
    for image in images:
        coloured = cv2.applyColorMap(image, cv2.COLORMAP_TURBO)
        coloured[image == 0] = 0
        ok, png = cv2.imencode(".png", coloured)
        urls.append("data:image/png;base64," + base64.b64encode(png.tobytes()).decode())
    return tuple(urls)


def table(cells: pd.DataFrame) -> Table:
    """A table for the page: its cells as text (``68.0 (54.2-79.2)``) or numbers."""
    return Table(
        columns=("class", *map(str, cells.columns)),
        rows=tuple((str(i), *(_cell(v) for v in row)) for i, row in cells.iterrows()),
    )


def _cell(value) -> str | float | None:  # noqa: ANN001 (a table's cell)
    if isinstance(value, str):
        return value
    return None if pd.isna(value) else float(value)
