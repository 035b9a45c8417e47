"""CheckpointMeta: a checkpoint's stored metadata read as one record, the defaults for
older files supplied in one place, and written back as it was stored."""

import dataclasses
import pickle
import subprocess
import sys
from pathlib import Path

import pytest
import torch

from garnet_viz.model.checkpoint_meta import CheckpointMeta
from garnet_viz.model.checkpoints import read_checkpoint_meta
from garnet_viz.model.configs import get_config

TOP = Path(__file__).resolve().parent.parent

# the keys the first checkpoints recorded (training as of 2026-12-13), in their order
FIRST = {
    "task": "weight",
    "fold": 2,
    "config": "cpu",
    "modality": "depth",
    "input_size": 64,
    "class_names": ["light", "medium", "heavy"],
    "label_fingerprint": "abc",
    "label_source": "labels.csv",
    "database_fingerprint": "0123456789abcdef",
    "train_garments": ["jeans_2"],
    "test_garments": ["jeans_1"],
    "mean": 0.25,
    "std": 0.5,
    "train_config": {"name": "cpu", "epochs": 2},
    "backbone_weights": "",
    "frozen": False,
    "version": "0.1.0",
    "epochs": 2,
    "train_seconds": 3.5,
    "history": [{"epoch": 1, "loss": 0.5}],
}


def test_a_checkpoint_from_before_the_later_keys_reads_with_the_values_it_was_used_with():
    meta = CheckpointMeta.from_dict(FIRST)
    assert meta.seed == get_config("cpu").seed  # no seed recorded: the config's own
    assert (meta.garment_window, meta.point_heads, meta.share_map) == (0.0, 0, False)
    assert (meta.kernels, meta.imported_from, meta.backbone_from) == (None, None, "")
    assert (meta.validation, meta.validation_garments) == ("videos", [])
    assert not meta.mirror_average


def test_a_seed_recorded_only_in_the_training_settings_is_the_networks_seed():
    stored = {**FIRST, "train_config": {"name": "cpu", "seed": 7}}
    assert CheckpointMeta.from_dict(stored).seed == 7
    assert CheckpointMeta.from_dict({**stored, "seed": 9}).seed == 9


def test_metadata_is_written_back_with_the_keys_and_order_it_was_stored_with():
    stored = {"kernels": "avx2", **FIRST, "note from elsewhere": [1, 2]}
    meta = CheckpointMeta.from_dict(stored)
    assert meta.extra == {"note from elsewhere": [1, 2]}
    written = meta.as_dict()
    assert written == stored and list(written) == list(stored)  # no default added
    assert "seed" not in written and "garment_window" not in written


def test_every_trained_checkpoints_metadata_is_written_back_byte_for_byte(trained):
    _, checkpoints = trained
    paths = sorted(checkpoints.glob("*.pt"))
    assert paths
    for path in paths:
        stored = torch.load(path, map_location="cpu", weights_only=True)["meta"]
        written = read_checkpoint_meta(path).as_dict()
        assert pickle.dumps(written) == pickle.dumps(stored), path.name


def test_a_record_owns_its_values_and_a_changed_copy_writes_the_change():
    stored = {**FIRST, "train_garments": ["jeans_2"]}
    meta = CheckpointMeta.from_dict(stored)
    stored["train_garments"].append("towels_2")
    assert meta.train_garments == ["jeans_2"]
    changed = dataclasses.replace(meta, epochs=5)
    assert changed.as_dict()["epochs"] == 5 and meta.as_dict()["epochs"] == 2


def test_metadata_without_a_key_every_checkpoint_records_is_refused_naming_it():
    stored = {k: v for k, v in FIRST.items() if k not in ("fold", "mean")}
    with pytest.raises(ValueError, match=r"^net\.pt: its metadata records no fold, mean$"):
        CheckpointMeta.from_dict(stored, source="net.pt")


def test_the_metadata_record_imports_no_torch():
    code = "import sys, garnet_viz.model.checkpoint_meta; print('torch' in sys.modules)"
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=TOP
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False"]
