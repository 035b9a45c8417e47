"""Continuous perception live: frames decided one by one as they arrive.

``replay`` feeds a recorded sequence at the capture rate as if it came from the camera;
``watch`` picks up PNG frames a capture process writes into a folder (hidden or ``.tmp``
names, i.e. files still being written, are never read). Each frame is embedded, its
decision point updated, voted and checked for the early stop, and logged per frame.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import rerun as rr

from garnet_viz.analysis.decisions import (
    MIN_FRAME,
    THRESHOLD,
    UNKNOWN,
    OnlineDecider,
    decide_video,
)
from garnet_viz.analysis.evaluation import FoldMap
from garnet_viz.data.frames import FrameError, read_frame, resize_frame
from garnet_viz.model.checkpoints import load_checkpoint
from garnet_viz.model.inference import PointNetwork, point_network
from garnet_viz.viz.logging import TIMELINE, log_map
from garnet_viz.viz.style import class_colour


@dataclass
class TaskState:
    """One task's network, map and running decision."""

    map: FoldMap
    network: PointNetwork
    mean: float
    std: float
    size: int
    min_frame: int = MIN_FRAME
    threshold: float = THRESHOLD
    decider: OnlineDecider = field(init=False)

    def __post_init__(self) -> None:
        self.restart()

    def restart(self) -> None:
        """A fresh decision, for a new sequence."""
        self.decider = OnlineDecider(self.map.regions, True, self.min_frame, self.threshold)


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

    def step(self, path: Path) -> dict[str, LiveStep]:
        """Read one frame and decide it for every task; FrameError, naming the file, for an
        unreadable frame or one whose size differs from the stream's first frame."""
        started = time.perf_counter()
        raw = read_frame(path)
        if self.frame_shape is None:
            self.frame_shape = raw.shape
        elif raw.shape != self.frame_shape:
            raise FrameError(
                f"{path}: {raw.shape[1]}x{raw.shape[0]}, the stream is "
                f"{self.frame_shape[1]}x{self.frame_shape[0]}"
            )
        self.frame += 1
        out = {}
        for task, state in self.tasks.items():
            image = resize_frame(raw, state.size)
            x = (image.astype(np.float32) / 255 - state.mean) / state.std
            point = state.network(x[None, None])[0].astype(np.float64)
            dp, vote, shares = state.decider.step(point)
            out[task] = LiveStep(
                self.frame, point, dp, vote, shares, 1000 * (time.perf_counter() - started)
            )
        return out


def log_static(rec: rr.RecordingStream, perceiver: LivePerceiver) -> None:
    """Each task's map, once."""
    for task, state in perceiver.tasks.items():
        log_map(rec, f"/{task}/map", state.map)
        for k, name in enumerate(state.map.classes):
            rec.log(
                f"/{task}/votes/{name}",
                rr.SeriesLines(colors=[class_colour(k)], names=[name]),
                static=True,
            )


def log_step(rec: rr.RecordingStream, perceiver: LivePerceiver, steps: dict[str, LiveStep]):
    """Per-frame ``log`` (not columns): the viewer shows the decision forming."""
    for task, step in steps.items():
        state = perceiver.tasks[task]
        rec.set_time(TIMELINE, sequence=step.frame)
        rec.log(f"/{task}/map/live/point", rr.Points2D([step.point], radii=-3.0))
        vote_id = 255 if step.vote == UNKNOWN else step.vote
        rec.log(
            f"/{task}/map/live/decision_point",
            rr.Points2D([step.decision_point], class_ids=[vote_id], radii=-6.0),
        )
        for k, name in enumerate(state.map.classes):
            rec.log(f"/{task}/votes/{name}", rr.Scalars(step.shares[k]))
        rec.log(f"/{task}/latency_ms", rr.Scalars(step.latency_ms))


def frames_of_sequence(paths: list[Path], rate: float) -> Iterator[Path]:
    """The recorded frames, paced at ``rate`` frames per second (0: as fast as possible)."""
    start = time.perf_counter()
    for i, path in enumerate(paths):
        if rate > 0:
            time.sleep(max(0.0, start + i / rate - time.perf_counter()))
        yield path


