"""Looking at a simulated database: contact sheets of captures and motion measured from depth.

The measurements read only the rendered depth PNGs (as a user of the real database would):
the silhouette's top and bottom rows and its horizontal centre per frame, in pixels.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pandas as pd

from garnet_viz.data.atomic import write_bytes_atomic
from garnet_viz.data.frames import load_frames
from garnet_viz.data.index import DatabaseIndex


def contact_sheet(
    index: DatabaseIndex,
    sequences: list[str],
    frames: list[int],
    modality: str = "depth",
    scale: int = 2,
) -> np.ndarray:
    """One row per sequence, one column per frame number, colour-mapped, with labels."""
    rows = []
    for sequence in sequences:
        paths = index.frame_paths(sequence, modality)
        images = load_frames([paths[f - 1] for f in frames], (160, 120))
        tiles = []
        for image in images:
            tile = cv2.applyColorMap(image, cv2.COLORMAP_TURBO)
            tile[image == 0] = 0
            tiles.append(
                cv2.resize(tile, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST)
            )
        row = np.hstack(tiles)
        cv2.putText(row, sequence, (4, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1)
        rows.append(row)
    header = np.zeros((18, rows[0].shape[1], 3), np.uint8)
    for i, f in enumerate(frames):
        cv2.putText(
            header,
            f"frame {f}",
            (i * 160 * scale + 4, 13),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            (255, 255, 255),
            1,
        )
    return np.vstack([header, *rows])


def silhouette_track(frames: np.ndarray) -> pd.DataFrame:
    """Per frame: top and bottom foreground rows, height and horizontal centre (pixels)."""
    rows = []
    for image in frames:
        ys, xs = np.nonzero(image)
        if len(ys) == 0:
            rows.append((np.nan, np.nan, np.nan, np.nan))
            continue
        rows.append((ys.min(), ys.max(), ys.max() - ys.min() + 1, xs.mean()))
    return pd.DataFrame(rows, columns=["top", "bottom", "height", "centre_x"])


def motion_measures(frames: np.ndarray, release_frame: int = 36) -> dict[str, float]:
    """Hanging length (rows), swing (std of the centre while held) and fall time (frames
    after the release until the top edge is within 3 rows of where it ends)."""
    track = silhouette_track(frames)
    held = track.iloc[release_frame - 12 : release_frame - 1]
    final_top = track.top.iloc[-1]
    after = track.iloc[release_frame - 1 :]
    landed = after.index[(after.top - final_top).abs() <= 3]
    return {
        "hanging_length_px": float(held.height.mean()),
        "swing_px": float(held.centre_x.std()),
        "fall_frames": float(landed[0] - (release_frame - 1)) if len(landed) else np.nan,
    }


def weight_bin_measures(index: DatabaseIndex, bins: pd.Series) -> pd.DataFrame:
    """``motion_measures`` of every sequence, with its garment's weight bin."""
    rows = []
    for sequence, row in index.sequences.iterrows():
        frames = load_frames(index.frame_paths(sequence), (int(row.width), int(row.height)))
        rows.append(
            {
                "sequence": sequence,
                "shape": row["shape"],
                "garment_id": row.garment_id,
                "weight_bin": bins[row.garment_id],
                **motion_measures(frames),
            }
        )
    return pd.DataFrame(rows)


def write_image(path: str | Path, image: np.ndarray) -> None:
    """Write a PNG, failing loudly."""
    ok, png = cv2.imencode(".png", image)
    if not ok:
        raise OSError(f"could not encode {path} as PNG")
    write_bytes_atomic(path, png.tobytes())
