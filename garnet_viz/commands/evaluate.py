"""``garnet-viz evaluate ROOT``: the paper's tables and more, written as CSV and JSON."""

from __future__ import annotations

import argparse
from pathlib import Path

from garnet_viz.commands.args import add_checkpoints, add_root, add_rule_args, rules_from_args

NAME = "evaluate"
HELP = "accuracy tables, confusions, early stops and the region-mass ablation"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_root(parser)
    add_checkpoints(parser)
    add_rule_args(parser)
    parser.add_argument(
        "--out", type=Path, default=Path("results"), help="folder for the CSV and JSON files"
    )


def run(args: argparse.Namespace) -> int:
    from garnet_viz.analysis.report import format_report, write_report
    from garnet_viz.pipeline.database import data_kind
    from garnet_viz.pipeline.evaluation import run_evaluation

    result = run_evaluation(args.root, args.checkpoints, rules_from_args(args))
    tables = result.tables()
    db = result.db
    header = (
        f"GarNet evaluation on {data_kind(db.index.root)} data ({db.index.root}), "
        f"{result.rules.describe()}, labels {db.labels.source}; paper columns: the "
        "authors' real data"
    )
    print(format_report(tables, header))
    if result.meta()["simulator_mismatch"]:
        print(f"note: {result.meta()['simulator_mismatch']}")
    print(f"wrote {write_report(tables, result.per_video, result.meta(), args.out)}")
    return 0
