"""Logging GarNet's similarity maps, decisions and frames into a Rerun recording.

Static data (training points, contours, class names) is logged once; per-frame history
(points, decision points, vote shares) goes through ``send_columns`` in one call per entity.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import rerun as rr

from garnet_viz.analysis.decisions import UNKNOWN, VideoDecision
from garnet_viz.analysis.evaluation import FoldMap
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.viz import entities
from garnet_viz.viz.style import annotation_context, class_colour, class_colours

TIMELINE = "frame"
# Negative radii are screen pixels in Rerun: sizes stay readable at any map scale.
TRAIN_RADIUS, POINT_RADIUS, DP_RADIUS, CENTRE_RADIUS = -1.5, -3.0, -6.0, -5.0
LINE_RADIUS, TRAIL_RADIUS = -1.5, -1.0


def _frames(n: int) -> list[rr.TimeColumn]:
    return [rr.TimeColumn(TIMELINE, sequence=np.arange(1, n + 1))]


def hide_labels(rec: rr.RecordingStream, path: str) -> None:
    """Class-coloured points draw their class name by default, which buries a scatter."""
    rec.log(path, rr.Points2D.from_fields(show_labels=False), static=True)


def log_map(rec: rr.RecordingStream, path: str, fold: FoldMap) -> None:
    """Static: class names and colours, the training points, every region's contours (an
    empty region's old contours cleared, so a relabel leaves none behind)."""
    rec.log(path, annotation_context(fold.classes), static=True)
    train = fold.train
    rec.log(
        entities.map_train(path),
        rr.Points2D(
            train[["x", "y"]].to_numpy(),
            class_ids=train.label,
            colors=class_colours(train.label),
            radii=TRAIN_RADIUS,
            show_labels=False,
        ),
        static=True,
    )
    for k, region in enumerate(fold.regions.regions):
        if region.is_empty:  # clear what an earlier label version drew there
            for entity in (
                entities.map_region(path, region.name),
                entities.map_centre(path, region.name),
            ):
                rec.log(entity, rr.Clear(recursive=False), static=True)
            continue
        rec.log(
            entities.map_region(path, region.name),
            rr.LineStrips2D(
                region.contours,
                class_ids=[k] * len(region.contours),
                colors=class_colours([k] * len(region.contours)),
                radii=LINE_RADIUS,
                show_labels=False,
            ),
            static=True,
        )
        rec.log(
            entities.map_centre(path, region.name),
            rr.Points2D(
                [region.centre],
                class_ids=[k],
                colors=class_colours([k]),
                radii=CENTRE_RADIUS,
                labels=[region.name],
            ),
            static=True,
        )


def log_decisions(
    rec: rr.RecordingStream,
    path: str,
    points: np.ndarray,
    decision: VideoDecision,
    truth: int,
) -> None:
    """Per frame: the frame's own point, the decision point and its trail, votes, shares."""
    n = len(points)
    time = _frames(n)
    for entity in ("points", "decision_point"):
        hide_labels(rec, f"{path}/{entity}")
    rec.send_columns(
        f"{path}/points",
        time,
        rr.Points2D.columns(
            positions=points,
            class_ids=np.full(n, truth),
            colors=class_colours(np.full(n, truth)),
            radii=np.full(n, POINT_RADIUS),
        ),
    )
    dp = decision.points
    vote_ids = np.where(decision.votes == UNKNOWN, 255, decision.votes)
    rec.send_columns(
        f"{path}/decision_point",
        time,
        rr.Points2D.columns(
            positions=dp,
            class_ids=vote_ids,
            colors=class_colours(vote_ids),
            radii=np.full(n, DP_RADIUS),
        ),
    )
    trails = [dp[: t + 1] for t in range(n)]
    rec.send_columns(
        f"{path}/decision_trail",
        time,
        rr.LineStrips2D.columns(strips=trails, radii=np.full(n, TRAIL_RADIUS)),
    )


