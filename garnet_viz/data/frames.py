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


class FrameError(ValueError):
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
    if image.ndim == 3:
        code = cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        image = cv2.cvtColor(image, code)
    if image.dtype == np.uint16:
        image = depth_to_uint8(image)
    elif image.dtype != np.uint8:
        raise FrameError(f"{path}: unsupported pixel type {image.dtype}")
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


def load_frames(paths: Sequence[str | Path], size: int | tuple[int, int]) -> np.ndarray:
    """Frames stacked as uint8 (T, H, W): a sequence at most, never the whole database."""
    width, height = _as_wh(size)
    out = np.empty((len(paths), height, width), np.uint8)
    for i, path in enumerate(paths):
        out[i] = load_frame(path, (width, height))
    return out


def load_frames_parallel(
    paths: Sequence[str | Path], size: int | tuple[int, int], workers: int = 4
) -> np.ndarray:
    """:func:`load_frames` with decoding spread over threads (OpenCV releases the GIL)."""
    width, height = _as_wh(size)
    out = np.empty((len(paths), height, width), np.uint8)

    def load(i: int) -> None:
        out[i] = load_frame(paths[i], (width, height))

    with ThreadPoolExecutor(workers) as pool:
        list(pool.map(load, range(len(paths))))
    return out
