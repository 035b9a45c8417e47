"""``garnet-viz annotate ROOT``: the annotation session in the browser, on 127.0.0.1."""

from __future__ import annotations

import argparse
import contextlib
import os

from garnet_viz.commands.args import (
    add_checkpoints,
    add_root,
    add_rule_args,
    add_seed,
    rules_from_args,
)
from garnet_viz.errors import MissingFile, UsageError

TOKEN_ENV = "GARNET_VIZ_TOKEN"  # as web.guard's, without loading the web stack to parse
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
            help="address the page binds (default: this machine only); the page opens from "
            "its printed link, which carries the session's token, and the maps come through "
            "the page's own port",
        )
        parser.add_argument(
            "--grpc-port",
            type=int,
            default=0,
            help="the port of Rerun's gRPC server, on 127.0.0.1 whatever --bind says: the "
            "page forwards the viewer's stream to it (default: free)",
        )
    parser.add_argument(
        "--token",
        default=None,
        help="the session's token, which the printed link carries (default: "
        f"${TOKEN_ENV}, else a new random one); '' for none, on loopback only",
    )
    parser.add_argument(
        "--certfile", default=None, help="serve the page over HTTPS with this certificate (PEM)"
    )
    parser.add_argument("--keyfile", default=None, help="the certificate's private key (PEM)")


def page_options(args: argparse.Namespace) -> dict:
    """The page's token and TLS files from the command line (and ``$GARNET_VIZ_TOKEN``),
    checked before anything is loaded or started."""
    from garnet_viz.web.guard import session_token

    token = args.token if args.token is not None else os.environ.get(TOKEN_ENV)
    session_token(token, args.bind)  # UsageError: a token refused, or none beyond loopback
    if (args.certfile is None) != (args.keyfile is None):
        raise UsageError("--certfile and --keyfile go together")
    for file in (args.certfile, args.keyfile):
        if file is not None and not os.path.isfile(file):
            raise MissingFile(f"{file}: no such file")
    return {"token": token, "certfile": args.certfile, "keyfile": args.keyfile}


def run(args: argparse.Namespace) -> int:
    options = page_options(args)
    from garnet_viz.pipeline.annotation import AnnotationSession
    from garnet_viz.pipeline.map_session import MapSession
    from garnet_viz.pipeline.maps import is_map_database

    if is_map_database(args.root):  # imported maps: the shape folds, read-only
        print(f"loading the maps of {args.root}: each video decided by all the others ...")
        session = MapSession(args.root, rules_from_args(args))
    else:
        print(f"loading {args.root}: index, labels, embeddings of {args.checkpoints} ...")
        session = AnnotationSession.open(
            args.root, args.checkpoints, rules_from_args(args), seed=args.seed
        )
    serve_session(session, args.bind, args.port, args.grpc_port, **options)
    return 0


def serve_session(
    session,  # noqa: ANN001 (an AnnotationSession or MapSession)
    bind: str,
    port: int,
    grpc_port: int = 0,
    workbench=None,  # noqa: ANN001
    **options,  # noqa: ANN003 (page_options: token, certfile, keyfile)
) -> None:
    """Start the viewer server (on 127.0.0.1) and the page for a session (with
    ``workbench``, the whole workbench; else the Annotate tab alone); serve until Ctrl-C."""
    from garnet_viz.viz.sinks import check_ports_free
    from garnet_viz.web.server import GRPC_HOST, session_servers

    check_ports_free(bind, {"--port": port})
    check_ports_free(GRPC_HOST, {"--grpc-port": grpc_port})
    with session_servers(session, bind, port, grpc_port, workbench, **options) as page:
        what = "the workbench of" if workbench is not None else "annotating"
        print(
            f"{what} {session.root} ({session.summary()}) at {page.link} (bound to {bind}); "
            "Ctrl-C to stop"
        )
        with contextlib.suppress(KeyboardInterrupt):  # Ctrl-C: close everything, quietly
            page.serve_forever()
