"""Shared fixtures: the tiny trained database is made once per test session."""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))

from trained_fixture import copy_trained, lay_out, make_trained  # noqa: E402


@pytest.fixture(scope="session")
def trained(tmp_path_factory):
    """(root, checkpoints) of the tiny database with both tasks trained on folds 1 and 2,
    their embedding cache written (every copy starts warm, as after a first ``python
    app.py``); read-only: a test that writes labels or results takes ``trained_copy``."""
    from trained_fixture import opened

    from garnet_viz.pipeline.models import load_embeddings

    base = tmp_path_factory.mktemp("trained")
    root = make_trained(base / "db", base / "ck")
    load_embeddings(*opened(root, base / "ck"))
    return root, base / "ck"


@pytest.fixture
def trained_copy(trained, tmp_path):
    """A private copy of ``trained`` that a test may change."""
    return copy_trained(trained, tmp_path)


@pytest.fixture(scope="session")
def laid_out(trained, tmp_path_factory):
    """``trained`` with its cached map points laid out by the test (``lay_out``): every
    garment on a place of its own, its frames on a grid, the same on every CPU. For the
    tests that click points on the screen; read-only (``laid_out_copy`` to write)."""
    root, checkpoints = copy_trained(trained, tmp_path_factory.mktemp("laid_out"))
    lay_out(checkpoints)
    return root, checkpoints


@pytest.fixture
def laid_out_copy(laid_out, tmp_path):
    """A private copy of ``laid_out`` that a test may change."""
    return copy_trained(laid_out, tmp_path)


def pytest_configure(config):
    config.addinivalue_line("markers", "slow: takes tens of seconds (deselect: -m 'not slow')")
