"""Fixed class colours and Rerun annotation contexts, so a class looks the same everywhere."""

from __future__ import annotations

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
