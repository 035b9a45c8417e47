"""How a depth frame in millimetres is stored in the layout's ``depth/`` PNGs.

- ``mm16``: the millimetres themselves, a lossless 16-bit PNG. The reader min-max
  normalises a 16-bit frame's valid (non-zero) pixels to 1..255 with the background 0
  (:func:`garnet_viz.data.frames.depth_to_uint8`), as the GarNet paper describes its
  frames, so the network sees what ``minmax`` stores, and the millimetres are kept.
- ``ros-div3``: the authors' capture node's ``np.array(depth / 3, dtype=np.uint8)``
  (KCNet-GarNet-ROS ``image_KCNetGarNet_video.py``, ``max_meter=3``), its wrap included:
  above 765 mm the value wraps around 256 (1500 mm gives 244), as their cast does on x86.
- ``minmax``: the paper's 8-bit per-frame min-max, background 0.
"""

from __future__ import annotations

import numpy as np

from garnet_viz.data.frames import depth_to_uint8

DEPTH_FORMATS: tuple[str, ...] = ("mm16", "ros-div3", "minmax")


def authors_div3(depth_mm: np.ndarray) -> np.ndarray:
    """The authors' ``np.array(depth / 3, dtype=np.uint8)``, written in integers so that
    it gives the same bytes on every machine: for non-negative integers, ``depth / 3`` in
    float64 truncated is ``depth // 3``, and the cast to uint8 keeps it modulo 256 (a
    float-to-uint8 cast of an out-of-range value is the platform's choice; on x86 it
    wraps so)."""
    return (np.asarray(depth_mm, np.uint16) // 3).astype(np.uint8)


def stored_depth(depth_mm: np.ndarray, depth_format: str) -> np.ndarray:
    """A depth frame in millimetres as ``depth_format`` stores it (uint16 or uint8)."""
    if depth_format == "mm16":
        return np.asarray(depth_mm, np.uint16)
    if depth_format == "ros-div3":
        return authors_div3(depth_mm)
    if depth_format == "minmax":
        return depth_to_uint8(depth_mm)
    raise ValueError(f"depth format {depth_format!r}: expected one of {', '.join(DEPTH_FORMATS)}")
