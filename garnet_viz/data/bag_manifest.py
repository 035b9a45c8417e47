"""A manifest of bags to import at once: a CSV with columns ``bag, sequence`` and,
optionally, ``start`` (seconds after the bag's first depth message) and ``grams`` (the
garment's weight). A bag's path is read relative to the manifest's folder."""

from __future__ import annotations

import math
from pathlib import Path

import pandas as pd

from garnet_viz.data.bag_import import BagImport
from garnet_viz.data.problems import LabelError

REQUIRED = ("bag", "sequence")
OPTIONAL = ("start", "grams")


def _number(path: Path, line: int, column: str, text: str) -> float | None:
    """A row's optional number (None when empty); LabelError naming the row."""
    if text.strip() == "":
        return None
    try:
        value = float(text)
    except ValueError:
        raise LabelError(f"{path.name} line {line}: {column} {text!r} is not a number") from None
    if not math.isfinite(value) or value < 0 or (column == "grams" and value == 0):
        raise LabelError(f"{path.name} line {line}: {column} {text!r} is out of range")
    return value


def read_manifest(path: str | Path) -> list[BagImport]:
    """The imports a manifest lists, in its order; LabelError naming the file, column or
    row where it cannot be read."""
    path = Path(path)
    try:
        table = pd.read_csv(path, dtype=str, keep_default_na=False, skipinitialspace=True)
    except (OSError, UnicodeDecodeError, pd.errors.ParserError, pd.errors.EmptyDataError) as err:
        raise LabelError(f"{path}: cannot read the manifest: {err}") from err
    missing = [c for c in REQUIRED if c not in table.columns]
    if missing:
        raise LabelError(f"{path.name}: missing column(s) {', '.join(missing)} (bag, sequence)")
    if table.empty:
        raise LabelError(f"{path.name}: no row")
    imports = []
    for line, row in enumerate(table.to_dict("records"), start=2):
        if not row["bag"].strip() or not row["sequence"].strip():
            raise LabelError(f"{path.name} line {line}: a bag and a sequence are needed")
        bag = Path(row["bag"].strip())
        start, grams = (_number(path, line, c, row.get(c, "")) for c in OPTIONAL)
        imports.append(
            BagImport((path.parent / bag,), row["sequence"].strip(), start_s=start, grams=grams)
        )
    return imports
