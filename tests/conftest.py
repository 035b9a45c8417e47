"""Shared fixtures: the tiny trained database is made once per test session."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from trained_fixture import copy_trained, make_trained  # noqa: E402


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
    return copy_trained(trained, tmp_path)


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: takes tens of seconds (deselect: -m 'not slow')")
