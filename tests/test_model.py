"""The network, the loss, training on a tiny database, checkpoints and embeddings."""

import dataclasses
import hashlib

import numpy as np
import pytest
import torch
from fake_database import make_fake_database
from trained_fixture import tiny_config

from garnet_viz.data.labels import LabelSet
from garnet_viz.model.checkpoint_meta import REQUIRED, CheckpointMeta
from garnet_viz.model.checkpoints import (
    FILE_DIGESTS,
    CheckpointMismatch,
    check_compatible,
    file_digest,
    load_checkpoint,
    read_checkpoint,
    read_checkpoint_meta,
    save_checkpoint,
)
from garnet_viz.model.configs import get_config, with_overrides
from garnet_viz.model.dataset import split_sequences
from garnet_viz.model.embeddings import embed_database
from garnet_viz.model.network import GarNet, freeze_backbone, load_backbone_weights
from garnet_viz.model.training import TrainRequest, train
from garnet_viz.model.triplets import (
    batch_all_loss,
    random_offline_triplets,
    triplet_accuracy,
    triplet_loss,
)
from garnet_viz.pipeline.database import open_database


def test_backbone_parameter_count_and_forward_backward():
    model = GarNet(64)
    assert sum(p.numel() for p in model.backbone.parameters()) == 11_170_240
    assert model.head[1].in_features == 512 * 2 * 2
    assert GarNet(256).head[1].in_features == 512 * 8 * 8  # the authors' head
    out = model(torch.randn(4, 1, 64, 64))
    assert out.shape == (4, 2)
    out.pow(2).sum().backward()
    assert model.backbone.conv1.weight.grad is not None


def test_loss_on_hand_computed_triplets():
    a = torch.tensor([[0.0, 0.0], [0.0, 0.0]])
    p = torch.tensor([[1.0, 0.0], [0.0, 0.5]])  # d(a,p) = 1 and 0.25
    n = torch.tensor([[0.0, 1.5], [3.0, 0.0]])  # d(a,n) = 2.25 and 9
    # max(0, 1 - 2.25 + 1) = 0 and max(0, 0.25 - 9 + 1) = 0
    assert triplet_loss(a, p, n).item() == pytest.approx(0.0)
    n = torch.tensor([[0.0, 1.0], [0.0, 0.0]])  # d(a,n) = 1 and 0
    assert triplet_loss(a, p, n).item() == pytest.approx(((1 - 1 + 1) + (0.25 - 0 + 1)) / 2)


def test_batch_all_loss_counts_only_violating_triplets():
    points = torch.tensor([[0.0, 0.0], [0.1, 0.0], [5.0, 0.0], [5.1, 0.0]])
    labels = torch.tensor([0, 0, 1, 1])
    loss, accuracy = batch_all_loss(points, labels)
    assert loss.item() == 0.0 and accuracy.item() == 1.0
    loss, accuracy = batch_all_loss(points, torch.tensor([0, 1, 0, 1]))
    # 8 triplets, 2 satisfied; the 6 violating ones lose 25.99 (x4) and 1.99 (x2)
    assert accuracy.item() == pytest.approx(0.25)
    assert loss.item() == pytest.approx((4 * 25.99 + 2 * 1.99) / 6, rel=1e-4)


def test_random_offline_triplets_follow_the_rules():
    labels = np.array([0, 0, 0, 1, 1, 2, 2, 2])
    triplets = random_offline_triplets(labels, np.random.default_rng(0))
    assert (triplets[:, 0] == np.arange(len(labels))).all()
    assert (labels[triplets[:, 1]] == labels).all() and (triplets[:, 1] != triplets[:, 0]).all()
    assert (labels[triplets[:, 2]] != labels).all()


def _drawn_triplet_accuracy(points: np.ndarray, labels: np.ndarray) -> float:
    """Every valid triplet by brute force, each weighted by its chance under the earlier
    sample (uniform anchor; positive uniform over the anchor's label, self dropped;
    negative uniform over all frames, same label dropped): 1 / (size of the anchor's label)."""
    d = ((points[:, None] - points[None]) ** 2).sum(-1)
    hits = total = 0.0
    for a, label in enumerate(labels):
        weight = 1 / (labels == label).sum()
        for p in np.flatnonzero((labels == label) & (np.arange(len(labels)) != a)):
            for n in np.flatnonzero(labels != label):
                hits += weight * (d[a, p] < d[a, n])
                total += weight
    return hits / total


