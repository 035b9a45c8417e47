"""The annotation page's server: Rerun's web viewer next to a panel, the page's requests
turned into ``AnnotationSession`` calls, and the viewer's gRPC-web stream, all on one port.

Why this host (docs/guides/relabel.md says more): only an embedded web viewer sends selections
back, and the viewer bundle of the ``rerun-notebook`` wheel (``widget.js`` and its Wasm)
installs with pip, works offline and runs in headless Chromium. The page gives that
bundle the few calls it expects from a notebook widget and forwards the viewer's events
here; no Jupyter or marimo kernel runs.

The web stack is Starlette on uvicorn: request parsing (h11), limits, error answers and
streaming come from them, TLS from uvicorn's ssl options, and the viewer's stream is
forwarded with httpx (``web.proxy``). Starlette is small (one dependency, anyio), its
streaming answers notice a browser that goes away, and uvicorn takes a socket bound here,
so the port is known before it serves. What they lack is in ``web.limits``.

Security (``web.guard``): bound to loopback unless asked; Rerun's gRPC server always on
127.0.0.1, reached only through this server. Every request needs the session: the printed
link's token, kept as an HttpOnly cookie, or the token in a header.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterator
from pathlib import Path
from urllib.parse import quote

from garnet_viz.pipeline.annotation import AnnotationSession, connect_session
from garnet_viz.pipeline.map_session import MapSession, connect_map_session
from garnet_viz.pipeline.nearest import NearestFrames
from garnet_viz.pipeline.page_state import Videos, page_json, page_schema
from garnet_viz.pipeline.workbench import FOLDS_RECORDING, Workbench
from garnet_viz.viz.sinks import (
    free_port,
    grpc_url,
    is_loopback,
    reachable_host,
    start_grpc_server,
    stop_server,
)
from garnet_viz.web.api import act
from garnet_viz.web.guard import TOKEN_HEADER, Access, session_token
from garnet_viz.web.limits import Limits
from garnet_viz.web.proxy import ViewerProxy, upstream_of
from garnet_viz.web.routes import application
from garnet_viz.web.serving import Serving, listening, viewer_assets

__all__ = ["TOKEN_HEADER", "AnnotationServer", "Limits", "session_servers", "viewer_assets"]

PAGE = Path(__file__).with_name("page.html")
SCRIPT = Path(__file__).with_name("page.js")
CONFIG = "__CONFIG__"  # in page.html: the text of its JSON element of settings
# Written as \u escapes, the three characters that could end the element or start markup
# in it (``</script>``, ``<!--``); JSON.parse reads them back. Jinja's ``tojson`` does the
# same, but three replacements do not warrant a template engine.
HTML_SAFE = {ord("<"): "\\u003c", ord(">"): "\\u003e", ord("&"): "\\u0026"}
GRPC_HOST = "127.0.0.1"  # Rerun's gRPC server, whatever the page's --bind


class AnnotationServer:
    """Serves one session's page, API and viewer stream (``start()`` in a thread, or
    ``serve_forever()``) until ``close()``."""

    def __init__(
        self,
        session: AnnotationSession,
        grpc_url: str,
        bind: str = "127.0.0.1",
        port: int = 0,
        workbench: Workbench | None = None,
        *,
        token: str | None = None,
        limits: Limits = Limits(),
        certfile: str | Path | None = None,
        keyfile: str | Path | None = None,
    ) -> None:
        self.session = session
        self.workbench = workbench  # None: the Annotate tab alone (garnet-viz annotate)
        # the frames of the maps' points and the nearest ones (a database of maps has none)
        self.frames = None if isinstance(session, MapSession) else NearestFrames(session)
        self.limits = limits
        self.token = session_token(token, bind)  # None: no token (loopback only)
        self.assets = viewer_assets()
        self.script = SCRIPT
        self.bind = bind
        self.secure = certfile is not None
        self.upstream = upstream_of(grpc_url)  # Rerun's gRPC server, on loopback
        self.socket = listening(bind, port, limits.backlog)
        access = Access.of(self.token, bind, self.server_address[1])
        self.recordings = access.recordings  # the key of the recordings' addresses
        proxy = ViewerProxy(self.upstream, limits)
        app = application(self, access, proxy)
        self._serving = Serving(app, self.socket, limits, certfile=certfile, keyfile=keyfile)

    @property
    def server_address(self) -> tuple[str, int]:
        return self.socket.getsockname()[:2]

    @property
    def loopback(self) -> bool:
        return is_loopback(self.bind)

    @property
    def url(self) -> str:
        """The page's address, without the token (requests build on it)."""
        scheme = "https" if self.secure else "http"
        return f"{scheme}://{reachable_host(self.bind)}:{self.server_address[1]}/"

    @property
    def link(self) -> str:
        """The address to open: it carries the token, which the page turns into a cookie."""
        return self.url if self.token is None else f"{self.url}?token={self.token}"

    def start(self, timeout_s: float = 30.0) -> None:
        """Serve in a background thread (tests, the bench, the screenshots), from when
        this returns."""
        self._serving.start(timeout_s)

    def serve_forever(self) -> None:
        """Serve in this thread until Ctrl-C (then KeyboardInterrupt) or ``close()``."""
        self._serving.serve_forever()

    def close(self) -> None:
        """Stop serving (open streams are cut after a moment) and close the socket."""
        self._serving.close()

    def page(self, viewer: str) -> bytes:
        """The page, with its settings filled in: its mode, the address ``viewer`` of the
        viewer's stream, and the key of its recordings' addresses."""
        mode = "maps" if isinstance(self.session, MapSession) else "annotate"
        mode = "workbench" if self.workbench else mode
        config = {
            "mode": mode,
            "viewer": viewer,
            "recordings": self.recordings,
            "schema": page_schema(),
        }
        return page_with_config(PAGE.read_text(), config)

    def act(self, action: str, body) -> dict | list:  # noqa: ANN001 (any JSON value)
        """One API call: the session method it names, with the page's arguments checked
        (``web.api``), its answer as JSON-ready data (``page_state.page_json``, the one
        place answers are serialised); ``RequestError`` says why a call was refused."""
        return page_json(act(self, action, body))

    def videos(self) -> Videos:
        """The Videos tab: every test video, the folds and the classes to filter by, each
        task's accuracy per fold with its interval, and the two runs' paired summary where
        two are compared (else null)."""
        rows = self.workbench.videos()
        classes = [
            c for m in self.session.shape.maps[:1] + self.session.weight.maps[:1] for c in m.classes
        ]
        return Videos(
            videos=rows,
            folds=tuple(sorted({r.fold for r in rows})),
            classes=tuple(classes),
            comparison=self.workbench.comparison(),
            accuracy=self.workbench.accuracy(),
        )

    def frame_url(self, modality: str, sequence: str, frame: int) -> str | None:
        """The address of one frame's PNG on this server (``/frame/MODALITY/SEQUENCE/
        FRAME.png``), or None where the database's index has no such file."""
        if self.frames is None or self.frames.frame_file(modality, sequence, frame) is None:
            return None
        parts = (modality, sequence, f"{int(frame)}.png")
        return "/frame/" + "/".join(quote(p, safe="") for p in parts)

    def recording(self, name: str) -> bytes:
        """An .rrd the viewer opens by URL: the folds, or one test sequence."""
        if name == FOLDS_RECORDING:
            return self.workbench.folds_rrd()
        return self.workbench.sequence_rrd(name)


