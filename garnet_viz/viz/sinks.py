"""Where a recording goes, as in Rerun's examples: a native viewer, a file, the web viewer
(bound to 127.0.0.1 unless asked otherwise), or a viewer that is already running."""

from __future__ import annotations

import argparse
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb


def add_output_args(parser: argparse.ArgumentParser) -> None:
    """--save / --serve / --connect / --spawn and their ports and bind address."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--save", type=Path, help="write the recording to this .rrd file")
    group.add_argument(
        "--serve",
        action="store_true",
        help="serve the web viewer (bound to --bind) and print its URL",
    )
    group.add_argument(
        "--connect",
        nargs="?",
        const="rerun+http://127.0.0.1:9876/proxy",
        help="send to a running viewer (default URL: the local one)",
    )
    group.add_argument("--spawn", action="store_true", help="spawn a native viewer")
    parser.add_argument(
        "--bind",
        default="127.0.0.1",
        help="address the web viewer binds (default 127.0.0.1, this machine)",
    )
    parser.add_argument("--web-port", type=int, default=9090)
    parser.add_argument("--grpc-port", type=int, default=9876)


def has_display() -> bool:
    """Whether a native viewer window could open here."""
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")) or (
        sys.platform in ("darwin", "win32")
    )


def resolve_output(args: argparse.Namespace) -> str:
    """'save', 'serve', 'connect' or 'spawn': spawn where there is a display, else serve."""
    for mode in ("save", "connect"):
        if getattr(args, mode):
            return mode
    if args.serve:
        return "serve"
    return "spawn" if args.spawn or has_display() else "serve"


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


def serve_file(path: Path, bind: str, web_port: int, grpc_port: int) -> subprocess.Popen:
    """Serve a saved recording in the web viewer; returns the viewer process."""
    command = [
        *rerun_command(),
        "--bind",
        bind,
        "--serve-web",
        "--web-viewer-port",
        str(web_port),
        "--port",
        str(grpc_port),
        str(path),
    ]
    process = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    return process


def viewer_url(bind: str, web_port: int, grpc_port: int) -> str:
    """The address to open in a browser."""
    host = "127.0.0.1" if bind in ("127.0.0.1", "0.0.0.0", "localhost") else bind
    return f"http://{host}:{web_port}/?url=rerun%2Bhttp://{host}:{grpc_port}/proxy"


def deliver(
    rec: rr.RecordingStream, args: argparse.Namespace, blueprint: rrb.Blueprint, log: callable
) -> Path | None:
    """Open the chosen sink, log everything, and finish; returns the .rrd path if one."""
    mode = resolve_output(args)
    path = None
    if mode == "save":
        path = args.save
    elif mode == "serve":
        path = Path(tempfile.mkdtemp(prefix="garnet_viz_")) / "recording.rrd"
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        rec.save(path, default_blueprint=blueprint)
    elif mode == "connect":
        rec.connect_grpc(args.connect, default_blueprint=blueprint)
    else:
        rec.spawn(default_blueprint=blueprint)
    log(rec)
    rec.flush()
    if mode in ("save", "serve"):
        rec.disconnect()
    if mode == "serve":
        process = serve_file(path, args.bind, args.web_port, args.grpc_port)
        print(
            f"serving the viewer at {viewer_url(args.bind, args.web_port, args.grpc_port)} "
            f"(bound to {args.bind}); Ctrl-C to stop"
        )
        try:
            while process.poll() is None:
                time.sleep(0.5)
        except KeyboardInterrupt:
            process.terminate()
    return path
