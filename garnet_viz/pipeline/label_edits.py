"""The labels an annotation session edits: the database's label store, its current version,
and each edit committed as a new version through the same store as the ``relabel``
command (atomic, versioned, compare-and-swap on HEAD), so that an edit made on a page
that another writer has moved past is refused instead of lost.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from garnet_viz.data.label_store import (
    LabelStore,
    StaleLabels,
    Version,
    with_overrides,
    with_thresholds,
)
from garnet_viz.data.labels import LabelSet
from garnet_viz.data.problems import LabelError
from garnet_viz.errors import GarnetVizError
from garnet_viz.pipeline.page_state import VersionEntry
from garnet_viz.pipeline.relabel import commit_edit

Make = Callable[[LabelSet], LabelSet]  # the current labels -> the edited ones
Edit = tuple[Make, str]  # an edit and its note in the version's history


def bin_edit(garment: str, weight_bin: str) -> Edit:
    """One garment moved to another bin."""
    return (lambda labels: with_overrides(labels, {garment: weight_bin})), f"{garment}={weight_bin}"


def thresholds_edit(thresholds: Sequence[float]) -> Edit:
    """Every garment's bin from its grams at new thresholds."""
    values = tuple(float(t) for t in thresholds)
    note = "thresholds " + ",".join(f"{v:g}" for v in values)
    return (lambda labels: with_thresholds(labels, values)), note


@dataclass(frozen=True)
class Outcome:
    """What an edit did: ``new`` (the version written), or ``refused`` (why nothing was
    written: a bad edit), or ``stale`` (another writer moved on since ``base``: reload),
    or none of them (the labels were unchanged)."""

    new: Version | None = None
    refused: str = ""
    stale: str = ""


class LabelEdits:
    """The store and its current version; thread-unsafe (the session holds the lock)."""

    def __init__(self, store: LabelStore) -> None:
        self.store = store
        self.version: Version = store.current()
        self._versions: dict[int, Version] = {}

    @property
    def labels(self) -> LabelSet:
        """The current version's labels."""
        return self.version.labels

    def reload(self) -> Version:
        """The store's current version, now this one's."""
        self.version = self.store.current()
        return self.version

    def read(self, number: int) -> Version:
        """A stored version, read once: version files are never rewritten."""
        if number not in self._versions:
            self._versions[number] = self.store.read(number)
        return self._versions[number]

    def entries(self) -> tuple[VersionEntry, ...]:
        """Every stored version as the version list shows it, oldest first."""
        return tuple(self.entry(self.read(n)) for n in self.store.numbers())

    def entry(self, version: Version) -> VersionEntry:
        """One version as the version list shows it (``head``: the current one)."""
        head = version.number == self.version.number
        return VersionEntry(version.number, version.parent, version.time, version.note, head)

    def undo_edit(self) -> Edit:
        """The labels of the current version's parent again (refused on version 1); its
        note and labels name the same parent, read once."""
        parent = self.version.parent

        def parents(labels: LabelSet) -> LabelSet:
            if parent is None:
                raise LabelError("nothing to undo: this is version 1")
            return self.read(parent).labels

        return parents, f"revert to version {parent}"

    def revert_edit(self, number: int) -> Edit:
        """The labels of stored version ``number`` again."""
        return (lambda _: self.read(int(number)).labels), f"revert to version {number}"

    def commit(self, make: Make, note: str, base: int | None) -> Outcome:
        """Apply ``make`` to the current labels and store them on top of ``base`` (the
        version the page showed; default the current one)."""
        base = self.version.number if base is None else int(base)
        try:
            labels = make(self.version.labels)
            new = commit_edit(self.store, labels, f"annotate: {note}", expected_head=base)
        except StaleLabels as err:
            return Outcome(stale=str(err))
        except GarnetVizError as err:  # the edit is refused; any other error is a fault
            return Outcome(refused=str(err).strip("'\""))
        if new is not None:
            self.version = new
        return Outcome(new=new)
