"""The served web viewer's CPU while idle."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import rerun as rr

from garnet_viz.bench.measure import figure, process_cpu_percent


def _small_recording(rec: rr.RecordingStream) -> None:
    rec.log("/map/points", rr.Points2D(np.random.default_rng(0).normal(size=(1000, 2))))
    rec.flush()


def bench_serve_idle(settle_s: float = 3.0, measure_s: float = 10.0) -> list[dict]:
    """CPU of the served web viewer with no browser connected, once it has settled: as
    served now (the viewer started with no file, the recording sent to it) and, for the
    record, a saved file given to the same binary (rerun 0.41 spins on it)."""
    from garnet_viz.viz.sinks import (
        Sink,
        close_sink,
        free_port,
        open_sink,
        serve_file,
        served_url,
        start_server,
        stop_server,
    )

    figures = []
    with tempfile.TemporaryDirectory() as folder:
        sink = Sink("serve", web_port=free_port(), grpc_port=free_port())
        server = start_server(sink)
        try:
            rec = rr.RecordingStream("garnet_viz_bench")
            rec.connect_grpc(served_url(sink))
            _small_recording(rec)
            time.sleep(settle_s)
            # both processes: Rerun's server and the page serving the viewer
            sent = sum(process_cpu_percent(pid, measure_s) for pid in server.pids)
            rec.disconnect()
        finally:
            stop_server(server)
        path = Path(folder) / "small.rrd"
        rec = rr.RecordingStream("garnet_viz_bench")
        open_sink(rec, Sink("save", path), None)
        _small_recording(rec)
        close_sink(rec)
        server = serve_file(path, "127.0.0.1", free_port(), free_port())
        try:
            time.sleep(settle_s)
            from_file = process_cpu_percent(server.pid, measure_s)
        finally:
            stop_server(server)
    for name, value in (
        ("serve_idle_cpu_percent", sent),
        ("serve_file_idle_cpu_percent", from_file),
    ):
        figures.append(
            figure(name, "% of a core", [value], settle_s=settle_s, measured_s=measure_s)
        )
    return figures
