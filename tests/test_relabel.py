"""Versioned weight labels: atomic history, revert, refusals, and exact recomputation."""

import dataclasses
import re
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from rrd_table import read_rrd

from garnet_viz.analysis.evaluation import DecisionRules, fold_map
from garnet_viz.cli import main
from garnet_viz.data.label_store import LabelStore, labels_payload, with_overrides, with_thresholds
from garnet_viz.data.labels import LabelSet
from garnet_viz.data.problems import LabelError

LABELS = LabelSet(
    {
        "jeans_1": "heavy",
        "jeans_2": "medium",
        "towels_1": "light",
        "towels_2": "heavy",
        "shirts_1": "light",
        "shirts_2": "medium",
    },
    "grams",
    (175.0, 300.0),
    {
        "jeans_1": 400,
        "jeans_2": 250,
        "towels_1": 90,
        "towels_2": 320,
        "shirts_1": 150,
        "shirts_2": 200,
    },
)


def test_every_edit_is_a_version_and_revert_is_byte_identical(tmp_path):
    store = LabelStore(tmp_path / "labels")
    first = store.commit(LABELS, "initial")
    second = store.commit(with_overrides(LABELS, {"towels_1": "medium"}), "towel is thick")
    assert store.head() == 2 and second.parent == 1
    assert store.diff(1, 2) == [("towels_1", "light", "medium")]
    third = store.revert(1)
    assert third.number == 3 and third.parent == 2 and store.numbers() == [1, 2, 3]
    assert labels_payload(third.labels) == labels_payload(first.labels)
    assert third.labels.fingerprint == first.labels.fingerprint
    assert store.read(2).note == "towel is thick"  # nothing lost
    assert store.unchanged(first.labels) and not store.unchanged(second.labels)


def test_label_files_honour_the_umask_so_a_lab_can_share_them(tmp_path):
    import os

    old = os.umask(0o022)
    try:
        store = LabelStore(tmp_path / "labels")
        store.commit(LABELS, "initial")
    finally:
        os.umask(old)
    for path in (tmp_path / "labels").iterdir():
        assert path.stat().st_mode & 0o777 == 0o644, path


def test_a_crash_while_writing_leaves_the_previous_version_current(tmp_path, monkeypatch):
    import garnet_viz.data.atomic as atomic

    store = LabelStore(tmp_path / "labels")
    store.commit(LABELS, "initial")
    before = (tmp_path / "labels" / "v0001.json").read_bytes()

    def crash(*args, **kwargs):
        raise OSError("disk pulled out")

    monkeypatch.setattr(atomic.os, "replace", crash)
    with pytest.raises(OSError, match="disk pulled out"):
        store.commit(with_overrides(LABELS, {"jeans_2": "heavy"}), "lost edit")
    monkeypatch.undo()
    assert store.head() == 1 and store.numbers() == [1]
    assert (tmp_path / "labels" / "v0001.json").read_bytes() == before
    assert not list((tmp_path / "labels").glob("*.tmp"))


def test_empty_bins_and_bad_thresholds_are_refused(tmp_path):
    store = LabelStore(tmp_path / "labels")
    store.commit(LABELS, "initial")
    with pytest.raises(LabelError, match="weight bin\\(s\\) light would hold no garment"):
        store.commit(with_overrides(LABELS, {"towels_1": "medium", "shirts_1": "medium"}), "x")
    with pytest.raises(LabelError, match="not increasing"):
        with_thresholds(LABELS, (300, 175))
    with pytest.raises(LabelError, match="unknown garment 'hats_1'"):
        with_overrides(LABELS, {"hats_1": "light"})
    assert store.numbers() == [1]


def fake_weight_embeddings():
    """One fold (garment 2 tested), points clustered by garment."""
    rng = np.random.default_rng(3)
    centre = {
        "jeans_1": (4, 4),
        "towels_1": (-4, 0),
        "shirts_1": (-4, -1),
        "jeans_2": (4, 3),
        "towels_2": (4, 5),
        "shirts_2": (0, -4),
    }
    rows = []
    for gid, c in centre.items():
        split = "test" if gid.endswith("_2") else "train"
        for frame in range(1, 31):
            x, y = np.add(c, rng.normal(0, 0.3, 2))
            rows.append((f"{gid}_video_01", frame, gid, 1, "weight", "depth", x, y, split))
    return pd.DataFrame(
        rows,
        columns=["sequence", "frame", "garment_id", "fold", "task", "modality", "x", "y", "split"],
    )