def page_with_config(template: str, config: dict) -> bytes:
    """``template`` with ``config`` as the JSON of its settings' element (``CONFIG``),
    written so that no value can end the element: a value is data, never markup or code."""
    if template.count(CONFIG) != 1:
        raise ValueError(f"the page has {template.count(CONFIG)} places for its settings, not 1")
    return template.replace(CONFIG, json.dumps(config).translate(HTML_SAFE)).encode()


@contextlib.contextmanager
def session_servers(
    session: AnnotationSession,
    bind: str = "127.0.0.1",
    port: int = 0,
    grpc_port: int = 0,
    workbench: Workbench | None = None,
    **options,  # noqa: ANN003 (AnnotationServer's: token, limits, certfile, keyfile)
) -> Iterator[AnnotationServer]:
    """Rerun's gRPC server on 127.0.0.1, the session's recording connected to it, and the
    page's server on ``bind`` (not yet serving: ``serve_forever()`` or ``start()``),
    which forwards the viewer's stream to it; all closed on exit."""
    grpc_port = grpc_port or free_port()
    viewer_server = start_grpc_server(GRPC_HOST, grpc_port)
    rec = page = None
    try:
        url = grpc_url(GRPC_HOST, grpc_port)
        connect = connect_map_session if isinstance(session, MapSession) else connect_session
        rec = connect(session, url)
        page = AnnotationServer(session, url, bind, port, workbench, **options)
        yield page
    finally:
        if page is not None:
            page.close()
        if rec is not None:
            rec.disconnect()
        stop_server(viewer_server)
