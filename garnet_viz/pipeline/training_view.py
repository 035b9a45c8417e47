"""The training's recording: each epoch of each network as it trains, to a viewer or a file."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from garnet_viz.analysis.regions import confidence_regions
from garnet_viz.data.labels import GARMENTS_FILE
from garnet_viz.data.synth.database import CaptureWritten
from garnet_viz.model.training import EpochReport
from garnet_viz.viz import sinks
from garnet_viz.viz.simulation import log_capture, simulation_blueprint
from garnet_viz.viz.sinks import (
    Sink,
    close_sink,
    open_sink,
    serving_line,
    start_server,
    wait_for_ctrl_c,
)
from garnet_viz.viz.streams import release_closed_streams, send_blueprint
from garnet_viz.viz.training import log_epoch, network_path, training_blueprint
from garnet_viz.viz.view import recording

TRAINING = "training"  # the recording's name and application
BUILDING = "making the database and networks"  # the app's recording of its first run


class EpochRecorder:
    """Logs every :class:`EpochReport` it is given into one recording on ``sink``; a
    network seen for the first time gets its panels in the blueprint."""

    def __init__(self, sink: Sink, rec=None) -> None:
        """Open ``sink`` (starting its server when serving), or log into ``rec``, a
        recording someone else opened on a viewer already running (the app's)."""
        self.sink, self.owned = sink, rec is None
        self.server = start_server(sink) if sink.mode == "serve" and self.owned else None
        self.rec = rec if rec is not None else recording(TRAINING, "garnet_viz_training")
        if self.owned:
            open_sink(self.rec, sink, None)
        self.steps: dict[tuple[str, int], int] = {}

    def __call__(self, report: EpochReport) -> None:
        key = (report.task, report.fold)
        if key not in self.steps:
            self.steps[key] = 0
            layout = training_blueprint(list(self.steps))
            send_blueprint(self.rec, layout)
            release_closed_streams()
        log_epoch(
            self.rec,
            network_path(*key),
            report.classes,
            report.epoch,
            self.steps[key],
            step_losses=report.step_losses,
            val_accuracy=report.val_triplet_accuracy,
            points={
                "validation": (report.val_points, report.val_labels),
                "training sample": (report.sample_points, report.sample_labels),
            },
            contours=_contours(report),
        )
        self.steps[key] += len(report.step_losses)
        self.rec.flush()

    def close(self) -> None:
        """Close the file or connection; when serving, serve until Ctrl-C. A recording
        given is left open for its owner."""
        if not self.owned:
            self.rec.flush()
            return
        close_sink(self.rec)
        if self.server is not None:
            wait_for_ctrl_c(self.server, self.sink)


def _contours(report: EpochReport) -> dict[str, list]:
    """The 95% contours of the training sample's classes (none where a class's points
    cannot make a region yet: an early map may put them on a line)."""
    try:
        regions = confidence_regions(report.sample_points, report.sample_labels, report.classes)
    except ValueError:
        return {}
    return {r.name: r.contours for r in regions.regions if not r.is_empty}


class BuildRecorder:
    """The app's recording of the work before its views, on a viewer already open: the
    simulated database's captures as they are written, then each network's epochs."""

    def __init__(self, sink: Sink, root: Path) -> None:
        self.rec = recording(BUILDING, "garnet_viz_building")
        open_sink(self.rec, sink, simulation_blueprint())
        self.epochs = EpochRecorder(sink, self.rec)
        self.root, self.garments = root, None
        self.first_capture_s: float | None = None

    def capture(self, capture: CaptureWritten) -> None:
        """Show one capture just written (``synthesise_database``'s ``on_capture``)."""
        if self.garments is None:  # written before the first capture
            self.garments = pd.read_csv(self.root / GARMENTS_FILE).set_index(["shape", "garment"])
        row = self.garments.loc[(capture.garment.shape, capture.garment.number)]
        log_capture(self.rec, capture, float(row.grams), str(row.weight_bin))
        self.rec.flush()
        if self.first_capture_s is None:
            self.first_capture_s = capture.elapsed_s
            print(f"      the first capture is in the viewer ({capture.elapsed_s:.0f} s)")

    def close(self) -> None:
        """Flush and close the recording (the viewer keeps what it was sent)."""
        close_sink(self.rec)


class Building:
    """What the app shows while it makes what its views need, on the sink it will show
    them on (None: nothing): opened at the first capture or epoch, so a second start,
    which makes nothing, opens nothing. When serving it starts the server, which the
    views then take over (``server``)."""

    def __init__(self, sink: Sink | None, root: Path) -> None:
        self.sink, self.root = sink, root
        self.server = None
        self.recorder: BuildRecorder | None = None

    def _opened(self) -> BuildRecorder:
        if self.recorder is None:
            if self.sink.mode == "serve":
                self.server = start_server(self.sink)
                print(f"{serving_line(self.server)}: the database and networks as they are made")
            self.recorder = BuildRecorder(self.sink, self.root)
        return self.recorder

    def capture(self, capture: CaptureWritten) -> None:
        """A capture was written: show it."""
        if self.sink is not None:
            self._opened().capture(capture)

    def epoch(self, report: EpochReport) -> None:
        """A network finished an epoch: show its map."""
        if self.sink is not None:
            self._opened().epochs(report)

    def take_server(self):
        """The server started here (None if none), now the caller's to stop."""
        server, self.server = self.server, None
        return server

    def close(self, stop_server: bool = False) -> None:
        """Close the recording (the viewer keeps it); ``stop_server``: stop the server too
        (the workbench serves its own)."""
        if self.recorder is not None:
            self.recorder.close()
            self.recorder = None
        if stop_server and self.server is not None:
            sinks.stop_server(self.server)
            self.server = None
            self.sink = None
