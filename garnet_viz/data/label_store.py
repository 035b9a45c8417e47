"""Versioned weight label sets: every edit is a new version, none is ever lost.

A store is a folder (by default ``ROOT/labels/``) of ``vNNNN.json`` files, one per version
(labels, grams, thresholds, time, note, parent; four digits or more, ``v10000.json`` after
``v9999.json``: no ceiling), and ``HEAD`` naming the current one. A version file is written
atomically before ``HEAD`` moves to it, so a crash in the middle of an edit leaves the
previous version current and intact; the version it had written is kept, and is one that
was never current: no version names it as its parent (each edit records the version that
was current as its parent) and ``HEAD`` does not name it. The temporary files a killed
edit leaves are removed by the next edit, under the store's lock.

Reading never writes: a store without ``HEAD`` and without versions is empty (the first
edit stores the database's own labels as version 1 first); a store whose ``HEAD`` is
missing while versions are stored, or is not a file naming a stored version, or whose
version file is not one this module writes, is refused in one line (LabelError) naming
the file, what is wrong with it and how to mend it.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import math
import re
import reprlib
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
VERSION_NAME = re.compile(r"v([0-9]{4,})\.json")
HEAD_TEXT = re.compile(r"[0-9]{1,240}")  # a file name holds at most 255 bytes
MAX_HEAD_BYTES = 256
TEMPORARIES = (".v*.json.*.tmp", f".{HEAD}.*.tmp")  # as atomic.temporary_beside names them
LABEL_KEYS = ("weight", "grams", "thresholds", "source")
VERSION_KEYS = ("parent", "time", "note", "labels")
_SHORT = reprlib.Repr()
_SHORT.maxstring, _SHORT.maxother, _SHORT.maxlevel, _SHORT.maxlist = 40, 40, 2, 4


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
        """Every stored version, oldest first (by number: ``v10000`` after ``v9999``)."""
        found = []
        for path in self.folder.glob("v*.json"):
            match = VERSION_NAME.fullmatch(path.name)
            if match and path.name == self._path(int(match.group(1))).name:
                found.append(int(match.group(1)))
        return sorted(found)

    def _stored(self) -> str:
        """The stored versions in a few words, for a message."""
        numbers = self.numbers()
        if not numbers:
            return "no version is stored"
        return f"{len(numbers)} version(s) stored, v{numbers[0]} to v{numbers[-1]}"

    def _mend(self) -> str:
        """How to mend HEAD, for a message."""
        numbers = self.numbers()
        newest = f"; the newest is {numbers[-1]}" if numbers else ""
        return (
            f"write the current version's number into it ({self._stored()}{newest}; each "
            "vNNNN.json says its time and note); nothing was written"
        )

    def head(self) -> int | None:
        """The current version, or None for an empty store (no HEAD, no version);
        LabelError naming HEAD where it is missing beside stored versions, is not a file,
        or does not name a stored version."""
        path = self.folder / HEAD
        if not path.exists() and not path.is_symlink():
            if self.numbers():
                raise LabelError(f"{path} is missing, so no version is current: {self._mend()}")
            return None
        if not path.is_file():
            kind = "a folder" if path.is_dir() else "not a file"
            raise LabelError(
                f"{path} is {kind}, not the file naming the current version: remove it, "
                f"then {self._mend()}"
            )
        data = path.read_bytes()[: MAX_HEAD_BYTES + 1]
        text = data.decode("ascii", errors="replace").strip()
        if len(data) > MAX_HEAD_BYTES or not HEAD_TEXT.fullmatch(text):
            held = f"{path.stat().st_size} bytes" if len(text) > 40 else _SHORT.repr(text)
            raise LabelError(f"{path} holds {held}, not a version number: {self._mend()}")
        number = int(text)
        if not self._path(number).is_file():
            raise LabelError(f"{path} names version {number}, which is not stored: {self._mend()}")
        return number

    def read(self, number: int) -> Version:
        """One version; LabelError naming its file and what is wrong with it when it does
        not exist or is not a version as :meth:`commit` writes one."""
        path = self._path(number)
        if not path.is_file():
            raise LabelError(f"no label version {number} in {self.folder} ({self._stored()})")
        return version_of(path, number, _json(path, path.read_bytes(), "its contents"))

    def versions(self) -> list[Version]:
        """Every stored version, oldest first (LabelError naming the first unreadable)."""
        return [self.read(number) for number in self.numbers()]

    def never_current(self, versions: list[Version] | None = None) -> list[int]:
        """The stored versions (of ``versions``, by default all) that were never current:
        neither HEAD nor the parent of any version. An edit records the current version
        as its parent, so each version that was current is HEAD or some later version's
        parent; one that is neither was written by an edit stopped before it moved HEAD
        (kept, as every version is)."""
        head = self.head()
        versions = self.versions() if versions is None else versions
        parents = {v.parent for v in versions}
        return [v.number for v in versions if v.number != head and v.number not in parents]

    def temporaries(self) -> list[Path]:
        """The temporary files of edits that did not finish (a process killed while it
        wrote a version or HEAD): any there while the store's lock is held."""
        return sorted(p for pattern in TEMPORARIES for p in self.folder.glob(pattern))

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
        under the store's lock, so two writers never lose a version). The new version's
        number is one past every stored one; the temporary files of edits that did not
        finish are removed first (under the lock, none is another writer's)."""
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
            for stale in self.temporaries():
                stale.unlink(missing_ok=True)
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


def version_of(path: Path, number: int, doc: object) -> Version:
    """Version ``number`` from the JSON ``doc`` of its file ``path``; LabelError naming the
    file and what is wrong where it is not a version as ``LabelStore.commit`` writes one."""
    if not isinstance(doc, dict):
        raise LabelError(f"{path}: holds {_kind(doc)}, not a label version {_VERSION_FORM}")
    missing = [k for k in VERSION_KEYS if k not in doc]
    if missing:
        raise LabelError(f"{path}: no {', '.join(missing)}: not a label version {_VERSION_FORM}")
    parent, time, note = doc["parent"], doc["time"], doc["note"]
    if doc.get("version", number) != number:
        raise LabelError(f"{path}: says it is version {_SHORT.repr(doc['version'])}")
    if parent is not None and not (type(parent) is int and 1 <= parent < number):
        raise LabelError(
            f"{path}: parent {_SHORT.repr(parent)}: not an older version's number (or null)"
        )
    if not isinstance(time, str) or not isinstance(note, str):
        raise LabelError(f"{path}: its time and note are {_kind(time)} and {_kind(note)}, not text")
    if not isinstance(doc["labels"], str):
        raise LabelError(
            f"{path}: its labels are {_kind(doc['labels'])}, not the labels' JSON text"
        )
    labels = _label_set(path, _json(path, doc["labels"].encode(), "its labels"))
    return Version(number, parent, time, note, labels)


_VERSION_FORM = "(an object of version, parent, time, note and labels)"


def _kind(value: object) -> str:
    """What a JSON value is, for a message (``a list``, ``the number 5``)."""
    if isinstance(value, bool | int | float) or value is None:
        return f"the value {_SHORT.repr(value)}"
    names = {dict: "an object", list: "a list", str: "text"}
    return f"{names.get(type(value), type(value).__name__)} {_SHORT.repr(value)}"


def _json(path: Path, data: bytes, what: str):
    """``data`` parsed as JSON; LabelError naming the file where it is not JSON."""
    try:
        return json.loads(data)
    except RecursionError:
        raise LabelError(f"{path}: {what} nest too deep to be a label version") from None
    except ValueError as err:  # JSONDecodeError, and UnicodeDecodeError for binary bytes
        detail = " ".join(str(err).split())[:120]
        raise LabelError(f"{path}: {what} are not JSON ({detail})") from None


def _label_set(path: Path, data) -> LabelSet:
    """A version's labels as a LabelSet; LabelError naming the file and the first field
    that is not what :func:`labels_payload` writes."""
    if not isinstance(data, dict):
        raise LabelError(
            f"{path}: its labels are {_kind(data)}, not an object of {', '.join(LABEL_KEYS)}"
        )
    missing = [k for k in LABEL_KEYS if k not in data]
    if missing:
        raise LabelError(
            f"{path}: its labels have no {', '.join(missing)} (expected {', '.join(LABEL_KEYS)})"
        )
    weight, grams, thresholds, source = (data[k] for k in LABEL_KEYS)
    if not isinstance(weight, dict) or not all(isinstance(v, str) for v in weight.values()):
        raise LabelError(
            f"{path}: its weight bins are {_kind(weight)}, not an object of garment: bin"
        )
    if not isinstance(grams, dict) or not all(_is_grams(v) for v in grams.values()):
        raise LabelError(f"{path}: its grams are {_kind(grams)}, not an object of garment: grams")
    if thresholds is not None and not (
        isinstance(thresholds, list) and all(_is_grams(t) for t in thresholds)
    ):
        raise LabelError(
            f"{path}: its thresholds are {_kind(thresholds)}, not two numbers of grams or null"
        )
    if not isinstance(source, str):
        raise LabelError(f"{path}: its source is {_kind(source)}, not text")
    try:
        values = check_thresholds(thresholds) if thresholds is not None else None
        return LabelSet(weight, source, values, grams)
    except ValueError as err:  # LabelError, or a garment id that is none
        raise LabelError(f"{path}: {err}") from None


def _is_grams(value: object) -> bool:
    """Whether a JSON value is a number of grams (not a bool, finite)."""
    return type(value) in (int, float) and math.isfinite(value)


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
    for garment, weight_bin in overrides.items():
        if garment not in weight:
            raise LabelError(f"unknown garment {garment!r} (garments: {', '.join(sorted(weight))})")
        if weight_bin not in WEIGHT_BINS:
            raise LabelError(f"{garment}={weight_bin}: bin must be one of {', '.join(WEIGHT_BINS)}")
        weight[garment] = weight_bin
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
        garment, sep, weight_bin = item.partition("=")
        if not sep:
            raise LabelError(f"--set {item!r}: expected GARMENT=BIN, e.g. towels_3=medium")
        out[garment.strip()] = weight_bin.strip()
    return out
