"""Labels: shape classes, the garments table and weight label sets.

Shape is read off the file name. Weight is a label set: a map from garment id to one of
``light, medium, heavy``, made either by the authors' per-category rule or from grams per
garment and two thresholds (light below the first, heavy from the second on).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from garnet_viz.data.layout import (
    PAPER_WEIGHT_BY_SHAPE,
    SHAPES,
    WEIGHT_BINS,
    garment_id,
    split_garment_id,
)
from garnet_viz.data.problems import LabelError, Problem
from garnet_viz.data.tasks import get_task
from garnet_viz.errors import UnknownName

GARMENTS_FILE = "garments.csv"
DEFAULT_THRESHOLDS: tuple[float, float] = (175.0, 300.0)


def class_names(task: str) -> tuple[str, ...]:
    """The class names of a task, in the authors' order."""
    return get_task(task).classes


@dataclass(frozen=True)
class LabelSet:
    """A weight bin per garment, with where it came from."""

    weight: Mapping[str, str]
    source: str = "paper"
    thresholds: tuple[float, float] | None = None
    grams: Mapping[str, float] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for garment, weight_bin in self.weight.items():
            split_garment_id(garment)
            if weight_bin not in WEIGHT_BINS:
                raise LabelError(
                    f"garment {garment}: weight bin {weight_bin!r} not in {WEIGHT_BINS}"
                )

    @property
    def fingerprint(self) -> str:
        """A short hash of the garment -> bin map: what a trained weight network depends on."""
        text = json.dumps(sorted(self.weight.items()))
        return hashlib.sha256(text.encode()).hexdigest()[:16]

    def bin_of(self, garment: str) -> str:
        """The weight bin of one garment; KeyError naming it when the set has none."""
        try:
            return self.weight[garment]
        except KeyError:
            raise UnknownName(
                f"label set ({self.source}) has no weight bin for {garment}"
            ) from None

    def label(self, task: str, garment: str) -> int:
        """The class index of a garment for a task."""
        return get_task(task).label(self, garment)


def check_thresholds(thresholds: Iterable[float]) -> tuple[float, float]:
    """Two increasing positive gram thresholds, or LabelError naming the values."""
    values = tuple(float(t) for t in thresholds)
    if len(values) != 2 or not all(np.isfinite(values)) or values[0] <= 0:
        raise LabelError(f"thresholds {values}: expected two positive numbers of grams")
    if values[0] >= values[1]:
        raise LabelError(f"thresholds {values[0]:g},{values[1]:g} are not increasing")
    return values


def bins_from_grams(grams: Mapping[str, float], thresholds: Iterable[float]) -> dict[str, str]:
    """Light below the first threshold, heavy from the second on, medium between."""
    low, high = check_thresholds(thresholds)
    return {
        garment: "light" if g < low else "heavy" if g >= high else "medium"
        for garment, g in grams.items()
    }


def paper_label_set(garment_ids: Iterable[str]) -> LabelSet:
    """The authors' rule: the weight bin is a function of the shape category."""
    weight = {
        garment: PAPER_WEIGHT_BY_SHAPE[split_garment_id(garment)[0]] for garment in garment_ids
    }
    return LabelSet(weight, source="paper")


def grams_label_set(
    grams: Mapping[str, float], thresholds: Iterable[float] = DEFAULT_THRESHOLDS
) -> LabelSet:
    """Bins from grams per garment and two thresholds."""
    values = check_thresholds(thresholds)
    return LabelSet(bins_from_grams(grams, values), "grams", values, dict(grams))


