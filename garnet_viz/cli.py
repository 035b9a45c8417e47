"""The ``garnet-viz`` command line."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

DESCRIPTION = (
    "Train, evaluate, inspect and relabel GarNet (Duan & Aragon-Camarasa): garment shape and "
    "weight from depth videos of a robot grasping and dropping a garment, as points on a "
    "garment similarity map with per-class confidence regions, decision points and votes, "
    "logged to Rerun. Without a database of your own, 'python app.py' simulates one."
)


def build_parser() -> argparse.ArgumentParser:
    """The parser with every subcommand of ``garnet_viz.commands``."""
    from garnet_viz.commands import COMMANDS

    parser = argparse.ArgumentParser(prog="garnet-viz", description=DESCRIPTION)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for command in COMMANDS:
        sub_parser = sub.add_parser(command.NAME, help=command.HELP, description=command.HELP)
        command.add_arguments(sub_parser)
        sub_parser.set_defaults(run=command.run)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse, run, and report errors plainly."""
    from garnet_viz.commands.runner import run_parsed

    args = build_parser().parse_args(argv)
    return run_parsed(args, f"garnet-viz {args.command}", own_process=argv is None)


if __name__ == "__main__":
    sys.exit(main())
