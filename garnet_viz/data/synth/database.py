"""Write a simulated database in the authors' layout, in parallel, resumable and deterministic.

``depth/`` holds 8-bit masked depth (per-frame min-max, background 0) like the authors', or
16-bit millimetres; ``rgb/`` a grey shaded render of the same frame. ``garments.csv`` gives
grams and materials, ``simulation.json`` the parameters, the word that it is simulated and,
once every capture is written, the digest of the frames' bytes.
"""

from __future__ import annotations

import json
import multiprocessing
import os
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pandas as pd
from tqdm import tqdm

from garnet_viz import __version__
from garnet_viz.data.atomic import write_bytes_atomic, write_text_atomic
from garnet_viz.data.frames import depth_to_uint8
from garnet_viz.data.index import index_database
from garnet_viz.data.labels import DEFAULT_THRESHOLDS, GARMENTS_FILE, bins_from_grams
from garnet_viz.data.layout import PAPER_WEIGHT_BY_SHAPE, SHAPES, frame_file_name
from garnet_viz.data.synth.garments import Garment, make_garments
from garnet_viz.data.synth.gl import describe, running_simulator
from garnet_viz.errors import UsageError

SIMULATION_FILE = "simulation.json"


@dataclass(frozen=True)
class CaptureWritten:
    """One capture whose frames are all on disk, and how far the simulation is."""

    root: Path
    garment: Garment
    video: int
    frames: int
    done: int  # captures written so far, those found from an earlier run included
    total: int
    elapsed_s: float  # since this run started


@dataclass(frozen=True)
class SynthConfig:
    """What to simulate; bad values are refused on construction, before any simulation."""

    garments_per_shape: int = 4
    captures: int = 10
    frames: int = 60
    size: tuple[int, int] = (160, 120)
    seed: int = 0
    bins: str = "grams"
    depth_bits: int = 8

    def __post_init__(self) -> None:
        """Raise ValueError naming the first bad parameter."""
        if self.garments_per_shape < 2:
            raise UsageError(f"garments per shape {self.garments_per_shape}: need at least 2")
        if self.captures < 1 or self.captures > 99:
            raise UsageError(f"captures {self.captures}: expected 1..99 (two-digit video numbers)")
        if self.frames < 1 or self.frames > 9999:
            raise UsageError(f"frames {self.frames}: expected 1..9999")
        width, height = self.size
        if width < 16 or height < 12 or width % 2 or height % 2 or width > 1280 or height > 960:
            raise UsageError(f"size {width}x{height}: expected even sizes from 16x12 to 1280x960")
        if self.bins not in ("grams", "paper"):
            raise UsageError(f"bins {self.bins!r}: expected 'grams' or 'paper'")
        if self.depth_bits not in (8, 16):
            raise UsageError(f"depth bits {self.depth_bits}: expected 8 or 16")


def garments_table(garments: list[Garment], bins: str) -> pd.DataFrame:
    """The ``garments.csv`` rows, weight bins by grams (default thresholds) or the authors'."""
    table = pd.DataFrame([g.row() for g in garments])
    if bins == "paper":
        table["weight_bin"] = table["shape"].map(PAPER_WEIGHT_BY_SHAPE)
    else:
        ids = [g.id for g in garments]
        by_id = bins_from_grams(dict(zip(ids, table.grams, strict=True)), DEFAULT_THRESHOLDS)
        table["weight_bin"] = [by_id[i] for i in ids]
    return table


def _capture_done(root: Path, garment: Garment, video: int, frames: int) -> bool:
    names = [frame_file_name(garment.shape, garment.number, video, f + 1) for f in range(frames)]
    return all((root / m / n).is_file() for m in ("depth", "rgb") for n in names)


def _jobs(root: Path, config: SynthConfig) -> list[tuple[Path, Garment, int, SynthConfig]]:
    garments = make_garments(config.garments_per_shape, config.seed)
    return [(root, g, v, config) for g in garments for v in range(1, config.captures + 1)]


def pending_captures(root: str | Path, config: SynthConfig = SynthConfig()) -> int:
    """How many captures of ``config`` are not yet fully written at ``root``."""
    return sum(
        not _capture_done(Path(root), g, v, config.frames)
        for _, g, v, _ in _jobs(Path(root), config)
    )


