"""What the page's server answers, as a Starlette application: the page and its script,
the viewer's bundle, the API calls (``web.api``), the recordings and frames the viewer and the panel
fetch, and the viewer's gRPC-web stream (``web.proxy``); wrapped in the checks of who
may ask (``web.guard``) and how many at once (``web.limits``).

Every path needs the session (``guard``); the session's work runs in worker threads, so
that a slow call never holds up the viewer's stream.
"""

from __future__ import annotations

import contextlib
import json
import re
import sys
import traceback
from http import HTTPStatus
from pathlib import Path
from typing import Any, Protocol

from starlette.applications import Starlette
from starlette.concurrency import run_in_threadpool
from starlette.exceptions import HTTPException
from starlette.requests import Request
from starlette.responses import FileResponse, JSONResponse, Response
from starlette.routing import Route

from garnet_viz.errors import UnknownName
from garnet_viz.web.errors import RequestError, bad
from garnet_viz.web.guard import Access, Guarded, decoded
from garnet_viz.web.limits import Bounded, Limits, read_body, send_json
from garnet_viz.web.proxy import READ_MESSAGES, ViewerProxy

GET_ACTIONS = ("state", "videos", "nearest")  # the calls a GET may make (they change nothing)
FRAME_NUMBER = re.compile(r"[0-9]{1,9}")
START_SCRIPT = Path(__file__).with_name("page_start.js")  # what every page runs first
NO_STORE = {"Cache-Control": "no-store", "X-Content-Type-Options": "nosniff"}
REFUSED = {**NO_STORE, "Connection": "close"}  # a refused client's connection is not kept
PAGE_HEADERS = {
    **NO_STORE,
    # the printed link's token in the address is sent to no one, and no page frames this
    "Referrer-Policy": "no-referrer",
    "Content-Security-Policy": "frame-ancestors 'none'",
}


class PageServer(Protocol):
    """What the routes ask of the server they serve (``web.server.AnnotationServer``)."""

    assets: Path
    script: Path | None  # the page's module (page.js), or None: a page with none
    limits: Limits
    frames: Any  # the session's NearestFrames, or None on a database of maps
    workbench: Any  # the Workbench, or None on the Annotate page alone

    def page(self, viewer: str) -> bytes: ...

    def act(self, action: str, body: Any) -> dict | list: ...

    def recording(self, name: str) -> bytes: ...


class Endpoints:
    """The answers to each path, for one server."""

    def __init__(self, server: PageServer) -> None:
        self.server = server

    async def page(self, request: Request) -> Response:
        # the viewer's stream from this server, by the name the browser asked it by (the
        # guard has checked the Host): a browser on another machine asks the name it knows
        viewer = f"rerun+{request.url.scheme}://{request.headers['host']}/proxy"
        html = await run_in_threadpool(self.server.page, viewer)
        return Response(html, media_type="text/html; charset=utf-8", headers=PAGE_HEADERS)

    async def script(self, request: Request) -> Response:
        return FileResponse(self.server.script, media_type="text/javascript", headers=NO_STORE)

    async def start_script(self, request: Request) -> Response:
        """What every page of the package runs first (``page_start.js``)."""
        return FileResponse(START_SCRIPT, media_type="text/javascript", headers=NO_STORE)

    async def asset(self, request: Request) -> Response:
        name = request.url.path.removeprefix("/")
        kind = "text/javascript" if name.endswith(".js") else "application/wasm"
        return FileResponse(self.server.assets / name, media_type=kind, headers=NO_STORE)

    async def api(self, request: Request) -> Response:
        action = request.path_params["action"]
        if request.method == "GET":
            if action not in GET_ACTIONS:
                raise RequestError(HTTPStatus.NOT_FOUND, f"not found: {request.url.path}")
            data = _query_fields(decoded(request.scope)[1])
        else:
            data = _json(await read_body(request.scope, request.receive, self.server.limits))
        answer = await run_in_threadpool(self.server.act, action, data)
        return JSONResponse(answer, headers=NO_STORE)

    async def rrd(self, request: Request) -> Response:
        name = request.path_params["name"]
        try:
            data = await run_in_threadpool(self.server.recording, name.removesuffix(".rrd"))
        except UnknownName as err:  # a name of no test video; any other error is a fault
            raise RequestError(HTTPStatus.NOT_FOUND, str(err).strip("'\"")) from None
        return Response(data, media_type="application/octet-stream", headers=NO_STORE)

    async def frame(self, request: Request) -> Response:
        return await run_in_threadpool(_frame, self.server, request.path_params["rest"])