def describe_bins(labels: LabelSet) -> str:
    """Where a label set's bins come from, in words for a researcher: thresholds in grams,
    the authors' rule, a table's own column (and the thresholds it agrees with, if any),
    or edits by hand."""
    if labels.thresholds:
        low, high = labels.thresholds
        return f"from grams: light below {low:g} g, heavy from {high:g} g"
    if labels.source == "paper":
        return "the authors' rule: the bin follows the shape"
    if labels.source == GARMENTS_FILE:
        text = f"as {GARMENTS_FILE} states them (its weight_bin column)"
        has_grams = set(labels.grams) >= set(labels.weight)
        if has_grams and bins_from_grams(labels.grams, DEFAULT_THRESHOLDS) == labels.weight:
            low, high = DEFAULT_THRESHOLDS
            return f"{text}, the same as grams at {low:g} g and {high:g} g"
        return text
    return "edited by hand: no thresholds give these bins"


def _row_error(path: Path, line: int, message: str) -> LabelError:
    return LabelError(f"{path.name} line {line}: {message}")


def read_garments_table(path: str | Path) -> pd.DataFrame:
    """Read and validate a garments table (shape, garment, grams?, weight_bin?, ...).

    Returns it indexed by garment id. Every fault raises LabelError naming the row.
    """
    path = Path(path)
    try:
        table = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as err:
        raise LabelError(f"{path}: cannot read: {err}") from err
    for column in ("shape", "garment"):
        if column not in table.columns:
            raise LabelError(f"{path.name}: missing column {column!r}")
    ids, grams = [], []
    for line, row in enumerate(table.itertuples(index=False), start=2):
        row = row._asdict()
        if row["shape"] not in SHAPES:
            raise _row_error(path, line, f"unknown shape {row['shape']!r} (expected {SHAPES})")
        if not row["garment"].isdigit():
            raise _row_error(path, line, f"garment {row['garment']!r} is not a number")
        garment = garment_id(row["shape"], int(row["garment"]))
        if garment in ids:
            raise _row_error(path, line, f"duplicate garment {garment}")
        ids.append(garment)
        grams.append(_parse_grams(path, line, row.get("grams", "")))
        weight_bin = row.get("weight_bin", "")
        if weight_bin and weight_bin not in WEIGHT_BINS:
            raise _row_error(path, line, f"weight bin {weight_bin!r} not in {WEIGHT_BINS}")
    table.insert(0, "garment_id", ids)
    table["garment"] = table["garment"].astype(int)
    table["grams"] = grams
    return table.set_index("garment_id")


def _parse_grams(path: Path, line: int, text: str) -> float:
    if text == "":
        return float("nan")
    try:
        value = float(text)
    except ValueError:
        raise _row_error(path, line, f"grams {text!r} is not a number") from None
    if not np.isfinite(value) or value <= 0:
        raise _row_error(path, line, f"grams {text!r} must be a positive number")
    return value


def label_set_from_table(table: pd.DataFrame) -> LabelSet:
    """The label set a garments table states: its weight_bin column, else bins from grams."""
    if "weight_bin" in table.columns and (table.weight_bin != "").all():
        grams = table.grams.dropna().to_dict()
        return LabelSet(table.weight_bin.to_dict(), "garments.csv", None, grams)
    if table.grams.notna().all():
        return grams_label_set(table.grams.to_dict())
    missing = table.index[table.grams.isna() & (table.get("weight_bin", "") == "")]
    raise LabelError(f"garments.csv: no weight_bin and no grams for {', '.join(missing)}")


def check_garments_against_index(table: pd.DataFrame, garments: pd.DataFrame) -> list[Problem]:
    """Garments in the table with no sequences, and garments with sequences but no row."""
    problems = [
        Problem("garment-no-sequences", f"{GARMENTS_FILE} {garment}", "no sequence of this garment")
        for garment in table.index.difference(garments.index)
    ]
    problems += [
        Problem("garment-no-row", garment, f"has sequences but no {GARMENTS_FILE} row")
        for garment in garments.index.difference(table.index)
    ]
    return problems


def default_label_set(root: str | Path, garment_ids: Iterable[str]) -> LabelSet:
    """The database's own labels: ``garments.csv`` when present, else the authors' rule."""
    path = Path(root) / GARMENTS_FILE
    if path.is_file():
        return label_set_from_table(read_garments_table(path))
    return paper_label_set(garment_ids)
