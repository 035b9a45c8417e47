"""The annotation page: a small HTTP server on 127.0.0.1 that hosts Rerun's web viewer
next to a panel, and turns the page's requests into ``AnnotationSession`` calls.

Why this host (docs/guides/relabel.md says more): only an embedded web viewer sends selections
back, and the viewer bundle of the ``rerun-notebook`` wheel (``widget.js`` and its Wasm)
installs with pip, works offline and runs in headless Chromium. The page gives that
bundle the few calls it expects from a notebook widget and forwards the viewer's events
here; no Jupyter or marimo kernel runs.

Security: bound to loopback unless asked. Every API request carries the session's token
(a page of another origin can neither read it nor send the header without a CORS
preflight, which this server never grants) and, when it has an Origin, the origin of the
Host it was made to. Bound to loopback, the page carries the token (only this machine's
users reach it) and a request must name this server as its Host (DNS rebinding). Bound to
any other address, the page is served only to a request that brings the token
(``/?token=...``, the link printed at the start, as Jupyter does), so the token reaches
no one who has not got the link; the page then reads it from its own address. A request
the server cannot read gets a 4xx answer saying why, and at most ``MAX_HANDLERS``
requests are served at once (each may take ``_Handler.timeout`` seconds to arrive); one
beyond that gets 503.
"""

from __future__ import annotations

import contextlib
import importlib.util
import ipaddress
import json
import re
import secrets
import shutil
import socket
import sys
import threading
import traceback
from collections.abc import Iterator
from http import HTTPStatus
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from urllib.parse import parse_qs, quote, unquote, urlsplit

from garnet_viz.errors import MissingFile, UnknownName
from garnet_viz.pipeline.annotation import AnnotationSession, connect_session
from garnet_viz.pipeline.map_session import MapSession, connect_map_session
from garnet_viz.pipeline.nearest import NearestFrames
from garnet_viz.pipeline.workbench import FOLDS_RECORDING, Workbench
from garnet_viz.viz.sinks import free_port, grpc_url, reachable_host, start_grpc_server
from garnet_viz.web.api import RequestError, act, bad

PAGE = Path(__file__).with_name("page.html")
MAX_BODY = 1 << 20
TOKEN_HEADER = "X-Garnet-Token"
MAX_HANDLERS = 32  # requests served at once; the page itself opens a few at a time
HOST_NAME = re.compile(r"[A-Za-z0-9.\-]+(:[0-9]+)?|\[[0-9A-Fa-f:.]+\](:[0-9]+)?")


def viewer_assets() -> Path:
    """The folder holding the web viewer's ``widget.js`` and ``re_viewer_bg.wasm`` (from
    the rerun-notebook wheel; found without importing it, which would load Jupyter)."""
    spec = importlib.util.find_spec("rerun_notebook")
    if spec is None or not spec.submodule_search_locations:
        raise MissingFile("the annotation page needs the rerun-notebook package (pip install -e .)")
    folder = Path(next(iter(spec.submodule_search_locations))) / "static"
    for name in ("widget.js", "re_viewer_bg.wasm"):
        if not (folder / name).is_file():
            raise MissingFile(f"{folder / name} is missing: reinstall rerun-notebook")
    return folder


def is_loopback(bind: str) -> bool:
    """Whether only this machine reaches a server bound to ``bind``."""
    if bind == "localhost":
        return True
    try:
        return ipaddress.ip_address(bind).is_loopback
    except ValueError:  # a host name: reachable from wherever it resolves
        return False


def same_token(given: str | None, token: str) -> bool:
    """Whether ``given`` is ``token``, compared in constant time; text that is not ASCII
    (a header's odd bytes, a path's escapes) is simply not the token."""
    return given is not None and given.isascii() and secrets.compare_digest(given, token)


