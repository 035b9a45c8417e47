"""Where a recording goes, as in Rerun's examples: a native viewer, a file, the web viewer
(one port on ``--bind``, 127.0.0.1 unless asked, guarded by a token; Rerun's gRPC server
on 127.0.0.1 alone), or a viewer that is already running."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from garnet_viz.data.atomic import commit_temporary, discard_temporary, replacing, temporary_beside
from garnet_viz.errors import UsageError

if TYPE_CHECKING:  # the command line parses its options without loading rerun
    import rerun as rr
    import rerun.blueprint as rrb

SINK_MODES = ("save", "serve", "connect", "spawn")
# The recordings being saved: id of the stream -> (stream, its temporary file, the file).
# A saved recording is written under a temporary name and renamed when it is closed, so
# an interrupted delivery leaves the file as it was.
_SAVING: dict[int, tuple[rr.RecordingStream, Path, Path]] = {}
DEFAULT_GRPC_URL = "rerun+http://127.0.0.1:9876/proxy"
# Rerun's gRPC server has no authentication: on loopback alone, whatever --bind says
# (which places the page that serves the viewer, guarded by its token)
SERVE_HOST = "127.0.0.1"
TOKEN_ENV = "GARNET_VIZ_TOKEN"  # the served page's token, as the workbench's


@dataclass(frozen=True)
class Sink:
    """One destination: ``save`` to ``path``, ``serve`` the web viewer on ``bind``
    (``web_port``; the gRPC server on 127.0.0.1), ``connect`` to ``url``, or ``spawn`` a
    native viewer."""

    mode: str = "spawn"
    path: Path | None = None
    url: str = DEFAULT_GRPC_URL
    bind: str = "127.0.0.1"
    web_port: int = 9090
    grpc_port: int = 9876

    def __post_init__(self) -> None:
        if self.mode not in SINK_MODES:
            raise UsageError(f"sink {self.mode!r}: expected one of {SINK_MODES}")
        if self.mode == "save" and self.path is None:
            raise UsageError("saving a recording needs a file path")


def has_display() -> bool:
    """Whether a native viewer window could open here."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or (
        sys.platform in ("darwin", "win32")
    )


def default_mode() -> str:
    """Spawn a native viewer where there is a display, else serve the web viewer."""
    return "spawn" if has_display() else "serve"


def rerun_command() -> list[str]:
    """The viewer binary that came with rerun-sdk.

    ``bin/rerun`` is a Python wrapper that starts the binary as a child; running the binary
    itself lets ``terminate()`` stop the server it starts.
    """
    import rerun_cli

    binary = Path(rerun_cli.__file__).parent / "rerun"
    if binary.is_file():
        return [str(binary)]
    found = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    return [found] if found else [sys.executable, "-m", "rerun_cli"]


def serve_file(
    path: Path, bind: str, web_port: int, grpc_port: int, timeout_s: float = 60.0
) -> subprocess.Popen:
    """Serve a saved recording in the web viewer; returns the viewer process once its gRPC
    port accepts connections (a page opened before then shows Rerun's welcome screen and
    never the recording). It keeps a core busy while idle in rerun 0.41: see
    docs/research/rerun-idle-serve.md; the views are served by ``start_server`` and
    sending instead."""
    command = [*_serve_command(bind, web_port, grpc_port), str(path)]
    return _start_listening(command, reachable_host(bind), grpc_port, timeout_s)


def _serve_command(bind: str, web_port: int, grpc_port: int) -> list[str]:
    return [
        *rerun_command(),
        "--bind",
        bind,
        "--serve-web",
        "--web-viewer-port",
        str(web_port),
        "--port",
        str(grpc_port),
    ]


def free_port() -> int:
    """A TCP port free on 127.0.0.1 now."""
    import socket

    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def is_loopback(bind: str) -> bool:
    """Whether only this machine reaches a server bound to ``bind``."""
    import ipaddress

    if bind == "localhost":
        return True
    try:
        return ipaddress.ip_address(bind).is_loopback
    except ValueError:  # a host name: reachable from wherever it resolves
        return False


