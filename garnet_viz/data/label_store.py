"""Versioned weight label sets: every edit is a new version, none is ever lost.

A store is a folder (by default ``ROOT/labels/``) of ``vNNNN.json`` files, one per version
(labels, grams, thresholds, time, note, parent), and ``HEAD`` naming the current one. A
version file is written atomically before ``HEAD`` moves to it, so a crash in the middle
of an edit leaves the previous version current and intact.
"""

from __future__ import annotations

import contextlib
import datetime
import json
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

from garnet_viz.data.atomic import file_lock, write_text_atomic
from garnet_viz.data.labels import LabelSet, bins_from_grams, check_thresholds
from garnet_viz.data.layout import WEIGHT_BINS
from garnet_viz.data.problems import LabelError

HEAD = "HEAD"
LOCK = ".lock"
ANY_HEAD = -1  # commit on top of whatever version is current


class StaleLabels(LabelError):
    """An edit made on a version that is no longer current (another session or the CLI
    committed in between); nothing was written."""


@dataclass(frozen=True)
class Version:
    """One stored version: its number, parent, time, note and label set."""

    number: int
    parent: int | None
    time: str
    note: str
    labels: LabelSet


def labels_payload(labels: LabelSet) -> str:
    """The label set as canonical JSON: the same labels always give the same bytes."""
    return json.dumps(
        {
            "weight": dict(sorted(labels.weight.items())),
            "grams": dict(sorted(labels.grams.items())),
            "thresholds": list(labels.thresholds) if labels.thresholds else None,
            "source": labels.source,
        },
        sort_keys=True,
        indent=1,
    )


def check_no_empty_bin(labels: LabelSet) -> None:
    """Refuse a label set that leaves a weight bin with no garment."""
    used = set(labels.weight.values())
    empty = [b for b in WEIGHT_BINS if b not in used]
    if empty:
        raise LabelError(
            f"weight bin(s) {', '.join(empty)} would hold no garment; every bin needs at least one"
        )


class LabelStore:
    """The versions of one database's weight labels."""

    def __init__(self, folder: str | Path) -> None:
        self.folder = Path(folder)

    def _path(self, number: int) -> Path:
        return self.folder / f"v{number:04d}.json"

    def numbers(self) -> list[int]:
        """Every stored version, oldest first."""
        return sorted(int(p.stem[1:]) for p in self.folder.glob("v[0-9][0-9][0-9][0-9].json"))

    def head(self) -> int | None:
        """The current version, or None for an empty store."""
        path = self.folder / HEAD
        return int(path.read_text().strip()) if path.is_file() else None

    def read(self, number: int) -> Version:
        """One version; LabelError naming it when it does not exist or is unreadable."""
        path = self._path(number)
        if not path.is_file():
            raise LabelError(
                f"no label version {number} in {self.folder} (versions: {self.numbers()})"
            )
        try:
            doc = json.loads(path.read_text())
            data = json.loads(doc["labels"])
        except (json.JSONDecodeError, KeyError) as err:
            raise LabelError(f"{path}: unreadable label version ({err})") from err
        thresholds = tuple(data["thresholds"]) if data["thresholds"] else None
        labels = LabelSet(data["weight"], data["source"], thresholds, data["grams"])
        return Version(number, doc["parent"], doc["time"], doc["note"], labels)

    def current(self) -> Version:
        """The version HEAD names."""
        number = self.head()
        if number is None:
            raise LabelError(f"no label versions in {self.folder}")
        return self.read(number)

    def unchanged(self, labels: LabelSet) -> bool:
        """Whether ``labels`` are exactly the current version's (an edit that moves nothing)."""
        head = self.head()
        return head is not None and labels_payload(self.read(head).labels) == labels_payload(labels)

    @contextlib.contextmanager
    def locked(self) -> Iterator[None]:
        """Hold the store's lock (an advisory ``flock`` on ``.lock``): writers in other
        processes, a second annotation session or the CLI, wait for it."""
        with file_lock(self.folder / LOCK):
            yield

    def commit(self, labels: LabelSet, note: str, expected_head: int | None = ANY_HEAD) -> Version:
        """Store a new version and make it current; returns it.

        ``expected_head`` is the version the edit was made on: when another writer has
        moved HEAD since, nothing is written and ``StaleLabels`` says so (a compare-and-swap
        under the store's lock, so two writers never lose a version)."""
        check_no_empty_bin(labels)
        with self.locked():
            head = self.head()
            if expected_head != ANY_HEAD and head != expected_head:
                raise StaleLabels(
                    f"{self.folder}: the labels are now version {head}, not {expected_head} "
                    "(another session or the command line changed them); nothing was written"
                )
            number = max(self.numbers(), default=0) + 1
            doc = {
                "version": number,
                "parent": head,
                "note": note,
                "time": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
                "labels": labels_payload(labels),
            }
            write_text_atomic(self._path(number), json.dumps(doc, indent=1))
            write_text_atomic(self.folder / HEAD, f"{number}\n")
        return self.read(number)

    def revert(self, number: int, expected_head: int | None = ANY_HEAD) -> Version:
        """A new version whose labels are exactly those of version ``number``."""
        return self.commit(self.read(number).labels, f"revert to version {number}", expected_head)

    def diff(self, a: int, b: int) -> list[tuple[str, str | None, str | None]]:
        """(garment, bin in a, bin in b) for every garment whose bin differs."""
        left, right = self.read(a).labels.weight, self.read(b).labels.weight
        return [
            (g, left.get(g), right.get(g))
            for g in sorted(set(left) | set(right))
            if left.get(g) != right.get(g)
        ]