def test_moving_one_garment_changes_exactly_its_clusters():
    table = fake_weight_embeddings()
    classes = ("light", "medium", "heavy")
    moved = with_overrides(LABELS, {"shirts_1": "medium"})  # a training garment
    maps = [
        fold_map(table, classes, lambda g, lab=lab: classes.index(lab.bin_of(g)), DecisionRules())
        for lab in (LABELS, moved)
    ]
    before, after = (m.regions.regions for m in maps)
    heavy = classes.index("heavy")
    assert before[heavy].level == after[heavy].level  # the untouched bin is the same
    assert np.array_equal(before[heavy].centre, after[heavy].centre)
    light, medium = classes.index("light"), classes.index("medium")
    assert not np.allclose(before[light].centre, after[light].centre)
    assert before[medium].is_empty and not after[medium].is_empty


def test_relabel_command_versions_and_reports(trained_copy, capsys):
    root, checkpoints = trained_copy
    common = [str(root), "--checkpoints", str(checkpoints)]
    assert main(["relabel", *common, "--set", "towels_1=medium", "--note", "thick"]) == 0
    out = capsys.readouterr().out
    assert "wrote label version 2 (parent 1)" in out
    assert "towels_1" in out and "1 garment(s) moved bin" in out
    # towels_1 left fold 2 one light shape; fold 1 trains no light garment at all
    assert "note: fold 1: no training garment is light, so t-shirts_1 (light, tested)" in out
    assert "note: fold 2: light is trained on t-shirts alone (1 garment)" in out
    assert "knowing each garment's shape alone gives held-out triplet accuracy" in out
    assert "weight accuracy (%) per bin, before and after" in out
    # six test garments, too few a class for a garment interval: the videos' beside it
    assert re.search(r"\naverage +6 +\d+\.\d +\(\d+\.\d-\d+\.\d\)", out)
    assert "fewer than 4 test garments over the folds (before " in out
    assert "garment bootstrap" in out and "McNemar p" in out
    assert main(["relabel", *common, "--list"]) == 0
    listing = capsys.readouterr().out
    assert "v1" in listing and "* v2" in listing and "thick" in listing
    assert main(["relabel", *common, "--revert", "v1", "--no-recompute"]) == 0  # as listed
    assert main(["relabel", *common, "--diff", "v1", "3"]) == 0
    assert "0 garment(s) differ" in capsys.readouterr().out
    assert main(["relabel", *common, "--show", "v2"]) == 0
    assert "towels_1       medium" in capsys.readouterr().out
    assert main(["relabel", *common, "--revert", "1"]) == 0  # v3 holds v1's labels already
    assert "labels unchanged" in capsys.readouterr().out
    assert sorted(p.name for p in (root / "labels").glob("v*.json"))[-1] == "v0003.json"
    assert main(["relabel", *common, "--show", "version3"]) == 2
    assert "expected a number such as 3 or v3" in capsys.readouterr().err
    assert main(["relabel", *common, "--thresholds", "300,175"]) == 2
    assert "not increasing" in capsys.readouterr().err


def test_relabel_suggests_and_logs_before_and_after(trained_copy, tmp_path, capsys):
    root, checkpoints = trained_copy
    common = [str(root), "--checkpoints", str(checkpoints)]
    assert main(["relabel", *common, "--suggest"]) == 0
    out = capsys.readouterr().out
    assert "garments ranked by how much" in out
    assert "towels_1" in out and "margin" in out
    rrd = tmp_path / "relabel.rrd"
    assert (
        main(
            [
                "relabel",
                *common,
                "--set",
                "jeans_2=light",
                "--save",
                str(rrd),
                "--sequence",
                "jeans_1_video_01",
            ]
        )
        == 0
    )
    table = read_rrd(rrd, "garnet_viz")  # the overview recording, updated in place
    for root_path in ("/relabel/before", "/relabel/after", ""):
        assert f"{root_path}/fold1/weight/map/train:Points2D:class_ids" in table.columns
    sequence = read_rrd(rrd, "jeans_1_video_01")  # the open sequence's recording
    assert "/weight/votes/light:Scalars:scalars" in sequence.columns
    # fold 1 trains on the *_2 garments: jeans_2 moved from medium (1) to light (0)
    before = np.concatenate(
        table["/relabel/before/fold1/weight/map/train:Points2D:class_ids"]
        .dropna()
        .iloc[0:1]
        .tolist()
    )
    after = np.concatenate(
        table["/relabel/after/fold1/weight/map/train:Points2D:class_ids"]
        .dropna()
        .iloc[0:1]
        .tolist()
    )
    assert (before == 1).sum() > (after == 1).sum() and (after == 0).sum() > (before == 0).sum()


