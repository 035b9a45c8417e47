"""``garnet-viz folds ROOT --task T``: the folds' maps side by side."""

from __future__ import annotations

import argparse

from garnet_viz.commands.args import rules_from_args, sink_from_args
from garnet_viz.commands.view import add_view_arguments
from garnet_viz.errors import UsageError

NAME = "folds"
HELP = "the folds' maps side by side, with their test videos' decisions"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_view_arguments(parser, "shape")


def run(args: argparse.Namespace) -> int:
    from garnet_viz.commands.args import tasks_from_arg
    from garnet_viz.pipeline.database import open_database
    from garnet_viz.pipeline.maps import is_map_database, open_map_database
    from garnet_viz.pipeline.models import load_embeddings, open_networks
    from garnet_viz.pipeline.views import folds_view, published_folds_view
    from garnet_viz.viz.view import deliver

    if is_map_database(args.root):  # imported maps: no frames, no networks
        view = published_folds_view(open_map_database(args.root), rules_from_args(args))
        deliver([view], sink_from_args(args), "folds-published")
        return 0
    tasks = tasks_from_arg(args.task)
    if len(tasks) != 1:
        raise UsageError("folds shows one task at a time: --task shape or --task weight")
    db = open_database(args.root)
    embeddings = load_embeddings(db, open_networks(db, args.checkpoints, args.seed))
    view = folds_view(db, embeddings, tasks[0], rules=rules_from_args(args), modality=args.modality)
    deliver([view], sink_from_args(args), f"folds-{tasks[0]}")
    return 0
