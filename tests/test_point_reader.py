"""A weight map placed from the shape network's point: the reader, the shared map, and their
checkpoints and cached points."""

import dataclasses

import numpy as np
import pytest
import torch
from fake_database import make_fake_database
from trained_fixture import tiny_config

from garnet_viz.model.checkpoints import load_checkpoint, read_checkpoint
from garnet_viz.model.embeddings import embed_database, embed_frames
from garnet_viz.model.point_reader import fit_point_reader, simplex_plane
from garnet_viz.model.triplets import triplet_accuracy
from garnet_viz.pipeline.database import open_database


def three_clusters(n: int = 300, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """Points of three classes at x = 0, 10 and 20 (and a spread y that says nothing)."""
    rng = np.random.default_rng(seed)
    labels = rng.integers(0, 3, n)
    points = np.c_[10.0 * labels + rng.normal(0, 1, n), rng.normal(0, 5, n)]
    return points.astype(np.float32), labels


def test_a_reader_places_apart_the_classes_its_points_hold_deterministically():
    points, labels = three_clusters()
    reader, _ = fit_point_reader(points, labels, classes=3, heads=2, seed=7)
    with torch.no_grad():
        mapped = reader(torch.from_numpy(points)).numpy()
        probabilities = reader.probabilities(torch.from_numpy(points)).numpy()
    assert mapped.shape == (len(points), 2)
    assert triplet_accuracy(mapped, labels) > 0.95  # chance is 0.5
    assert np.allclose(probabilities.sum(1), 1, atol=1e-5)
    # laid on the simplex's plane, distances are the probabilities' own
    far = np.linalg.norm(mapped[:50, None] - mapped[None, :50], axis=-1)
    near = np.linalg.norm(probabilities[:50, None] - probabilities[None, :50], axis=-1)
    assert np.allclose(far, near, atol=1e-5)
    again, _ = fit_point_reader(points, labels, classes=3, heads=2, seed=7)
    for key, value in reader.state_dict().items():
        assert torch.equal(value, again.state_dict()[key]), key
    other, _ = fit_point_reader(points, labels, classes=3, heads=2, seed=8)
    assert not torch.equal(other.heads[0][0].weight, reader.heads[0][0].weight)


def test_a_reader_refuses_what_it_cannot_map():
    points, labels = three_clusters(30)
    with pytest.raises(ValueError, match="2-D only for 3 classes"):
        simplex_plane(5)
    with pytest.raises(ValueError, match="30 points and 29 labels"):
        fit_point_reader(points, labels[:-1], classes=3, heads=1, seed=0)
    with pytest.raises(ValueError, match="bad point_heads 2"):
        dataclasses.replace(tiny_config(), backbone_from="", point_heads=2)
    with pytest.raises(ValueError, match="bad share_map True"):  # heads or the map as it is
        dataclasses.replace(tiny_config(), backbone_from="shape", point_heads=1, share_map=True)


def cached_points_are_the_networks(db, path, cache):
    """The points the views read from the cache for ``path`` are the ones its network gives
    when run over every frame (no cache)."""
    written = sorted(cache.glob("*.parquet"))
    cached = embed_database(db.index, [path], db.labels.fingerprint, cache)
    assert sorted(cache.glob("*.parquet")) == written  # read, not run and written now
    run = embed_database(db.index, [path], db.labels.fingerprint, None)
    assert cached[["sequence", "frame", "task", "split"]].equals(
        run[["sequence", "frame", "task", "split"]]
    )
    assert np.allclose(cached[["x", "y"]], run[["x", "y"]], atol=1e-4)
    return cached


def weight_map_of_fold1(tmp_path, **settings):
    """A tiny database and its fold 1 weight map as ``python app.py`` makes it (the shape
    network first), the cpu config shrunk and given ``settings``: (database, what the
    training said, shape checkpoint, weight checkpoint)."""
    from garnet_viz.pipeline.models import TrainJob, ensure_models

    root = make_fake_database(
        tmp_path / "db", shapes=("jeans", "towels", "t-shirts"), garments=3, videos=2, frames=6
    )
    db = open_database(root)
    tiny = {"steps_per_epoch": "2", "batch": "4", "input_size": "32", **settings}
    job = TrainJob(["weight"], [1], epochs=1, out=tmp_path / "ck", overrides=tiny)
    said = []
    shape_path, weight_path = ensure_models(db, job, report=said.append)
    return db, said, shape_path, weight_path


def test_a_weight_map_from_the_shape_point_keeps_the_shape_network_and_serves_live(tmp_path):
    from garnet_viz.model.inference import point_network

    db, said, shape_path, weight_path = weight_map_of_fold1(
        tmp_path, point_heads="2", share_map="false"
    )
    assert said[1] == (
        "[2/4] fitting weight fold 1 (cpu config: 2 heads on the points of "
        "shape_fold1_cpu_depth.pt; seconds) ..."
    )
    shape, weight = read_checkpoint(shape_path), read_checkpoint(weight_path)
    for key, value in shape["state_dict"].items():  # the whole shape network, as it was
        assert torch.equal(weight["state_dict"][key], value), key
    (row,) = weight["meta"]["history"]
    assert 0 <= row["val_triplet_accuracy"] <= 1 and weight["meta"]["frozen"]
    shape_net, meta = load_checkpoint(shape_path)
    weight_net, _ = load_checkpoint(weight_path)
    frames = (np.random.default_rng(0).random((7, 32, 32)) * 255).astype(np.uint8)
    shape_points = embed_frames(shape_net, frames, meta.mean, meta.std)
    points = embed_frames(weight_net, frames, meta.mean, meta.std)
    with torch.no_grad():
        expected = weight_net.reader(torch.from_numpy(shape_points)).numpy()
    assert np.allclose(points, expected, atol=1e-5)  # a map that re-reads the shape map
    x = ((frames / 255.0 - meta.mean) / meta.std).astype(np.float32)[:, None]
    for runtime in ("onnx", "torchscript"):
        live = point_network(weight_net, runtime, threads=1)(x)
        assert np.allclose(live, points, atol=1e-4), runtime
    cached_points_are_the_networks(db, weight_path, tmp_path / "ck" / "embeddings")


def test_a_shared_map_is_the_shape_map_saved_for_the_weight_bins(tmp_path):
    db, said, shape_path, weight_path = weight_map_of_fold1(tmp_path)  # shares by default
    assert said[1] == (
        "[2/4] sharing weight fold 1 (cpu config: the map of shape_fold1_cpu_depth.pt, "
        "no training; its points of every frame, cached for the views: about a minute on 2 "
        "cores the first time) ..."
    )
    shape, weight = read_checkpoint(shape_path), read_checkpoint(weight_path)
    assert shape["state_dict"].keys() == weight["state_dict"].keys()  # no reader
    for key, value in shape["state_dict"].items():
        assert torch.equal(weight["state_dict"][key], value), key
    assert weight["meta"]["task"] == "weight" and weight["meta"]["share_map"]
    (row,) = weight["meta"]["history"]
    assert 0 <= row["val_triplet_accuracy"] <= 1
    cache = tmp_path / "ck" / "embeddings"
    points = cached_points_are_the_networks(db, weight_path, cache)
    shape_points = embed_database(db.index, [shape_path], None, cache)
    assert np.array_equal(points[["x", "y"]], shape_points[["x", "y"]])
