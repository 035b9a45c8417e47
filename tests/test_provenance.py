"""What made a result: the machine, the versions, the frames' digest, each network's file,
and the CPU kernel level, recorded and pinnable."""

import hashlib
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from fake_database import make_fake_database
from trained_fixture import opened

from garnet_viz.cli import main
from garnet_viz.data import index as index_module
from garnet_viz.data.index import hash_frame_files, index_database
from garnet_viz.data.synth.database import SIMULATION_FILE, SynthConfig, synthesise_database
from garnet_viz.model.checkpoint_meta import CheckpointMeta
from garnet_viz.model.checkpoints import read_checkpoint_meta
from garnet_viz.model.provenance import CPU_FLAGS, LIBRARIES, kernel_level
from garnet_viz.pipeline.evaluation import run_evaluation

PINS = ("ATEN_CPU_CAPABILITY", "ONEDNN_MAX_CPU_ISA")
TINY_TRAINING = [
    *("--fold", "1", "--epochs", "1"),
    *("--set", "steps_per_epoch=2", "--set", "batch=4", "--set", "input_size=32"),
]


def tiny_database(root: Path) -> Path:
    make_fake_database(root, shapes=("jeans", "towels"), garments=2, videos=2, frames=6)
    return root


def test_the_evaluation_meta_names_the_machine_versions_frames_and_networks(trained):
    root, checkpoints = trained
    meta = json.loads(json.dumps(run_evaluation(*opened(root, checkpoints)).meta()))  # as written

    machine = meta["machine"]
    assert isinstance(machine["cpu"], str) and machine["cpu"]
    assert machine["cores"] == os.cpu_count()
    flags = set(Path("/proc/cpuinfo").read_text().split("flags", 1)[1].split("\n", 1)[0].split())
    for name, flag in CPU_FLAGS.items():
        assert machine[name] is (flag in flags)
    assert machine["kernels"] == kernel_level()
    assert set(meta["versions"]) == {"python", *LIBRARIES}
    assert all(isinstance(v, str) for v in meta["versions"].values())
    assert meta["versions"]["python"] == ".".join(map(str, sys.version_info[:3]))
    assert meta["database_digest"] == hash_frame_files(index_database(root).frames)

    used = sorted(checkpoints.glob("*.pt"))
    assert sorted(Path(c["path"]) for c in meta["checkpoints"]) == used
    for record in meta["checkpoints"]:
        assert record["sha256"] == hashlib.sha256(Path(record["path"]).read_bytes()).hexdigest()
        assert record["kernels"] == read_checkpoint_meta(record["path"]).kernels


def test_a_network_trained_without_the_setting_records_the_level_torch_runs_at(trained):
    _, checkpoints = trained
    for path in checkpoints.glob("*.pt"):
        assert read_checkpoint_meta(path).kernels == kernel_level()


def test_the_digest_changes_when_a_frame_changes_its_bytes_but_not_its_size(tmp_path):
    root = tiny_database(tmp_path / "db")
    before = index_database(root)
    first = before.digest
    frame = Path(before.frames.path.iloc[3])
    data = bytearray(frame.read_bytes())
    data[-20] ^= 0xFF  # a byte of the image data: the header still reads
    frame.write_bytes(bytes(data))

    after = index_database(root)
    assert after.fingerprint == before.fingerprint  # names and sizes alike
    assert after.digest != first
    assert after.digest == hash_frame_files(after.frames)


def test_a_second_start_takes_the_digest_from_its_cache_without_reading_the_frames(
    tmp_path, monkeypatch
):
    root = tiny_database(tmp_path / "db")
    first = index_database(root).digest
    calls = []
    monkeypatch.setattr(
        index_module, "hash_frame_files", lambda frames: calls.append(frames) or "read"
    )
    assert index_database(root).digest == first
    assert calls == []


def test_the_index_command_prints_the_digest_and_writes_it_in_its_json(tmp_path, capsys):
    root = tiny_database(tmp_path / "db")
    assert main(["index", str(root), "--json", str(tmp_path / "index.json")]) == 0
    digest = hash_frame_files(index_database(root).frames)
    assert f"database digest (SHA-256 of every frame file): {digest}" in capsys.readouterr().out
    assert json.loads((tmp_path / "index.json").read_text())["database_digest"] == digest


def test_a_finished_simulation_records_the_digest_of_its_frames(tmp_path):
    config = SynthConfig(garments_per_shape=2, captures=1, frames=2, size=(16, 12))
    root = synthesise_database(tmp_path / "sim", config, workers=1, progress=False)
    record = json.loads((root / SIMULATION_FILE).read_text())
    assert record["database_digest"] == hash_frame_files(index_database(root).frames)


def test_kernels_cannot_be_pinned_where_torch_already_runs_in_the_process(
    tmp_path, monkeypatch, capsys
):
    for name in PINS:
        monkeypatch.delenv(name, raising=False)
    root = tiny_database(tmp_path / "db")
    out = tmp_path / "ck"
    argv = ["train", str(root), *TINY_TRAINING, "--kernels", "avx2", "--out", str(out)]
    assert main(argv) == 2
    assert "run the command in a process of its own" in capsys.readouterr().err
    assert not any(name in os.environ for name in PINS)
    assert not out.exists()


def _train_in_a_process(command: list[str], out: Path) -> CheckpointMeta:
    env = {k: v for k, v in os.environ.items() if k not in PINS}
    subprocess.run(command, check=True, env=env, capture_output=True, timeout=300)
    return read_checkpoint_meta(out / "shape_fold1_cpu_depth.pt")


@pytest.mark.slow
def test_train_with_avx2_kernels_records_them_in_the_checkpoint(tmp_path):
    root, out = tiny_database(tmp_path / "db"), tmp_path / "ck"
    script = Path(sys.executable).with_name("garnet-viz")
    argv = [str(script), "train", str(root), *TINY_TRAINING, "--kernels", "avx2"]
    assert _train_in_a_process([*argv, "--out", str(out)], out).kernels == "avx2"


@pytest.mark.slow
def test_a_process_that_imported_torch_first_starts_again_with_the_kernels_pinned(tmp_path):
    root, out = tiny_database(tmp_path / "db"), tmp_path / "ck"
    # torch runs a kernel, at its own level, before the command starts
    code = "import sys, torch; torch.ones(2).sum(); import garnet_viz.cli as c; sys.exit(c.main())"
    argv = [sys.executable, "-c", code, "train", str(root), *TINY_TRAINING, "--kernels", "avx2"]
    assert _train_in_a_process([*argv, "--out", str(out)], out).kernels == "avx2"
