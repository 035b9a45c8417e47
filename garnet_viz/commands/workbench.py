"""``garnet-viz workbench ROOT``: the whole job in one browser page, on 127.0.0.1."""

from __future__ import annotations

import argparse

from garnet_viz.commands.annotate import add_arguments as add_page_session_arguments
from garnet_viz.commands.annotate import page_options, serve_session
from garnet_viz.commands.args import rules_from_args
from garnet_viz.commands.compare import add_run_arguments, runs_from_args
from garnet_viz.errors import UsageError

NAME = "workbench"
HELP = (
    "one browser page for the whole job: every test video of every fold (a click opens its "
    "sequence in the embedded viewer), the folds side by side, and the weight-bin annotation; "
    "with --against, --against-labels or --against-seed, two runs side by side"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The annotation page's: the database, its networks, the rules and the page's ports;
    and, to compare two runs, ``compare``'s --against, --labels, --against-labels and
    --against-seed."""
    add_page_session_arguments(parser)
    add_run_arguments(parser)


def run(args: argparse.Namespace) -> int:
    from garnet_viz.pipeline.annotation import AnnotationSession
    from garnet_viz.pipeline.database import open_database
    from garnet_viz.pipeline.models import load_embeddings, open_networks
    from garnet_viz.pipeline.workbench import Workbench

    options = page_options(args)
    db = open_database(args.root)  # once: the runs compared take copies under their labels
    pair = paired_runs(args, db)
    print(f"loading {args.root}: index, labels, embeddings of {args.checkpoints} ...")
    networks = open_networks(db, args.checkpoints, args.seed)
    embeddings = load_embeddings(db, networks, check_labels=False)  # as the session reads them
    session = AnnotationSession.open(
        args.root,
        args.checkpoints,
        rules_from_args(args),
        db=db,
        embeddings=embeddings,
    )
    workbench = Workbench(session, networks, pair=pair)
    serve_session(session, args.bind, args.port, args.grpc_port, workbench, **options)
    return 0


def paired_runs(args: argparse.Namespace, db):
    """The two runs to show side by side on the open database, or None when no other run
    is named."""
    from garnet_viz.pipeline.paired_runs import PairedRuns

    if args.against is None and args.against_labels is None and args.against_seed is None:
        if args.labels is not None:
            raise UsageError(
                f"--labels {args.labels}: run A's labels are compared only with another run "
                "(--against DIR, --against-labels V or --against-seed T); the Annotate tab "
                "edits the current ones"
            )
        return None
    a, b = runs_from_args(args)
    print(f"comparing A: {a.describe()} with B: {b.describe()} ...")
    return PairedRuns.open(db, a, b, rules_from_args(args))