def train_own_weight_networks(root, checkpoints, folds=(1,)):
    """Replace the fixture's shared weight maps by weight networks of their own, trained
    as ``train --set share_map=false`` trains them (tiny: two epochs of two steps)."""
    import dataclasses

    from trained_fixture import tiny_config

    from garnet_viz.model.checkpoints import checkpoint_name
    from garnet_viz.model.training import TrainRequest, train
    from garnet_viz.pipeline.database import open_database

    db = open_database(root)
    config = dataclasses.replace(tiny_config(), share_map=False)
    for k in folds:
        shape = checkpoints / checkpoint_name("shape", k, "cpu", "depth")
        request = TrainRequest("weight", db.fold(k), config, out=checkpoints, backbone_from=shape)
        train(db.index, db.labels, request, progress=False)
    return [checkpoints / checkpoint_name("weight", k, "cpu", "depth") for k in folds]


def test_retrain_trains_each_weight_network_again_with_its_own_recipe(trained_copy):
    from garnet_viz.model.checkpoints import checkpoint_name, read_checkpoint_meta
    from garnet_viz.pipeline.database import open_database

    root, checkpoints = trained_copy
    # fold 1: a weight network of its own (share_map=false); fold 2: the shared map
    paths = [*train_own_weight_networks(root, checkpoints, folds=(1,))]
    paths.append(checkpoints / checkpoint_name("weight", 2, "cpu", "depth"))
    before = [read_checkpoint_meta(p) for p in paths]
    assert [m.train_config["share_map"] for m in before] == [False, True]
    common = [str(root), "--checkpoints", str(checkpoints)]
    assert main(["relabel", *common, "--set", "towels_1=medium", "--retrain"]) == 0
    labels = open_database(root).labels.fingerprint
    for path, old in zip(paths, before, strict=True):
        new = read_checkpoint_meta(path)
        assert new.label_fingerprint == labels != old.label_fingerprint
        # the same recipe (tiny, 32x32, two epochs of two steps), not the cpu config's
        assert new.train_config == old.train_config
        # the backbone: the fold's shape network in this folder (the copy's, not the original's)
        assert new.backbone_from == str(checkpoints / Path(old.backbone_from).name)
        training_figures = {"label_fingerprint", "label_source", "train_seconds", "history"}
        stored, before_stored = new.as_dict(), old.as_dict()
        changed = {k for k in stored if stored[k] != before_stored.get(k)}
        assert changed <= training_figures | {"backbone_from"}
    assert read_checkpoint_meta(paths[0]).epochs == 2  # trained again, not shared
    assert len(read_checkpoint_meta(paths[0]).history) == 2
    assert not list(checkpoints.glob("*.partial.pt"))


def test_a_retrain_job_rebuilds_every_recorded_setting(trained):
    from garnet_viz.model.checkpoints import checkpoint_name, read_checkpoint_meta
    from garnet_viz.pipeline.database import open_database
    from garnet_viz.pipeline.relabel import retrain_job

    root, checkpoints = trained
    path = checkpoints / checkpoint_name("weight", 1, "cpu", "depth")
    meta = read_checkpoint_meta(path)
    job = retrain_job(meta, checkpoints)
    assert job.overrides == {
        "epochs": "2",
        "steps_per_epoch": "2",
        "batch": "4",
        "input_size": "32",
    }
    request = job.requests(open_database(root))[-1]
    assert request.path == path and request.config.as_dict() == meta.train_config
    assert request.backbone_from == checkpoints / checkpoint_name("shape", 1, "cpu", "depth")


def test_a_retrain_refuses_a_setting_this_version_does_not_know(trained):
    from garnet_viz.model.checkpoints import checkpoint_name, read_checkpoint_meta
    from garnet_viz.pipeline.relabel import retrain_job

    root, checkpoints = trained
    meta = read_checkpoint_meta(checkpoints / checkpoint_name("weight", 1, "cpu", "depth"))
    meta = dataclasses.replace(meta, train_config={**meta.train_config, "dropout": 0.5})
    with pytest.raises(ValueError, match=r"weight fold 1 was trained with settings .*\(dropout\)"):
        retrain_job(meta, checkpoints)
