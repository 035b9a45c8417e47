"""Fixed class colours and Rerun annotation contexts, so a class looks the same everywhere.

Every class-coloured thing is logged with its colours spelled out beside its class ids:
in rerun 0.41 a static ``AnnotationContext`` logged again at the same entity (a relabel,
an annotation edit) is dropped by the viewer, which then draws its own colours
(docs/research/rerun-annotation-context.md). Explicit colours win over any context.
"""

from __future__ import annotations

import numpy as np
import rerun as rr

# Colour-blind-safe (Okabe-Ito) colours, in class order.
PALETTE = [
    (0, 114, 178),
    (230, 159, 0),
    (0, 158, 115),
    (204, 121, 167),
    (86, 180, 233),
    (213, 94, 0),
    (240, 228, 66),
]
UNKNOWN_COLOUR = (150, 150, 150)


def class_colour(k: int) -> tuple[int, int, int]:
    """The colour of class ``k`` (-1, unknown, is grey)."""
    return UNKNOWN_COLOUR if k < 0 else PALETTE[k % len(PALETTE)]


def class_colours(ids) -> np.ndarray:
    """(N, 3) uint8 colours of class ids; negative ids and 255 (unknown) are grey."""
    ids = np.asarray(ids, dtype=int).reshape(-1)
    table = np.array([*PALETTE, UNKNOWN_COLOUR], dtype=np.uint8)
    known = (ids >= 0) & (ids != 255)
    return table[np.where(known, ids % len(PALETTE), len(PALETTE))]


def annotation_context(classes: tuple[str, ...]) -> rr.AnnotationContext:
    """Class ids 0..C-1 named and coloured; id 255 is "unknown"."""
    descriptions = [
        rr.ClassDescription(info=rr.AnnotationInfo(id=k, label=name, color=class_colour(k)))
        for k, name in enumerate(classes)
    ]
    descriptions.append(
        rr.ClassDescription(info=rr.AnnotationInfo(id=255, label="unknown", color=UNKNOWN_COLOUR))
    )
    return rr.AnnotationContext(descriptions)
