"""The simulator's rate: frames of a small simulated database per second."""

from __future__ import annotations

import os
import tempfile

from garnet_viz.bench.measure import figure, seconds
from garnet_viz.data.synth.database import SynthConfig, synthesise_database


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
