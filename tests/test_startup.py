"""Start-up loads what it uses: a start on a database whose networks and points are made
imports neither torch (no network runs) nor scikit-learn (no fold is split), and what it
reads instead (the checkpoints' metadata, the kept folds, the kernel level) is what torch
and scikit-learn would have said."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from processes import lines_until, started

from garnet_viz.data.folds import FOLDS_CACHE, database_folds, make_folds
from garnet_viz.model.checkpoints import read_checkpoint_meta, save_checkpoint
from garnet_viz.model.meta_reader import read_meta_without_torch
from garnet_viz.model.network import GarNet
from garnet_viz.model.provenance import kernel_level
from garnet_viz.viz.sinks import free_port

TOP = Path(__file__).resolve().parent.parent
HEAVY = ("torch", "sklearn")
# app.py's main, with a line saying which heavy libraries are loaded printed just before
# the workbench's address is
AT_THE_ADDRESS = f"""
import builtins, json, sys
from garnet_viz.commands.app import main
shown = builtins.print
def checked(*args, **kwargs):
    if args and str(args[0]).startswith("the workbench of"):
        shown("LOADED " + json.dumps({{m: m in sys.modules for m in {HEAVY!r}}}), flush=True)
    shown(*args, **kwargs)
builtins.print = checked
sys.exit(main(sys.argv[1:]))
"""


def _no_display() -> dict[str, str]:
    return {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}


def _loaded_at_the_workbench(root: Path, checkpoints: Path, results: Path) -> dict:
    """``python app.py --all-folds`` without a display, to the workbench's address: which
    of HEAVY it had loaded then (it is stopped there)."""
    command = [sys.executable, "-c", AT_THE_ADDRESS, "--root", str(root)]
    command += ["--checkpoints", str(checkpoints), "--all-folds", "--results", str(results)]
    command += ["--port", str(free_port()), "--grpc-port", str(free_port())]
    with started(command, cwd=TOP, env=_no_display()) as app:
        seen = lines_until(app, lambda line: line.startswith("LOADED "), timeout_s=600)
    return json.loads(seen[-1].removeprefix("LOADED "))


@pytest.mark.slow
def test_the_second_start_of_the_app_on_all_folds_loads_neither_torch_nor_sklearn(
    trained_copy, tmp_path
):
    root, checkpoints = trained_copy
    _loaded_at_the_workbench(root, checkpoints, tmp_path / "results")  # the first start
    loaded = _loaded_at_the_workbench(root, checkpoints, tmp_path / "results")
    assert loaded == {"torch": False, "sklearn": False}


def test_a_checkpoints_metadata_reads_the_same_without_torch_as_with_it(trained):
    _, checkpoints = trained
    for path in sorted(checkpoints.glob("*.pt")):
        with_torch = torch.load(path, map_location="cpu", weights_only=True)["meta"]
        assert read_meta_without_torch(path) == with_torch


def test_a_checkpoint_holding_more_than_tensors_and_data_is_read_by_torch(trained, tmp_path):
    _, checkpoints = trained
    made = read_checkpoint_meta(sorted(checkpoints.glob("*.pt"))[0]).as_dict()
    stored = {**made, "device": torch.device("cpu")}
    path = tmp_path / "odd.pt"
    save_checkpoint(path, GarNet(32), stored)
    assert read_meta_without_torch(path) is None  # a torch.device: not this reader's
    assert read_checkpoint_meta(path).as_dict() == stored
    (tmp_path / "broken.pt").write_bytes(path.read_bytes()[:200])
    assert read_meta_without_torch(tmp_path / "broken.pt") is None
    with pytest.raises(ValueError, match="broken.pt: not a readable garnet_viz checkpoint"):
        read_checkpoint_meta(tmp_path / "broken.pt")


def test_reading_a_checkpoints_metadata_does_not_import_torch(trained):
    _, checkpoints = trained
    path = sorted(checkpoints.glob("*.pt"))[0]
    code = (
        "import sys; from garnet_viz.model.checkpoints import read_checkpoint_meta; "
        f"meta = read_checkpoint_meta({str(path)!r}); "
        "print(meta.task, 'torch' in sys.modules)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=TOP
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == [read_checkpoint_meta(path).task, "False"]


GARMENTS = [f"{shape}_{k}" for shape in ("jeans", "towels", "shirts") for k in (1, 2, 3)]


def test_a_databases_folds_are_kept_and_read_back_as_made(tmp_path):
    made = make_folds(GARMENTS)
    assert database_folds(tmp_path, GARMENTS) == made
    kept = json.loads((tmp_path / FOLDS_CACHE).read_text())
    assert kept["garments"] == sorted(GARMENTS)
    assert database_folds(tmp_path, list(reversed(GARMENTS))) == made  # read back
    fewer = [g for g in GARMENTS if not g.endswith("_3")]
    assert database_folds(tmp_path, fewer) == make_folds(fewer)  # other garments: made again


def test_a_kept_fold_file_that_does_not_split_the_garments_is_made_again(tmp_path):
    database_folds(tmp_path, GARMENTS)
    kept = json.loads((tmp_path / FOLDS_CACHE).read_text())
    kept["folds"][0]["test"] = ["jeans_1"]  # the other test garments of fold 1 are lost
    (tmp_path / FOLDS_CACHE).write_text(json.dumps(kept))
    assert database_folds(tmp_path, GARMENTS) == make_folds(GARMENTS)
    (tmp_path / FOLDS_CACHE).write_text("not json")
    assert database_folds(tmp_path, GARMENTS) == make_folds(GARMENTS)


def test_the_kernel_level_is_remembered_and_read_back_without_torch(tmp_path):
    memo = tmp_path / "kernel_levels.json"
    code = (
        "import sys; from pathlib import Path; "
        "from garnet_viz.model.provenance import remembered_kernel_level; "
        f"print(remembered_kernel_level(Path({str(memo)!r})), 'torch' in sys.modules)"
    )

    def in_a_new_process() -> list[str]:
        done = subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=TOP
        )
        assert done.returncode == 0, done.stderr
        return done.stdout.split()

    assert in_a_new_process() == [kernel_level(), "True"]  # not remembered yet: torch asked
    assert list(json.loads(memo.read_text()).values()) == [kernel_level()]
    assert in_a_new_process() == [kernel_level(), "False"]  # remembered