def reachable_host(bind: str) -> str:
    """The address this machine reaches a server bound to ``bind`` at."""
    return "127.0.0.1" if bind in ("127.0.0.1", "0.0.0.0", "localhost") else bind


def check_ports_free(bind: str, ports: dict[str, int]) -> None:
    """Refuse, naming the port and its option, a port that something already holds (another
    viewer, a second app), before a server is started that would die on it."""
    import socket

    for option, port in ports.items():
        if port == 0:  # the system picks a free one
            continue
        with socket.socket() as sock:
            # as a server binds: closed connections still waiting out (TIME_WAIT) a
            # viewer just stopped do not hold the port
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
            try:
                sock.bind((bind, port))
            except OSError as err:
                raise UsageError(
                    f"port {port} on {bind} is in use ({err.strerror}): another viewer or app "
                    f"holds it; stop it, or pass another {option}"
                ) from None


class ServedViewer:
    """The served web viewer: Rerun's gRPC server on 127.0.0.1, which recordings are sent
    to, and the page that serves the viewer and forwards its stream, on ``bind`` with the
    session's token (``garnet_viz.web.viewer_front``); stopped and awaited as one process."""

    def __init__(self, grpc: subprocess.Popen, page: subprocess.Popen, *, link: str) -> None:
        self.grpc, self.page, self.link = grpc, page, link
        self.pid = grpc.pid  # Rerun's server, which holds the recordings

    @property
    def pids(self) -> tuple[int, int]:
        return self.grpc.pid, self.page.pid

    def poll(self) -> int | None:
        """None while both serve, else the exit code of the first that stopped."""
        for process in (self.grpc, self.page):
            if process.poll() is not None:
                return process.returncode
        return None

    def terminate(self) -> None:
        self.page.terminate()
        self.grpc.terminate()

    def wait(self, timeout: float | None = None) -> int:
        self.page.wait(timeout)
        return self.grpc.wait(timeout)

    def kill(self) -> None:
        self.page.kill()
        self.grpc.kill()


def start_server(sink: Sink, timeout_s: float = 30.0) -> ServedViewer:
    """Start Rerun's gRPC server with no file on 127.0.0.1 (it asks no token) and the page
    that serves the web viewer on ``sink.bind``, one port for the viewer and its stream,
    guarded by a token (``$GARNET_VIZ_TOKEN``, else a new one); wait until both accept
    connections. Recordings are then sent to the gRPC server (idle, it costs no CPU)."""
    import secrets

    check_ports_free(sink.bind, {"--web-port": sink.web_port})
    check_ports_free(SERVE_HOST, {"--grpc-port": sink.grpc_port})
    token = os.environ.get(TOKEN_ENV) or secrets.token_urlsafe(24)
    grpc = start_grpc_server(SERVE_HOST, sink.grpc_port, timeout_s)
    command = [sys.executable, "-m", "garnet_viz.web.viewer_front", "--bind", sink.bind]
    command += ["--port", str(sink.web_port), "--grpc-port", str(sink.grpc_port)]
    try:
        env = {**os.environ, TOKEN_ENV: token}  # not in the command line, which ps shows
        page = _start_listening(command, reachable_host(sink.bind), sink.web_port, timeout_s, env)
    except BaseException:
        stop_server(grpc)
        raise
    link = f"http://{reachable_host(sink.bind)}:{sink.web_port}/?token={token}"
    return ServedViewer(grpc, page, link=link)


def start_grpc_server(bind: str, port: int, timeout_s: float = 30.0) -> subprocess.Popen:
    """Start a gRPC server alone (no web viewer of its own: a page embeds the viewer), and
    wait until it accepts connections."""
    check_ports_free(bind, {"--grpc-port": port})
    command = [*rerun_command(), "--serve-grpc", "--bind", bind, "--port", str(port)]
    return _start_listening(command, reachable_host(bind), port, timeout_s)


def _start_listening(
    command: list[str], host: str, port: int, timeout_s: float, env: dict | None = None
) -> subprocess.Popen:
    import socket

    process = _spawn(command, env)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if process.poll() is not None:
            raise RuntimeError(f"the viewer server exited with code {process.returncode}")
        try:
            with socket.create_connection((host, port), timeout=0.5):
                return process
        except OSError:
            time.sleep(0.1)
    stop_server(process)
    raise RuntimeError(f"the viewer server did not open port {port} in {timeout_s} s")


