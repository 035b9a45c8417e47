"""``garnet-viz workbench ROOT``: the whole job in one browser page, on 127.0.0.1."""

from __future__ import annotations

import argparse

from garnet_viz.commands.annotate import add_page_args, serve_session
from garnet_viz.commands.args import add_checkpoints, add_root, add_rule_args, rules_from_args

NAME = "workbench"
HELP = (
    "one browser page for the whole job: every test video of every fold (a click opens its "
    "sequence in the embedded viewer), the folds side by side, and the weight-bin annotation"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_root(parser)
    add_checkpoints(parser)
    add_rule_args(parser)
    add_page_args(parser)


def run(args: argparse.Namespace) -> int:
    from garnet_viz.pipeline.annotation import AnnotationSession
    from garnet_viz.pipeline.workbench import Workbench

    print(f"loading {args.root}: index, labels, embeddings of {args.checkpoints} ...")
    session = AnnotationSession(args.root, args.checkpoints, rules_from_args(args))
    serve_session(
        session, args.bind, args.port, args.grpc_port, Workbench(session, args.checkpoints)
    )
    return 0
