"""``garnet-viz bench``: the speed figures, measured in one run, as JSON."""

from __future__ import annotations

import argparse
from pathlib import Path

from garnet_viz.bench import PARTS

NAME = "bench"
HELP = "measure the project's speed figures and write them as JSON"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="small inputs, about a minute")
    parser.add_argument("--out", type=Path, default=Path("bench.json"), help="the JSON file")
    parser.add_argument(
        "--only",
        choices=PARTS,
        default=None,
        help="measure one part alone: app (its starts as a user runs it, minutes), browser "
        "(the workbench in headless Chromium, 60 sequences: about 6 minutes on 2 cores) or "
        "first-run (python app.py in a new folder, no database: 8-12 minutes)",
    )


def run(args: argparse.Namespace) -> int:
    from garnet_viz.bench.run import write_benchmarks

    document = write_benchmarks(args.out, args.quick, args.only)
    for f in document["figures"]:
        print(
            f"{f['name']:40s} {f['median']:12.4g} {f['unit']} (min {f['min']:.4g}, "
            f"max {f['max']:.4g}, n={f['repeats']})"
        )
    print(f"wrote {args.out}")
    return 0
