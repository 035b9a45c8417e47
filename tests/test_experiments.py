"""The experiment scripts run as their README says, on the installed package alone (no
``sys.path`` tricks), from the repository root."""

import subprocess
import sys
from pathlib import Path

import pytest

TOP = Path(__file__).resolve().parent.parent
SCRIPTS = sorted((TOP / "experiments").glob("*.py"))


def run(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, *args], cwd=TOP, capture_output=True, text=True, timeout=300
    )


def test_every_script_is_listed_in_the_readme():
    readme = (TOP / "experiments" / "README.md").read_text()
    assert SCRIPTS and all(f"`{s.name}`" in readme for s in SCRIPTS)


@pytest.mark.parametrize("script", SCRIPTS, ids=lambda p: p.name)
def test_a_script_starts_and_explains_itself(script):
    done = run(str(script.relative_to(TOP)), "--help")
    assert done.returncode == 0, done.stderr
    assert "usage:" in done.stdout


def test_the_decisions_by_first_frame_run_on_a_trained_database(trained):
    root, checkpoints = trained
    done = run(
        "experiments/decisions_by_first_frame.py", str(root), "--checkpoints", str(checkpoints)
    )
    assert done.returncode == 0, done.stderr
    assert "shape" in done.stdout and "%" in done.stdout