def log_series_styles(
    rec: rr.RecordingStream,
    path: str,
    classes: Sequence[str],
    shown: Sequence[int] | None = None,
    width: float | None = None,
) -> None:
    """Static: one line per class under ``path``, in the class's colour everywhere."""
    for k in range(len(classes)) if shown is None else shown:
        rec.log(
            f"{path}/{classes[k]}",
            rr.SeriesLines(
                colors=[class_colour(k)],
                names=[classes[k]],
                widths=None if width is None else [width],
            ),
            static=True,
        )


def log_vote_curves(
    rec: rr.RecordingStream,
    task: str,
    decision: VideoDecision,
    classes: Sequence[str],
    rules: DecisionRules,
    *,
    root: str = "",
) -> None:
    """Per-class vote-share curves, the threshold line, the stop marker (at the last frame
    under the ``final`` rule, when the winner then holds), the leading class; under
    ``root``."""
    n = len(decision.votes)
    time = _frames(n)
    path = entities.votes(task, root)
    log_series_styles(rec, path, classes, width=2.0)
    for k, name in enumerate(classes):
        rec.send_columns(f"{path}/{name}", time, rr.Scalars.columns(scalars=decision.shares[:, k]))
    rec.log(
        f"{path}/threshold",
        rr.SeriesLines(colors=[(200, 200, 200)], names=[f"{rules.threshold:.0%}"]),
        static=True,
    )
    threshold = np.full(n, rules.threshold)
    rec.send_columns(f"{path}/threshold", time, rr.Scalars.columns(scalars=threshold))
    marker = "early stop" if rules.stop_rule == "first" else "final-frame decision"
    if decision.stop_frame is not None:
        rec.log(
            f"{path}/stop",
            rr.SeriesPoints(
                colors=[class_colour(decision.prediction)], names=[marker], marker_sizes=[8.0]
            ),
            static=True,
        )
        rec.set_time(TIMELINE, sequence=decision.stop_frame)
        rec.log(f"{path}/stop", rr.Scalars(decision.shares[decision.stop_frame - 1].max()))
    leading = decision.shares.argmax(axis=1)
    changes = [0] + [t for t in range(1, n) if leading[t] != leading[t - 1]]
    for t in changes:
        rec.set_time(TIMELINE, sequence=t + 1)
        rec.log(
            entities.leading_class(task, root),
            rr.TextLog(f"{classes[leading[t]]} leads ({decision.shares[t, leading[t]]:.0%})"),
        )


def log_depth_frames(rec: rr.RecordingStream, path: str, frames: np.ndarray) -> None:
    """The sequence's 8-bit depth frames (T, H, W; background 0) as depth images with a
    fixed range, in one column. Raw pixels, not the stored PNGs: an 8-bit PNG logged as an
    EncodedDepthImage rendered without its colour range in rerun 0.41's web viewer here."""
    n, height, width = frames.shape
    rec.log(
        path,
        rr.DepthImage.from_fields(
            format=rr.components.ImageFormat(width, height, channel_datatype="U8"),
            meter=255.0,
            depth_range=(1.0, 255.0),
            colormap="turbo",
        ),
        static=True,
    )
    rec.send_columns(path, _frames(n), rr.DepthImage.columns(buffer=frames.reshape(n, -1)))


def log_grey_pngs(rec: rr.RecordingStream, path: str, pngs: list[bytes]) -> None:
    """The sequence's grey (RGB-converted) PNGs as stored."""
    rec.send_columns(
        path,
        _frames(len(pngs)),
        rr.EncodedImage.columns(blob=pngs, media_type=["image/png"] * len(pngs)),
    )


def log_text(rec: rr.RecordingStream, path: str, markdown: str) -> None:
    """A static markdown panel."""
    rec.log(path, rr.TextDocument(markdown, media_type="text/markdown"), static=True)
