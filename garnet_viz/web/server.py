"""The annotation page: a small HTTP server on 127.0.0.1 that hosts Rerun's web viewer
next to a panel, and turns the page's requests into ``AnnotationSession`` calls.

Why this host (docs/guides/relabel.md says more): only an embedded web viewer sends selections
back, and the viewer bundle of the ``rerun-notebook`` wheel (``widget.js`` and its Wasm)
installs with pip, works offline and runs in headless Chromium. The page gives that
bundle the few calls it expects from a notebook widget and forwards the viewer's events
here; no Jupyter or marimo kernel runs.

Security: bound to loopback unless asked; every API request carries the session's token
(a page of another origin can neither read it nor send the header without a CORS
preflight, which this server never grants), must name this server as its Host (DNS
rebinding) and, when it has an Origin, this server's origin.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import secrets
import shutil
import threading
from collections.abc import Iterator
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import unquote, urlsplit

from garnet_viz.pipeline.annotation import AnnotationSession, connect_session
from garnet_viz.pipeline.map_session import MapSession, connect_map_session
from garnet_viz.pipeline.workbench import FOLDS_RECORDING, Workbench
from garnet_viz.viz.sinks import free_port, grpc_url, reachable_host, start_grpc_server

PAGE = Path(__file__).with_name("page.html")
MAX_BODY = 1 << 20
TOKEN_HEADER = "X-Garnet-Token"


def viewer_assets() -> Path:
    """The folder holding the web viewer's ``widget.js`` and ``re_viewer_bg.wasm`` (from
    the rerun-notebook wheel; found without importing it, which would load Jupyter)."""
    spec = importlib.util.find_spec("rerun_notebook")
    if spec is None or not spec.submodule_search_locations:
        raise FileNotFoundError(
            "the annotation page needs the rerun-notebook package (pip install -e .)"
        )
    folder = Path(next(iter(spec.submodule_search_locations))) / "static"
    for name in ("widget.js", "re_viewer_bg.wasm"):
        if not (folder / name).is_file():
            raise FileNotFoundError(f"{folder / name} is missing: reinstall rerun-notebook")
    return folder


class AnnotationServer(ThreadingHTTPServer):
    """Serves one session's page and API until ``shutdown()``."""

    daemon_threads = True

    def __init__(
        self,
        session: AnnotationSession,
        grpc_url: str,
        bind: str = "127.0.0.1",
        port: int = 0,
        workbench: Workbench | None = None,
    ) -> None:
        super().__init__((bind, port), _Handler)
        self.session = session
        self.workbench = workbench  # None: the Annotate tab alone (garnet-viz annotate)
        self.grpc_url = grpc_url
        self.token = secrets.token_urlsafe(24)
        self.assets = viewer_assets()
        port_ = self.server_address[1]
        self.origin = f"http://{reachable_host(bind)}:{port_}"
        self.hosts = {f"127.0.0.1:{port_}", f"localhost:{port_}", f"{bind}:{port_}"}
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's address."""
        return self.origin + "/"

    def start(self) -> None:
        """Serve in a background thread (tests, the bench, the screenshots)."""
        self._thread = threading.Thread(target=self.serve_forever, daemon=True)
        self._thread.start()

    def close(self) -> None:
        """Stop the background thread, if one serves, and close the socket."""
        if self._thread is not None:
            self.shutdown()
            self._thread.join()
            self._thread = None
        self.server_close()

    def page(self) -> bytes:
        """The page, with this session's token and gRPC address filled in."""
        text = PAGE.read_text()
        text = text.replace("__TOKEN__", json.dumps(self.token))
        mode = "maps" if isinstance(self.session, MapSession) else "annotate"
        text = text.replace("__MODE__", json.dumps("workbench" if self.workbench else mode))
        return text.replace("__GRPC_URL__", json.dumps(self.grpc_url)).encode()

    def act(self, action: str, body: dict) -> dict:
        """One API call: the session method it names, with the page's arguments."""
        session = self.session
        base = body.get("base")
        if action == "state":
            return session.state()
        if action == "videos" and self.workbench is not None:
            return self.videos()
        if action == "event":
            return session.select_from_event(body.get("event", "{}"))
        if action == "select":
            return session.select(body.get("garment"))
        if action == "select_video" and isinstance(session, MapSession):
            fold = body.get("fold")
            return session.select_video(
                str(body.get("sequence")), None if fold is None else int(fold)
            )
        if action == "set_bin":
            return session.set_bin(str(body.get("garment")), str(body.get("bin")), base)
        if action == "thresholds":
            return session.set_thresholds(_thresholds(body.get("thresholds")), base)
        if action == "test_decisions":
            return session.show_test_decisions(bool(body.get("show")))
        if action == "undo":
            return session.undo(base)
        if action == "revert":
            return session.revert(int(body.get("version")), base)
        raise KeyError(action)

    def videos(self) -> dict:
        """The Videos tab: every test video, the folds and the classes to filter by."""
        rows = self.workbench.videos()
        classes = [
            c for m in self.session.shape.maps[:1] + self.session.weight.maps[:1] for c in m.classes
        ]
        return {"videos": rows, "folds": sorted({r["fold"] for r in rows}), "classes": classes}

    def recording(self, name: str) -> bytes:
        """An .rrd the viewer opens by URL: the folds, or one test sequence."""
        if name == FOLDS_RECORDING:
            return self.workbench.folds_rrd()
        return self.workbench.sequence_rrd(name)


