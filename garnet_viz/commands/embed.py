"""``garnet-viz embed ROOT``: the similarity point of every frame, cached."""

from __future__ import annotations

import argparse
from pathlib import Path

from garnet_viz.commands.args import add_checkpoints, add_root
from garnet_viz.model.configs import PRECISIONS

NAME = "embed"
HELP = "compute and cache the similarity point of every frame"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_root(parser)
    add_checkpoints(parser)
    parser.add_argument("--out", type=Path, default=None, help="also write the table (CSV)")
    parser.add_argument(
        "--precision",
        choices=PRECISIONS,
        default="fp32",
        help="bf16: bfloat16 autocast, for CPUs with AMX or AVX512-BF16 (elsewhere it is "
        "emulated and slower than fp32, and says so); prints whether every test video's "
        "decision is the same as in fp32",
    )


def run(args: argparse.Namespace) -> int:
    from garnet_viz.data.atomic import write_text_atomic
    from garnet_viz.pipeline.database import open_database
    from garnet_viz.pipeline.models import load_embeddings, open_networks

    db = open_database(args.root)
    networks = open_networks(db, args.checkpoints)
    table = load_embeddings(db, networks, precision=args.precision)
    print(table.groupby(["task", "fold", "modality", "split"]).size().to_string())
    if args.precision != "fp32":
        from garnet_viz.pipeline.evaluation import precision_agreement

        print("decisions against fp32 (exact 95% regions, decision points):")
        print(precision_agreement(db, networks).to_string())
    if args.out:
        write_text_atomic(args.out, table.to_csv(index=False))
        print(f"wrote {args.out}")
    return 0
