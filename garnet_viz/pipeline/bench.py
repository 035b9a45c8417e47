"""``garnet-viz bench``: the project's speed figures, measured in one run, written as JSON.

Each figure records its unit, median, min, max, repeats and input sizes; the document
records the machine and versions. Timings belong here, never in unit tests.
"""

from __future__ import annotations

import datetime
import functools
import json
import os
import platform
import statistics
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np
import rerun as rr
import torch

from garnet_viz import __version__
from garnet_viz.analysis.decisions import OnlineDecider, decide_video
from garnet_viz.analysis.evaluation import decide_fold, fold_map
from garnet_viz.analysis.regions import confidence_regions
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.data.synth.database import SynthConfig, synthesise_database
from garnet_viz.model.configs import PRECISIONS, get_config
from garnet_viz.model.embeddings import cpu_has_bf16
from garnet_viz.model.inference import export_onnx, inference_model, point_network
from garnet_viz.model.network import GarNet
from garnet_viz.model.triplets import batch_all_loss, triplet_loss
from garnet_viz.pipeline.database import DEFAULT_ROOT
from garnet_viz.viz.recordings import log_fold_grid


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


def _blobs(n_per_class: int, classes: int = 5, seed: int = 0):
    rng = np.random.default_rng(seed)
    centres = rng.uniform(-5, 5, (classes, 2))
    points = np.concatenate([rng.normal(c, 0.6, (n_per_class, 2)) for c in centres])
    return points, np.repeat(np.arange(classes), n_per_class), centres


def bench_synth(quick: bool) -> dict:
    config = SynthConfig(2, 1, 6, (32, 24)) if quick else SynthConfig(2, 2, 60, (160, 120))
    frames = 5 * config.garments_per_shape * config.captures * config.frames

    def run() -> None:
        with tempfile.TemporaryDirectory() as folder:
            synthesise_database(folder, config, workers=None, progress=False)

    rates = [frames / s for s in seconds(run, 1)]
    return figure(
        "synth_frames_per_s",
        "frames/s",
        rates,
        frames=frames,
        size=list(config.size),
        workers=os.cpu_count(),
    )


@torch.inference_mode()
def bench_inference(size: int, batch: int, repeats: int) -> list[dict]:
    model = inference_model(GarNet(size), batch)
    x = torch.rand(batch, 1, size, size)
    one = x[:1]
    model(x)  # warm-up
    batch_rate = [batch / s for s in seconds(lambda: model(x), repeats)]
    single = [1000 * s for s in seconds(lambda: model(one), repeats * 5)]
    return [
        figure(
            f"inference_{size}_batch_frames_per_s",
            "frames/s",
            batch_rate,
            input_size=size,
            batch=batch,
        ),
        figure(f"inference_{size}_single_frame_ms", "ms", single, input_size=size),
    ]


def bench_embedding_precision(size: int, frames: int, repeats: int) -> list[dict]:
    """Embedding ``frames`` uint8 frames (``embed_frames``, batch 256) in fp32 (TorchScript)
    and in bf16 (autocast, channels-last), measured back to back in one run."""
    from garnet_viz.model.embeddings import embed_frames

    model = _shipped_network(size)
    images = np.random.default_rng(0).integers(0, 256, (frames, size, size), dtype=np.uint8)
    out = []
    for precision in PRECISIONS:
        embed_frames(model, images[:256], 0.1, 0.2, precision=precision)  # warm-up
        samples = seconds(
            lambda p=precision: embed_frames(model, images, 0.1, 0.2, precision=p), repeats
        )
        out.append(
            figure(
                f"embed_{frames}_frames_{size}_{precision}_s",
                "s",
                samples,
                input_size=size,
                frames=frames,
            )
        )
    return out


def precision_agreement_check() -> dict | None:
    """bf16 against fp32 decisions on every test video of the default database's folds;
    None where it has no checkpoints yet."""
    from garnet_viz.pipeline.evaluation import precision_agreement

    if not _default_database_checkpoints():
        return None
    table = precision_agreement(DEFAULT_ROOT, Path("checkpoints"))
    return {task: row.to_dict() for task, row in table.iterrows()}


