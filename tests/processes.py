"""Processes a test starts, with every wait bounded: lines are read with a deadline, and a
process that does not stop when asked is killed, never awaited for ever."""

from __future__ import annotations

import contextlib
import queue
import signal
import subprocess
import threading
import time
from collections.abc import Callable, Iterator, Sequence

STOP_TIMEOUT_S = 60.0  # a server closes its viewer and page within this, even when loaded


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)


@contextlib.contextmanager
def started(
    command: Sequence[str], *, ignore_sigint: bool = False, **popen
) -> Iterator[subprocess.Popen]:
    """Start ``command`` with its output (stdout and stderr together) read line by line
    into a queue (``lines_until`` takes them); stopped with ``stop`` on the way out,
    whatever happened. ``ignore_sigint`` starts it as a background job or ``nohup`` would
    on many job runners, with SIGINT ignored."""
    process = subprocess.Popen(
        list(command),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        preexec_fn=_ignore_sigint if ignore_sigint else None,
        **popen,
    )
    process.lines = queue.Queue()  # type: ignore[attr-defined]
    reader = threading.Thread(target=_read_lines, args=(process,), daemon=True)
    reader.start()
    try:
        yield process
    finally:
        stop(process)


def _read_lines(process: subprocess.Popen) -> None:
    for line in process.stdout:
        process.lines.put(line)
    process.lines.put(None)  # the end of its output


def lines_until(
    process: subprocess.Popen, wanted: Callable[[str], bool], timeout_s: float
) -> list[str]:
    """The lines the process prints up to and including the first that ``wanted`` holds
    for; AssertionError with what it printed when none comes within ``timeout_s`` or its
    output ends first."""
    deadline = time.monotonic() + timeout_s
    seen: list[str] = []
    while True:
        line = _next_line(process, deadline, seen, timeout_s)
        if line is None:
            raise AssertionError(f"its output ended (rc {process.poll()}): {''.join(seen)}")
        seen.append(line)
        if wanted(line):
            return seen


def rest_of_output(process: subprocess.Popen, timeout_s: float) -> list[str]:
    """The lines the process prints until its output ends; AssertionError with them when
    it has not ended within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    seen: list[str] = []
    while (line := _next_line(process, deadline, seen, timeout_s)) is not None:
        seen.append(line)
    return seen


def _next_line(process, deadline: float, seen: list[str], timeout_s: float) -> str | None:
    try:
        return process.lines.get(timeout=max(deadline - time.monotonic(), 0.01))
    except queue.Empty:
        raise AssertionError(f"still printing after {timeout_s} s: {''.join(seen)}") from None


def stop(
    process: subprocess.Popen, how: int = signal.SIGTERM, timeout_s: float = STOP_TIMEOUT_S
) -> int | None:
    """Send ``how`` and wait at most ``timeout_s`` for the process to end; one that does
    not is killed. Its exit status, or None where it had to be killed."""
    if process.poll() is not None:
        return process.returncode
    process.send_signal(how)
    try:
        return process.wait(timeout=timeout_s)
    except subprocess.TimeoutExpired:
        process.kill()
        process.wait(timeout=10)
        return None


def port_free(port: int) -> bool:
    """Whether a server could bind ``port`` on 127.0.0.1 now (as the package checks it
    before starting one: ``viz.sinks.check_ports_free``)."""
    from garnet_viz.errors import UsageError
    from garnet_viz.viz.sinks import check_ports_free

    try:
        check_ports_free("127.0.0.1", {"port": port})
    except UsageError:
        return False
    return True
