"""What the data layer reports: problems that leave a database usable, and errors that do not."""

from __future__ import annotations

from dataclasses import dataclass

from garnet_viz.errors import GarnetVizError


class DatabaseError(GarnetVizError, ValueError):
    """The database cannot be used at all (missing root, no sequence)."""


class LabelError(GarnetVizError, ValueError):
    """A labels file or label edit is invalid; the message names the file, row or value."""


@dataclass(frozen=True)
class Problem:
    """One fault found in the database; ``path`` names the file or row concerned."""

    kind: str
    path: str
    detail: str

    def __str__(self) -> str:
        return f"{self.kind}: {self.path}: {self.detail}"


class BagError(GarnetVizError, ValueError):
    """A recorded ROS bag cannot be read as asked (damaged, unindexed, not a bag, a topic
    or encoding it lacks, too few frames); the message names the file."""
