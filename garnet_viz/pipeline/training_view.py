"""The training's recording: each epoch of each network as it trains, to a viewer or a file."""

from __future__ import annotations

from garnet_viz.analysis.regions import confidence_regions
from garnet_viz.model.training import EpochReport
from garnet_viz.viz.sinks import Sink, close_sink, open_sink, start_server, wait_for_ctrl_c
from garnet_viz.viz.training import log_epoch, network_path, training_blueprint
from garnet_viz.viz.view import recording

TRAINING = "training"  # the recording's name and application


class EpochRecorder:
    """Logs every :class:`EpochReport` it is given into one recording on ``sink``; a
    network seen for the first time gets its panels in the blueprint."""

    def __init__(self, sink: Sink) -> None:
        self.sink = sink
        self.server = start_server(sink) if sink.mode == "serve" else None
        self.rec = recording(TRAINING, "garnet_viz_training")
        open_sink(self.rec, sink, None)
        self.steps: dict[tuple[str, int], int] = {}

    def __call__(self, report: EpochReport) -> None:
        key = (report.task, report.fold)
        if key not in self.steps:
            self.steps[key] = 0
            layout = training_blueprint(list(self.steps))
            self.rec.send_blueprint(layout, make_active=True, make_default=True)
        log_epoch(
            self.rec,
            network_path(*key),
            report.classes,
            report.epoch,
            self.steps[key],
            report.step_losses,
            report.val_triplet_accuracy,
            {
                "validation": (report.val_points, report.val_labels),
                "training sample": (report.sample_points, report.sample_labels),
            },
            _contours(report),
        )
        self.steps[key] += len(report.step_losses)
        self.rec.flush()

    def close(self) -> None:
        """Close the file or connection; when serving, serve until Ctrl-C."""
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