def test_triplet_accuracy_is_exact_over_every_triplet():
    rng = np.random.default_rng(3)
    labels = np.array([0] * 7 + [1] * 4 + [2] * 2 + [3])  # unbalanced, one label alone
    points = rng.integers(0, 4, (len(labels), 2)).astype(float)  # many ties, which fail
    expected = _drawn_triplet_accuracy(points, labels)
    assert 0.3 < expected < 0.9
    for chunk in (1, 3, 256):  # however the anchors are cut into chunks
        assert triplet_accuracy(points, labels, chunk=chunk) == pytest.approx(expected, abs=1e-12)
    apart = np.array([[0.0, 0.0], [0.1, 0.0], [5.0, 0.0], [5.1, 0.0]])
    assert triplet_accuracy(apart, np.array([0, 0, 1, 1])) == 1.0
    assert triplet_accuracy(apart, np.array([0, 1, 0, 1])) == pytest.approx(0.25)
    assert triplet_accuracy(np.zeros((4, 2)), np.array([0, 0, 1, 1])) == 0.0  # ties fail
    assert np.isnan(triplet_accuracy(apart, np.zeros(4)))


def test_torchvision_format_weights_load_and_freeze(tmp_path):
    source = GarNet(64).backbone.state_dict()
    state = {k: v.clone() for k, v in source.items()}
    state["conv1.weight"] = torch.randn(64, 3, 7, 7)  # torchvision's RGB stem
    state["fc.weight"], state["fc.bias"] = torch.randn(1000, 512), torch.randn(1000)
    torch.save(state, tmp_path / "resnet18.pth")
    model = GarNet(64)
    load_backbone_weights(model, tmp_path / "resnet18.pth")
    assert torch.allclose(model.backbone.conv1.weight, state["conv1.weight"].sum(1, keepdim=True))
    assert torch.equal(model.backbone.layer3[1].bn2.running_var, state["layer3.1.bn2.running_var"])
    freeze_backbone(model)
    trainable = {n for n, p in model.named_parameters() if p.requires_grad}
    assert "backbone.conv1.weight" in trainable
    assert "backbone.layer1.0.conv1.weight" not in trainable
    assert "head.1.weight" in trainable
    torch.save({"conv1.weight": torch.randn(64, 3, 7, 7)}, tmp_path / "bad.pth")
    with pytest.raises(ValueError, match="not a ResNet-18 state dict"):
        load_backbone_weights(GarNet(64), tmp_path / "bad.pth")


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    root = make_fake_database(
        tmp_path_factory.mktemp("db"),
        shapes=("jeans", "towels"),
        garments=2,
        videos=3,
        frames=6,
        size=(32, 24),
        rgb=False,
    )
    db = open_database(root)
    out = tmp_path_factory.mktemp("ck")
    # a network of its own backbone: what every training does, whichever the task
    config = dataclasses.replace(tiny_config(), backbone_from="")
    request = TrainRequest("weight", db.fold(1), config, out=out)
    return db, request, train(db.index, db.labels, request, progress=False)


def test_fold_isolation_no_test_garment_reaches_training(trained):
    db, request, _ = trained
    splits = split_sequences(db.index, request.fold)
    garments = db.index.sequences.garment_id
    assert set(garments[splits["train"]]) | set(garments[splits["val"]]) == set(request.fold.train)
    assert not set(garments[splits["train"]]) & set(request.fold.test)
    assert set(db.index.sequences.loc[splits["val"]].video) == {3}  # whole held-out videos
    assert not set(splits["train"]) & set(splits["val"])


