"""A tiny database with tiny trained networks (both tasks, two folds), made in seconds;
and the same with its cached map points laid out by the test (``lay_out``), for the tests
whose outcome depends on where the points fall on the screen."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pandas as pd
from fake_database import make_fake_database

from garnet_viz.data.atomic import write_bytes_atomic
from garnet_viz.model.checkpoints import checkpoint_name
from garnet_viz.model.configs import TrainConfig, get_config
from garnet_viz.model.training import TrainRequest, train
from garnet_viz.pipeline.database import Database, open_database
from garnet_viz.pipeline.models import Networks, open_networks


def tiny_config() -> TrainConfig:
    """The cpu config shrunk to 32x32 inputs and two steps of two epochs."""
    config = get_config("cpu", epochs=2)
    return TrainConfig(**{**config.as_dict(), "steps_per_epoch": 2, "batch": 4, "input_size": 32})


def opened(root: Path, checkpoints: Path, seed: int | None = None) -> tuple[Database, Networks]:
    """The database at ``root`` and its networks in ``checkpoints`` (of ``seed``; by
    default the config's own), opened as a command opens them, once."""
    db = open_database(root)
    return db, open_networks(db, checkpoints, seed)


def workbench_of(session, checkpoints: Path, **options):  # noqa: ANN001, ANN003, ANN201
    """The workbench over an annotation session and its networks in ``checkpoints``."""
    from garnet_viz.pipeline.workbench import Workbench

    return Workbench(session, open_networks(session.db, checkpoints, session.seed), **options)


def copy_trained(trained: tuple[Path, Path], folder: Path) -> tuple[Path, Path]:
    """A private copy of the trained database and its checkpoints in ``folder`` (as
    ``db`` and ``ck``), for tests that write labels, networks or caches."""
    root, checkpoints = trained
    shutil.copytree(root, folder / "db")
    shutil.copytree(checkpoints, folder / "ck")
    return folder / "db", folder / "ck"


def make_trained(root: Path, checkpoints: Path, folds=(1, 2), videos=3, frames=24) -> Path:
    """Write the database and train shape and weight networks for ``folds``."""
    make_fake_database(
        root,
        shapes=("jeans", "towels", "t-shirts"),
        garments=2,
        videos=videos,
        frames=frames,
        size=(32, 24),
    )
    (root / "garments.csv").write_text(
        "shape,garment,grams,weight_bin\n"
        "jeans,1,400,heavy\njeans,2,250,medium\ntowels,1,90,light\ntowels,2,320,heavy\n"
        "t-shirts,1,150,light\nt-shirts,2,200,medium\n"
    )
    db = open_database(root)
    for task in ("shape", "weight"):
        for k in folds:
            train(
                db.index,
                db.labels,
                TrainRequest(
                    task,
                    db.fold(k),
                    tiny_config(),
                    out=checkpoints,
                    # as the cpu config's weight maps: the fold's shape network's map
                    backbone_from=checkpoints / checkpoint_name("shape", k, "cpu", "depth")
                    if task == "weight"
                    else None,
                ),
                progress=False,
            )
    return root


# The laid-out maps: every garment on a place of its own, its frames on a grid of unit
# pitch, the places PLACE_PITCH units apart in rows of PLACES_PER_ROW. What a network
# learns on a CPU decides nothing here: the browser tests click these points.
PLACE_PITCH = 16.0
PLACES_PER_ROW = 3


def garment_places(garments: list[str]) -> dict[str, np.ndarray]:
    """The centre of each garment's place (sorted names, row by row)."""
    return {
        g: PLACE_PITCH * np.array([i % PLACES_PER_ROW, -(i // PLACES_PER_ROW)], float)
        for i, g in enumerate(sorted(garments))
    }


def laid_out_points(table: pd.DataFrame) -> np.ndarray:
    """(N, 2) points for one network's cached table: the frames of each garment, in
    sequence and frame order, fill a square grid of unit pitch centred on its place."""
    places = garment_places(list(table.garment_id.unique()))
    points = np.zeros((len(table), 2))
    for garment, rows in table.groupby("garment_id").groups.items():
        ordered = table.loc[rows].sort_values(["sequence", "frame"]).index
        side = int(np.ceil(np.sqrt(len(ordered))))
        cells = np.arange(len(ordered))
        grid = np.stack([cells % side, -(cells // side)], axis=1) - (side - 1) / 2 * np.array(
            [1, -1]
        )
        points[table.index.get_indexer(ordered)] = places[garment] + grid
    return points


def lay_out(checkpoints: Path) -> None:
    """Rewrite every cached points table under ``checkpoints/embeddings`` with the
    laid-out points (the networks themselves stay as trained)."""
    caches = sorted((checkpoints / "embeddings").glob("embeddings_*.parquet"))
    assert caches, f"no cached points under {checkpoints}: embed before laying out"
    for cache in caches:
        table = pd.read_parquet(cache)
        xy = laid_out_points(table)
        table = table.assign(x=xy[:, 0].astype("float32"), y=xy[:, 1].astype("float32"))
        write_bytes_atomic(cache, table.to_parquet(index=False))
