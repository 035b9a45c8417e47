"""The analysis's speed: regions, decisions, a fold logged, a relabel recomputed."""

from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import rerun as rr

from garnet_viz.analysis.decisions import OnlineDecider, decide_video
from garnet_viz.analysis.evaluation import decide_fold, fold_map
from garnet_viz.analysis.regions import confidence_regions
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.bench.measure import blobs, figure, seconds
from garnet_viz.viz.recordings import log_fold_grid
from garnet_viz.viz.sinks import Sink, close_sink, open_sink


def bench_analysis(repeats: int) -> list[dict]:
    points, labels, centres = blobs(1800)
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

    points, labels, _ = blobs(1800)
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
            open_sink(rec, Sink("save", Path(folder) / "fold.rrd"), None)
            log_fold_grid(rec, [fold], [decide_fold(fold, DecisionRules())], "bench")
            close_sink(rec)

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
        for garment in garments:
            points = rng.normal(centres[garment], 0.7, (videos * frames, 2))
            tables.append(
                pd.DataFrame(
                    {
                        "sequence": [
                            f"{garment}_video_{v:02d}"
                            for v in range(1, videos + 1)
                            for _ in range(frames)
                        ],
                        "frame": np.tile(np.arange(1, frames + 1), videos),
                        "garment_id": garment,
                        "fold": fold,
                        "task": "weight",
                        "modality": "depth",
                        "x": points[:, 0],
                        "y": points[:, 1],
                        "split": "test" if garment.endswith(f"_{fold}") else "train",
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
        return lambda garment: new.label(task, garment)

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
