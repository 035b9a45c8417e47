"""Reading frames as the network sees them: 8-bit grey, background 0, at a requested size.

The authors' depth PNGs are float metres min-max normalised per frame to 8 bits with the
background masked to 0. 16-bit PNGs (millimetres, a user's re-export of raw captures) are
brought to the same representation by :func:`depth_to_uint8`, so both load alike.
"""

from __future__ import annotations

from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from garnet_viz.errors import GarnetVizError, UsageError


class FrameError(GarnetVizError, ValueError):
    """A frame file cannot be read; the message names it."""


def depth_to_uint8(depth: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """Min-max normalise the valid pixels of one depth frame to 1..255; background is 0."""
    valid = depth > 0 if valid is None else valid
    out = np.zeros(depth.shape, np.uint8)
    if not valid.any():
        return out
    values = depth[valid].astype(np.float64)
    low, high = values.min(), values.max()
    scaled = (values - low) / (high - low) if high > low else np.zeros_like(values)
    out[valid] = np.rint(1 + 254 * scaled).astype(np.uint8)
    return out


def read_frame(path: str | Path) -> np.ndarray:
    """One frame as uint8 grey (H, W); 16-bit depth is normalised, colour made grey."""
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise FrameError(f"{path}: unreadable or not an image")
    return grey_frame(image, path)


def grey_frame(image: np.ndarray, name: str | Path) -> np.ndarray:
    """A decoded frame as :func:`read_frame` gives it (uint8 grey; 16-bit depth
    normalised, colour made grey), for frames that come as arrays (a bag's); FrameError
    naming ``name`` for another pixel type."""
    if image.ndim == 3:
        code = cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        image = cv2.cvtColor(image, code)
    if image.dtype == np.uint16:
        image = depth_to_uint8(image)
    elif image.dtype != np.uint8:
        raise FrameError(f"{name}: unsupported pixel type {image.dtype}")
    return image


def _as_wh(size: int | tuple[int, int]) -> tuple[int, int]:
    return (size, size) if isinstance(size, int) else (int(size[0]), int(size[1]))


def load_frame(path: str | Path, size: int | tuple[int, int] | None = None) -> np.ndarray:
    """One frame resized to ``size`` (an int for square, else (width, height))."""
    image = read_frame(path)
    return image if size is None else resize_frame(image, size)


def resize_frame(image: np.ndarray, size: int | tuple[int, int]) -> np.ndarray:
    """A frame at ``size``: area averaging when shrinking, bilinear when growing."""
    width, height = _as_wh(size)
    if image.shape[1] == width and image.shape[0] == height:
        return image
    interpolation = cv2.INTER_AREA if image.shape[1] > width else cv2.INTER_LINEAR
    return cv2.resize(image, (width, height), interpolation=interpolation)


def garment_window(image: np.ndarray, share: float) -> np.ndarray:
    """The square of side ``share`` x the frame's height centred on the garment's bounding
    box (the non-zero pixels of a masked frame), background 0 beyond the frame's edge.

    A network input at the garment's own place: the whole frame resized to 64x64 leaves a
    garment lying on the table a few pixels high, while a window keeps its size in pixels
    (a cue to shape and weight) at a resolution the share chooses. A share of the height,
    not a pixel count, so 160x120 and 640x480 captures are framed alike. An empty frame
    gives the window at the frame's centre.
    """
    if not 0 < share <= 1:
        raise UsageError(f"garment window {share!r}: expected a share of the height in (0, 1]")
    height, width = image.shape[:2]
    side = max(1, round(share * height))
    rows, cols = np.nonzero(image.any(axis=1)), np.nonzero(image.any(axis=0))
    if rows[0].size:
        centre_y = (rows[0][0] + rows[0][-1] + 1) / 2
        centre_x = (cols[0][0] + cols[0][-1] + 1) / 2
    else:
        centre_y, centre_x = height / 2, width / 2
    top, left = round(centre_y - side / 2), round(centre_x - side / 2)
    out = np.zeros((side, side), image.dtype)
    y0, y1 = max(top, 0), min(top + side, height)
    x0, x1 = max(left, 0), min(left + side, width)
    out[y0 - top : y1 - top, x0 - left : x1 - left] = image[y0:y1, x0:x1]
    return out


def network_frame(
    image: np.ndarray, size: int | tuple[int, int], window: float = 0.0
) -> np.ndarray:
    """A frame as a network takes it: the whole frame (``window`` 0) or the garment's
    window (:func:`garment_window`), resized to ``size``."""
    return resize_frame(garment_window(image, window) if window else image, size)


def load_frames(paths: Sequence[str | Path], size: int | tuple[int, int]) -> np.ndarray:
    """Frames stacked as uint8 (T, H, W): a sequence at most, never the whole database."""
    width, height = _as_wh(size)
    out = np.empty((len(paths), height, width), np.uint8)
    for i, path in enumerate(paths):
        out[i] = load_frame(path, (width, height))
    return out


def load_frames_parallel(
    paths: Sequence[str | Path],
    size: int | tuple[int, int],
    workers: int = 4,
    window: float = 0.0,
) -> np.ndarray:
    """:func:`load_frames` with decoding spread over threads (OpenCV releases the GIL);
    with ``window``, each frame the garment's window (:func:`network_frame`, square)."""
    width, height = _as_wh(size)
    if window and width != height:
        raise ValueError(f"a garment window is square: size {width}x{height}")
    out = np.empty((len(paths), height, width), np.uint8)

    def load(i: int) -> None:
        out[i] = network_frame(read_frame(paths[i]), (width, height), window)

    with ThreadPoolExecutor(workers) as pool:
        list(pool.map(load, range(len(paths))))
    return out
