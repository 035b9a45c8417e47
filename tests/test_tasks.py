"""A third task registered in the registry alone runs through evaluation and a view."""

import numpy as np
import pandas as pd
import pytest
from fake_database import make_fake_database
from rrd_table import read_rrd

from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.commands.args import tasks_from_arg
from garnet_viz.data import tasks
from garnet_viz.data.layout import SHAPES, split_garment_id
from garnet_viz.pipeline.database import open_database
from garnet_viz.pipeline.evaluation import label_functions
from garnet_viz.pipeline.views import folds_view, sequence_view
from garnet_viz.viz.sinks import Sink
from garnet_viz.viz.view import deliver


@pytest.fixture
def size_task():
    """A toy task that splits every shape's garments into "small" and "large"."""

    def size_of(labels, gid: str) -> str:
        shape, number = split_garment_id(gid)
        return "small" if (SHAPES.index(shape) + number) % 2 else "large"

    task = tasks.register(tasks.Task("size", ("small", "large"), size_of))
    yield task
    del tasks.TASKS[task.name]


def hand_made_embeddings(db, task: str, fold: int) -> pd.DataFrame:
    """Points near (-2, 0) for small garments and (2, 0) for large ones, every frame."""
    rng = np.random.default_rng(0)
    frames = db.index.frames[db.index.frames.modality == "depth"]
    test = set(db.fold(fold).test)
    label = frames.garment_id.map(lambda g: db.labels.label(task, g)).to_numpy()
    points = rng.normal(0, 0.3, (len(frames), 2)) + np.c_[4 * label - 2, np.zeros(len(frames))]
    return pd.DataFrame(
        {
            "sequence": frames.sequence.to_numpy(),
            "frame": frames.frame.to_numpy(),
            "garment_id": frames.garment_id.to_numpy(),
            "fold": fold,
            "task": task,
            "modality": "depth",
            "x": points[:, 0],
            "y": points[:, 1],
            "split": np.where(frames.garment_id.isin(test), "test", "train"),
        }
    )


def test_a_registered_third_task_is_evaluated_and_shown(size_task, tmp_path):
    from garnet_viz.analysis.evaluation import evaluate

    root = make_fake_database(tmp_path / "db", shapes=("jeans", "towels"), garments=2, frames=24)
    db = open_database(root)
    embeddings = hand_made_embeddings(db, "size", fold=1)
    assert "size" in tasks_from_arg("both")
    per_video = evaluate(embeddings, *label_functions(db), DecisionRules())
    dp = per_video[per_video.method == "DP"]
    assert set(dp.truth) == {"small", "large"}  # fold 1 tests jeans_1 and towels_1
    assert dp.correct.all() and (dp.stop_frame == 20).all()
    sequence = dp.sequence.iloc[0]
    views = [
        sequence_view(db, embeddings, sequence, tasks=["size"], rules=DecisionRules()),
        folds_view(db, embeddings, "size", rules=DecisionRules()),
    ]
    out = deliver(views, Sink("save", tmp_path / "size.rrd"), "size")
    table = read_rrd(out)
    assert "/size/votes/small:Scalars:scalars" in table.columns
    assert any(c.startswith("/fold1/size/map/regions/large") for c in table.columns)
