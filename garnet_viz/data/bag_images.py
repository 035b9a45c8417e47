"""A bag's image messages as arrays: depth in millimetres (uint16), colour as grey (uint8).

``sensor_msgs/Image`` is decoded by rosbags-image, which is exact for ``16UC1``, ``mono16``,
``32FC1`` and the colour encodings. Two cases are done here by hand, because it gets them
wrong: asked for ``16UC1`` it casts ``32FC1`` metres to 0 and 1 without a word, so metres
are converted to millimetres here (no return, NaN, to 0); and it fails on the
``compressedDepth`` format of ``sensor_msgs/CompressedImage`` with a bare AssertionError,
so that is decoded here too: a 12-byte header (``<iff``: the format, then the depth
quantisation parameters A and B of image_transport's compressed_depth_image_transport),
then a PNG holding millimetres for ``16UC1`` and quantised inverse depth for ``32FC1``
(metres = A / (v - B), 0 for no return).
"""

from __future__ import annotations

import struct

import cv2
import numpy as np
from rosbags.image import ImageError, message_to_cvimage

from garnet_viz.data.problems import BagError

DEPTH_ENCODINGS = ("16UC1", "mono16", "32FC1")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
COMPRESSED_DEPTH_HEADER = struct.Struct("<iff")


def metres_to_mm(metres: np.ndarray) -> np.ndarray:
    """Float metres as uint16 millimetres, rounded; NaN, infinite, negative (no return)
    and beyond 65.535 m to 0."""
    mm = np.rint(np.asarray(metres, np.float64) * 1000.0)
    mm[~np.isfinite(mm) | (mm < 0) | (mm > 65535)] = 0
    return mm.astype(np.uint16)


def _raw_image(message, where: str) -> np.ndarray:
    """rosbags-image's array of a plain Image, its byte order applied; BagError where the
    data does not hold the size the message states."""
    try:
        return message_to_cvimage(message)
    except (ImageError, TypeError, ValueError) as err:
        raise BagError(
            f"{where}: a {message.width}x{message.height} {message.encoding} image that "
            f"cannot be decoded ({err})"
        ) from err


def _compressed_depth_mm(message, where: str) -> np.ndarray:
    """A ``compressedDepth`` CompressedImage in millimetres."""
    data = bytes(message.data)
    encoding = message.format.split(";")[0].strip()
    if "rvl" in message.format.lower() or data[12:20] != PNG_SIGNATURE:
        raise BagError(
            f"{where}: compressedDepth format {message.format!r} not handled "
            "(a 12-byte header and a PNG is)"
        )
    _, quant_a, quant_b = COMPRESSED_DEPTH_HEADER.unpack_from(data)
    image = cv2.imdecode(np.frombuffer(data, np.uint8, offset=12), cv2.IMREAD_UNCHANGED)
    if image is None or image.dtype != np.uint16 or image.ndim != 2:
        raise BagError(f"{where}: its compressedDepth PNG is not a 16-bit grey image")
    if encoding in ("16UC1", "mono16"):
        return image
    if encoding == "32FC1":
        with np.errstate(divide="ignore", invalid="ignore"):
            metres = quant_a / (image.astype(np.float64) - quant_b)
        metres[image == 0] = np.nan
        return metres_to_mm(metres)
    raise BagError(f"{where}: compressedDepth of {encoding!r} not handled (16UC1 or 32FC1)")


def _compressed_png_mm(message, where: str) -> np.ndarray:
    """A CompressedImage that is a 16-bit PNG of millimetres (image_transport's
    ``compressed`` plugin on a ``16UC1`` image)."""
    image = cv2.imdecode(np.frombuffer(bytes(message.data), np.uint8), cv2.IMREAD_UNCHANGED)
    if image is None or image.dtype != np.uint16 or image.ndim != 2:
        raise BagError(
            f"{where}: CompressedImage format {message.format!r} is not depth "
            "(compressedDepth, or a 16-bit PNG, is)"
        )
    return image


def depth_mm(message, where: str) -> np.ndarray:
    """One depth message as uint16 millimetres (a new array, safe to change); BagError
    naming ``where`` (the bag and the message) for an encoding not handled."""
    if hasattr(message, "format"):
        if "compresseddepth" in message.format.lower():
            return _compressed_depth_mm(message, where)
        return _compressed_png_mm(message, where)
    if message.encoding not in DEPTH_ENCODINGS:
        raise BagError(
            f"{where}: depth encoding {message.encoding!r} not handled "
            f"({', '.join(DEPTH_ENCODINGS)} or compressedDepth)"
        )
    image = _raw_image(message, where)
    if message.encoding == "32FC1":
        return metres_to_mm(image)
    return np.array(image, np.uint16)


def grey(message, where: str) -> np.ndarray:
    """One colour (or grey) image message as uint8 grey, as the layout's ``rgb/`` frames
    are (OpenCV's BT.601 weights, rosbags-image's conversion)."""
    try:
        image = message_to_cvimage(message, "mono8")
    except (ImageError, TypeError, ValueError, AssertionError, cv2.error) as err:
        # rosbags-image asserts that a CompressedImage decoded
        kind = getattr(message, "encoding", None) or getattr(message, "format", "?")
        raise BagError(f"{where}: rgb encoding {kind!r} cannot be made grey ({err})") from err
    if image is None:
        raise BagError(f"{where}: rgb image cannot be decoded")
    return np.array(image, np.uint8)
