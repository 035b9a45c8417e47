"""Shared fixtures: the tiny trained database is made once per test session."""

import shutil
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from trained_fixture import make_trained  # noqa: E402


@pytest.fixture(scope="session")
def trained(tmp_path_factory):
    """(root, checkpoints) of the tiny database with both tasks trained on folds 1 and 2,
    their embedding cache written (every copy starts warm, as after a first ``python
    app.py``); read-only: a test that writes labels or results takes ``trained_copy``."""
    from garnet_viz.pipeline.models import load_embeddings

    base = tmp_path_factory.mktemp("trained")
    root = make_trained(base / "db", base / "ck")
    load_embeddings(root, base / "ck")
    return root, base / "ck"


@pytest.fixture
def trained_copy(trained, tmp_path):
    """A private copy of ``trained`` that a test may change."""
    root, checkpoints = trained
    shutil.copytree(root, tmp_path / "db")
    shutil.copytree(checkpoints, tmp_path / "ck")
    return tmp_path / "db", tmp_path / "ck"


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: takes tens of seconds (deselect: -m 'not slow')")