def test_validation_garments_are_unseen_in_training_and_marked_in_the_points(tmp_path):
    root = make_fake_database(
        tmp_path / "db", shapes=("jeans", "towels"), garments=3, videos=2, frames=4, rgb=False
    )
    db = open_database(root)
    fold = db.fold(1)
    held = TrainRequest("shape", fold, tiny_config(), out=tmp_path, validation="garments")
    meta = read_checkpoint_meta(train(db.index, db.labels, held, progress=False))
    assert meta.validation_garments == ["jeans_3", "towels_3"]
    assert meta.train_garments == ["jeans_2", "towels_2"]
    splits = split_sequences(db.index, fold, "garments", {g: g[0] for g in fold.train})
    garments = db.index.sequences.garment_id
    assert set(garments[splits["val"]]) == {"jeans_3", "towels_3"}
    assert set(garments[splits["train"]]) == {"jeans_2", "towels_2"}
    table = embed_database(db.index, [held.path], None)
    sides = table.groupby("garment_id").split.first().to_dict()
    assert sides == {
        "jeans_1": "test", "towels_1": "test",  # the fold's test garments unchanged
        "jeans_2": "train", "towels_2": "train",
        "jeans_3": "val", "towels_3": "val",
    }  # fmt: skip
    with pytest.raises(ValueError, match="validation 'frames'"):
        TrainRequest("shape", fold, tiny_config(), validation="frames")


def test_config_overrides_parse_by_field_type_and_name_bad_ones():
    config = with_overrides(
        get_config("cpu"), {"input_size": "96", "scale": "0.1", "mining": "batch-all"}
    )
    assert (config.input_size, config.scale, config.name) == (96, 0.1, "cpu")
    with pytest.raises(ValueError, match="unknown training setting 'size'"):
        with_overrides(config, {"size": "96"})
    with pytest.raises(ValueError, match="input_size='big': expected int"):
        with_overrides(config, {"input_size": "big"})
    assert with_overrides(config, {"input_size": "40"}).input_size == 40
    with pytest.raises(ValueError, match="bad input_size 31"):  # below the backbone's 32
        with_overrides(config, {"input_size": "31"})
    with pytest.raises(ValueError, match="bad scale 1.5"):
        with_overrides(config, {"scale": "1.5"})
    assert with_overrides(config, {"frozen_stem": "True"}).frozen_stem is True
    assert with_overrides(config, {"frozen_stem": "false"}).frozen_stem is False
    with pytest.raises(ValueError, match="frozen_stem='no': expected bool"):
        with_overrides(config, {"frozen_stem": "no"})


def test_a_network_trains_and_maps_every_frame_at_an_input_size_between_multiples_of_32(
    tmp_path,
):
    root = make_fake_database(
        tmp_path / "db", shapes=("jeans", "towels"), garments=3, videos=2, frames=6, rgb=False
    )
    db = open_database(root)
    config = with_overrides(tiny_config(), {"input_size": "40"})
    path = train(db.index, db.labels, TrainRequest("shape", db.fold(1), config, out=tmp_path))
    model, meta = load_checkpoint(path)
    assert meta.input_size == model.input_size == 40
    table = embed_database(db.index, [path], db.labels.fingerprint)
    assert len(table) == len(db.index.frames[db.index.frames.modality == "depth"])
    assert np.isfinite(table[["x", "y"]].to_numpy()).all()


def test_zoom_augmentation_resizes_the_garment_about_the_centre():
    from garnet_viz.model.training import training_inputs

    frames = np.zeros((2, 32, 32), np.uint8)
    frames[:, 12:20, 12:20] = 255  # an 8x8 garment in the middle
    config = with_overrides(get_config("cpu"), {"noise": "0", "hflip": "0", "scale": "0.5"})
    x = training_inputs(frames, 0.0, 1.0, config, np.random.default_rng(0))
    area = (x[:, 0] > 0.5).sum((1, 2)).numpy()
    factors = 1 + np.random.default_rng(0).uniform(-0.5, 0.5, 2)
    assert np.allclose(area, 64 * factors**2, rtol=0.35)  # area scales with the factor squared
    assert x[:, 0, 15:17, 15:17].min() > 0.5  # still centred


def test_stretch_augmentation_changes_the_width_alone():
    from garnet_viz.model.training import training_inputs

    frames = np.zeros((3, 32, 32), np.uint8)
    frames[:, 12:20, 12:20] = 255  # an 8x8 garment in the middle
    overrides = {"noise": "0", "hflip": "0", "scale": "0", "stretch": "0.5"}
    config = with_overrides(get_config("cpu"), overrides)
    x = training_inputs(frames, 0.0, 1.0, config, np.random.default_rng(1))[:, 0] > 0.5
    widths = 1 + np.random.default_rng(1).uniform(-0.5, 0.5, 3)
    assert np.allclose(x.any(1).sum(1).numpy(), 8 * widths, atol=1.5)  # columns: wider/narrower
    assert (x.any(2).sum(1).numpy() == 8).all()  # rows: the height kept