def bench_training(config_name: str, steps: int, batch: int | None = None) -> dict:
    config = get_config(config_name)
    model = GarNet(config.input_size)
    optimiser = torch.optim.Adam(model.parameters(), config.lr)
    images = (batch or config.batch) * (5 if config.mining == "batch-all" else 3)
    x = torch.rand(images, 1, config.input_size, config.input_size)
    labels = torch.arange(images) % 5

    def step() -> None:
        points = model(x)
        if config.mining == "batch-all":
            loss, _ = batch_all_loss(points, labels)
        else:
            loss = triplet_loss(*points.chunk(3))
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()

    step()  # warm-up (oneDNN picks its kernels on the first call)
    rates = [images / s for s in seconds(step, steps)]
    return figure(
        f"training_{config_name}_frames_per_s",
        "frames/s",
        rates,
        input_size=config.input_size,
        images_per_step=images,
    )


def bench_analysis(repeats: int) -> list[dict]:
    points, labels, centres = _blobs(1800)
    classes = tuple("abcde")
    build = seconds(lambda: confidence_regions(points, labels, classes, "exact"), repeats)
    regions = confidence_regions(points, labels, classes, "exact")
    rng = np.random.default_rng(1)
    videos = [rng.normal(centres[k % 5], 0.8, (60, 2)) for k in range(50)]
    decide = seconds(lambda: [decide_video(regions, v) for v in videos], repeats)
    decider = OnlineDecider(regions)
    step = [1e6 * s for s in seconds(lambda: decider.step(videos[0][0]), repeats * 200)]
    return [
        figure(
            "regions_contours_one_fold_s", "s", build, points=len(points), classes=5, mode="exact"
        ),
        figure("decisions_50_videos_s", "s", decide, videos=50, frames=60),
        figure("online_step_us", "us", step, classes=5),
    ]


def bench_log_fold(repeats: int) -> dict:
    import pandas as pd

    points, labels, _ = _blobs(1800)
    rows = []
    for i, (p, k) in enumerate(zip(points, labels, strict=True)):
        split = "test" if i % 3 == 0 else "train"
        rows.append((f"s{k}_{(i // 3) % 10}", i, f"g{k}", 1, "shape", "depth", *p, split, k))
    table = pd.DataFrame(
        rows,
        columns=[
            "sequence",
            "frame",
            "garment_id",
            "fold",
            "task",
            "modality",
            "x",
            "y",
            "split",
            "label",
        ],
    )
    fold = fold_map(table, tuple("abcde"), lambda g: int(g[1]), DecisionRules())

    def run() -> None:
        with tempfile.TemporaryDirectory() as folder:
            rec = rr.RecordingStream("garnet_viz_bench")
            rec.save(Path(folder) / "fold.rrd")
            log_fold_grid(rec, [fold], [decide_fold(fold, DecisionRules())], "bench")
            rec.flush()

    return figure(
        "log_fold_to_rrd_s",
        "s",
        seconds(run, repeats),
        points=len(table),
        test_videos=int(table[table.split == "test"].sequence.nunique()),
    )


def _database_sized_embeddings(folds: int = 4, videos: int = 10, frames: int = 60):
    """A weight embeddings table the size of the default database (20 garments)."""
    import pandas as pd

    from garnet_viz.data.layout import SHAPES

    rng = np.random.default_rng(2)
    garments = [f"{s}_{g}" for s in SHAPES for g in range(1, folds + 1)]
    centres = {g: rng.uniform(-5, 5, 2) for g in garments}
    tables = []
    for fold in range(1, folds + 1):
        for gid in garments:
            points = rng.normal(centres[gid], 0.7, (videos * frames, 2))
            tables.append(
                pd.DataFrame(
                    {
                        "sequence": [
                            f"{gid}_video_{v:02d}"
                            for v in range(1, videos + 1)
                            for _ in range(frames)
                        ],
                        "frame": np.tile(np.arange(1, frames + 1), videos),
                        "garment_id": gid,
                        "fold": fold,
                        "task": "weight",
                        "modality": "depth",
                        "x": points[:, 0],
                        "y": points[:, 1],
                        "split": "test" if gid.endswith(f"_{fold}") else "train",
                    }
                )
            )
    return pd.concat(tables, ignore_index=True), garments


