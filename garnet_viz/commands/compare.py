"""``garnet-viz compare ROOT --checkpoints A --against B``: two runs on the same test
videos, video by video, with McNemar's exact test and a paired interval of the difference."""

from __future__ import annotations

import argparse
from pathlib import Path

from garnet_viz.commands.args import (
    add_checkpoints,
    add_modality,
    add_root,
    add_rule_args,
    add_seed,
    rules_from_args,
)

NAME = "compare"
HELP = (
    "the same test videos decided by two runs (two checkpoint folders, two label versions, "
    "two training seeds, or more of these at once): what each gets right that the other "
    "gets wrong, McNemar's exact p-value and the difference of accuracy with a paired "
    "garment bootstrap interval"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_root(parser)
    add_checkpoints(parser)
    add_seed(parser)
    add_run_arguments(parser)
    add_modality(parser)
    parser.add_argument(
        "--method",
        choices=("DP", "GSP"),
        default="DP",
        help="DP: decision points (the method); GSP: each frame's own point",
    )
    add_rule_args(parser)
    parser.add_argument("--out", type=Path, default=Path("results"), help="folder for compare.csv")


def add_run_arguments(parser: argparse.ArgumentParser) -> None:
    """``--against``, ``--labels``, ``--against-labels``, ``--against-seed``: what runs B
    and A are, beside ``--checkpoints`` and ``--seed`` (``workbench`` takes them too)."""
    parser.add_argument(
        "--against",
        type=Path,
        default=None,
        metavar="DIR",
        help="run B's checkpoint folder (default: the same as --checkpoints)",
    )
    parser.add_argument(
        "--labels",
        default=None,
        metavar="V",
        help="run A's label version, e.g. v2 (default: the current)",
    )
    parser.add_argument(
        "--against-labels",
        default=None,
        metavar="V",
        help="run B's label version (default: the same as --labels)",
    )
    parser.add_argument(
        "--against-seed",
        type=int,
        default=None,
        metavar="T",
        help="run B's training seed, of the networks in its folder (default: the same as "
        "--seed), e.g. --seed 42 --against-seed 1 for two seeds of one folder",
    )


def runs_from_args(args: argparse.Namespace):
    """Runs A and B of ``add_run_arguments``' options."""
    from garnet_viz.pipeline.compare import Run

    b_seed = args.seed if args.against_seed is None else args.against_seed
    a = Run(args.checkpoints, args.labels, args.seed)
    return a, Run(args.against or args.checkpoints, args.against_labels or args.labels, b_seed)


def run(args: argparse.Namespace) -> int:
    from garnet_viz.pipeline.compare import (
        compare_runs,
        comparison_summary,
        format_comparison,
        write_pairs,
    )
    from garnet_viz.pipeline.database import open_database

    a, b = runs_from_args(args)
    pairs = compare_runs(
        open_database(args.root),
        a,
        b,
        rules_from_args(args),
        modality=args.modality,
        method=args.method,
    )
    print(f"{args.modality} {args.method}, {rules_from_args(args).describe()}")
    print(format_comparison(comparison_summary(pairs), a.describe(), b.describe()))
    print(f"wrote {write_pairs(pairs, args.out)}")
    return 0
