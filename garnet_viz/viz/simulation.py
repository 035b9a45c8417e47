"""The simulated database as it is made: each capture's depth and grey frames as soon as
they are written, with the garment's shape, grams and weight bin, and the simulation's
progress, on a ``capture`` timeline (one step per capture written)."""

from __future__ import annotations

import cv2
import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from garnet_viz.data.layout import frame_file_name
from garnet_viz.data.synth.database import CaptureWritten
from garnet_viz.errors import MissingFile

CAPTURE = "capture"
STRIP = "/simulation/capture"
INFO = "/simulation/info"
PROGRESS = "/simulation/progress"
STRIP_FRAMES = 6  # frames of each capture shown, evenly from its first to its last


def simulation_blueprint() -> rrb.Blueprint:
    """The latest capture's frames above its text, the progress curve beside them."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(origin=STRIP, name="the capture just written (depth, grey)"),
                rrb.TextDocumentView(origin=INFO, name="simulation"),
                row_shares=[3, 2],
            ),
            rrb.TimeSeriesView(
                origin=PROGRESS,
                name="captures written (%)",
                axis_y=rrb.ScalarAxis(range=(0.0, 100.0)),
            ),
            column_shares=[3, 1],
        ),
        rrb.TimePanel(timeline=CAPTURE, state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )


def capture_strip(capture: CaptureWritten) -> np.ndarray:
    """A few of the capture's frames side by side, as written: depth colour-mapped (its
    background black) above the grey render (BGR)."""
    g = capture.garment
    frames = capture.frames
    picked = np.linspace(1, frames, min(STRIP_FRAMES, frames)).round().astype(int)
    rows = []
    for modality in ("depth", "rgb"):
        tiles = []
        for f in picked:
            path = capture.root / modality / frame_file_name(g.shape, g.number, capture.video, f)
            image = cv2.imread(str(path), cv2.IMREAD_GRAYSCALE)
            if image is None:
                raise MissingFile(f"{path}: the capture's frame is missing or unreadable")
            tile = cv2.applyColorMap(image, cv2.COLORMAP_TURBO) if modality == "depth" else None
            if tile is not None:
                tile[image == 0] = 0
            tiles.append(tile if tile is not None else cv2.cvtColor(image, cv2.COLOR_GRAY2BGR))
        rows.append(np.hstack(tiles))
    return np.vstack(rows)


def log_capture(
    rec: rr.RecordingStream, capture: CaptureWritten, grams: float, weight_bin: str
) -> None:
    """One capture just written: its frames, what it is, how far the simulation is."""
    g = capture.garment
    rec.set_time(CAPTURE, sequence=capture.done)
    ok, png = cv2.imencode(".png", capture_strip(capture))
    if not ok:
        raise RuntimeError("PNG encoding of the capture strip failed")
    rec.log(STRIP, rr.EncodedImage(contents=png.tobytes(), media_type="image/png"))
    share = 100.0 * capture.done / capture.total
    rec.log(PROGRESS, rr.Scalars(share))
    left = capture.elapsed_s / max(share, 1e-9) * (100.0 - share) if share < 100 else 0.0
    rec.log(
        INFO,
        rr.TextDocument(
            f"### SIMULATED data (MuJoCo cloth) being made in {capture.root}\n\n"
            f"**{g.id} video {capture.video:02d}**: {g.shape}, {grams:.1f} g, weight bin "
            f"**{weight_bin}**; frames {capture.frames} (shown: {STRIP_FRAMES} of them, "
            f"depth above grey)\n\ncapture {capture.done} of {capture.total} ({share:.0f}%), "
            f"{capture.elapsed_s:.0f} s so far, about {left:.0f} s left. The networks "
            "train next: their maps form here epoch by epoch.",
            media_type="text/markdown",
        ),
    )
