"""Rerun's web viewer alone, served on the workbench's terms, for ``view --serve``, ``folds
--serve``, ``live --serve`` and ``python app.py --serve``: one port (the page, the viewer's
bundle and its stream, forwarded to Rerun's gRPC server on 127.0.0.1), the session's token
in the printed link and then a cookie, the same limits.

Run as its own process (``python -m garnet_viz.web.viewer_front --bind B --port P
--grpc-port G``, the token in ``$GARNET_VIZ_TOKEN``) by ``viz.sinks.start_server``, so that
the views' process keeps its work and the viewer's layer does not load the web stack; it
serves until SIGTERM or Ctrl-C.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import sys
from http import HTTPStatus
from pathlib import Path
from typing import Any

from garnet_viz.errors import UnknownName
from garnet_viz.viz.sinks import grpc_url
from garnet_viz.web.errors import RequestError
from garnet_viz.web.guard import TOKEN_ENV, Access, session_token
from garnet_viz.web.limits import Limits
from garnet_viz.web.proxy import ViewerProxy, upstream_of
from garnet_viz.web.routes import application
from garnet_viz.web.serving import Serving, listening, viewer_assets

PAGE = Path(__file__).with_name("viewer.html")
GRPC_HOST = "127.0.0.1"


class ViewerPage:
    """The routes' server (``routes.PageServer``) with the viewer's page and nothing else:
    no API call, no frames, no recordings by address."""

    frames = None
    workbench = None
    script = None  # the viewer's page keeps its few lines of script inline

    def __init__(self, limits: Limits) -> None:
        self.limits = limits
        self.assets = viewer_assets()

    def page(self, viewer: str) -> bytes:
        """The viewer's page, as it is: it builds the viewer's address itself."""
        return PAGE.read_bytes()

    def act(self, action: str, body: Any) -> dict:
        raise RequestError(HTTPStatus.NOT_FOUND, f"no action {action!r}")

    def recording(self, name: str) -> bytes:
        raise UnknownName(name)  # the viewer's page serves no recording by address


def front(bind: str, port: int, grpc_port: int, token: str | None) -> Serving:
    """The viewer's page on ``bind``:``port``, forwarding to Rerun's server on
    127.0.0.1:``grpc_port`` (not yet serving)."""
    limits = Limits()
    sock = listening(bind, port, limits.backlog)
    access = Access.of(session_token(token, bind), bind, sock.getsockname()[1])
    proxy = ViewerProxy(upstream_of(grpc_url(GRPC_HOST, grpc_port)), limits)
    return Serving(application(ViewerPage(limits), access, proxy), sock, limits)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--bind", default="127.0.0.1")
    parser.add_argument("--port", type=int, required=True)
    parser.add_argument("--grpc-port", type=int, required=True)
    args = parser.parse_args(argv)
    try:
        serving = front(args.bind, args.port, args.grpc_port, os.environ.get(TOKEN_ENV))
    except (OSError, ValueError) as err:
        print(f"garnet_viz viewer: {err}", file=sys.stderr)
        return 2
    with contextlib.suppress(KeyboardInterrupt):
        serving.serve_forever()
    return 0


if __name__ == "__main__":
    sys.exit(main())
