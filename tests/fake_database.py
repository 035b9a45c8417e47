"""Tiny fake databases in the authors' layout, made in seconds for tests (TorchGeo's way).

Each frame is a small blob whose position and size depend on shape, garment and frame, so
the files differ, also seen through a window around the garment; no physics here (the
simulator's own tests cover that).
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from garnet_viz.data.layout import SHAPES, frame_file_name


def fake_frame(shape_index: int, garment: int, frame: int, size=(32, 24), bits=8) -> np.ndarray:
    """A blob on a black background; 16-bit frames hold millimetres."""
    width, height = size
    image = np.zeros((height, width), np.float64)
    yy, xx = np.mgrid[0:height, 0:width]
    cx = width * (0.3 + 0.1 * shape_index % 0.5) + frame % 3
    cy = height * 0.5
    radius = 3 + shape_index + garment % 2 + frame % 4 / 2  # a garment changes as it moves
    inside = (xx - cx) ** 2 + (yy - cy) ** 2 <= radius**2
    image[inside] = 1000 + 10 * yy[inside] + frame
    if bits == 16:
        return image.astype(np.uint16)
    out = np.zeros((height, width), np.uint8)
    out[inside] = 1 + (image[inside] - image[inside].min()).astype(np.uint8) % 255
    return out


def make_fake_database(
    root: Path,
    shapes=SHAPES,
    garments=2,
    videos=2,
    frames=5,
    size=(32, 24),
    bits=8,
    rgb=True,
) -> Path:
    """Write ``root/depth`` (and ``root/rgb``) with every sequence complete."""
    for modality in ("depth", "rgb") if rgb else ("depth",):
        folder = root / modality
        folder.mkdir(parents=True, exist_ok=True)
        for s, shape in enumerate(shapes):
            for g in range(1, garments + 1):
                for v in range(1, videos + 1):
                    for f in range(1, frames + 1):
                        image = fake_frame(s, g, f, size, bits if modality == "depth" else 8)
                        cv2.imwrite(str(folder / frame_file_name(shape, g, v, f)), image)
    return root
