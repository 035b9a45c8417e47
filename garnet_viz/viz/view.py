"""A view: a named layout and the function that logs what it shows, delivered as one.

Every view of the tool (a sequence, the folds side by side, a relabel's before and after,
the live stream) is a ``View``; a ``Recording`` holds views as tabs under one name (the
viewer lists recordings by name), and ``deliver_recordings`` sends any number of them to
a sink, so there is one way out for all of them. Serving starts the web viewer with no
file and sends the recordings to it: a served file keeps a core busy in rerun 0.41.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from garnet_viz.errors import UsageError
from garnet_viz.viz.blueprints import blueprint
from garnet_viz.viz.sinks import (
    Sink,
    abandon_sink,
    close_sink,
    merge_rrd,
    open_sink,
    serving_line,
    start_server,
    stop_server,
    wait_for_ctrl_c,
)
from garnet_viz.viz.streams import release_closed_streams, send_blueprint

APP_ID = "garnet_viz"
# The viewer keeps one blueprint per application, so the overview (videos' table, folds)
# is an application of its own beside the sequences' (each sequence a recording of it).
OVERVIEW_APP_ID = "garnet_viz_overview"
OVERVIEW = "garnet_viz"  # the overview's recording name


@dataclass(frozen=True)
class View:
    """What one tab shows (``layout``) and how its data is logged (``log``)."""

    name: str
    layout: rrb.Container
    log: Callable[[rr.RecordingStream], None]


def recording(name: str, application: str = APP_ID) -> rr.RecordingStream:
    """A recording of ``application``, named ``name`` in the viewer."""
    rec = rr.RecordingStream(application, recording_id=name)
    rec.send_recording_name(name)
    return rec


def open_views(
    rec: rr.RecordingStream,
    views: Sequence[View],
    sink: Sink,
    with_blueprint: bool = True,
    replace_layout: bool = False,
) -> Path | None:
    """Send the views' blueprint to the sink (unless this application's was sent already)
    and log each view's data; the recording stays open for more (a live stream). Returns
    the .rrd being written, if one. ``replace_layout``: the blueprint replaces the one a
    viewer already shows (views that gained panels); else it is the default only."""
    layout = blueprint(*(v.layout for v in views)) if with_blueprint else None
    path = open_sink(rec, sink, None if replace_layout else layout)
    if replace_layout and layout is not None:
        send_blueprint(rec, layout)
        release_closed_streams()
    for view in views:
        view.log(rec)
    return path


@dataclass(frozen=True)
class Recording:
    """Views shown together (as tabs) under one name in the viewer's recording list."""

    name: str
    views: Sequence[View]
    application: str = APP_ID


def _send(
    recording_: Recording, sink: Sink, with_blueprint: bool = True, replace_layout: bool = False
) -> Path | None:
    rec = recording(recording_.name, recording_.application)
    try:
        path = open_views(rec, recording_.views, sink, with_blueprint, replace_layout)
    except BaseException:
        abandon_sink(rec)
        raise
    close_sink(rec)
    return path


def _sender(sink_of: Callable[[int], Sink], recordings: Sequence[Recording], replace_layout: bool):
    """Send recording ``i`` to ``sink_of(i)``; the viewer keeps one blueprint per
    application, so each process sends an application's blueprint with its first
    recording only."""
    sent: set[str] = set()  # per process: a forked worker starts with its own copy

    def send(i: int) -> Path | None:
        r = recordings[i]
        first = r.application not in sent
        sent.add(r.application)
        return _send(r, sink_of(i), with_blueprint=first, replace_layout=replace_layout)

    return send


def deliver_recordings(recordings: Sequence[Recording], sink: Sink) -> Path | None:
    """Send every recording to the sink (saved: one file holding them all, each under its
    name); when serving, serve until Ctrl-C. Returns the .rrd path if one was written.

    Several recordings are logged by forked worker processes (see ``in_workers``)."""
    with ViewerSession(sink) as viewer:
        return viewer.send(recordings)