def application(server: PageServer, access: Access, proxy: ViewerProxy):  # noqa: ANN201
    """The server's ASGI application, checks included."""
    answer = Endpoints(server)

    @contextlib.asynccontextmanager
    async def lifespan(app):  # noqa: ANN001, ANN202
        await proxy.start()
        try:
            yield
        finally:
            await proxy.close()

    routes = [
        Route("/", answer.page),
        Route("/index.html", answer.page),
        Route("/widget.js", answer.asset),
        Route("/page_start.js", answer.start_script),
        Route("/re_viewer_bg.wasm", answer.asset),
        Route("/api/{action}", answer.api, methods=["GET", "POST"]),
        Route(READ_MESSAGES, proxy),
    ]
    if server.script is not None:
        routes.append(Route("/page.js", answer.script))
    if server.frames is not None:
        routes.append(Route("/frame/{rest:path}", answer.frame))
    if server.workbench is not None:
        routes.append(Route("/rrd/{name:path}", answer.rrd))
    handlers = {RequestError: _refused, HTTPException: _refused, Exception: _fault}
    app = Starlette(routes=routes, lifespan=lifespan, exception_handlers=handlers)
    exempt = lambda scope: scope["path"] == READ_MESSAGES  # noqa: E731 (bounded apart)
    return Faults(Bounded(Guarded(app, access), server.limits.requests, exempt))


def _frame(server: PageServer, rest: str) -> Response:
    """``MODALITY/SEQUENCE/FRAME.png``: the PNG file the database's index holds for that
    frame, byte for byte (``NearestFrames.frame_bytes``); the request names a frame, never
    a path, and a frame the index lacks, or whose file is no longer a regular file inside
    the database root, is 404."""
    modality, _, rest = rest.partition("/")
    sequence, _, name = rest.rpartition("/")
    number = name.removesuffix(".png")
    data = None
    if name.endswith(".png") and FRAME_NUMBER.fullmatch(number):
        data = server.frames.frame_bytes(modality, sequence, int(number))
    if data is None:
        raise RequestError(HTTPStatus.NOT_FOUND, f"no {modality} frame {name[:40]} of {sequence!r}")
    return Response(data, media_type="image/png", headers=NO_STORE)


def _query_fields(query: dict[str, list[str]]) -> dict[str, str]:
    """A GET request's query as a call's fields, each given once."""
    for name, values in query.items():
        if len(values) > 1:
            raise bad(f"{name} is given {len(values)} times")
    return {name: values[0] for name, values in query.items()}


def _json(raw: bytes):  # noqa: ANN202 (any JSON value)
    """The request's JSON body (an empty one reads as {})."""
    try:
        return json.loads(raw or b"{}")
    except (ValueError, RecursionError) as err:  # not UTF-8, not JSON, nested too deep
        raise bad(f"the request is not JSON: {err}") from None


async def _refused(request: Request, err: Exception) -> Response:
    """A refusal's answer: its status and, in JSON, its reason."""
    status = getattr(err, "status", None) or getattr(err, "status_code", 400)
    reason = str(err) if isinstance(err, RequestError) else err.detail
    if status == HTTPStatus.NOT_FOUND and not isinstance(err, RequestError):
        reason = f"not found: {request.url.path}"
    return JSONResponse({"error": reason}, status_code=int(status), headers=REFUSED)


async def _fault(request: Request, err: Exception) -> Response:
    """A fault of the server: 500, its traceback on stderr first, as a fault's should be."""
    traceback.print_exception(err, file=sys.stderr)
    err._garnet_logged = True  # Faults, which sees it again, does not print it twice
    return JSONResponse({"error": "internal error"}, status_code=500, headers=REFUSED)


class Faults:
    """ASGI middleware: a fault of the server is answered 500 (by Starlette's handler,
    ``_fault``, or here) with its traceback on stderr once, and the server goes on."""

    def __init__(self, app) -> None:  # noqa: ANN001
        self.app = app

    async def __call__(self, scope, receive, send) -> None:  # noqa: ANN001 (ASGI)
        started = False

        async def sending(message: dict) -> None:
            nonlocal started
            started = started or message["type"] == "http.response.start"
            await send(message)

        try:
            await self.app(scope, receive, sending)
        except Exception as err:
            if not getattr(err, "_garnet_logged", False):
                traceback.print_exception(err, file=sys.stderr)
            if not started and scope["type"] == "http":
                await send_json(send, 500, {"error": "internal error"})
