"""Results that do not change between starts are computed once and kept."""

import pandas as pd
import pytest
from trained_fixture import opened

import garnet_viz.pipeline.evaluation as evaluation


def test_a_second_evaluation_counts_no_triplet_again_and_gives_the_same_table(
    trained_copy, monkeypatch
):
    root, checkpoints = trained_copy
    first = evaluation.run_evaluation(*opened(root, checkpoints)).tables(ablation=False)["training"]
    assert (checkpoints / "embeddings" / evaluation.TRIPLET_MEMO).is_file()

    def counted(*_):
        raise AssertionError("a triplet accuracy was counted again")

    monkeypatch.setattr(evaluation, "triplet_accuracy", counted)
    second = evaluation.run_evaluation(*opened(root, checkpoints)).tables(ablation=False)[
        "training"
    ]
    pd.testing.assert_frame_equal(first, second)


def test_other_points_are_counted_and_an_unreadable_memo_is_rebuilt(tmp_path):
    import numpy as np

    path = tmp_path / "memo.json"
    path.write_text("not json")
    memo = evaluation.TripletAccuracyMemo(path)
    points = np.array([[0.0, 0], [0, 1], [5, 5], [5, 6]])
    labels = np.array([0, 0, 1, 1])
    assert memo(points, labels) == pytest.approx(1.0)
    assert memo(points, np.array([0, 1, 0, 1])) < 0.5  # other labels: counted, not recalled
    memo.save()
    assert len(evaluation.TripletAccuracyMemo(path).known) == 2
