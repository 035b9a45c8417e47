"""A view: a named layout and the function that logs what it shows, delivered as one.

Every view of the tool (a sequence, the folds side by side, a relabel's before and after,
the live stream) is a ``View``; a ``Recording`` holds views as tabs under one name (the
viewer lists recordings by name), and ``deliver_recordings`` sends any number of them to
a sink, so there is one way out for all of them. Serving starts the web viewer with no
file and sends the recordings to it: a served file keeps a core busy in rerun 0.41.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from garnet_viz.viz.blueprints import blueprint
from garnet_viz.viz.sinks import (
    Sink,
    close_sink,
    merge_rrd,
    open_sink,
    start_server,
    wait_for_ctrl_c,
)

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


def open_views(rec: rr.RecordingStream, views: Sequence[View], sink: Sink) -> Path | None:
    """Send the views' blueprint to the sink and log each view's data; the recording stays
    open for more (a live stream). Returns the .rrd being written, if one."""
    path = open_sink(rec, sink, blueprint(*(v.layout for v in views)))
    for view in views:
        view.log(rec)
    return path


@dataclass(frozen=True)
class Recording:
    """Views shown together (as tabs) under one name in the viewer's recording list."""

    name: str
    views: Sequence[View]
    application: str = APP_ID


def _send(recording_: Recording, sink: Sink) -> Path | None:
    rec = recording(recording_.name, recording_.application)
    path = open_views(rec, recording_.views, sink)
    close_sink(rec)
    return path


def deliver_recordings(recordings: Sequence[Recording], sink: Sink) -> Path | None:
    """Send every recording to the sink (saved: one file holding them all, each under its
    name); when serving, serve until Ctrl-C. Returns the .rrd path if one was written."""
    server = start_server(sink) if sink.mode == "serve" else None
    path = None
    if sink.mode == "save" and len(recordings) > 1:
        with tempfile.TemporaryDirectory(prefix="garnet_viz_") as folder:
            parts = [
                _send(r, Sink("save", Path(folder) / f"{i:04d}.rrd"))
                for i, r in enumerate(recordings)
            ]
            path = merge_rrd(parts, sink.path)
    else:
        for r in recordings:
            path = _send(r, sink) or path
    if server is not None:
        wait_for_ctrl_c(server, sink)
    return path


def deliver(views: Sequence[View], sink: Sink, name: str, application: str = APP_ID) -> Path | None:
    """Log the views into one recording (tabs when several) and deliver it."""
    return deliver_recordings([Recording(name, views, application)], sink)
