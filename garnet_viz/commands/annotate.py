"""``garnet-viz annotate ROOT``: the annotation session in the browser, on 127.0.0.1."""

from __future__ import annotations

import argparse
import contextlib

from garnet_viz.commands.args import (
    add_checkpoints,
    add_root,
    add_rule_args,
    add_seed,
    rules_from_args,
)

NAME = "annotate"
HELP = (
    "annotate weight bins in the browser: click a garment on the map, change its bin or the "
    "gram thresholds, watch the clusters move (every edit a label version); on a database "
    "of maps (import-map), its shape folds read-only, a click naming the video"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_root(parser)
    add_checkpoints(parser)
    add_seed(parser)
    add_rule_args(parser)
    add_page_args(parser)


def add_page_args(parser: argparse.ArgumentParser, viewer_options: bool = True) -> None:
    """Where the page and its viewer server listen (``app.py --annotate`` has its own
    --bind and --grpc-port already)."""
    parser.add_argument("--port", type=int, default=9092, help="the annotation page's port")
    if viewer_options:
        parser.add_argument(
            "--bind",
            default="127.0.0.1",
            help="address to bind (default: this machine only; bound to another, the page "
            "opens from its printed link alone, which carries its token)",
        )
        parser.add_argument(
            "--grpc-port", type=int, default=0, help="the viewer server's port (default: free)"
        )


def run(args: argparse.Namespace) -> int:
    from garnet_viz.pipeline.annotation import AnnotationSession
    from garnet_viz.pipeline.map_session import MapSession
    from garnet_viz.pipeline.maps import is_map_database

    if is_map_database(args.root):  # imported maps: the shape folds, read-only
        print(f"loading the maps of {args.root}: each video decided by all the others ...")
        session = MapSession(args.root, rules_from_args(args))
    else:
        print(f"loading {args.root}: index, labels, embeddings of {args.checkpoints} ...")
        session = AnnotationSession(
            args.root, args.checkpoints, rules_from_args(args), seed=args.seed
        )
    serve_session(session, args.bind, args.port, args.grpc_port)
    return 0


def serve_session(session, bind: str, port: int, grpc_port: int = 0, workbench=None) -> None:
    """Start the viewer server and the page for a session (with ``workbench``, the whole
    workbench; else the Annotate tab alone); serve until Ctrl-C."""
    from garnet_viz.viz.sinks import check_ports_free
    from garnet_viz.web.server import session_servers

    check_ports_free(bind, {"--port": port, "--grpc-port": grpc_port})
    with session_servers(session, bind, port, grpc_port, workbench) as page:
        what = "the workbench of" if workbench is not None else "annotating"
        print(
            f"{what} {session.root} ({session.summary()}) at {page.link} (bound to {bind}); "
            "Ctrl-C to stop"
        )
        with contextlib.suppress(KeyboardInterrupt):  # Ctrl-C: close everything, quietly
            page.serve_forever()
