"""The authors' model files open as checkpoints, without running anything they hold."""

import os
import subprocess
import sys

import pytest
import torch
from authors_files import write_authors_model
from fake_database import make_fake_database

from garnet_viz.cli import main
from garnet_viz.model.authors import pickle_globals
from garnet_viz.model.checkpoints import load_checkpoint, read_checkpoint

AUTHORS_GLOBALS = {
    "__main__.TripletNet",
    "__main__.ResNet18_Embedding",
    "torchvision.models.resnet.BasicBlock",
    "torch.nn.modules.activation.PReLU",
    "torch.nn.modules.batchnorm.BatchNorm2d",
}


@pytest.fixture(scope="module")
def authors_file(tmp_path_factory):
    return write_authors_model(tmp_path_factory.mktemp("authors") / "no_01.pth")


def points_of(checkpoint, expected):
    model, _ = load_checkpoint(checkpoint)
    with torch.no_grad():
        return model(expected["x"])


@pytest.mark.parametrize("kind", ["whole", "state"])
def test_an_authors_file_imports_with_the_original_points(authors_file, tmp_path, kind):
    path = authors_file if kind == "whole" else write_authors_model(tmp_path / "sd.pth", "state")
    if kind == "whole":
        assert set(pickle_globals(path)) >= AUTHORS_GLOBALS  # a real whole-model pickle
    out = tmp_path / "ck"
    assert (
        main(["import-model", str(path), "--task", "shape", "--fold", "1", "--out", str(out)]) == 0
    )
    checkpoint = out / "shape_fold1_paper_depth.pt"
    state = torch.load(checkpoint, weights_only=True)  # the project's safe format
    meta = state["meta"]
    assert meta["imported_from"]["format"] == (
        "whole-model pickle" if kind == "whole" else "state dict"
    )
    assert meta["imported_from"]["sha256"] and meta["config"] == "paper"
    assert (meta["input_size"], meta["mean"], meta["std"]) == (256, 0.00586554, 0.03234654)
    assert meta["test_garments"] == ["jeans_1", "shirts_1", "sweaters_1", "towels_1", "t-shirts_1"]
    expected = torch.load(str(path) + ".expected", weights_only=True)
    assert torch.allclose(points_of(checkpoint, expected), expected["points"], atol=1e-4)


def test_a_pickle_that_would_run_a_command_is_refused_by_name_and_runs_nothing(tmp_path, capsys):
    marker = tmp_path / "ran"
    script = (
        "import os, sys, torch\n"
        "class Payload:\n"
        "    def __reduce__(self):\n"
        f"        return (os.system, ('touch {marker}',))\n"
        "torch.save({'model': Payload()}, sys.argv[1])\n"
    )
    evil = tmp_path / "no_02.pth"
    subprocess.run([sys.executable, "-c", script, str(evil)], check=True)
    system = f"{os.name == 'posix' and 'posix' or 'nt'}.system"
    assert system in pickle_globals(evil)
    out = tmp_path / "ck"
    assert (
        main(["import-model", str(evil), "--task", "shape", "--fold", "2", "--out", str(out)]) == 2
    )
    error = capsys.readouterr().err
    assert system in error and "refused" in error
    assert not marker.exists() and not out.exists()


def test_a_model_of_another_structure_is_refused_naming_the_first_tensor_that_does_not_fit(
    tmp_path, capsys
):
    path = write_authors_model(tmp_path / "three.pth", classes=3)
    assert (
        main(["import-model", str(path), "--task", "shape", "--fold", "1", "--out", str(tmp_path)])
        == 2
    )
    error = capsys.readouterr().err
    assert "embedding_net.fc.4.weight has shape (3, 256)" in error and "head.5.weight" in error


def test_an_imported_network_evaluates_and_views_a_database_like_any_checkpoint(
    authors_file, tmp_path
):
    root = make_fake_database(tmp_path / "db", shapes=("jeans", "towels"), videos=2, frames=22)
    out = tmp_path / "authors"
    args = ["import-model", str(authors_file), "--task", "shape", "--fold", "1", "--out", str(out)]
    assert main(args) == 0
    assert (
        read_checkpoint(out / "shape_fold1_paper_depth.pt")["meta"]["database_fingerprint"] is None
    )
    results = tmp_path / "results"
    assert main(["evaluate", str(root), "--checkpoints", str(out), "--out", str(results)]) == 0
    training = (results / "training.csv").read_text()
    assert "the authors' network (no_01.pth)" in training
    rrd = tmp_path / "view.rrd"
    view = ["view", str(root), "--checkpoints", str(out), "--sequence", "jeans_1_video_01"]
    assert main([*view, "--task", "shape", "--save", str(rrd)]) == 0
    assert rrd.stat().st_size > 0