def _encode_png(image: np.ndarray) -> bytes:
    ok, buffer = cv2.imencode(".png", image, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:
        raise RuntimeError("PNG encoding failed")
    return buffer.tobytes()


def _run_capture(job: tuple[Path, Garment, int, SynthConfig]) -> tuple[str, int, int]:
    from garnet_viz.data.synth.capture import simulate_capture

    root, garment, video, config = job
    shape_index = SHAPES.index(garment.shape)
    rng = np.random.default_rng([config.seed, shape_index, garment.number, video])
    capture = simulate_capture(garment, rng, config.frames, config.size)
    for f in range(config.frames):
        name = frame_file_name(garment.shape, garment.number, video, f + 1)
        depth = capture.depth[f]
        if config.depth_bits == 16:
            depth_image = np.rint(depth * 1000).astype(np.uint16)
        else:
            depth_image = depth_to_uint8(depth, depth > 0)
        grey = np.rint(capture.grey[f] * 255).astype(np.uint8)
        write_bytes_atomic(root / "depth" / name, _encode_png(depth_image))
        write_bytes_atomic(root / "rgb" / name, _encode_png(grey))
    return garment.id, video, config.frames


def _check_same_parameters(root: Path, parameters: dict) -> None:
    path = root / SIMULATION_FILE
    if path.is_file():
        before = json.loads(path.read_text())["parameters"]
        if before != parameters:
            raise UsageError(
                f"{path} was written with other parameters {before}; "
                f"use a new folder or the same parameters {parameters} to resume"
            )


def _write_record(root: Path, parameters: dict, progress: bool) -> None:
    """``simulation.json``: simulated, the parameters, and which MuJoCo and GL made the
    frames. A resumed database keeps the record of what made its first frames and lists
    what resumed it where that differs (its new frames may not match the old ones)."""
    path, running = root / SIMULATION_FILE, running_simulator()
    before = json.loads(path.read_text()) if path.is_file() else {}
    made_with = before.get("made_with", running)
    resumed = list(before.get("resumed_with", []))
    if running != made_with and running not in resumed:
        resumed.append(running)
        if progress:
            print(
                f"warning: {root} was made with {describe(made_with)}, resumed with "
                f"{describe(running)}: the new captures may differ from the old ones"
            )
    record = {
        "simulated": True,
        "simulator": "MuJoCo flex cloth, garnet_viz " + __version__,
        "parameters": parameters,
        "made_with": made_with,
    }
    if resumed:
        record["resumed_with"] = resumed
    write_text_atomic(path, json.dumps(record, indent=2))


def simulator_mismatch(root: str | Path) -> str | None:
    """A sentence naming the MuJoCo and GL that made a simulated database where they are
    not the ones running here (its frames would not be remade byte for byte); None where
    they are, or where the database is not simulated or predates the record."""
    path = Path(root) / SIMULATION_FILE
    if not path.is_file():
        return None
    record = json.loads(path.read_text())
    made = [record["made_with"], *record.get("resumed_with", [])] if "made_with" in record else []
    running = running_simulator()
    if all(m == running for m in made):
        return None
    return (
        f"{path} was made with {' and '.join(describe(m) for m in made)}; running here: "
        f"{describe(running)} (a database made here would differ)"
    )


def synthesise_database(
    root: str | Path,
    config: SynthConfig = SynthConfig(),
    workers: int | None = None,
    progress: bool = True,
    on_capture: Callable[[CaptureWritten], None] | None = None,
) -> Path:
    """Write (or finish writing) a simulated database at ``root``; returns ``root``.

    Captures whose frames all exist are kept, so an interrupted run resumes; every PNG is
    written under a temporary name and renamed, so none is ever half-written.
    ``on_capture`` is called in this process as each capture is written (a viewer shows
    the database as it is made).
    """
    root = Path(root)
    garments = make_garments(config.garments_per_shape, config.seed)
    jobs = _jobs(root, config)
    cores = os.cpu_count() or 1
    most = min(len(jobs), 4 * cores)
    if workers is not None and not 1 <= workers <= most:
        raise UsageError(
            f"workers {workers}: expected 1..{most} ({len(jobs)} captures, {cores} cores)"
        )
    from garnet_viz.data.synth.capture import SIMULATOR_VERSION

    parameters = {**config.__dict__, "size": list(config.size), "simulator": SIMULATOR_VERSION}
    (root / "depth").mkdir(parents=True, exist_ok=True)
    (root / "rgb").mkdir(exist_ok=True)
    _check_same_parameters(root, parameters)
    _write_record(root, parameters, progress)
    write_text_atomic(
        root / GARMENTS_FILE, garments_table(garments, config.bins).to_csv(index=False)
    )
    todo = [j for j in jobs if not _capture_done(root, j[1], j[2], config.frames)]
    workers = min(workers or cores, max(len(todo), 1))
    bar = tqdm(
        total=len(jobs) * config.frames,
        initial=(len(jobs) - len(todo)) * config.frames,
        unit="frame",
        desc="simulating",
        disable=not progress,
    )
    by_id, start = {g.id: g for g in garments}, time.perf_counter()
    with bar:
        for done, (garment, video, frames) in enumerate(_captures_written(todo, workers), 1):
            bar.update(frames)
            if on_capture is not None:
                elapsed, finished = time.perf_counter() - start, len(jobs) - len(todo) + done
                on_capture(
                    CaptureWritten(
                        root, by_id[garment], video, frames, finished, len(jobs), elapsed
                    )
                )
    _record_digest(root)
    return root


def _record_digest(root: Path) -> None:
    """Add the finished database's digest (of every frame file's bytes) to
    ``simulation.json``: what a copy, or a database made elsewhere, is compared with."""
    path = root / SIMULATION_FILE
    record = json.loads(path.read_text())
    record["database_digest"] = index_database(root).digest
    write_text_atomic(path, json.dumps(record, indent=2))


def _captures_written(todo: list, workers: int):
    """Each capture's (garment id, video, frames) as its frames are written."""
    if workers == 1:
        yield from map(_run_capture, todo)
        return
    with multiprocessing.get_context("spawn").Pool(workers) as pool:
        yield from pool.imap_unordered(_run_capture, todo)


def is_simulated(root: str | Path) -> bool:
    """Whether the database at ``root`` was written by this simulator."""
    path = Path(root) / SIMULATION_FILE
    return path.is_file() and bool(json.loads(path.read_text()).get("simulated"))