@contextlib.contextmanager
def session_servers(
    session: AnnotationSession,
    bind: str = "127.0.0.1",
    port: int = 0,
    grpc_port: int = 0,
    workbench: Workbench | None = None,
) -> Iterator[AnnotationServer]:
    """A gRPC viewer server, the session's recording connected to it and the page's server
    (not yet serving: ``serve_forever()`` or ``start()``); all closed on exit."""
    grpc_port = grpc_port or free_port()
    viewer_server = start_grpc_server(bind, grpc_port)
    rec = page = None
    try:
        url = grpc_url(bind, grpc_port)
        connect = connect_map_session if isinstance(session, MapSession) else connect_session
        rec = connect(session, url)
        page = AnnotationServer(session, url, bind, port, workbench)
        yield page
    finally:
        if page is not None:
            page.close()
        if rec is not None:
            rec.disconnect()
        viewer_server.terminate()
        viewer_server.wait(10)


def _thresholds(values) -> list[float]:
    if not isinstance(values, list) or not values:
        raise ValueError(f"thresholds {values!r}: expected a list of grams such as [150, 300]")
    try:
        return [float(v) for v in values]
    except (TypeError, ValueError):
        raise ValueError(f"thresholds {values!r}: every threshold must be a number") from None


class _Handler(BaseHTTPRequestHandler):
    server: AnnotationServer
    timeout = 10.0  # seconds a request (its headers or its body) may take to arrive

    def log_message(self, format: str, *args) -> None:  # noqa: A002 (the base's name)
        return

    def _send(self, status: int, body: bytes, content_type: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def _json(self, status: int, data: dict) -> None:
        self._send(status, json.dumps(data, allow_nan=False).encode(), "application/json")

    def _refused(self) -> str | None:
        """Why this request may not touch the session, or None."""
        if self.headers.get("Host") not in self.server.hosts:
            return f"unexpected Host {self.headers.get('Host')!r}"
        origin = self.headers.get("Origin")
        if origin is not None and origin != self.server.origin:
            return f"cross-origin request from {origin!r}"
        if not secrets.compare_digest(self.headers.get(TOKEN_HEADER, ""), self.server.token):
            return "missing or wrong session token"
        return None

    def do_GET(self) -> None:
        path = urlsplit(self.path).path  # the page takes a query (?sequence=NAME)
        if self.headers.get("Host") not in self.server.hosts:
            self._send(HTTPStatus.FORBIDDEN, b"unexpected Host", "text/plain")
        elif path in ("/", "/index.html"):
            self._send(HTTPStatus.OK, self.server.page(), "text/html; charset=utf-8")
        elif path in ("/widget.js", "/re_viewer_bg.wasm"):
            self._asset(path[1:])
        elif path in ("/api/state", "/api/videos"):
            self._api(path.removeprefix("/api/"), {})
        elif path.startswith("/rrd/") and self.server.workbench is not None:
            self._rrd(path.removeprefix("/rrd/"))
        else:
            self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain")

    def do_POST(self) -> None:
        if not self.path.startswith("/api/"):
            self._send(HTTPStatus.NOT_FOUND, b"not found", "text/plain")
            return
        text = (self.headers.get("Content-Length") or "0").strip()
        if not text.isdigit():  # a number, not negative: anything else is refused
            self._json(HTTPStatus.BAD_REQUEST, {"error": f"bad Content-Length {text!r}"})
            self.close_connection = True
            return
        if int(text) > MAX_BODY:
            self._json(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, {"error": "request too large"})
            self.close_connection = True
            return
        try:
            raw = self.rfile.read(int(text))
        except TimeoutError:  # the body never came: answer, and free the thread
            self._json(HTTPStatus.REQUEST_TIMEOUT, {"error": "the request's body did not arrive"})
            self.close_connection = True
            return
        try:
            body = json.loads(raw or b"{}")
        except json.JSONDecodeError as err:
            self._json(HTTPStatus.BAD_REQUEST, {"error": f"the request is not JSON: {err}"})
            return
        self._api(self.path.removeprefix("/api/"), body if isinstance(body, dict) else {})

    def _api(self, action: str, body: dict) -> None:
        why = self._refused()
        if why is not None:
            self._json(HTTPStatus.FORBIDDEN, {"error": f"refused: {why}"})
            return
        try:
            self._json(HTTPStatus.OK, self.server.act(action, body))
        except KeyError:
            self._json(HTTPStatus.NOT_FOUND, {"error": f"no action {action!r}"})
        except (TypeError, ValueError) as err:
            self._json(HTTPStatus.BAD_REQUEST, {"error": str(err)})

    def _rrd(self, rest: str) -> None:
        """``/rrd/TOKEN/NAME.rrd``: the viewer fetches it without our header, so the token
        is in the path; a wrong one, or a name of no test video, gets 403 or 404."""
        token, _, name = rest.partition("/")
        if not secrets.compare_digest(unquote(token), self.server.token):
            self._send(HTTPStatus.FORBIDDEN, b"missing or wrong session token", "text/plain")
            return
        try:
            data = self.server.recording(unquote(name).removesuffix(".rrd"))
        except KeyError as err:
            self._send(HTTPStatus.NOT_FOUND, str(err).encode(), "text/plain")
            return
        self._send(HTTPStatus.OK, data, "application/octet-stream")

    def _asset(self, name: str) -> None:
        path = self.server.assets / name
        kind = "text/javascript" if name.endswith(".js") else "application/wasm"
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(path.stat().st_size))
        self.end_headers()
        with path.open("rb") as handle:
            shutil.copyfileobj(handle, self.wfile)