def bench_relabel(repeats: int) -> dict:
    """Move one garment's bin, recompute the weight results of every fold, re-log them."""
    from garnet_viz.analysis.evaluation import fold_maps
    from garnet_viz.data.labels import LabelSet, class_names
    from garnet_viz.pipeline.relabel import compare

    table, garments = _database_sized_embeddings()
    bins = ("light", "medium", "heavy")
    old = LabelSet({g: bins[i % 3] for i, g in enumerate(garments)}, "bench")
    new = LabelSet({**old.weight, garments[0]: "heavy"}, "bench")
    rules = DecisionRules()

    def label_of(task: str):
        return lambda gid: new.label(task, gid)

    def run() -> None:
        compare(table, old, new, rules)
        maps = fold_maps(table, class_names, label_of, rules)
        rec = rr.RecordingStream("garnet_viz_bench")
        storage = rec.memory_recording()  # keep the sink alive while logging
        decided = [decide_fold(m, rules) for m in maps.values()]
        log_fold_grid(rec, list(maps.values()), decided, "bench")
        rec.flush()
        storage.drain_as_bytes()

    return figure(
        "relabel_recompute_relog_s",
        "s",
        seconds(run, repeats),
        frames=len(table) // 4,
        folds=4,
        garments=len(garments),
    )


def _default_database_checkpoints() -> list[Path]:
    """The cpu checkpoints beside the default database, [] where either is missing
    (``python app.py`` makes both)."""
    if not (DEFAULT_ROOT / "simulation.json").is_file():
        return []
    return sorted(Path("checkpoints").glob("*_cpu_depth.pt"))


def bench_app_second_start(repeats: int) -> dict | None:
    """``python app.py`` with everything already made, to the views saved; None when the
    default database and its checkpoints are not there (run ``python app.py`` once)."""
    from garnet_viz.commands import app

    root = DEFAULT_ROOT
    if not _default_database_checkpoints():
        return None
    with tempfile.TemporaryDirectory() as folder:
        args = ["--save", str(Path(folder) / "app.rrd"), "--results", str(Path(folder))]
        app.main(args)  # makes sure the embedding cache is warm
        samples = seconds(lambda: app.main(args), repeats)
    return figure("app_second_start_s", "s", samples, root=str(root), views="saved .rrd")


def bench_annotate_click_to_map(repeats: int) -> dict | None:
    """The annotation page's bin change: the page's request, the new label version, the
    weight maps of every fold recomputed and re-logged to a served viewer and flushed,
    to the page's answer. On a copy of the default database (its labels untouched);
    None where it or its checkpoints are missing."""
    import shutil
    import urllib.request

    from garnet_viz.pipeline.annotation import AnnotationSession
    from garnet_viz.web.server import TOKEN_HEADER, session_servers

    checkpoints = _default_database_checkpoints()
    if not checkpoints:
        return None
    with tempfile.TemporaryDirectory() as folder:
        root = Path(folder) / "db"
        shutil.copytree(DEFAULT_ROOT, root, ignore=shutil.ignore_patterns("labels"))
        session = AnnotationSession(root, checkpoints[0].parent)
        garment = sorted(session.version.labels.weight)[0]
        first = session.version.labels.weight[garment]
        other = next(b for b in session.task.classes if b != first)
        samples = []
        with session_servers(session) as page:
            page.start()
            for i in range(repeats):
                body = json.dumps({"garment": garment, "bin": (other, first)[i % 2]}).encode()
                headers = {TOKEN_HEADER: page.token, "Content-Type": "application/json"}
                request = urllib.request.Request(page.url + "api/set_bin", body, headers)
                start = time.perf_counter()
                with urllib.request.urlopen(request, timeout=60) as response:
                    answer = json.loads(response.read())
                samples.append(time.perf_counter() - start)
                assert answer["version"]["number"] == i + 2
    folds = [m.fold for m in session.weight.maps]
    frames = sum(len(m.train) + len(m.test) for m in session.weight.maps) // len(folds)
    return figure(
        "annotate_click_to_map_s", "s", samples, root=str(DEFAULT_ROOT), folds=folds, frames=frames
    )


