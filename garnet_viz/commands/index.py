"""``garnet-viz index ROOT``: summarise a database and report every problem found."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from garnet_viz.commands.args import add_root

NAME = "index"
HELP = "summarise a database and report every problem found"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_root(parser, "database root holding depth/ (and rgb/)")
    parser.add_argument("--json", type=Path, help="also write the report as JSON here")


def run(args: argparse.Namespace) -> int:
    from garnet_viz.data.atomic import write_text_atomic
    from garnet_viz.data.index import index_database
    from garnet_viz.data.report import format_report, index_report

    index = index_database(args.root)
    report = {**index_report(index), "database_digest": index.digest}
    print(format_report(report))
    print(f"database digest (SHA-256 of every frame file): {index.digest}")
    if args.json:
        write_text_atomic(args.json, json.dumps(report, indent=2))
        print(f"wrote {args.json}")
    return 0