class AnnotationServer(ThreadingHTTPServer):
    """Serves one session's page and API until ``shutdown()``, at most ``max_handlers``
    requests at a time."""

    daemon_threads = True

    def __init__(
        self,
        session: AnnotationSession,
        grpc_url: str,
        bind: str = "127.0.0.1",
        port: int = 0,
        workbench: Workbench | None = None,
        *,
        max_handlers: int = MAX_HANDLERS,
    ) -> None:
        super().__init__((bind, port), _Handler)
        self.session = session
        self.workbench = workbench  # None: the Annotate tab alone (garnet-viz annotate)
        # the frames of the maps' points and the nearest ones (a database of maps has none)
        self.frames = None if isinstance(session, MapSession) else NearestFrames(session)
        self.grpc_url = grpc_url
        self.token = secrets.token_urlsafe(24)
        self.assets = viewer_assets()
        self.handlers = threading.BoundedSemaphore(max_handlers)
        port_ = self.server_address[1]
        self.origin = f"http://{reachable_host(bind)}:{port_}"
        # Bound to loopback, the Hosts this machine names the server by (DNS rebinding);
        # beyond it, the token guards the page too, and any name of the machine serves.
        self.loopback = is_loopback(bind)
        loopback_hosts = {f"127.0.0.1:{port_}", f"localhost:{port_}", f"{bind}:{port_}"}
        self.hosts = frozenset(loopback_hosts) if self.loopback else None
        self._thread: threading.Thread | None = None

    @property
    def url(self) -> str:
        """The page's address, without the token (requests build on it)."""
        return self.origin + "/"

    @property
    def link(self) -> str:
        """The address to open: bound beyond loopback, it carries the token the page needs
        (and that the page then does not hold itself)."""
        return self.url if self.loopback else f"{self.url}?token={self.token}"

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

    def process_request(self, request, client_address) -> None:
        """Serve the request in a thread of its own while fewer than ``max_handlers`` are
        busy; beyond that, answer 503 at once and close (a client that opens connections
        and sends nothing holds a thread for the handler's timeout, no longer)."""
        if not self.handlers.acquire(blocking=False):
            _turn_away(request)
            self.shutdown_request(request)
            return
        try:
            super().process_request(request, client_address)
        except BaseException:  # no thread started: its place is free again
            self.handlers.release()
            raise

    def process_request_thread(self, request, client_address) -> None:
        try:
            super().process_request_thread(request, client_address)
        finally:
            self.handlers.release()

    def page(self) -> bytes:
        """The page, with its gRPC address and mode filled in, and its token when only
        this machine reaches the server (else the page reads it from its address)."""
        text = PAGE.read_text()
        text = text.replace("__TOKEN__", json.dumps(self.token if self.loopback else None))
        mode = "maps" if isinstance(self.session, MapSession) else "annotate"
        text = text.replace("__MODE__", json.dumps("workbench" if self.workbench else mode))
        return text.replace("__GRPC_URL__", json.dumps(self.grpc_url)).encode()

    def act(self, action: str, body) -> dict:
        """One API call: the session method it names, with the page's arguments checked
        (``web.api``); ``RequestError`` says why a call was refused."""
        return act(self, action, body)

    def videos(self) -> dict:
        """The Videos tab: every test video, the folds and the classes to filter by, each
        task's accuracy per fold with its interval, and the two runs' paired summary where
        two are compared (else null)."""
        rows = self.workbench.videos()
        classes = [
            c for m in self.session.shape.maps[:1] + self.session.weight.maps[:1] for c in m.classes
        ]
        return {
            "videos": rows,
            "folds": sorted({r["fold"] for r in rows}),
            "classes": classes,
            "comparison": self.workbench.comparison(),
            "accuracy": self.workbench.accuracy(),
        }

    def frame_url(self, modality: str, sequence: str, frame: int) -> str | None:
        """The address of one frame's PNG on this server (``/frame/TOKEN/MODALITY/SEQUENCE/
        FRAME.png``), or None where the database's index has no such file."""
        if self.frames is None or self.frames.frame_file(modality, sequence, frame) is None:
            return None
        parts = (self.token, modality, sequence, f"{int(frame)}.png")
        return "/frame/" + "/".join(quote(p, safe="") for p in parts)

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


def _query_fields(query: dict[str, list[str]]) -> dict[str, str]:
    """A GET request's query as a call's fields, each given once."""
    for name, values in query.items():
        if len(values) > 1:
            raise bad(f"{name} is given {len(values)} times")
    return {name: values[0] for name, values in query.items()}


