"""The package's errors: each is a GarnetVizError and still the built-in it replaces; the
command line gives one line and exit status 2 for them, and a bug keeps its traceback and
exit status 1."""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

from garnet_viz.cli import main
from garnet_viz.commands import index
from garnet_viz.data.frames import FrameError
from garnet_viz.data.label_store import StaleLabels
from garnet_viz.data.problems import DatabaseError, LabelError
from garnet_viz.data.published_maps import PublishedMapError
from garnet_viz.errors import GarnetVizError, MissingFile, UnknownName, UnreadableFile, UsageError
from garnet_viz.model.checkpoints import CheckpointMismatch
from garnet_viz.model.torch_zip import TorchFileError
from garnet_viz.web.api import RequestError

PACKAGE = Path(__file__).resolve().parent.parent / "garnet_viz"
BUILT_INS = {"Exception", "ValueError", "KeyError", "LookupError", "FileNotFoundError", "OSError"}
# the base itself, and an error caught where it is raised (it never leaves its module)
EXEMPT = {"errors.py:GarnetVizError", "model/torch_zip.py:Refused"}


@pytest.mark.parametrize(
    ("error", "built_in"),
    [
        (UsageError, ValueError),
        (UnknownName, KeyError),
        (MissingFile, FileNotFoundError),
        (UnreadableFile, ValueError),
        (DatabaseError, ValueError),
        (LabelError, ValueError),
        (StaleLabels, LabelError),
        (FrameError, ValueError),
        (PublishedMapError, ValueError),
        (CheckpointMismatch, ValueError),
        (TorchFileError, ValueError),
        (RequestError, ValueError),
    ],
)
def test_each_error_is_the_packages_and_the_built_in_it_replaces(error, built_in):
    assert issubclass(error, GarnetVizError) and issubclass(error, built_in)


def test_every_error_class_the_package_defines_is_under_the_base():
    loose = []
    for path in sorted(PACKAGE.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef):
                bases = {b.id for b in node.bases if isinstance(b, ast.Name)}
                name = f"{path.relative_to(PACKAGE).as_posix()}:{node.name}"
                if bases & BUILT_INS and "GarnetVizError" not in bases and name not in EXEMPT:
                    loose.append(name)
    assert not loose, f"error classes outside GarnetVizError: {loose}"


def _raising(error: BaseException):
    def run(args):
        raise error

    return run


def test_a_package_error_in_a_command_gives_one_line_and_exit_status_2(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.setattr(index, "run", _raising(UsageError("--frames 0: expected 1 or more")))
    assert main(["index", str(tmp_path)]) == 2
    assert capsys.readouterr().err == "garnet-viz index: error: --frames 0: expected 1 or more\n"


def test_an_unknown_name_is_reported_without_the_quotes_of_a_key_error(
    tmp_path, monkeypatch, capsys
):
    monkeypatch.setattr(index, "run", _raising(UnknownName("no sequence 'x_video_01'")))
    assert main(["index", str(tmp_path)]) == 2
    assert capsys.readouterr().err == "garnet-viz index: error: no sequence 'x_video_01'\n"


def test_a_missing_file_the_user_named_is_bad_input_and_any_other_is_a_bug(
    tmp_path, monkeypatch, capsys
):
    def open_missing(args):
        (Path(args.root) / "garments.csv").read_text()

    monkeypatch.setattr(index, "run", open_missing)
    assert main(["index", str(tmp_path / "nowhere")]) == 2
    assert "No such file or directory" in capsys.readouterr().err
    monkeypatch.setattr(index, "run", lambda args: (tmp_path.parent / "elsewhere").read_text())
    with pytest.raises(FileNotFoundError):
        main(["index", str(tmp_path)])


def test_a_plain_value_error_in_a_command_keeps_its_traceback_and_exits_with_status_1(tmp_path):
    code = (
        "import sys\n"
        "from garnet_viz import cli\n"
        "from garnet_viz.commands import index\n"
        "def broken(args):\n"
        "    raise ValueError('a bug, not bad input')\n"
        "index.run = broken\n"
        "sys.exit(cli.main(sys.argv[1:]))\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", code, "index", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=PACKAGE.parent,
    )
    assert done.returncode == 1
    assert "Traceback (most recent call last)" in done.stderr
    assert "ValueError: a bug, not bad input" in done.stderr
    assert "error: a bug" not in done.stderr
