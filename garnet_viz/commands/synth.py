"""``garnet-viz synth OUT``: write a simulated database in the authors' layout."""

from __future__ import annotations

import argparse
from pathlib import Path

from garnet_viz.commands.args import size_arg

NAME = "synth"
HELP = "write a simulated database (MuJoCo cloth) in the authors' layout"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("out", type=Path, help="database root to write (resumed if present)")
    parser.add_argument(
        "--garments-per-shape", type=int, default=4, help="garments of each shape (at least 2)"
    )
    parser.add_argument("--captures", type=int, default=10, help="videos per garment")
    parser.add_argument("--frames", type=int, default=60, help="frames per video (10 Hz)")
    parser.add_argument("--size", type=size_arg, default=(160, 120), help="WIDTHxHEIGHT")
    parser.add_argument("--seed", type=int, default=0, help="the garments and captures drawn")
    parser.add_argument("--workers", type=int, default=None, help="processes (all cores)")
    parser.add_argument(
        "--bins",
        choices=("grams", "paper"),
        default="grams",
        help="garments.csv's weight bins: from each garment's grams at the default thresholds, "
        "or the authors' bin per shape",
    )
    parser.add_argument(
        "--depth-bits",
        type=int,
        choices=(8, 16),
        default=8,
        help="depth PNGs as 8-bit grey (the authors' files) or 16-bit millimetres",
    )


def run(args: argparse.Namespace) -> int:
    from garnet_viz.data.synth.database import SynthConfig, synthesise_database

    config = SynthConfig(
        garments_per_shape=args.garments_per_shape,
        captures=args.captures,
        frames=args.frames,
        size=args.size,
        seed=args.seed,
        bins=args.bins,
        depth_bits=args.depth_bits,
    )
    root = synthesise_database(args.out, config, args.workers)
    print(f"wrote a simulated database to {root}; check it with: garnet-viz index {root}")
    return 0
