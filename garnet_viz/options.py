"""Command-line options shared by ``garnet-viz`` and ``app.py``; light to import."""

from __future__ import annotations

import argparse

from garnet_viz.analysis.evaluation import DecisionRules


def add_rule_args(parser: argparse.ArgumentParser) -> None:
    """``--mode`` and ``--level``: how regions are made, for every command that decides."""
    parser.add_argument(
        "--mode",
        choices=("paper", "exact"),
        default="exact",
        help="paper: the authors' regions; exact: true mass, all components",
    )
    parser.add_argument("--level", type=float, default=95.0, help="region mass, percent")


def rules_from_args(args: argparse.Namespace) -> DecisionRules:
    """The decision rules those two options name."""
    return DecisionRules(args.mode, args.level / 100)
