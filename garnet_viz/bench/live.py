"""The live path: frame-to-vote latency per runtime, and its agreement with offline."""

from __future__ import annotations

import functools
import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.bench.measure import blobs, default_database_checkpoints, figure, small_fold_map
from garnet_viz.bench.network import shipped_network
from garnet_viz.data.atomic import write_bytes_atomic
from garnet_viz.model.configs import get_config
from garnet_viz.model.inference import export_onnx, point_network
from garnet_viz.model.network import GarNet
from garnet_viz.pipeline.database import DEFAULT_ROOT


def bench_live_latency(
    size: int, threads: int, frames: int, runtime: str = "onnx", interval_s: float = 0.0
) -> dict:
    """Frame read -> vote latency of the live path (a 160x120 PNG, one task, the `cpu`
    config's garment window) on ``runtime``: frames back to back, or one every
    ``interval_s`` as from a camera (the machine idles between frames, and the next one
    finds colder caches)."""
    import cv2

    from garnet_viz.pipeline.live import LivePerceiver, TaskState

    points, labels, _ = blobs(500, classes=3)
    table_map = small_fold_map(points, labels)
    previous = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        model, graph = _live_model(size)
        network = point_network(model, runtime, threads, graph)
        window = get_config("cpu").garment_window  # the crop is part of the live path's cost
        state = TaskState(table_map, network, 0.02, 0.1, size, window=window)
        perceiver = LivePerceiver({"shape": state})
        with tempfile.TemporaryDirectory() as folder:
            png = Path(folder) / "frame.png"
            rng = np.random.default_rng(0)
            frame = (rng.random((120, 160)) * 255).astype(np.uint8)
            write_bytes_atomic(png, cv2.imencode(".png", frame)[1].tobytes())
            for _ in range(5):
                perceiver.step(png)
            latency = []
            for _ in range(frames):
                latency.append(perceiver.step(png)["shape"].latency_ms)
                if interval_s:
                    time.sleep(max(0.0, interval_s - latency[-1] / 1000))
    finally:
        torch.set_num_threads(previous)
    p99 = float(np.percentile(latency, 99))
    paced = f"_every_{round(interval_s * 1000)}ms" if interval_s else ""
    return figure(
        f"live_latency_{size}_{threads}core_{runtime}{paced}_ms",
        "ms",
        latency,
        input_size=size,
        threads=threads,
        runtime=runtime,
        interval_s=interval_s,
        p99=p99,
        frame="160x120 PNG",
        garment_window=window,
    )


@functools.cache
def _live_model(size: int) -> tuple[GarNet, bytes]:
    """One untrained network per input size and its ONNX export, shared by the live
    figures (an export takes seconds, and no figure times it)."""
    torch.manual_seed(0)
    model = shipped_network(size)
    return model, export_onnx(model)


def live_agreement_check() -> dict | None:
    """The live path on ONNX Runtime against the offline float32 decisions, every test
    video of the default database's four folds; None where it has no checkpoints yet."""
    from garnet_viz.pipeline.database import open_database
    from garnet_viz.pipeline.live import live_agreement
    from garnet_viz.pipeline.models import open_networks

    if not default_database_checkpoints():
        return None
    db = open_database(DEFAULT_ROOT)
    networks = open_networks(db, Path("checkpoints"))
    found = live_agreement(db, networks, DecisionRules(), "onnx")
    return {task: vars(a) for task, a in found.items()}
