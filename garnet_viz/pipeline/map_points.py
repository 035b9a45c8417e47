"""Which garment or frame a click in the viewer is: a viewer ``selection_change`` event's
entity path and instance, turned into the garment it belongs to or the frame it stands
for, on the maps an annotation session shows.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from garnet_viz.analysis.decisions import decision_points
from garnet_viz.analysis.evaluation import FoldDecisions, FoldMap
from garnet_viz.pipeline.annotation_maps import TaskMaps
from garnet_viz.pipeline.page_state import PointPanel
from garnet_viz.viz import entities


def selected_items(event: dict) -> list[tuple[str, int]]:
    """The (entity path, instance) of each item a ``selection_change`` event selects on
    a shown point, in order; none for any other event."""
    if event.get("type") != "selection_change":
        return []
    found = []
    for item in event.get("items", []):
        if item.get("type") != "entity" or item.get("instance_id") is None:
            continue
        path = "/" + str(item.get("entity_path", "")).lstrip("/")
        found.append((path, int(item["instance_id"])))
    return found


def garment_of_selection(event: dict, garments_at: Mapping[str, np.ndarray]) -> str | None:
    """The garment a viewer ``selection_change`` event points at (its first item on a
    shown point), or None. A test decision point's instance is its video's index in the
    frame (the frame's points are the fold's test videos in name order)."""
    for path, index in selected_items(event):
        garments = garments_at.get(path)
        if garments is not None and 0 <= index < len(garments):
            return str(garments[index])
    return None


@dataclass(frozen=True, kw_only=True)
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


@dataclass(frozen=True)
class Click:
    """Where a click landed: the viewer's recording, the entity path and instance, and
    the time cursor's frame (None where the viewer reported none)."""

    recording: str
    path: str
    instance: int
    time: int | None


def map_point(grids: Sequence[tuple[TaskMaps, str]], click: Click) -> MapPoint | None:
    """The frame the clicked point stands for, or None. A folds grid (``grids``: shown
    maps and their entity root; the Annotate tab's, or the workbench's folds) holds each
    fold's training points (instance = row of ``FoldMap.train``) and its test videos'
    decision points (instance = video in name order, at time ``time``); a sequence's
    recording holds the map of the fold testing it, and the sequence's own point and
    decision point at time ``time`` (frame ``time`` of the sequence)."""
    for shown, root in grids:
        for m, decided in zip(shown.maps, shown.decided, strict=True):
            grid = entities.fold_map(m.fold, m.task, root)
            if click.path == entities.map_train(grid):
                return _train_point(m, click.instance)
            if click.path == entities.fold_test_decisions(m.fold, m.task, root):
                return _grid_decision(m, decided, click.instance, click.time)
    tested = {(m.task, m.fold): m for shown, _ in grids for m in shown.maps}
    for m in tested.values():  # a sequence's recording: each task's map of its fold
        found = _sequence_point(m, click) if m.tests(click.recording) else None
        if found is not None:
            return found
    return None


def _train_point(m: FoldMap, row: int) -> MapPoint | None:
    if not 0 <= row < len(m.train):
        return None
    r = m.train.iloc[row]
    garment, label = str(r.garment_id), int(r.label)
    x, y = float(r.x), float(r.y)
    frame = int(r.frame)
    return MapPoint(
        map=m,
        kind="train",
        sequence=str(r.sequence),
        frame=frame,
        garment=garment,
        label=label,
        x=x,
        y=y,
    )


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
    return MapPoint(
        map=m,
        kind="decision",
        sequence=v.sequence,
        frame=frame,
        garment=v.garment_id,
        label=v.label,
        x=float(x),
        y=float(y),
    )


def _sequence_point(m: FoldMap, click: Click) -> MapPoint | None:
    sequence, time = click.recording, click.time
    if click.path == entities.map_train(entities.task_map(m.task)):
        return _train_point(m, click.instance)
    kinds = {"/points": "test", "/decision_point": "decision"}
    kind = kinds.get(click.path.removeprefix(entities.sequence_points(m.task)))
    points = m.test_points(sequence)
    if kind is None or time is None or not 1 <= time <= len(points) or click.instance != 0:
        return None
    x, y = (points if kind == "test" else decision_points(points))[time - 1]
    frame = int(_test_frames(m, sequence)[time - 1])
    garment = str(m.test.garment_id[m.test.sequence == sequence].iloc[0])
    label = m.test_label(sequence)
    return MapPoint(
        map=m,
        kind=kind,
        sequence=sequence,
        frame=frame,
        garment=garment,
        label=label,
        x=float(x),
        y=float(y),
    )


def point_of_event(
    grids: Sequence[tuple[TaskMaps, str]], event: dict, time: int | None = None
) -> MapPoint | None:
    """The frame a ``selection_change`` event's first map point stands for, or None
    (``time``: the time cursor's frame, for points shown per frame)."""
    recording = str(event.get("recording_id", ""))
    for path, instance in selected_items(event):
        found = map_point(grids, Click(recording, path, instance, time))
        if found is not None:
            return found
    return None


def point_panel(point: MapPoint, weight_bin: str | None) -> PointPanel:
    """The panel of a clicked point: its frame, garment, class, the garment's weight bin
    and the classes whose regions hold it."""
    m = point.map
    inside = m.regions.contains(np.array([[point.x, point.y]]))[0]
    return PointPanel(
        task=m.task,
        fold=m.fold,
        kind=point.kind,
        sequence=point.sequence,
        frame=point.frame,
        garment=point.garment,
        class_name=m.classes[point.label],
        bin=weight_bin,
        x=point.x,
        y=point.y,
        regions=tuple(c for c, held in zip(m.classes, inside, strict=True) if held),
    )
