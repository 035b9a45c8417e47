"""A cheap structural check of PNG files: size and bit depth from IHDR, truncation from IEND.

Decoding every frame of the database to index it would cost minutes at 640x480; reading the
first 33 and last 12 bytes of each file finds truncated and non-PNG files in milliseconds.
No library reads just the header without decoding, hence these few lines.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass
from pathlib import Path

from garnet_viz.errors import UnreadableFile

_SIGNATURE = b"\x89PNG\r\n\x1a\n"
_IEND = b"\x00\x00\x00\x00IEND\xaeB`\x82"


@dataclass(frozen=True)
class PngHeader:
    width: int
    height: int
    bit_depth: int
    channels: int


_CHANNELS = {0: 1, 2: 3, 3: 1, 4: 2, 6: 4}


def read_png_header(path: Path) -> PngHeader:
    """Return the size and bit depth of a PNG; raise ValueError saying why it is unusable."""
    with open(path, "rb") as f:
        head = f.read(33)
        if len(head) < 33 or head[:8] != _SIGNATURE or head[12:16] != b"IHDR":
            raise UnreadableFile("not a PNG file (bad signature or header)")
        f.seek(0, 2)
        if f.tell() < 33 + len(_IEND):
            raise UnreadableFile("truncated PNG (no image data)")
        f.seek(-len(_IEND), 2)
        if f.read() != _IEND:
            raise UnreadableFile("truncated PNG (no IEND chunk at the end)")
    width, height, bit_depth, colour = struct.unpack(">IIBB", head[16:26])
    return PngHeader(width, height, bit_depth, _CHANNELS.get(colour, 1))
