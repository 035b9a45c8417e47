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
    from garnet_viz.pipeline.maps import is_map_database

    if is_map_database(args.root):
        return _evaluate_published(args)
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


def _evaluate_published(args: argparse.Namespace) -> int:
    """Imported maps: each video decided by the regions of all the others, per fold."""
    import json
    import sys

    from garnet_viz.data.atomic import write_text_atomic
    from garnet_viz.pipeline.maps import evaluate_published, open_map_database

    maps = open_map_database(args.root)
    rules = rules_from_args(args)
    per_video, table, warnings = evaluate_published(maps, rules)
    for line in warnings:
        print(f"warning: {line}", file=sys.stderr)
    print(
        f"{maps.meta['kind']} ({args.root}): {maps.meta['note']}; {rules.describe()}\n"
        "shape, decision points, % of videos right (leave one video out):"
    )
    print(table.to_string())
    args.out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out / "per_video.csv", per_video.to_csv(index=False))
    write_text_atomic(args.out / "accuracy_shape_lovo.csv", table.to_csv())
    meta = {"root": str(args.root), **maps.meta, **rules.as_dict(), "warnings": warnings}
    write_text_atomic(args.out / "evaluation.json", json.dumps({"meta": meta}, indent=1))
    print(f"wrote {args.out}")
    return 0