def with_thresholds(labels: LabelSet, thresholds) -> LabelSet:
    """Bins recomputed from each garment's grams at new thresholds."""
    values = check_thresholds(thresholds)
    missing = sorted(set(labels.weight) - set(labels.grams))
    if missing:
        raise LabelError(
            f"no grams for {', '.join(missing)}: thresholds need grams for every "
            "garment (set bins by hand with --set)"
        )
    return LabelSet(bins_from_grams(labels.grams, values), "grams", values, dict(labels.grams))


def with_overrides(labels: LabelSet, overrides: dict[str, str]) -> LabelSet:
    """Bins set by hand for some garments (``{"towels_3": "medium"}``)."""
    weight = dict(labels.weight)
    for gid, weight_bin in overrides.items():
        if gid not in weight:
            raise LabelError(f"unknown garment {gid!r} (garments: {', '.join(sorted(weight))})")
        if weight_bin not in WEIGHT_BINS:
            raise LabelError(f"{gid}={weight_bin}: bin must be one of {', '.join(WEIGHT_BINS)}")
        weight[gid] = weight_bin
    if weight == dict(labels.weight):  # every garment already in that bin: nothing to edit
        return labels
    return LabelSet(
        weight, "edited", labels.thresholds if not overrides else None, dict(labels.grams)
    )


def parse_version(text: str | int) -> int:
    """A version as the store lists it (``v3``, ``v0003``) or as a number (``3``)."""
    value = str(text).strip()
    digits = value[1:] if value[:1] in ("v", "V") else value
    if not digits.isdigit():
        raise LabelError(f"label version {text!r}: expected a number such as 3 or v3")
    return int(digits)


def parse_overrides(items: list[str]) -> dict[str, str]:
    """``["towels_3=medium"]`` -> ``{"towels_3": "medium"}``, naming a malformed item."""
    out = {}
    for item in items:
        gid, sep, weight_bin = item.partition("=")
        if not sep:
            raise LabelError(f"--set {item!r}: expected GARMENT=BIN, e.g. towels_3=medium")
        out[gid.strip()] = weight_bin.strip()
    return out
