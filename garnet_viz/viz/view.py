"""A view: a named layout and the function that logs what it shows, delivered as one.

Every view of the tool (a sequence, the folds side by side, a relabel's before and after,
the live stream) is a ``View``; ``deliver`` puts any number of them into one recording
as tabs and sends it to a sink, so there is one way out for all of them.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import rerun as rr
import rerun.blueprint as rrb

from garnet_viz.viz.blueprints import blueprint
from garnet_viz.viz.sinks import Sink, close_sink, open_sink

APP_ID = "garnet_viz"


@dataclass(frozen=True)
class View:
    """What one tab shows (``layout``) and how its data is logged (``log``)."""

    name: str
    layout: rrb.Container
    log: Callable[[rr.RecordingStream], None]


def recording(name: str) -> rr.RecordingStream:
    """A recording of this application, named ``name`` in the viewer."""
    return rr.RecordingStream(APP_ID, recording_id=name)


def open_views(rec: rr.RecordingStream, views: Sequence[View], sink: Sink) -> Path | None:
    """Send the views' blueprint to the sink and log each view's data; the recording stays
    open for more (a live stream). Returns the .rrd being written, if one."""
    path = open_sink(rec, sink, blueprint(*(v.layout for v in views)))
    for view in views:
        view.log(rec)
    return path


def deliver(views: Sequence[View], sink: Sink, name: str) -> Path | None:
    """Log the views into one recording (tabs when several) and finish it at the sink;
    returns the .rrd path if one was written."""
    rec = recording(name)
    path = open_views(rec, views, sink)
    close_sink(rec, sink, path)
    return path