def bench_live_latency(
    size: int, threads: int, frames: int, runtime: str = "onnx", interval_s: float = 0.0
) -> dict:
    """Frame read -> vote latency of the live path (a 160x120 PNG, one task, the `cpu`
    config's garment window) on ``runtime``: frames back to back, or one every
    ``interval_s`` as from a camera (the machine idles between frames, and the next one
    finds colder caches)."""
    import cv2

    from garnet_viz.pipeline.live import LivePerceiver, TaskState

    points, labels, _ = _blobs(500, classes=3)
    table_map = _fold_map_of(points, labels)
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
            cv2.imwrite(str(png), (rng.random((120, 160)) * 255).astype(np.uint8))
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
    model = _shipped_network(size)
    return model, export_onnx(model)


def _shipped_network(size: int) -> GarNet:
    """An untrained network used as the ``cpu`` config's are (with its mirror averaging,
    which doubles the work of a point), in eval mode."""
    return GarNet(size, mirror_average=get_config("cpu").mirror_average).eval()


def _fold_map_of(points: np.ndarray, labels: np.ndarray):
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


def bench_peak_memory() -> dict | None:
    """Peak resident memory of indexing and embedding the default database with its
    checkpoints, cold cache, in a child process; None where they do not exist yet or
    where /proc is missing (not Linux)."""
    import shutil
    import subprocess
    import sys

    root, found = DEFAULT_ROOT, _default_database_checkpoints()
    if not found or not Path("/proc").is_dir():
        return None
    with tempfile.TemporaryDirectory() as folder:
        for path in found:
            shutil.copy(path, folder)
        # The child reports its own VmHWM: the peak of its memory since its exec. (Its
        # rusage maxrss would also count the parent's size at the fork.)
        embed = ["embed", str(root), "--checkpoints", folder]
        script = (
            "import sys; from garnet_viz.cli import main; rc = main(sys.argv[1:]); "
            "print(open('/proc/self/status').read()); sys.exit(rc)"
        )
        done = subprocess.run(
            [sys.executable, "-c", script, *embed], check=True, capture_output=True, text=True
        )
    line = next(x for x in done.stdout.splitlines() if x.startswith("VmHWM:"))
    peak_mb = int(line.split()[1]) / 1024
    return figure(
        "peak_memory_index_embed_mb",
        "MB",
        [peak_mb],
        root=str(root),
        checkpoints=len(found),
        frames="all depth frames",
    )


def live_agreement_check() -> dict | None:
    """The live path on ONNX Runtime against the offline float32 decisions, every test
    video of the default database's four folds; None where it has no checkpoints yet."""
    from garnet_viz.pipeline.live import live_agreement

    if not _default_database_checkpoints():
        return None
    found = live_agreement(DEFAULT_ROOT, Path("checkpoints"), DecisionRules(), "onnx")
    return {task: vars(a) for task, a in found.items()}


DEFAULT_NETWORKS = 8  # 2 tasks x the 4 leave-one-garment-out folds of the paper
TRAINING_BUDGET_S = 1800  # for those 8 default networks, on 2 cores


