"""What every benchmark shares: the machine, timed repeats, one figure, CPU share."""

from __future__ import annotations

import os
import platform
import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import rerun as rr
import torch

from garnet_viz import __version__
from garnet_viz.analysis.evaluation import fold_map
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.model.embeddings import cpu_has_bf16
from garnet_viz.pipeline.database import DEFAULT_ROOT


def machine() -> dict:
    """CPU model, cores and versions."""
    model = platform.processor()
    cpuinfo = Path("/proc/cpuinfo")
    if cpuinfo.is_file():
        for line in cpuinfo.read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    return {
        "cpu": model,
        "cores": os.cpu_count(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "cpu_has_bf16": cpu_has_bf16(),
        "torch": torch.__version__,
        "torch_threads": torch.get_num_threads(),
        "rerun": rr.__version__,
        "python": platform.python_version(),
        "garnet_viz": __version__,
    }


def seconds(fn: Callable[[], object], repeats: int) -> list[float]:
    """Wall-clock seconds of each of ``repeats`` calls (their results are dropped)."""
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        samples.append(time.perf_counter() - start)
    return samples


def figure(name: str, unit: str, samples: list[float], **inputs) -> dict:
    """One figure of the document."""
    return {
        "name": name,
        "unit": unit,
        "median": statistics.median(samples),
        "min": min(samples),
        "max": max(samples),
        "repeats": len(samples),
        "inputs": inputs,
    }


def process_cpu_percent(pid: int, seconds: float, children: bool = False) -> float:
    """Share of one core a process (and its threads; with ``children``, its live child
    processes too) used over ``seconds`` (Linux)."""
    pids = [pid, *(_children(pid) if children else [])]

    def ticks() -> int:
        total = 0
        for p in pids:
            fields = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()
            total += int(fields[11]) + int(fields[12])  # utime + stime
        return total

    start, t0 = ticks(), time.perf_counter()
    time.sleep(seconds)
    return 100.0 * (ticks() - start) / os.sysconf("SC_CLK_TCK") / (time.perf_counter() - t0)


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").iterdir():
        text = (task / "children").read_text().split()
        found += [int(c) for c in text]
    return found + [g for c in found for g in _children(c)]


def blobs(n_per_class: int, classes: int = 5, seed: int = 0):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-5, 5, (classes, 2))
    points = np.concatenate([rng.normal(c, 0.6, (n_per_class, 2)) for c in centres])
    return points, np.repeat(np.arange(classes), n_per_class), centres


def small_fold_map(points: np.ndarray, labels: np.ndarray):
    import pandas as pd

    table = pd.DataFrame(
        {
            "sequence": [f"s{i % 7}" for i in range(len(points))],
            "frame": np.arange(len(points)),
            "garment_id": [f"g{k}" for k in labels],
            "fold": 1,
            "task": "shape",
            "modality": "depth",
            "x": points[:, 0],
            "y": points[:, 1],
            "split": np.where(np.arange(len(points)) % 5 == 0, "test", "train"),
        }
    )
    return fold_map(table, ("a", "b", "c"), lambda g: int(g[1]), DecisionRules())


def default_database_checkpoints() -> list[Path]:
    """The cpu checkpoints beside the default database, [] where either is missing
    (``python app.py`` makes both)."""
    if not (DEFAULT_ROOT / "simulation.json").is_file():
        return []
    return sorted(Path("checkpoints").glob("*_cpu_depth.pt"))
