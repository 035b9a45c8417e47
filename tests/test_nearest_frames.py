"""The nearest training frames of a session's map: every field against a brute-force search
over the cached points, and the files are the database's frames."""

import numpy as np
import pytest

from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.nearest import NearestFrames


@pytest.fixture(scope="module")
def frames(trained):
    root, checkpoints = trained
    return NearestFrames(AnnotationSession.open(root, checkpoints))


@pytest.mark.parametrize("task", ["shape", "weight"])
def test_the_nearest_frames_are_the_brute_force_nearest_with_every_field(frames, task):
    m = frames.fold_map(task, 1)
    train = m.train.reset_index(drop=True)
    x, y = train.x.mean(), train.y.mean()
    answer = frames.nearest(task, 1, x, y, 8)
    distances = np.hypot(train.x - x, train.y - y).to_numpy()
    order = np.lexsort((np.arange(len(train)), distances))[:8]
    assert [(a["sequence"], a["frame"]) for a in answer] == [
        (train.sequence[i], int(train.frame[i])) for i in order
    ]
    for a, i in zip(answer, order, strict=True):
        assert a["garment"] == train.garment_id[i]
        assert a["class"] == m.classes[int(train.label[i])]
        assert (a["x"], a["y"]) == (train.x[i], train.y[i])
        assert a["distance"] == pytest.approx(distances[i])
        assert a["file"].name.startswith(a["garment"]) and a["file"].parent.name == "depth"
        assert f"{a['frame']:0>1}" in a["file"].stem


@pytest.mark.parametrize(
    ("task", "fold", "named"), [("colour", 1, "task='colour'"), ("shape", 7, "fold=7")]
)
def test_a_task_or_fold_without_a_map_is_refused_by_name(frames, task, fold, named):
    with pytest.raises(ValueError, match=named):
        frames.nearest(task, fold, 0.0, 0.0, 8)
