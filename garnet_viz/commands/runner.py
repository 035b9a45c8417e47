"""Running one parsed command: the library's errors become one clear line and exit code 2."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from types import ModuleType

from garnet_viz.data.problems import DatabaseError, LabelError

ERRORS = (DatabaseError, LabelError, FileNotFoundError, ValueError, KeyError)


def run_parsed(args: argparse.Namespace, name: str) -> int:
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
    return run_parsed(parser.parse_args(argv), prog)
