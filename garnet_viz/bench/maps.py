"""The speed of ``import-map``: synthetic files in the form of the authors' published maps."""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from garnet_viz.bench.measure import figure, seconds
from garnet_viz.data.atomic import write_text_atomic
from garnet_viz.data.published_maps import PublishedMapError
from garnet_viz.pipeline.maps import import_published_maps

CENTRES = {1: (-2.0, 0.0), 2: (0.0, 2.0), 3: (2.0, 0.0), 4: (0.0, -2.0), 5: (0.0, 0.0)}


def write_authors_shaped_file(path: Path, fold: int, rows: int, frames: int = 60) -> Path:
    """A file of ``rows`` point rows in the published layout: per shape number 1-5, three
    garments of 60-frame videos numbered from 1 per garment, points around a centre per
    shape; the last video shorter where ``rows`` asks it."""
    rng = np.random.default_rng(fold)
    per_garment = -(-rows // 15)
    lines = ["no,x,y,shape_labels,video_labels"]
    for shape in range(1, 6):
        for _garment in range(3):
            count = max(0, min(per_garment, rows + 1 - len(lines)))
            points = rng.normal(CENTRES[shape], 0.35, (count, 2))
            for i, (x, y) in enumerate(points):
                lines.append(f"{shape},{x:.10f},{y:.10f},{shape},{i // frames + 1}")
    write_text_atomic(path, "\n".join(lines[: rows + 1]) + "\n")
    return path


def bench_import_map(rows: int = 100_000, files: int = 4, repeats: int = 1) -> dict:
    """``import-map`` of ``rows`` rows split over ``files`` fold files (as the authors
    publish one file per fold), the report of both modes included."""
    with tempfile.TemporaryDirectory() as folder:
        paths = [
            write_authors_shaped_file(Path(folder) / f"embeddings_no_0{k}.csv", k, rows // files)
            for k in range(1, files + 1)
        ]
        samples = seconds(lambda: import_published_maps(paths, Path(folder) / "maps"), repeats)
    return figure(f"import_map_{rows // 1000}k_s", "s", samples, rows=rows, files=files)


def bench_import_map_million(rows: int = 1_000_000, files: int = 4) -> dict:
    """``import-map`` of a million authors-shaped rows in four fold files of 250,000: a
    fold's report would refit more (video, point) pairs than an import decides
    (``MAX_REFIT_PAIRS``), so it is refused once its file is read. The figure is the
    seconds to that refusal (or to the import, were it made), with what came of it
    (``outcome``)."""
    with tempfile.TemporaryDirectory() as folder:
        paths = [
            write_authors_shaped_file(Path(folder) / f"embeddings_no_0{k}.csv", k, rows // files)
            for k in range(1, files + 1)
        ]
        start = time.perf_counter()
        try:
            import_published_maps(paths, Path(folder) / "maps")
            outcome = "imported"
        except PublishedMapError as err:
            outcome = f"refused: {str(err).replace(folder, '')}"
        took = time.perf_counter() - start
    return figure("import_map_million_s", "s", [took], rows=rows, files=files, outcome=outcome)