def frames_in_folder(folder: Path, timeout_s: float, poll_s: float = 0.02) -> Iterator[Path]:
    """New ``*.png`` files in name order as they appear; hidden and temporary names are
    skipped (a writer renames a finished file into place). Stops after ``timeout_s`` with
    no new frame. A missing folder is refused at the call, not at the first frame."""
    if not folder.is_dir():
        raise FileNotFoundError(f"--watch {folder}: no such folder")
    return _poll_folder(folder, timeout_s, poll_s)


def _poll_folder(folder: Path, timeout_s: float, poll_s: float) -> Iterator[Path]:
    seen: set[str] = set()
    last = time.perf_counter()
    while time.perf_counter() - last < timeout_s:
        new = sorted(
            p for p in folder.glob("*.png") if p.name not in seen and not p.name.startswith(".")
        )
        for path in new:
            seen.add(path.name)
            last = time.perf_counter()
            yield path
        time.sleep(poll_s)


def run_live(
    perceiver: LivePerceiver,
    frames: Iterator[Path],
    rec: rr.RecordingStream | None,
    keep_observing: bool = False,
    report=print,
) -> dict[str, tuple[int, int | None]]:
    """Decide frames as they come; returns each task's (prediction, stop frame)."""
    if rec is not None:
        log_static(rec, perceiver)
    for path in frames:
        try:
            steps = perceiver.step(path)
        except FrameError as err:
            report(f"skipped {err}")
            continue
        if rec is not None:
            log_step(rec, perceiver, steps)
        for task, state in perceiver.tasks.items():
            decider = state.decider
            if decider.stop_frame == steps[task].frame:
                name = state.map.classes[decider.prediction]
                report(
                    f"{task}: {name} at frame {decider.stop_frame} "
                    f"({steps[task].latency_ms:.1f} ms for that frame)"
                )
        if not keep_observing and all(s.decider.stop_frame for s in perceiver.tasks.values()):
            break
    return {t: (s.decider.prediction, s.decider.stop_frame) for t, s in perceiver.tasks.items()}


def build_perceiver(
    root,
    checkpoints: Path,
    tasks: list[str],
    fold: int,
    modality: str,
    rules,
    db=None,
    runtime: str = "onnx",
) -> LivePerceiver:
    """Each task's map of ``fold`` (from the cached embeddings) and its network on
    ``runtime``; ``db``, the database already opened, saves indexing it again."""
    from garnet_viz.workflow import (
        load_embeddings,
        open_database,
        usable_checkpoint_metas,
        view_maps,
    )

    db = db or open_database(root)
    embeddings = load_embeddings(root, checkpoints, db)
    maps = view_maps(db, embeddings, tasks, fold, modality, rules)
    paths = {}
    for path, meta in usable_checkpoint_metas(db, checkpoints):
        if meta["task"] in tasks and meta["fold"] == fold and meta["modality"] == modality:
            paths[meta["task"]] = path
    return LivePerceiver({t: task_state(maps[t], paths[t], rules, runtime) for t in tasks})


def task_state(fold: FoldMap, checkpoint: Path, rules, runtime: str = "onnx") -> TaskState:
    """A task's map with its network, prepared for batch-1 inference on ``runtime``, and
    the early-stop ``rules``."""
    model, meta = load_checkpoint(checkpoint)
    network = point_network(model, runtime)
    return TaskState(
        fold,
        network,
        meta["mean"],
        meta["std"],
        meta["input_size"],
        rules.min_frame,
        rules.threshold,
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
    root, checkpoints: Path, rules, runtime: str = "onnx", folds=(1, 2, 3, 4)
) -> dict[str, Agreement]:
    """Replay every test video of ``folds`` through the live path on ``runtime`` and
    compare each (prediction, stop frame) and point with the offline evaluation of the
    cached float32 embeddings: the check that a faster runtime changes no decision."""
    from garnet_viz.workflow import open_database

    db = open_database(root)
    found: dict[str, list] = {"shape": [], "weight": []}
    for fold in folds:
        perceiver = build_perceiver(
            root, checkpoints, list(found), fold, "depth", rules, db, runtime
        )
        for sequence in perceiver.tasks["shape"].map.test.sequence.unique():
            perceiver.reset()
            steps = [perceiver.step(p) for p in db.index.frame_paths(sequence)]
            for task, state in perceiver.tasks.items():
                offline_points = state.map.test_points(sequence)
                offline = decide_video(
                    state.map.regions, offline_points, True, rules.min_frame, rules.threshold
                )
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
