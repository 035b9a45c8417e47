"""Every benchmark in one run, written as one JSON document."""

from __future__ import annotations

import datetime
import json
from pathlib import Path

from garnet_viz.bench.analysis import bench_analysis, bench_log_fold, bench_relabel
from garnet_viz.bench.app import (
    bench_annotate_click_to_map,
    bench_app_first_run,
    bench_app_second_start,
    bench_app_serve_all_folds,
    bench_inspection_all_folds,
    bench_peak_memory,
    bench_workbench_second_start,
    bench_workbench_sequence,
    recorded_training_check,
)
from garnet_viz.bench.bags import bench_bag_import, bench_live_bag_latency
from garnet_viz.bench.browser import bench_workbench_browser
from garnet_viz.bench.live import bench_live_latency, live_agreement_check
from garnet_viz.bench.maps import bench_import_map, bench_import_map_million
from garnet_viz.bench.measure import machine
from garnet_viz.bench.nearest import bench_nearest_million, bench_workbench_nearest
from garnet_viz.bench.network import (
    bench_embedding_precision,
    bench_inference,
    bench_training,
    precision_agreement_check,
)
from garnet_viz.bench.proxy import bench_workbench_proxy
from garnet_viz.bench.serve import bench_serve_idle
from garnet_viz.bench.simulator import bench_synth
from garnet_viz.bench.workbench_memory import bench_workbench_server_memory
from garnet_viz.data.atomic import write_text_atomic
from garnet_viz.model.embeddings import cpu_has_bf16


def run_benchmarks(quick: bool = False, only: str | None = None) -> dict:
    """Every figure; ``quick`` shrinks inputs and repeats to finish in about a minute;
    ``only`` (one of ``garnet_viz.bench.PARTS``) measures that part alone."""
    figures, checks = [], {}
    if only is None:
        figures, checks = _component_figures(quick)
    if not quick and only in (None, "app"):
        figures += _app_figures()
    if not quick and only in (None, "browser"):
        figures += bench_workbench_browser() or []
        figures += [f for f in (bench_workbench_proxy(),) if f]
    if not quick and only in (None, "first-run"):
        figures += bench_app_first_run()
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "quick": quick,
        "only": only,
        "machine": machine(),
        "figures": figures,
        "checks": checks,
    }


def _component_figures(quick: bool) -> tuple[list[dict], dict]:
    """The simulator, the networks, the analysis, the live stream and the served viewer."""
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
    if not quick:
        figures.append(bench_import_map())
        figures.append(bench_import_map_million())
    for runtime in ("onnx", "torchscript"):
        figures.append(bench_live_latency(64, 1, 10 if quick else 200, runtime))
        figures.append(bench_live_latency(256, 2, 5 if quick else 100, runtime))
    figures.append(bench_live_latency(64, 1, 5 if quick else 100, "onnx", 0.1))
    figures.append(bench_live_latency(256, 2, 5 if quick else 50, "onnx", 0.1))
    figures.append(bench_live_bag_latency(5 if quick else 100))
    figures += bench_bag_import(1 if quick else 5, 10 if quick else 60)
    if Path("/proc").is_dir():
        figures += bench_serve_idle(*((1.0, 2.0) if quick else (3.0, 10.0)))
    checks = {}
    if not quick:
        checks["live_onnx_vs_float32_decisions"] = live_agreement_check()
        checks["embedding_bf16_vs_fp32_decisions"] = (
            precision_agreement_check() if cpu_has_bf16() else "skipped: bf16 is emulated here"
        )
        checks["default_networks_recorded_training"] = recorded_training_check()
    return figures, checks


def _app_figures() -> list[dict]:
    """The app as a user starts it, each run a new process on the default database."""
    figures = [f for f in (bench_app_second_start(3), bench_peak_memory()) if f]
    figures += [f for f in (bench_workbench_sequence(10), bench_annotate_click_to_map(9)) if f]
    figures += bench_workbench_second_start(5) or []
    figures += bench_inspection_all_folds(3) or []
    figures += bench_app_serve_all_folds(3) or []
    figures += [f for f in (bench_workbench_server_memory(300),) if f]
    figures += [f for f in (bench_workbench_nearest(), bench_nearest_million()) if f]
    return figures


def write_benchmarks(out: str | Path, quick: bool = False, only: str | None = None) -> dict:
    """Run and write the JSON document; returns it."""
    document = run_benchmarks(quick, only)
    write_text_atomic(out, json.dumps(document, indent=2))
    return document
