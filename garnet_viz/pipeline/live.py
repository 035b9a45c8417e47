"""Continuous perception live: frames decided one by one as they arrive.

The frames come from a source of ``garnet_viz.data.live_frames``: a recorded sequence
replayed at the capture rate as if it came from the camera, PNG frames a capture process
writes into a folder (hidden or ``.tmp`` names, i.e. files still being written, are never
read), or a recorded ROS bag played by its header stamps (``garnet_viz.data.bag_playback``).
Each frame is embedded, its decision point updated, voted and checked for the early stop,
and logged per frame (and, with ``csv``, written as rows: ``live_csv``).
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import rerun as rr

from garnet_viz.analysis.decisions import UNKNOWN, OnlineDecider, decide_video
from garnet_viz.analysis.evaluation import FoldMap
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.data.frames import FrameError, grey_frame, network_frame, read_frame
from garnet_viz.data.live_frames import (  # noqa: F401 (the frame sources, imported from here too)
    LiveFrame,
    as_live_frame,
    frames_in_folder,
    frames_of_sequence,
)
from garnet_viz.data.tasks import task_names
from garnet_viz.model.checkpoints import load_checkpoint
from garnet_viz.model.inference import PointNetwork, cached_onnx, point_network
from garnet_viz.pipeline.database import Database
from garnet_viz.pipeline.evaluation import view_maps
from garnet_viz.pipeline.live_csv import LiveCsv
from garnet_viz.pipeline.live_sources import LiveSource  # noqa: F401 (the commands' import)
from garnet_viz.pipeline.models import Networks, load_embeddings
from garnet_viz.viz import entities
from garnet_viz.viz.blueprints import live_layout
from garnet_viz.viz.logging import TIMELINE, log_map, log_series_styles
from garnet_viz.viz.sinks import Sink, close_sink, serving_line
from garnet_viz.viz.style import class_colours
from garnet_viz.viz.view import View, ViewerSession, open_views, recording


@dataclass
class TaskState:
    """One task's network, map and running decision."""

    map: FoldMap
    network: PointNetwork
    mean: float
    std: float
    size: int
    rules: DecisionRules = DecisionRules()
    window: float = 0.0  # the garment window's share of the frame height (0: whole frame)
    decider: OnlineDecider = field(init=False)

    def __post_init__(self) -> None:
        self.restart()

    def restart(self) -> None:
        """A fresh decision, for a new sequence."""
        self.decider = OnlineDecider(self.map.regions, self.rules)


@dataclass
class LiveStep:
    """What one frame gave for one task."""

    frame: int
    point: np.ndarray
    decision_point: np.ndarray
    vote: int
    shares: np.ndarray
    latency_ms: float


class LivePerceiver:
    """Embed, vote and stop, one frame at a time, for each task."""

    def __init__(self, tasks: dict[str, TaskState]) -> None:
        self.tasks = tasks
        for state in tasks.values():  # warm-up before the first real frame
            for _ in range(3):
                state.network(np.zeros((1, 1, state.size, state.size), np.float32))
        self.reset()

    def reset(self) -> None:
        """Start a new sequence: fresh decisions, frame count and frame size."""
        for state in self.tasks.values():
            state.restart()
        self.frame = 0
        self.frame_shape: tuple[int, ...] | None = None

    def step(self, frame: Path | LiveFrame) -> dict[str, LiveStep]:
        """Read one frame (a file, or a LiveFrame's pixels) and decide it for every task;
        FrameError, naming it, for an unreadable frame or one whose size differs from the
        stream's first frame. The latency counts from the frame's ``due`` time where it
        has one, else from now."""
        started = time.perf_counter()
        if isinstance(frame, LiveFrame) and frame.image is not None:
            started = frame.due if frame.due is not None else started
            raw, name = grey_frame(frame.image, frame.name), frame.name
        else:
            path = frame.path if isinstance(frame, LiveFrame) else frame
            raw, name = read_frame(path), path
        if self.frame_shape is None:
            self.frame_shape = raw.shape
        elif raw.shape != self.frame_shape:
            raise FrameError(
                f"{name}: {raw.shape[1]}x{raw.shape[0]}, the stream is "
                f"{self.frame_shape[1]}x{self.frame_shape[0]}"
            )
        self.frame += 1
        out = {}
        for task, state in self.tasks.items():
            image = network_frame(raw, state.size, state.window)
            x = (image.astype(np.float32) / 255 - state.mean) / state.std
            point = state.network(x[None, None])[0].astype(np.float64)
            dp, vote, shares = state.decider.step(point)
            out[task] = LiveStep(
                self.frame, point, dp, vote, shares, 1000 * (time.perf_counter() - started)
            )
        return out