def recorded_training_check() -> dict | None:
    """The seconds the default database's networks spent in their epochs, as each checkpoint
    recorded them while it trained (a full training is too long to repeat here), against
    the project's budget for the 8; None where there are no checkpoints yet."""
    from garnet_viz.model.checkpoints import read_checkpoint_meta

    found = _default_database_checkpoints()
    if not found:
        return None
    seconds = {path.name: read_checkpoint_meta(path)["train_seconds"] for path in found}
    total = sum(seconds.values())
    return {
        "networks": len(seconds),
        "train_seconds": seconds,
        "total_s": total,
        "budget_s": TRAINING_BUDGET_S,
        "within_budget": len(seconds) == DEFAULT_NETWORKS and total <= TRAINING_BUDGET_S,
        "note": "epochs only, as recorded in each checkpoint; loading the frames excluded",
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


def _small_recording(rec: rr.RecordingStream) -> None:
    rec.log("/map/points", rr.Points2D(np.random.default_rng(0).normal(size=(1000, 2))))
    rec.flush()


def bench_serve_idle(settle_s: float = 3.0, measure_s: float = 10.0) -> list[dict]:
    """CPU of the served web viewer with no browser connected, once it has settled: as
    served now (the viewer started with no file, the recording sent to it) and, for the
    record, a saved file given to the same binary (rerun 0.41 spins on it)."""
    from garnet_viz.viz.sinks import Sink, free_port, serve_file, served_url, start_server

    figures = []
    with tempfile.TemporaryDirectory() as folder:
        sink = Sink("serve", web_port=free_port(), grpc_port=free_port())
        server = start_server(sink)
        try:
            rec = rr.RecordingStream("garnet_viz_bench")
            rec.connect_grpc(served_url(sink))
            _small_recording(rec)
            time.sleep(settle_s)
            sent = process_cpu_percent(server.pid, measure_s)
            rec.disconnect()
        finally:
            server.terminate()
            server.wait()
        path = Path(folder) / "small.rrd"
        rec = rr.RecordingStream("garnet_viz_bench")
        rec.save(path)
        _small_recording(rec)
        rec.disconnect()
        server = serve_file(path, "127.0.0.1", free_port(), free_port())
        try:
            time.sleep(settle_s)
            from_file = process_cpu_percent(server.pid, measure_s)
        finally:
            server.terminate()
            server.wait()
    for name, value in (
        ("serve_idle_cpu_percent", sent),
        ("serve_file_idle_cpu_percent", from_file),
    ):
        figures.append(
            figure(name, "% of a core", [value], settle_s=settle_s, measured_s=measure_s)
        )
    return figures


def bench_inspection_all_folds(repeats: int) -> list[dict] | None:
    """``python app.py --all-folds`` with everything made: every test sequence of the four
    folds saved as recordings, the start time and the file's size; None without the
    default database's four folds of checkpoints."""
    from garnet_viz.commands import app

    if len(_default_database_checkpoints()) < 8:
        return None
    with tempfile.TemporaryDirectory() as folder:
        rrd = Path(folder) / "app.rrd"
        args = ["--all-folds", "--save", str(rrd), "--results", folder]
        app.main(args)  # a warm embedding cache
        samples = seconds(lambda: app.main(args), repeats)
        size_mb = rrd.stat().st_size / 1e6
    return [
        figure("app_second_start_all_folds_s", "s", samples, sequences=200, views="saved .rrd"),
        figure("app_all_folds_rrd_mb", "MB", [size_mb], sequences=200),
    ]


def bench_app_serve_all_folds(repeats: int, measure_s: float = 10.0) -> list[dict] | None:
    """``python app.py --all-folds --serve`` as a user runs it (a new process, everything
    made): the time until it prints the viewer's address, that is until every recording
    has been sent; then the CPU of the app and its viewer server together while idle, and
    how many runs did not end within 30 s of Ctrl-C (killed then, and counted).
    None without the default database's four folds of checkpoints."""
    import signal
    import subprocess
    import sys

    from garnet_viz.viz.sinks import free_port

    if len(_default_database_checkpoints()) < 8 or not Path("/proc").is_dir():
        return None
    starts, idle, stuck = [], [], 0
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(repeats):
            ports = ["--web-port", str(free_port()), "--grpc-port", str(free_port())]
            command = [sys.executable, "app.py", "--all-folds", "--serve", *ports]
            start = time.perf_counter()
            app = subprocess.Popen(
                [*command, "--results", folder], stdout=subprocess.PIPE, text=True
            )
            try:
                for line in app.stdout:
                    if line.startswith("serving the viewer at"):
                        break
                starts.append(time.perf_counter() - start)
                time.sleep(3.0)  # settle
                idle.append(process_cpu_percent(app.pid, measure_s, children=True))
            finally:
                app.send_signal(signal.SIGINT)
                try:
                    app.wait(30)
                except subprocess.TimeoutExpired:  # a stuck Ctrl-C is a finding, not a lost run
                    app.kill()
                    app.wait()
                    stuck += 1
    return [
        figure(
            "app_serve_all_folds_to_views_s",
            "s",
            starts,
            sequences=200,
            folds=4,
            ctrl_c_exits_over_30_s=stuck,
        ),
        figure("app_serve_idle_cpu_percent", "% of a core", idle, measured_s=measure_s, folds=4),
    ]


def run_benchmarks(quick: bool = False) -> dict:
    """Every figure; ``quick`` shrinks inputs and repeats to finish in about a minute."""
    repeats = 3 if quick else 7
    figures = [bench_synth(quick)]
    figures += bench_inference(64, 64 if quick else 256, repeats)
    figures += bench_inference(256, 8 if quick else 32, repeats)
    # bf16 emulated (no AMX or AVX512-BF16) is slower than fp32: the full run's 12,000
    # frames at 256x256 would take hours there, so both precisions are measured on the
    # quick run's counts, side by side as everywhere (the figures' names carry the count)
    full = not quick and cpu_has_bf16()
    figures += bench_embedding_precision(64, 12000 if full else 256, 3 if full else 1)
    figures += bench_embedding_precision(256, 12000 if full else 16, 1)
    figures.append(bench_training("cpu", 2 if quick else 5))
    figures.append(bench_training("paper", 1 if quick else 3, 4 if quick else None))
    figures += bench_analysis(repeats)
    figures.append(bench_log_fold(repeats))
    figures.append(bench_relabel(1 if quick else 3))
    figures += [f for f in [bench_annotate_click_to_map(3 if quick else 9)] if f]
    for runtime in ("onnx", "torchscript"):
        figures.append(bench_live_latency(64, 1, 10 if quick else 200, runtime))
        figures.append(bench_live_latency(256, 2, 5 if quick else 100, runtime))
    figures.append(bench_live_latency(64, 1, 5 if quick else 100, "onnx", 0.1))
    figures.append(bench_live_latency(256, 2, 5 if quick else 50, "onnx", 0.1))
    if Path("/proc").is_dir():
        figures += bench_serve_idle(*((1.0, 2.0) if quick else (3.0, 10.0)))
    checks = {}
    if not quick:
        figures += [f for f in (bench_app_second_start(3), bench_peak_memory()) if f]
        figures += bench_inspection_all_folds(3) or []
        figures += bench_app_serve_all_folds(3) or []
        checks["live_onnx_vs_float32_decisions"] = live_agreement_check()
        checks["embedding_bf16_vs_fp32_decisions"] = (
            precision_agreement_check() if cpu_has_bf16() else "skipped: bf16 is emulated here"
        )
        checks["default_networks_recorded_training"] = recorded_training_check()
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "quick": quick,
        "machine": machine(),
        "figures": figures,
        "checks": checks,
    }


def write_benchmarks(out: str | Path, quick: bool = False) -> dict:
    """Run and write the JSON document; returns it."""
    document = run_benchmarks(quick)
    Path(out).write_text(json.dumps(document, indent=2))
    return document
