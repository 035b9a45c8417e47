"""A tiny database with tiny trained networks (both tasks, two folds), made in seconds."""

from __future__ import annotations

import shutil
from pathlib import Path

from fake_database import make_fake_database

from garnet_viz.model.checkpoints import checkpoint_name
from garnet_viz.model.configs import TrainConfig, get_config
from garnet_viz.model.training import TrainRequest, train
from garnet_viz.pipeline.database import open_database


def tiny_config() -> TrainConfig:
    """The cpu config shrunk to 32x32 inputs and two steps of two epochs."""
    config = get_config("cpu", epochs=2)
    return TrainConfig(**{**config.as_dict(), "steps_per_epoch": 2, "batch": 4, "input_size": 32})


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