def stop_server(process: subprocess.Popen | ServedViewer, timeout_s: float = 10.0) -> None:
    """Stop a viewer server and wait until it has gone (its port free again); one that
    does not end within ``timeout_s`` of SIGTERM is killed."""
    process.terminate()
    try:
        process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(timeout=timeout_s)


def _spawn(command: list[str], env: dict | None = None) -> subprocess.Popen:
    """A viewer process, quiet, that dies with this one (see ``_die_with_parent``)."""
    return subprocess.Popen(
        command,
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        preexec_fn=_die_with_parent if sys.platform == "linux" else None,
    )


def _die_with_parent() -> None:
    """In the server's process before it starts (Linux): ask the kernel for SIGTERM when
    the process that started it dies, however it dies, so no server outlives its app.
    (The kernel watches the starting thread: servers are started from the main thread.)"""
    import ctypes
    import signal

    PR_SET_PDEATHSIG = 1
    ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGTERM)


def grpc_url(bind: str, port: int) -> str:
    """The gRPC address of a server bound to ``bind`` at ``port``."""
    return f"rerun+http://{reachable_host(bind)}:{port}/proxy"


def served_url(sink: Sink) -> str:
    """The gRPC address recordings are sent to when serving."""
    return grpc_url(SERVE_HOST, sink.grpc_port)


def merge_rrd(parts: list[Path], out: Path) -> Path:
    """Several recordings' .rrd files as one file that holds them all (``rerun rrd merge``
    keeps each recording apart)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    with replacing(out) as tmp:
        command = [*rerun_command(), "rrd", "merge", *map(str, parts), "-o", str(tmp)]
        subprocess.run(command, check=True, capture_output=True)
    return out


def serving_line(server: ServedViewer) -> str:
    """Where the served viewer is, for the console: its link, with the token."""
    return f"serving the viewer at {server.link}"


def wait_for_ctrl_c(process: ServedViewer, sink: Sink) -> None:
    """Print the viewer's address and keep serving until Ctrl-C (or SIGTERM, which the
    command runner makes the same) or the server exits; the server has gone on return."""
    print(f"{serving_line(process)}; Ctrl-C to stop")
    try:
        while process.poll() is None:
            time.sleep(0.5)
    except KeyboardInterrupt:
        stop_server(process)


def viewer_url(bind: str, web_port: int, grpc_port: int) -> str:
    """The address to open in a browser."""
    host = reachable_host(bind)
    return f"http://{host}:{web_port}/?url=rerun%2Bhttp://{host}:{grpc_port}/proxy"


def open_sink(rec: rr.RecordingStream, sink: Sink, blueprint: rrb.Blueprint | None) -> Path | None:
    """Point the recording at the sink with its blueprint; returns the .rrd being written.
    Serving sends to the server ``start_server`` started (the caller's job)."""
    if sink.mode == "save":
        sink.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = temporary_beside(sink.path)
        _SAVING[id(rec)] = (rec, tmp, sink.path)
        rec.save(tmp, default_blueprint=blueprint)
        return sink.path
    if sink.mode in ("connect", "serve"):
        url = sink.url if sink.mode == "connect" else served_url(sink)
        rec.connect_grpc(url, default_blueprint=blueprint)
    else:
        rec.spawn(default_blueprint=blueprint)
    return None


def close_sink(rec: rr.RecordingStream) -> None:
    """Flush, then close the file or the connection (a viewer keeps what it was sent; an
    open connection per recording kept this process busy while serving). A saved
    recording is renamed over its file now, whole."""
    rec.flush()
    rec.disconnect()
    saving = _SAVING.pop(id(rec), None)
    if saving is not None:
        commit_temporary(*saving[1:])


def abandon_sink(rec: rr.RecordingStream) -> None:
    """Close a recording whose logging failed: a file being saved is left as it was
    before (its temporary file removed); a viewer keeps what it was sent."""
    rec.disconnect()
    saving = _SAVING.pop(id(rec), None)
    if saving is not None:
        discard_temporary(saving[1])