def test_checkpoint_round_trip_and_mismatch_refusal(trained):
    db, request, path = trained
    model, meta = load_checkpoint(path)
    assert meta.task == "weight" and meta.fold == 1 and meta.epochs == 2
    assert meta.class_names == ["light", "medium", "heavy"]
    assert meta.train_garments == list(request.fold.train)
    assert model.mirror_average and meta.train_config["mirror_average"]  # the cpu recipe
    raw = torch.load(path, weights_only=True)
    reloaded = GarNet(32, mirror_average=True)
    reloaded.load_state_dict(raw["state_dict"])
    x = torch.rand(2, 1, 32, 32)
    assert torch.equal(model(x), reloaded.eval()(x))
    check_compatible(meta, db.index.fingerprint, db.labels.fingerprint)
    with pytest.raises(CheckpointMismatch, match="trained on database"):
        check_compatible(meta, "0123456789abcdef", db.labels.fingerprint)
    relabelled = LabelSet({**db.labels.weight, "jeans_1": "light"}, "edit")
    with pytest.raises(CheckpointMismatch, match="weight labels"):
        check_compatible(meta, db.index.fingerprint, relabelled.fingerprint)


def test_interrupted_training_resumes_to_the_same_weights(trained, tmp_path, monkeypatch):
    import garnet_viz.model.training as training

    db, request, path = trained
    again = TrainRequest(request.task, request.fold, request.config, out=tmp_path)
    real_epoch, calls = training._train_epoch, []

    def crash_on_second_epoch(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real_epoch(*args, **kwargs)

    monkeypatch.setattr(training, "_train_epoch", crash_on_second_epoch)
    with pytest.raises(KeyboardInterrupt):
        train(db.index, db.labels, again, progress=False)
    partial = again.path.with_suffix(".partial.pt")
    assert torch.load(partial, weights_only=True)["meta"]["epochs"] == 1
    monkeypatch.setattr(training, "_train_epoch", real_epoch)
    resumed = torch.load(train(db.index, db.labels, again, progress=False), weights_only=True)
    assert not partial.exists() and resumed["meta"]["epochs"] == 2
    first = torch.load(path, weights_only=True)  # the same request, never interrupted
    for key, value in first["state_dict"].items():
        assert torch.allclose(value.float(), resumed["state_dict"][key].float()), key


def test_embedding_cache_hit_and_miss(trained, tmp_path):
    db, _, path = trained
    table = embed_database(db.index, [path], db.labels.fingerprint, tmp_path)
    assert set(table.columns) >= {"sequence", "frame", "fold", "task", "x", "y", "split"}
    assert len(table) == len(db.index.frames)
    assert set(table[table.split == "test"].garment_id) == {"jeans_1", "towels_1"}
    cached = list(tmp_path.glob("embeddings_*.parquet"))
    assert len(cached) == 1
    mtime = cached[0].stat().st_mtime_ns
    again = embed_database(db.index, [path], db.labels.fingerprint, tmp_path)
    assert cached[0].stat().st_mtime_ns == mtime  # a hit: nothing recomputed or rewritten
    assert np.allclose(again[["x", "y"]], table[["x", "y"]])
    other = tmp_path / "other.pt"
    other.write_bytes(path.read_bytes() + b"")
    embed_database(db.index, [other], db.labels.fingerprint, tmp_path)
    assert len(list(tmp_path.glob("embeddings_*.parquet"))) == 2  # another key: a miss


def test_points_come_from_the_garment_window_the_network_trained_on(trained):
    from garnet_viz.data.frames import load_frames_parallel
    from garnet_viz.model.embeddings import embed_frames

    db, request, path = trained
    model, meta = load_checkpoint(path)
    assert meta.garment_window == request.config.garment_window == get_config("cpu").garment_window
    table = embed_database(db.index, [path], db.labels.fingerprint)
    rows = db.index.frames[db.index.frames.modality == "depth"].sort_values(["sequence", "frame"])
    for window, same in ((meta.garment_window, True), (0.0, False)):
        frames = load_frames_parallel(list(rows.path), meta.input_size, window=window)
        points = embed_frames(model, frames, meta.mean, meta.std)
        assert np.allclose(points, table[["x", "y"]], atol=1e-5) is same


def _recording(train_config: dict, task: str | None = None) -> CheckpointMeta:
    """Metadata that records ``train_config`` (and ``task``), the rest left empty."""
    stored = dict.fromkeys(REQUIRED) | {"task": task, "train_config": train_config}
    return CheckpointMeta.from_dict(stored)


def test_recipe_changes_count_a_setting_a_checkpoint_predates_at_its_default():
    from garnet_viz.pipeline.models import recipe_changes

    config = get_config("cpu")
    recorded = config.as_dict()
    assert recipe_changes(_recording(recorded), config) == {}
    del recorded["garment_window"]  # a checkpoint written before the window existed
    assert recipe_changes(_recording(recorded), config) == {
        "garment_window": (0.0, config.garment_window)
    }
    before = {k: v for k, v in config.as_dict().items() if k != "backbone_from"}
    assert recipe_changes(_recording(before, "shape"), config) == {}
    assert recipe_changes(_recording(before, "weight"), config) == {"backbone_from": ("", "shape")}


@pytest.mark.parametrize("mirror_average", [False, True])
def test_fast_inference_gives_the_same_points(mirror_average):
    from garnet_viz.model.embeddings import embed_frames

    torch.manual_seed(0)
    model = GarNet(64, mirror_average=mirror_average)
    model.train()
    for _ in range(3):  # give BatchNorm non-trivial running statistics
        model(torch.rand(8, 1, 64, 64) * 3)
    frames = (np.random.default_rng(0).random((10, 64, 64)) * 255).astype(np.uint8)
    fast = embed_frames(model, frames, 0.1, 0.2)
    assert model.training  # the caller's model is untouched
    with torch.no_grad():
        x = (torch.from_numpy(frames).float().div(255).unsqueeze(1) - 0.1) / 0.2
        eager = model.eval()(x).numpy()
    assert np.allclose(fast, eager, rtol=1e-4, atol=1e-4)


@pytest.mark.parametrize("mirror_average", [False, True])
@pytest.mark.parametrize("runtime", ["onnx", "torchscript"])
def test_live_runtimes_give_the_eager_points_at_any_batch(runtime, mirror_average):
    from garnet_viz.model.inference import point_network

    torch.manual_seed(0)
    model = GarNet(32, mirror_average=mirror_average)
    model.train()
    for _ in range(3):  # give BatchNorm non-trivial running statistics
        model(torch.rand(8, 1, 32, 32) * 3)
    network = point_network(model, runtime, threads=1)
    assert model.training  # the caller's model is untouched
    frames = torch.rand(5, 1, 32, 32) * 2 - 1
    with torch.no_grad():
        eager = model.eval()(frames).numpy()
    for batch in (1, 5):
        points = network(frames[:batch].numpy())
        assert points.shape == (batch, 2)
        assert np.allclose(points, eager[:batch], rtol=1e-4, atol=1e-5)


def test_mirror_average_gives_a_frame_and_its_mirror_image_one_point_in_use_only():
    torch.manual_seed(0)
    mirrored = GarNet(32, mirror_average=True)
    with torch.no_grad():
        for _ in range(3):  # give BatchNorm non-trivial running statistics
            mirrored.train()(torch.rand(8, 1, 32, 32) * 3)
    plain = GarNet(32)
    plain.load_state_dict(mirrored.state_dict())
    x = torch.rand(4, 1, 32, 32)
    with torch.no_grad():
        # training sees each frame once, as the plain network does
        assert torch.equal(mirrored.train()(x), plain.train()(x))
        mirrored.eval(), plain.eval()
        both = (plain(x) + plain(x.flip(-1))) / 2
        assert torch.allclose(mirrored(x), both, atol=1e-6)
        assert torch.allclose(mirrored(x.flip(-1)), mirrored(x), atol=1e-6)
        assert not torch.allclose(plain(x.flip(-1)), plain(x), atol=1e-3)


def test_a_checkpoint_written_before_mirror_averaging_is_used_as_it_was(trained, tmp_path):
    from garnet_viz.model.checkpoints import read_checkpoint, save_checkpoint

    _, _, path = trained
    state = read_checkpoint(path)
    del state["meta"]["train_config"]["mirror_average"]
    old = tmp_path / path.name
    save_checkpoint(old, load_checkpoint(path)[0], state["meta"])
    assert not load_checkpoint(old)[0].mirror_average


def test_unknown_runtime_is_refused():
    from garnet_viz.model.inference import point_network

    with pytest.raises(ValueError, match="runtime 'tensorrt'"):
        point_network(GarNet(32), "tensorrt")


def test_training_inputs_mirror_frames_only_when_asked():
    from dataclasses import replace

    from garnet_viz.model.training import training_inputs

    config = replace(get_config("cpu"), noise=0.0, scale=0.0)
    frames = np.zeros((4, 8, 8), np.uint8)
    frames[:, :, 0] = 255  # a bright left column
    rng = np.random.default_rng(0)
    kept = training_inputs(frames, 0.0, 1.0, replace(config, hflip=0.0), rng)
    mirrored = training_inputs(frames, 0.0, 1.0, replace(config, hflip=1.0), rng)
    assert (kept[:, 0, :, 0] == 1).all() and (kept[:, 0, :, -1] == 0).all()
    assert (mirrored[:, 0, :, -1] == 1).all() and (mirrored[:, 0, :, 0] == 0).all()


def test_a_checkpoint_rewritten_in_place_is_embedded_again(trained, tmp_path):
    db, _, path = trained
    checkpoint, cache = tmp_path / "net.pt", tmp_path / "cache"
    checkpoint.write_bytes(path.read_bytes())
    first = embed_database(db.index, [checkpoint], db.labels.fingerprint, cache)
    assert read_checkpoint_meta(checkpoint) == load_checkpoint(checkpoint)[1]
    model, meta = load_checkpoint(checkpoint)
    with torch.no_grad():
        for parameter in model.parameters():
            parameter.mul_(1.5)
    save_checkpoint(checkpoint, model, meta)  # another network under the same name
    memo = cache / FILE_DIGESTS
    assert file_digest(checkpoint, memo) == hashlib.sha256(checkpoint.read_bytes()).hexdigest()
    second = embed_database(db.index, [checkpoint], db.labels.fingerprint, cache)
    assert len(list(cache.glob("embeddings_*.parquet"))) == 2  # not the old table
    assert not np.allclose(first[["x", "y"]], second[["x", "y"]])


def test_bf16_training_trains_and_records_its_precision(trained, tmp_path):

    db, request, _ = trained
    config = dataclasses.replace(request.config, precision="bf16", epochs=1)
    bf16 = TrainRequest(request.task, request.fold, config, out=tmp_path)
    meta = read_checkpoint_meta(train(db.index, db.labels, bf16, progress=False))
    assert meta.train_config["precision"] == "bf16"
    assert np.isfinite(meta.history[-1]["loss"])
    with pytest.raises(ValueError, match="bad precision 'fp16'"):
        dataclasses.replace(request.config, precision="fp16")


def test_a_trial_on_validation_garments_never_replaces_the_shipped_networks(tmp_path):
    from garnet_viz.cli import main

    shipped = tmp_path / "checkpoints"
    shipped.mkdir()
    (shipped / "shape_fold1_cpu_depth.pt").write_bytes(b"the network the views use")
    args = ["train", str(tmp_path / "db"), "--validation", "garments"]
    with pytest.MonkeyPatch.context() as patch:
        patch.chdir(tmp_path)
        with pytest.raises(SystemExit, match="give it its own --out DIR"):
            main(args)
        with pytest.raises(SystemExit, match="give it its own --out DIR"):
            main([*args, "--out", str(shipped)])  # the same folder, spelled absolute
    assert (shipped / "shape_fold1_cpu_depth.pt").read_bytes() == b"the network the views use"


def test_weight_networks_take_the_folds_shape_network_as_a_frozen_backbone(tmp_path):
    from garnet_viz.pipeline.models import TrainJob, ensure_models, missing_requests

    root = make_fake_database(
        tmp_path / "db",
        shapes=("jeans", "towels", "t-shirts"),
        garments=3,
        videos=2,
        frames=6,
        rgb=False,
    )
    db = open_database(root)
    # a weight network of its own (the cpu config shares the shape map instead)
    tiny = {"steps_per_epoch": "2", "batch": "4", "input_size": "32", "share_map": "false"}
    out = tmp_path / "ck"
    job = TrainJob(["weight"], [1], epochs=1, out=out, overrides=tiny)
    shape_path = out / "shape_fold1_cpu_depth.pt"
    planned = job.requests(db)  # the shape network first, as it is missing
    assert [(r.task, r.path) for r in planned] == [
        ("shape", shape_path),
        ("weight", out / "weight_fold1_cpu_depth.pt"),
    ]
    assert planned[1].backbone_from == shape_path
    said = []
    assert ensure_models(db, job, report=said.append) == [shape_path, planned[1].path]
    assert said[0].startswith("[2/4] training shape fold 1 (cpu config: 1 epochs of 2 steps;")
    assert "on the frozen backbone of shape_fold1_cpu_depth.pt" in said[1]
    weight_path = planned[1].path
    shape, weight = read_checkpoint(shape_path), read_checkpoint(weight_path)
    assert weight["meta"]["backbone_from"] == str(shape_path) and weight["meta"]["frozen"]
    for name in ("backbone.layer1.0.conv1.weight", "backbone.layer4.1.bn2.weight"):
        assert torch.equal(weight["state_dict"][name], shape["state_dict"][name])  # frozen
    assert not torch.equal(
        weight["state_dict"]["head.5.weight"], shape["state_dict"]["head.5.weight"]
    )
    assert [r.task for r in job.requests(db)] == ["weight"]  # kept, not retrained
    assert missing_requests(db, job) == []
    # a trial on validation garments gets a shape network of its own, without them
    trial = dataclasses.replace(job, validation="garments", out=tmp_path / "trial")
    source = trial.requests(db)[0]
    assert source.path == tmp_path / "trial" / "backbones-for-weight" / "shape_fold1_cpu_depth.pt"
    assert set(source.fold.train) < set(db.fold(1).train)
    # a backbone that trained on garments the network does not train on is refused by name
    other_fold = dataclasses.replace(planned[1], fold=db.fold(2), out=tmp_path / "other")
    with pytest.raises(ValueError, match="trained on jeans_2, t-shirts_2, towels_2, which"):
        train(db.index, db.labels, other_fold, progress=False)
    with pytest.raises(ValueError, match="give backbone_from"):
        TrainRequest("weight", db.fold(1), planned[1].config)


def test_a_frozen_stem_keeps_every_backbone_tensor_of_the_source_network(tmp_path):
    from garnet_viz.pipeline.models import TrainJob, ensure_models

    root = make_fake_database(
        tmp_path / "db", shapes=("jeans", "towels"), garments=3, videos=2, frames=6, rgb=False
    )
    db = open_database(root)
    tiny = {"steps_per_epoch": "2", "batch": "4", "input_size": "32", "share_map": "false"}
    networks = {}
    for stem in ("false", "true"):
        job = TrainJob(["weight"], [1], epochs=1, out=tmp_path / stem,
                       overrides={**tiny, "frozen_stem": stem})  # fmt: skip
        shape_path, weight_path = ensure_models(db, job, report=lambda _: None)
        networks[stem] = read_checkpoint(shape_path), read_checkpoint(weight_path)
    shape, weight = networks["true"]
    backbone = [k for k in shape["state_dict"] if k.startswith("backbone.")]
    changed = [
        k for k in backbone if not torch.equal(weight["state_dict"][k], shape["state_dict"][k])
    ]
    assert changed == []  # conv1 and the batch-norm statistics included
    assert not torch.equal(
        weight["state_dict"]["head.5.weight"], shape["state_dict"]["head.5.weight"]
    )
    shape, weight = networks["false"]  # the authors' way: conv1 trains, statistics follow the data
    for name in ("backbone.conv1.weight", "backbone.bn1.running_mean"):
        assert not torch.equal(weight["state_dict"][name], shape["state_dict"][name])
