"""The command reference page, generated from the parsers themselves so that it cannot drift
from them: ``python -m garnet_viz.commands.reference > docs/reference/commands.md`` writes it,
and a test fails when the committed page differs."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Iterator

PAGE_HEADER = """# Command reference

Generated from the command line's parsers by `python -m garnet_viz.commands.reference >
docs/reference/commands.md`; a test fails when this page and the parsers differ. Every
command is `garnet-viz COMMAND`; `python app.py` is `garnet-viz app`.

Every command stops on Ctrl-C and on SIGTERM alike, also where it was started with SIGINT
ignored (`nohup`, a background job, a job runner): a server closes its page and its viewer
server, frees its ports and exits 0; any other command removes what it was writing, says
`stopped` in one line and exits 130 (Ctrl-C) or 143 (SIGTERM).

Bad input (an option, a value, a file or a database that cannot be used) gets one line,
`garnet-viz COMMAND: error: ...` naming the file, row or value, and exit status 2; these
are the package's errors (`garnet_viz/errors.py`). Any other error is a fault of the
program: it prints its traceback and exits 1.
"""
WIDTH = 92  # the usage lines' width, fixed so that the page does not depend on the terminal


def _fixed_width(prog: str) -> argparse.HelpFormatter:
    return argparse.HelpFormatter(prog, width=WIDTH)


def _flags(action: argparse.Action) -> str:
    if not action.option_strings:
        return f"`{action.metavar or action.dest}`"
    metavar = ""
    if action.nargs != 0:
        formatter = _fixed_width("x")
        metavar = " " + formatter._format_args(action, action.dest.upper())
    return ", ".join(f"`{flag}{metavar}`" for flag in action.option_strings)


def _default(action: argparse.Action) -> str:
    """The default as a user types it: ``160x120`` for a size, ``1,2`` for a list of folds."""
    if not action.option_strings or action.nargs == 0 or action.default in (None, []):
        return ""
    value = action.default
    if isinstance(value, tuple):
        return f"`{'x'.join(map(str, value))}`"
    if isinstance(value, list):
        return f"`{','.join(map(str, value))}`"
    return f"`{value}`"


def _help(action: argparse.Action) -> str:
    text = (action.help or "") % {"default": action.default, "prog": ""}
    if action.choices:
        text += f" (one of: {', '.join(map(str, action.choices))})"
    return text.strip().replace("|", "\\|").replace("\n", " ")


def _rows(parser: argparse.ArgumentParser) -> Iterator[str]:
    for action in parser._actions:
        if isinstance(action, argparse._HelpAction) or action.help == argparse.SUPPRESS:
            continue
        yield f"| {_flags(action)} | {_default(action)} | {_help(action)} |"


def command_section(name: str, parser: argparse.ArgumentParser) -> str:
    """One command's section: what it does, its usage, and a table of its arguments."""
    parser.formatter_class = _fixed_width
    usage = parser.format_usage().removeprefix("usage: ").strip()
    usage = "\n".join(line.removeprefix(" " * len("usage: ")) for line in usage.splitlines())
    lines = [f"## `{name}`", "", parser.description or "", "", "```", usage, "```", ""]
    lines += ["| argument | default | what it sets |", "| --- | --- | --- |", *_rows(parser)]
    return "\n".join(lines) + "\n"


def command_reference() -> str:
    """The whole page: every subcommand of ``garnet-viz``, in the order of ``--help``."""
    from garnet_viz.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    sections = [command_section(name, p) for name, p in sub.choices.items()]
    return "\n".join([PAGE_HEADER, *sections])


if __name__ == "__main__":
    sys.stdout.write(command_reference())