class ViewerSession:
    """One sink for several deliveries: views shown as soon as they are ready, then sent
    again, completed, while the viewer stays open (``python app.py`` shows the shape views
    while the weight network trains). When serving, the server starts on entry and is
    served until Ctrl-C on a clean exit, or stopped on an error."""

    def __init__(self, sink: Sink, server=None) -> None:
        """``server``: the sink's server where someone started it already (the app, to
        show its first run)."""
        self.sink = sink
        self.server = server
        self.deliveries = 0

    def __enter__(self) -> ViewerSession:
        if self.sink.mode == "serve" and self.server is None:
            self.server = start_server(self.sink)
        return self

    def send(self, recordings: Sequence[Recording]) -> Path | None:
        """Send the recordings; from the second delivery on, the same names replace what
        the viewer shows, layouts included (frames already shown may be left out)."""
        if self.sink.mode == "save" and self.deliveries:
            raise UsageError(f"{self.sink.path} was written already: a file takes one delivery")
        path = _deliver(list(recordings), self.sink, replace_layout=self.deliveries > 0)
        self.deliveries += 1
        return path

    def announce(self) -> None:
        """Print where the views are while the work goes on (serving only)."""
        if self.server is not None:
            print(f"{serving_line(self.server)}; the views fill in as the work goes on")

    def __exit__(self, kind, error, trace) -> None:
        if self.server is None:
            return
        if kind is not None:
            stop_server(self.server)
            return
        wait_for_ctrl_c(self.server, self.sink)


def _deliver(recordings: list[Recording], sink: Sink, replace_layout: bool) -> Path | None:
    if len(recordings) == 1 or sink.mode == "spawn":  # one native viewer, spawned once
        path = None
        for r in recordings:
            path = _send(r, sink, replace_layout=replace_layout) or path
        return path
    indices = list(range(len(recordings)))
    if sink.mode != "save":
        in_workers(indices, _sender(lambda i: sink, recordings, replace_layout))
        return None
    with tempfile.TemporaryDirectory(prefix="garnet_viz_") as folder:
        parts = [Path(folder) / f"{i:04d}.rrd" for i in indices]
        in_workers(indices, _sender(lambda i: Sink("save", parts[i]), recordings, False))
        return merge_rrd(parts, sink.path)


def in_workers(items: Sequence, work: Callable[[object], object], workers: int | None = None):
    """Run ``work`` on every item in forked worker processes, each its share, and wait.

    Two reasons: the cores log in parallel, and rerun 0.41 keeps two threads of every
    recording stream alive after it disconnects (about 1% of a core per 50 recordings while
    the app then idles, serving); they end with the workers. Where there is no fork (or one
    item), the work runs here.

    Forking a process with threads is safe here only because the children touch nothing
    those threads hold: no recording stream exists in the parent before (the commands
    deliver last), and OpenCV runs single-threaded around the fork (``_no_opencv_threads``);
    torch is not used in the children. Python 3.12 warns about such forks all the same."""
    count = min(len(items), workers or min(os.cpu_count() or 1, 4))
    if count <= 1 or not hasattr(os, "fork"):
        for item in items:
            work(item)
        return
    sys.stdout.flush()
    sys.stderr.flush()
    with _no_opencv_threads():
        pids = [_fork(lambda w=w: [work(item) for item in items[w::count]]) for w in range(count)]
    failed = sum(os.waitstatus_to_exitcode(os.waitpid(pid, 0)[1]) != 0 for pid in pids)
    if failed:
        raise RuntimeError(f"{failed} of {count} worker processes failed (their errors are above)")


@contextlib.contextmanager
def _no_opencv_threads():
    """OpenCV's thread pool does not survive a fork: a child decoding frames with it, or
    even resizing the pool, waits forever on threads it does not have. With one thread,
    OpenCV keeps no pool; the parent gets its threads back once the workers are forked."""
    cv2 = sys.modules.get("cv2")
    if cv2 is None:
        yield
        return
    threads = cv2.getNumThreads()
    cv2.setNumThreads(1)
    try:
        yield
    finally:
        cv2.setNumThreads(threads)


def _fork(job: Callable[[], object]) -> int:
    pid = os.fork()
    if pid:
        return pid
    code = 1
    try:
        job()
        code = 0
    except BaseException:
        traceback.print_exc()
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os._exit(code)


def deliver(views: Sequence[View], sink: Sink, name: str, application: str = APP_ID) -> Path | None:
    """Log the views into one recording (tabs when several) and deliver it."""
    return deliver_recordings([Recording(name, views, application)], sink)
