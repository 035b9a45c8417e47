"""Recorded bags: ``import-bag``'s frames a second, and ``live --bag``'s latency from a
message's due time to its vote."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import torch

from garnet_viz.bench.live import _live_model
from garnet_viz.bench.measure import blobs, figure, small_fold_map
from garnet_viz.data.bag_import import BagImport, import_bags
from garnet_viz.data.bag_options import BagOptions
from garnet_viz.data.bag_playback import play_bag
from garnet_viz.data.bag_writer import write_bag
from garnet_viz.model.configs import get_config
from garnet_viz.model.inference import point_network

START_NS = 1_700_000_000 * 1_000_000_000


def camera_frames(count: int, size=(640, 480), seed: int = 0):
    """A depth camera's frames: a table plane 700-900 mm away with 2 mm of noise and a
    garment-sized blob nearer, uint16 mm; its colour frames as bgr8 with noise."""
    rng = np.random.default_rng(seed)
    width, height = size
    yy, xx = np.mgrid[0:height, 0:width]
    plane = 700 + 200 * yy / height
    depth, colour = [], []
    for k in range(count):
        blob = (xx - width * (0.3 + 0.004 * k)) ** 2 + (yy - height / 2) ** 2 < (height / 5) ** 2
        frame = plane + rng.normal(0, 2, (height, width))
        frame[blob] -= 120
        depth.append(np.clip(frame, 0, 65535).astype(np.uint16))
        base = np.stack([xx % 256, yy % 256, (xx + yy) % 256], axis=2)
        colour.append((base + rng.integers(0, 8, base.shape)).astype(np.uint8))
    return depth, colour


def _grasp(folder: Path, storage: str, compressed: bool, count: int, size) -> Path:
    depth, colour = camera_frames(count, size)
    stamps = [START_NS + k * 100_000_000 for k in range(count)]
    name = "grasp.bag" if storage == "ros1" else "grasp"
    return write_bag(
        folder / name,
        list(zip(stamps, depth, strict=True)),
        [(s + 3_000_000, c) for s, c in zip(stamps, colour, strict=True)],
        storage=storage,
        compressed=compressed,
    )


def bench_bag_import(repeats: int, frames: int = 60, size=(640, 480)) -> list[dict]:
    """``import-bag`` of one recorded grasp of ``frames`` 640x480 16UC1 depth frames with
    bgr8 colour at 10 Hz, as a ROS 1 bag (uncompressed) and as a zstd-compressed MCAP:
    frames written a second (depth mm16 and grey PNGs, two writer threads), each repeat
    into a new root; the bag read once before, so from the page cache (target: 100
    frames a second on 2 cores, uncompressed)."""
    out = []
    for storage, compressed, label in (("ros1", False, "ros1"), ("mcap", True, "mcap_zstd")):
        with tempfile.TemporaryDirectory() as folder:
            bag = _grasp(Path(folder), storage, compressed, frames, size)
            rates = []
            for k in range(repeats + 1):  # the first run warms the page cache and imports
                started = time.perf_counter()
                import_bags([BagImport((bag,), "jeans_1_video_01")], Path(folder) / f"db{k}",
                            BagOptions(frames=frames), report=lambda _: None)  # fmt: skip
                rates.append(frames / (time.perf_counter() - started))
            out.append(
                figure(
                    f"bag_import_frames_per_s_{label}",
                    "frames/s",
                    rates[1:],
                    frames=frames,
                    size=f"{size[0]}x{size[1]}",
                    storage=label,
                    depth_format="mm16",
                    writer_threads=2,
                    target=100 if label == "ros1" else None,
                )
            )
    return out


def bench_live_bag_latency(frames: int, interval_s: float = 0.1, size: int = 64) -> dict:
    """``live --bag``'s latency from a message's due time (its header stamp, paced in
    real time at ``1 / interval_s`` Hz) to its vote: the decoding, the mm16 frame's
    normalisation and the network at ``size`` on one core, one task, the ``cpu`` config's
    garment window, on 160x120 16UC1 frames, the live PNG figure's frame size."""
    from garnet_viz.pipeline.live import LivePerceiver, TaskState

    points, labels, _ = blobs(500, classes=3)
    previous = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        model, graph = _live_model(size)
        window = get_config("cpu").garment_window
        state = TaskState(small_fold_map(points, labels), point_network(model, "onnx", 1, graph),
                          0.02, 0.1, size, window=window)  # fmt: skip
        perceiver = LivePerceiver({"shape": state})
        with tempfile.TemporaryDirectory() as folder:
            depth, _ = camera_frames(frames + 5, (160, 120))
            stamps = [START_NS + round(k * interval_s * 1e9) for k in range(frames + 5)]
            bag = write_bag(Path(folder) / "live.bag", list(zip(stamps, depth, strict=True)))
            options = BagOptions(rgb_topic=None, rate=1 / interval_s, frames=frames + 5)
            latency = [perceiver.step(f)["shape"].latency_ms for f in play_bag([bag], options)]
    finally:
        torch.set_num_threads(previous)
    latency = latency[5:]  # as the live figure, past five frames of warm-up
    return figure(
        f"live_bag_latency_{size}_1core_onnx_every_{round(interval_s * 1000)}ms_ms",
        "ms",
        latency,
        input_size=size,
        threads=1,
        runtime="onnx",
        interval_s=interval_s,
        p99=float(np.percentile(latency, 99)),
        frame="160x120 16UC1 in a ROS 1 bag, mm16",
        garment_window=window,
    )
