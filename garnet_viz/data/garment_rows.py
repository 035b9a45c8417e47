"""New garments' rows in a database's ``garments.csv``, for an import that brings them.

A garment's shape and number come from its sequence name; its grams, where given, go in
the ``grams`` column, from which the reader bins its weight (175 / 300 g). Without grams
for any garment and without a ``garments.csv``, none is written: the reader then applies
the authors' rule (the bin follows the shape). The table written is checked as the reader
will read it before anything is written, so that an import never leaves labels that stop
the database from opening. A root whose labels are versioned (``labels/``, which the
commands read first) gets a new version holding the new garments.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from pathlib import Path

import pandas as pd

from garnet_viz.data.label_store import LabelStore
from garnet_viz.data.labels import (
    DEFAULT_THRESHOLDS,
    GARMENTS_FILE,
    LabelSet,
    bins_from_grams,
    label_set_from_table,
    read_garments_table,
)
from garnet_viz.data.layout import (
    MODALITIES,
    PAPER_WEIGHT_BY_SHAPE,
    parse_frame_name,
    split_garment_id,
)
from garnet_viz.data.problems import LabelError


def garments_in_root(root: Path) -> set[str]:
    """The garment ids of the frames already in ``root`` (read off the file names)."""
    found = set()
    for modality in MODALITIES:
        folder = root / modality
        if folder.is_dir():
            for entry in os.scandir(folder):
                name = parse_frame_name(entry.name)
                if name is not None:
                    found.add(name.garment_id)
    return found


def _existing(root: Path) -> pd.DataFrame | None:
    path = root / GARMENTS_FILE
    return read_garments_table(path) if path.is_file() else None


def _merged(table: pd.DataFrame, grams: Mapping[str, float | None], root: Path) -> bool:
    """Add or complete the rows of ``grams`` in ``table`` (in place); whether it changed.
    LabelError where a garment's grams differ from those the table has."""
    changed = False
    for garment, value in grams.items():
        if garment in table.index:
            have = table.at[garment, "grams"]
            if value is None or (not math.isnan(have) and math.isclose(have, value)):
                continue
            if not math.isnan(have):
                raise LabelError(
                    f"{root / GARMENTS_FILE}: {garment} weighs {have:g} g there, not "
                    f"{value:g} g as the import says; edit the table to change it"
                )
            table.at[garment, "grams"] = value
        else:
            shape, number = split_garment_id(garment)
            row = {"shape": shape, "garment": number, "grams": math.nan if value is None else value}
            if "weight_bin" in table.columns:
                row["weight_bin"] = "" if value is None else _bin(value)
            table.loc[garment] = pd.Series(row)
        changed = True
    return changed


def _bin(grams: float) -> str:
    return bins_from_grams({"g": grams}, DEFAULT_THRESHOLDS)["g"]


def garments_text(root: Path, grams: Mapping[str, float | None]) -> str | None:
    """The ``garments.csv`` text that ``root`` needs once the garments of ``grams`` (their
    grams, or None where unknown) are in it; None where the file stays as it is (or
    absent). LabelError where a garment's grams differ from the table's; the caller
    checks the text with :func:`check_garments_file` once staged."""
    table = _existing(root)
    if table is None:
        if all(value is None for value in grams.values()):
            return None
        known = sorted(garments_in_root(root) - set(grams))
        table = pd.DataFrame(columns=["shape", "garment", "grams"], dtype=object)
        table.index.name = "garment_id"
        _merged(table, {garment: None for garment in known}, root)
    if not _merged(table, grams, root):
        return None
    table = table.sort_values(["shape", "garment"])
    return table.assign(grams=table.grams.map(_grams_text)).to_csv(index=False)


def _grams_text(value: float) -> str:
    return "" if math.isnan(value) else f"{value:g}"


def check_garments_file(path: Path) -> None:
    """Read a staged ``garments.csv`` as the database will; LabelError if it cannot (grams
    for some garments and not for others)."""
    try:
        label_set_from_table(read_garments_table(path))
    except LabelError as err:
        raise LabelError(
            f"{err}: give grams for every garment of the database or for none"
        ) from err


def versioned_labels_with(root: Path, grams: Mapping[str, float | None]) -> LabelSet | None:
    """Where ``root`` keeps versioned labels (``labels/HEAD``, which the commands read
    before ``garments.csv``) that lack some garments of ``grams``: the current version
    with them added (binned from their grams at its thresholds, else the authors' rule);
    None where there is nothing to add."""
    store = LabelStore(root / "labels")
    if store.head() is None:
        return None
    labels = store.current().labels
    new = {g: v for g, v in grams.items() if g not in labels.weight}
    if not new:
        return None
    thresholds = labels.thresholds or DEFAULT_THRESHOLDS
    weight, known = dict(labels.weight), dict(labels.grams)
    for garment, value in new.items():
        if value is None:
            weight[garment] = PAPER_WEIGHT_BY_SHAPE[split_garment_id(garment)[0]]
        else:
            weight[garment] = bins_from_grams({garment: value}, thresholds)[garment]
            known[garment] = value
    return LabelSet(weight, labels.source, labels.thresholds, known)


def commit_versioned_labels(root: Path, labels: LabelSet, garments: list[str]) -> None:
    """Store ``labels`` as the new current version, noting the garments imported."""
    note = f"import-bag: added {', '.join(sorted(garments))}"
    LabelStore(root / "labels").commit(labels, note)
