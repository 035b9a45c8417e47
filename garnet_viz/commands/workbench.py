"""``garnet-viz workbench ROOT``: the whole job in one browser page, on 127.0.0.1."""

from __future__ import annotations

import argparse

from garnet_viz.commands.annotate import add_arguments as add_page_session_arguments
from garnet_viz.commands.annotate import serve_session
from garnet_viz.commands.args import rules_from_args

NAME = "workbench"
HELP = (
    "one browser page for the whole job: every test video of every fold (a click opens its "
    "sequence in the embedded viewer), the folds side by side, and the weight-bin annotation"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The annotation page's: the database, its networks, the rules and the page's ports."""
    add_page_session_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from garnet_viz.pipeline.annotation import AnnotationSession
    from garnet_viz.pipeline.workbench import Workbench

    print(f"loading {args.root}: index, labels, embeddings of {args.checkpoints} ...")
    session = AnnotationSession(args.root, args.checkpoints, rules_from_args(args))
    workbench = Workbench(session, args.checkpoints)
    serve_session(session, args.bind, args.port, args.grpc_port, workbench)
    return 0