def log_static(rec: rr.RecordingStream, perceiver: LivePerceiver) -> None:
    """Each task's map and curve styles, once."""
    for task, state in perceiver.tasks.items():
        log_map(rec, entities.task_map(task), state.map)
        log_series_styles(rec, entities.votes(task), state.map.classes)


def live_view(perceiver: LivePerceiver) -> View:
    """The live tab: each task's map (the stream's points arrive frame by frame), vote
    shares and latency."""
    return View("live", live_layout(list(perceiver.tasks)), lambda rec: log_static(rec, perceiver))


def log_step(rec: rr.RecordingStream, perceiver: LivePerceiver, steps: dict[str, LiveStep]):
    """Per-frame ``log`` (not columns): the viewer shows the decision forming."""
    for task, step in steps.items():
        state = perceiver.tasks[task]
        rec.set_time(TIMELINE, sequence=step.frame)
        live = entities.live_points(task)
        rec.log(f"{live}/point", rr.Points2D([step.point], radii=-3.0))
        vote_id = 255 if step.vote == UNKNOWN else step.vote
        rec.log(
            f"{live}/decision_point",
            rr.Points2D(
                [step.decision_point],
                class_ids=[vote_id],
                colors=class_colours([vote_id]),
                radii=-6.0,
            ),
        )
        for k, name in enumerate(state.map.classes):
            rec.log(f"{entities.votes(task)}/{name}", rr.Scalars(step.shares[k]))
        rec.log(entities.latency(task), rr.Scalars(step.latency_ms))


@dataclass
class LiveResult:
    """Each task's (prediction, stop frame) and every decided frame's latency."""

    decisions: dict[str, tuple[int, int | None]]
    latencies_ms: dict[str, list[float]]

    def latency_summary(self) -> str:
        """Median and 99th percentile per task, as the command prints them."""
        return "; ".join(
            f"{task}: median {np.median(v):.1f} ms, p99 {np.percentile(v, 99):.1f} ms over "
            f"{len(v)} frames"
            for task, v in self.latencies_ms.items()
            if v
        )


def _report_stops(perceiver: LivePerceiver, steps: dict[str, LiveStep], report) -> None:
    for task, state in perceiver.tasks.items():
        decider = state.decider
        if decider.settled and decider.stop_frame == steps[task].frame:
            name = state.map.classes[decider.prediction]
            report(
                f"{task}: {name} at frame {decider.stop_frame} "
                f"({steps[task].latency_ms:.1f} ms for that frame)"
            )


def run_live(
    perceiver: LivePerceiver,
    frames: Iterator[Path],
    rec: rr.RecordingStream | None = None,
    *,
    keep_observing: bool = False,
    report=print,
    on_step: Callable[[LiveFrame, dict[str, LiveStep]], None] | None = None,
) -> LiveResult:
    """Decide frames (paths or LiveFrames) as they come, logging each to ``rec`` (whose
    static maps the live view has logged) and handing it to ``on_step``; stops once every
    task is settled unless ``keep_observing``."""
    latencies: dict[str, list[float]] = {task: [] for task in perceiver.tasks}
    origin = time.perf_counter()
    for item in frames:
        frame = as_live_frame(item, origin)
        try:
            steps = perceiver.step(frame)
        except FrameError as err:
            report(f"skipped {err}")
            continue
        if rec is not None:
            log_step(rec, perceiver, steps)
        if on_step is not None:
            on_step(frame, steps)
        for task, step in steps.items():
            latencies[task].append(step.latency_ms)
        _report_stops(perceiver, steps, report)
        if not keep_observing and all(s.decider.settled for s in perceiver.tasks.values()):
            break
    decisions = {
        t: (s.decider.prediction, s.decider.stop_frame) for t, s in perceiver.tasks.items()
    }
    return LiveResult(decisions, latencies)


def live_session(
    db: Database,
    networks: Networks,
    fold: int,
    frames: Iterator,
    *,
    tasks: list[str],
    rules: DecisionRules,
    runtime: str = "onnx",
    sink: Sink | None = None,
    keep_observing: bool = False,
    report=print,
    csv: Path | None = None,
) -> tuple[LivePerceiver, LiveResult]:
    """Decide ``frames`` (a ``LiveSource``'s: a replay, a watched folder or a bag) on the
    maps of ``fold`` of the open database's ``networks``, log each frame through the live
    view at ``sink``, and write its rows to ``csv``."""
    perceiver = build_perceiver(db, networks, tasks, fold, "depth", rules=rules, runtime=runtime)
    rec, table = None, LiveCsv(csv, perceiver) if csv is not None else None
    if sink is not None:  # with --serve, the served viewer is the caller's: serving_while_live
        rec = recording("live")
        open_views(rec, [live_view(perceiver)], sink)
    result = _run_and_keep(
        perceiver, frames, rec, table, keep_observing=keep_observing, report=report
    )
    return perceiver, result


