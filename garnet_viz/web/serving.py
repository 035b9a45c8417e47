"""One of the project's web servers running: uvicorn on a socket bound here (so its port is
known at once, and connections made before it serves wait in the queue), with the
project's limits (``web.limits``) and TLS where asked; in a background thread, or in this
one until Ctrl-C. Shared by the workbench's page (``web.server``) and the served viewer
(``web.viewer_front``)."""

from __future__ import annotations

import importlib.util
import socket
import threading
import time
from pathlib import Path

import uvicorn

from garnet_viz.errors import MissingFile
from garnet_viz.web.limits import Limits, protocol_for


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


def listening(bind: str, port: int, backlog: int) -> socket.socket:
    """A socket bound to ``bind``:``port`` and listening now."""
    family = socket.AF_INET6 if ":" in bind else socket.AF_INET
    return socket.create_server((bind, port), family=family, backlog=backlog)


class Serving:
    """uvicorn serving ``app`` on ``sock`` (``start()`` in a thread, or
    ``serve_forever()``) until ``close()``."""

    def __init__(
        self,
        app,  # noqa: ANN001 (an ASGI application)
        sock: socket.socket,
        limits: Limits,
        *,
        certfile: str | Path | None = None,
        keyfile: str | Path | None = None,
    ) -> None:
        self.socket = sock
        config = uvicorn.Config(
            app,
            http=protocol_for(limits),
            lifespan="on",
            log_config=None,
            log_level="error",  # a refused request is the client's, not the log's
            access_log=False,
            server_header=False,
            proxy_headers=False,  # no proxy in front: X-Forwarded-* headers change nothing
            ws="none",  # no WebSocket: an Upgrade is an ordinary request, checked as any
            timeout_keep_alive=limits.keep_alive_s,
            timeout_graceful_shutdown=2,  # the viewer's endless stream is cut, not awaited
            backlog=limits.backlog,
            ssl_certfile=None if certfile is None else str(certfile),
            ssl_keyfile=None if keyfile is None else str(keyfile),
        )
        self.server = uvicorn.Server(config)
        self._thread: threading.Thread | None = None

    def start(self, timeout_s: float = 30.0) -> None:
        """Serve in a background thread, from when this returns."""
        self._thread = threading.Thread(target=self.serve_forever, daemon=True)
        self._thread.start()
        deadline = time.monotonic() + timeout_s
        while not self.server.started:
            if not self._thread.is_alive() or time.monotonic() > deadline:
                raise RuntimeError(f"the server did not start within {timeout_s} s")
            time.sleep(0.01)

    def serve_forever(self) -> None:
        """Serve in this thread until Ctrl-C or SIGTERM (then, in the main thread, the
        signal is raised again once the server is closed) or ``close()``."""
        self.server.run(sockets=[self.socket])

    def close(self) -> None:
        """Stop serving (open streams are cut after a moment) and close the socket."""
        if self._thread is not None:
            self.server.should_exit = True
            self._thread.join(10)
            if self._thread.is_alive():
                self.server.force_exit = True
                self._thread.join(10)
            self._thread = None
        self.socket.close()
