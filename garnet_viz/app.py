"""The main job behind ``python app.py``: find or make a database, then show what it holds."""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path

from garnet_viz.data.index import index_database
from garnet_viz.data.report import format_report, index_report
from garnet_viz.data.synth.database import (
    SynthConfig,
    is_simulated,
    pending_captures,
    synthesise_database,
)

DEFAULT_ROOT = Path("datasets/garnet-sim")


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="app.py",
        description="GarNet visualisation. With no arguments: make the simulated database "
        f"in {DEFAULT_ROOT} if missing, and summarise it.",
    )
    parser.add_argument(
        "--root",
        type=Path,
        default=DEFAULT_ROOT,
        help="database root (the authors' real Database/ works too)",
    )
    parser.add_argument("--workers", type=int, default=None, help="simulator processes")
    return parser.parse_args(argv)


def ensure_database(root: Path, workers: int | None) -> None:
    """Make the simulated default database when it is missing or unfinished."""
    if root != DEFAULT_ROOT or pending_captures(root, SynthConfig()) == 0:
        return
    print(
        f"simulating the default database into {root} (MuJoCo cloth; about 75 s on "
        "2 cores, resumes if interrupted) ..."
    )
    start = time.perf_counter()
    synthesise_database(root, SynthConfig(), workers)
    print(f"database ready in {time.perf_counter() - start:.0f} s")


def main(argv: Sequence[str] | None = None) -> int:
    """Run the main job and say what was done."""
    args = parse_args(argv)
    ensure_database(args.root, args.workers)
    index = index_database(args.root)
    kind = "SIMULATED (MuJoCo cloth)" if is_simulated(args.root) else "real (not simulated)"
    print(f"data: {kind}")
    print(format_report(index_report(index)))
    return 0