def _run_and_keep(perceiver, frames, rec, table, *, keep_observing: bool, report) -> LiveResult:
    """Decide every frame; stopped (Ctrl-C) or not, a saved stream and table keep the
    frames decided so far."""
    try:
        return run_live(
            perceiver,
            frames,
            rec,
            keep_observing=keep_observing,
            report=report,
            on_step=table.add if table is not None else None,
        )
    finally:
        if rec is not None:
            close_sink(rec)
        if table is not None:
            table.write()


@contextlib.contextmanager
def serving_while_live(sink: Sink | None, report) -> Iterator[None]:
    """With ``--serve``: the served web viewer, started before the first frame (Rerun's
    server keeps every frame sent, so a page opened later shows the run from its start),
    and kept serving after what the block does (the run and its summary) until Ctrl-C or
    SIGTERM; a run that fails or is stopped stops it at once. Without: nothing."""
    if sink is None or sink.mode != "serve":
        yield
        return
    with ViewerSession(sink) as viewer:  # served on, or stopped where the block failed
        report(f"{serving_line(viewer.server)}: the frames as they are decided")
        yield


def build_perceiver(
    db: Database,
    networks: Networks,
    tasks: list[str],
    fold: int,
    modality: str,
    *,
    rules,
    runtime: str = "onnx",
    embeddings: pd.DataFrame | None = None,
) -> LivePerceiver:
    """Each task's map of ``fold`` (from the cached points of ``networks``; ``embeddings``,
    those points already read) and its network on ``runtime``."""
    if embeddings is None:
        embeddings = load_embeddings(db, networks)
    maps = view_maps(db, embeddings, tasks, fold, modality, rules=rules)
    paths = {}
    for path, meta in networks.checkpoints:
        if meta.task in tasks and meta.fold == fold and meta.modality == modality:
            paths[meta.task] = path
    return LivePerceiver({t: task_state(maps[t], paths[t], rules, runtime) for t in tasks})


def task_state(fold: FoldMap, checkpoint: Path, rules, runtime: str = "onnx") -> TaskState:
    """A task's map with its network, prepared for batch-1 inference on ``runtime`` (its
    ONNX export kept beside the checkpoint, in ``onnx/``), and the early-stop ``rules``."""
    model, meta = load_checkpoint(checkpoint)
    graph = (
        cached_onnx(model, checkpoint, checkpoint.parent / "onnx") if runtime == "onnx" else None
    )
    network = point_network(model, runtime, graph=graph)
    return TaskState(
        fold,
        network,
        meta.mean,
        meta.std,
        meta.input_size,
        rules,
        meta.garment_window,
    )


@dataclass
class Agreement:
    """How the live path's decisions compare with the offline ones of the cached points."""

    task: str
    videos: int
    same_decisions: int
    max_point_difference: float
    differing: list[str]


def live_agreement(
    db: Database, networks: Networks, rules, runtime: str = "onnx", folds=(1, 2, 3, 4)
) -> dict[str, Agreement]:
    """Replay every test video of ``folds`` through the live path on ``runtime`` and
    compare each (prediction, stop frame) and point with the offline evaluation of the
    cached float32 embeddings: the check that a faster runtime changes no decision."""
    found: dict[str, list] = {task: [] for task in task_names()}
    embeddings = load_embeddings(db, networks)
    for fold in folds:
        perceiver = build_perceiver(
            db,
            networks,
            list(found),
            fold,
            "depth",
            rules=rules,
            runtime=runtime,
            embeddings=embeddings,
        )
        first = next(iter(perceiver.tasks.values()))
        for sequence in first.map.test.sequence.unique():
            perceiver.reset()
            steps = [perceiver.step(p) for p in db.index.frame_paths(sequence)]
            for task, state in perceiver.tasks.items():
                offline_points = state.map.test_points(sequence)
                offline = decide_video(state.map.regions, offline_points, rules)
                live = np.array([s[task].point for s in steps])
                same = (state.decider.prediction, state.decider.stop_frame) == (
                    offline.prediction,
                    offline.stop_frame,
                )
                found[task].append((sequence, same, float(np.abs(live - offline_points).max())))
    return {
        task: Agreement(
            task,
            len(rows),
            sum(same for _, same, _ in rows),
            max(d for _, _, d in rows),
            [name for name, same, _ in rows if not same],
        )
        for task, rows in found.items()
    }
