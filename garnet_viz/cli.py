"""The ``garnet-viz`` command line: a dispatcher over ``garnet_viz.commands``."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from types import ModuleType

from garnet_viz.data.problems import DatabaseError, LabelError

ERRORS = (DatabaseError, LabelError, FileNotFoundError, ValueError, KeyError)


def build_parser() -> argparse.ArgumentParser:
    """The parser with every subcommand of ``garnet_viz.commands``."""
    from garnet_viz.commands import COMMANDS

    parser = argparse.ArgumentParser(prog="garnet-viz", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for command in COMMANDS:
        sub_parser = sub.add_parser(command.NAME, help=command.HELP, description=command.HELP)
        command.add_arguments(sub_parser)
        sub_parser.set_defaults(run=command.run)
    return parser


def _run(args: argparse.Namespace, name: str) -> int:
    """Run a parsed command, turning the library's errors into one clear line."""
    try:
        return int(args.run(args) or 0)
    except ERRORS as err:
        message = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"{name}: error: {message}", file=sys.stderr)
        return 2


def run_command(module: str | ModuleType, argv: Sequence[str] | None, prog: str) -> int:
    """One command on its own, under its own program name (``app.py``)."""
    if isinstance(module, str):
        module = sys.modules[module]
    parser = argparse.ArgumentParser(prog=prog, description=module.HELP)
    module.add_arguments(parser)
    parser.set_defaults(run=module.run)
    return _run(parser.parse_args(argv), prog)


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse, run, and report errors plainly."""
    args = build_parser().parse_args(argv)
    return _run(args, f"garnet-viz {args.command}")


if __name__ == "__main__":
    sys.exit(main())