def _turn_away(request: socket.socket) -> None:
    """Answer 503 on a connection no thread will serve, without waiting on the client."""
    body = json.dumps({"error": "busy: too many requests at once; try again"}).encode()
    head = (
        "HTTP/1.0 503 Service Unavailable\r\nContent-Type: application/json\r\n"
        f"Content-Length: {len(body)}\r\nRetry-After: 1\r\nConnection: close\r\n\r\n"
    )
    with contextlib.suppress(OSError):
        request.setblocking(False)
        request.send(head.encode() + body)
        with contextlib.suppress(BlockingIOError):
            for _ in range(16):  # what already came: left unread, closing would reset
                if not request.recv(65536):
                    break


class _Handler(BaseHTTPRequestHandler):
    server: AnnotationServer
    timeout = 10.0  # seconds a request (its headers or its body) may take to arrive
    _answered = False  # whether a status line went out (then no other answer may follow)

    def log_message(self, format: str, *args) -> None:  # noqa: A002 (the base's name)
        return

    def send_response(self, code: int, message: str | None = None) -> None:
        self._answered = True
        super().send_response(code, message)

    def _send(self, status: int, body: bytes, content_type: str) -> None:
        self.send_response(status)
        self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(body)))
        self.send_header("Cache-Control", "no-store")
        self.end_headers()
        self.wfile.write(body)

    def _json(self, status: int, data: dict) -> None:
        self._send(status, json.dumps(data, allow_nan=False).encode(), "application/json")

    def do_GET(self) -> None:
        self._answer(self._get)

    def do_POST(self) -> None:
        self._answer(self._post)

    def _answer(self, route) -> None:
        """Run ``route``; a request it cannot read gets its 4xx answer with the reason, a
        client that left gets nothing, and a fault of the server 500 (its traceback goes
        to the log, as a fault's should)."""
        try:
            route()
        except RequestError as err:
            self.close_connection = True
            if not self._answered:
                self._json(err.status, {"error": str(err)})
        except (BrokenPipeError, ConnectionResetError, TimeoutError):
            self.close_connection = True  # the client left or stalled while answered
        except Exception:
            self.close_connection = True
            traceback.print_exc(file=sys.stderr)
            if not self._answered:
                self._json(HTTPStatus.INTERNAL_SERVER_ERROR, {"error": "internal error"})

    def _header(self, name: str) -> str | None:
        """The request's one ``name`` header, or None; sent twice, it is refused."""
        values = self.headers.get_all(name) or []
        if len(values) > 1:
            raise bad(f"more than one {name} header")
        return values[0] if values else None

    def _host(self) -> str:
        """The Host the request was made to, if this server answers to it."""
        host = self._header("Host")
        known = self.server.hosts
        if host is None or not HOST_NAME.fullmatch(host) or (known and host not in known):
            raise RequestError(HTTPStatus.FORBIDDEN, f"unexpected Host {host!r}")
        return host

    def _path(self) -> tuple[str, dict[str, list[str]]]:
        """The request's path and query, both decoded; odd ones are refused."""
        if not self.path.isascii():
            raise bad("the path is not ASCII: escape it (%XX)")
        try:
            parts = urlsplit(self.path)
            path = unquote(parts.path, errors="strict")
            query = parse_qs(parts.query, errors="strict")
        except ValueError as err:  # escapes of no UTF-8 text
            raise bad(f"the path does not decode: {err}") from None
        return path, query

    def _check_origin(self, host: str) -> None:
        """A request a browser marks with an Origin must come from this page: the origin
        of the Host it was made to (127.0.0.1 and localhost each are one)."""
        origin = self._header("Origin")
        if origin is not None and origin != f"http://{host}":
            raise RequestError(HTTPStatus.FORBIDDEN, f"cross-origin request from {origin!r}")

    def _check_token(self, given: str | None) -> None:
        if not same_token(given, self.server.token):
            raise RequestError(HTTPStatus.FORBIDDEN, "missing or wrong session token")

    def _get(self) -> None:
        path, query = self._path()  # the page takes a query (?sequence=NAME, ?token=...)
        host = self._host()
        if path in ("/", "/index.html"):
            if not self.server.loopback:  # the page is its link's: the token comes with it
                self._check_token(next(iter(query.get("token", [])), None))
            self._send(HTTPStatus.OK, self.server.page(), "text/html; charset=utf-8")
        elif path in ("/widget.js", "/re_viewer_bg.wasm"):
            self._asset(path[1:])
        elif path in ("/api/state", "/api/videos"):
            self._api(host, path.removeprefix("/api/"), {})
        elif path == "/api/nearest":
            self._api(host, "nearest", _query_fields(query))
        elif path.startswith("/frame/") and self.server.frames is not None:
            self._frame(path.removeprefix("/frame/"))
        elif path.startswith("/rrd/") and self.server.workbench is not None:
            self._rrd(path.removeprefix("/rrd/"))
        else:
            raise RequestError(HTTPStatus.NOT_FOUND, f"not found: {path}")

    def _post(self) -> None:
        path, _ = self._path()
        host = self._host()
        if not path.startswith("/api/"):
            raise RequestError(HTTPStatus.NOT_FOUND, f"not found: {path}")
        self._api(host, path.removeprefix("/api/"), self._body())

    def _body(self):
        """The request's JSON body (an empty one reads as {})."""
        if self._header("Transfer-Encoding") is not None:
            raise RequestError(HTTPStatus.LENGTH_REQUIRED, "send the body with a Content-Length")
        text = (self._header("Content-Length") or "0").strip()
        if not (text.isascii() and text.isdigit()):  # a count, not negative: else refused
            raise bad(f"bad Content-Length {text!r}")
        if int(text) > MAX_BODY:
            raise RequestError(HTTPStatus.REQUEST_ENTITY_TOO_LARGE, "request too large")
        try:
            raw = self.rfile.read(int(text))
        except TimeoutError:  # the body never came: answer, and free the thread
            raise RequestError(
                HTTPStatus.REQUEST_TIMEOUT, "the request's body did not arrive"
            ) from None
        try:
            return json.loads(raw or b"{}")
        except (ValueError, RecursionError) as err:  # not UTF-8, not JSON, nested too deep
            raise bad(f"the request is not JSON: {err}") from None

    def _api(self, host: str, action: str, body) -> None:
        self._check_origin(host)
        self._check_token(self._header(TOKEN_HEADER))
        self._json(HTTPStatus.OK, self.server.act(action, body))

    def _rrd(self, rest: str) -> None:
        """``/rrd/TOKEN/NAME.rrd`` (the path already decoded): the viewer fetches it
        without our header, so the token is in the path; a wrong one, or a name of no test
        video, gets 403 or 404."""
        token, _, name = rest.partition("/")
        self._check_token(token)
        try:
            data = self.server.recording(name.removesuffix(".rrd"))
        except UnknownName as err:  # a name of no test video; any other error is a fault
            raise RequestError(HTTPStatus.NOT_FOUND, str(err).strip("'\"")) from None
        self._send(HTTPStatus.OK, data, "application/octet-stream")

    def _frame(self, rest: str) -> None:
        """``/frame/TOKEN/MODALITY/SEQUENCE/FRAME.png`` (decoded): the PNG file the
        database's index holds for that frame, byte for byte; the request names a frame,
        never a path, and a frame the index lacks, or whose file is no longer a regular
        file inside the database root (``NearestFrames.frame_bytes``), is 404."""
        token, _, rest = rest.partition("/")
        self._check_token(token)
        modality, _, rest = rest.partition("/")
        sequence, _, name = rest.rpartition("/")
        number = name.removesuffix(".png")
        data = None
        if name.endswith(".png") and number.isascii() and number.isdigit():
            data = self.server.frames.frame_bytes(modality, sequence, int(number))
        if data is None:
            raise RequestError(HTTPStatus.NOT_FOUND, f"no {modality} frame {name} of {sequence!r}")
        self._send(HTTPStatus.OK, data, "image/png")

    def _asset(self, name: str) -> None:
        path = self.server.assets / name
        kind = "text/javascript" if name.endswith(".js") else "application/wasm"
        self.send_response(HTTPStatus.OK)
        self.send_header("Content-Type", kind)
        self.send_header("Content-Length", str(path.stat().st_size))
        self.end_headers()
        with path.open("rb") as handle:
            shutil.copyfileobj(handle, self.wfile)
