"""``garnet-viz figures ROOT|DIR --out DIR``: publication figures as SVG and PNG."""

from __future__ import annotations

import argparse
from pathlib import Path

from garnet_viz.commands.args import add_checkpoints, add_modality, add_rule_args, rules_from_args

NAME = "figures"
HELP = (
    "publication figures (SVG and PNG): each fold's map with its contours, the folds side by "
    "side, and a sequence's vote curves, of a database with its networks or of imported maps"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("root", type=Path, help="database root, or a folder of imported maps")
    add_checkpoints(parser)
    add_modality(parser)
    add_rule_args(parser)
    parser.add_argument("--sequence", default=None, help="whose vote curves (default: the first)")
    parser.add_argument("--out", type=Path, default=Path("figures"), help="folder written")


def run(args: argparse.Namespace) -> int:
    from garnet_viz.pipeline.database import open_database
    from garnet_viz.pipeline.figures import database_figures, published_figures
    from garnet_viz.pipeline.maps import is_map_database, open_map_database
    from garnet_viz.pipeline.models import open_networks

    rules = rules_from_args(args)
    if is_map_database(args.root):
        written = published_figures(open_map_database(args.root), args.out, rules, args.sequence)
    else:
        db = open_database(args.root)
        networks = open_networks(db, args.checkpoints)
        written = database_figures(
            db, networks, args.out, rules, args.sequence, modality=args.modality
        )
    for path in written:
        print(f"wrote {path}")
    return 0
