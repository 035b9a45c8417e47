"""The workbench's nearest training frames: ``GET /api/nearest`` through the page's server
on a database's maps, and one KD-tree question on a synthetic map of a million points."""

from __future__ import annotations

import json
import urllib.request
from pathlib import Path

import numpy as np

from garnet_viz.analysis.nearest import MapNeighbours
from garnet_viz.bench.measure import default_database_checkpoints, figure, seconds
from garnet_viz.pipeline.database import DEFAULT_ROOT

NO_VIEWER = "rerun+http://127.0.0.1:1/proxy"  # the page's server alone: no viewer is asked


def bench_workbench_nearest(
    root: str | Path = DEFAULT_ROOT, checkpoints: str | Path | None = None, repeats: int = 100
) -> dict | None:
    """The page's question for the 8 training frames nearest a place, request to answer
    through the server, at ``repeats`` places drawn over every fold's shape map of
    ``root``; None where the default database or its networks are missing."""
    from garnet_viz.pipeline.annotation import AnnotationSession
    from garnet_viz.web.server import TOKEN_HEADER, AnnotationServer

    if checkpoints is None:
        found = default_database_checkpoints()
        if not found:
            return None
        checkpoints = found[0].parent
    session = AnnotationSession.open(root, checkpoints)
    maps = session.shape.maps
    rng = np.random.default_rng(0)
    server = AnnotationServer(session, NO_VIEWER)
    server.start()
    try:
        urls = []
        for i in range(repeats):
            m = maps[i % len(maps)]
            x, y = rng.uniform(m.train[["x", "y"]].min(), m.train[["x", "y"]].max())
            query = f"task=shape&fold={m.fold}&x={x}&y={y}&k=8"
            urls.append(f"{server.url}api/nearest?{query}")
        _ask(urls[0], server.token, TOKEN_HEADER)  # the KD-trees are built on the first
        asked = iter(urls)
        samples = seconds(lambda: _ask(next(asked), server.token, TOKEN_HEADER), repeats)
    finally:
        server.close()
    points = sum(len(m.train) for m in maps) // len(maps)
    return figure(
        "workbench_nearest_ms",
        "ms",
        [1000 * s for s in samples],
        database=str(root),
        folds=len(maps),
        training_points_per_map=points,
        k=8,
        target_ms=20,
    )


def _ask(url: str, token: str, header: str) -> list:
    request = urllib.request.Request(url, headers={header: token})
    with urllib.request.urlopen(request, timeout=30) as response:
        answer = json.loads(response.read())
    assert len(answer) == 8, answer
    return answer


def bench_nearest_million(repeats: int = 100, points: int = 1_000_000) -> dict:
    """One map's 8 nearest points of ``points`` (five Gaussian blobs), the KD-tree built
    once, at ``repeats`` places drawn over the map."""
    rng = np.random.default_rng(0)
    centres = rng.uniform(-5, 5, (5, 2))
    cloud = centres[rng.integers(0, 5, points)] + rng.normal(0, 0.6, (points, 2))
    tree = MapNeighbours(cloud)
    places = iter(rng.uniform(cloud.min(axis=0), cloud.max(axis=0), (repeats, 2)))
    samples = seconds(lambda: tree.nearest(*next(places), 8), repeats)
    return figure(
        "workbench_nearest_million_ms",
        "ms",
        [1000 * s for s in samples],
        points=points,
        k=8,
        target_ms=50,
    )
