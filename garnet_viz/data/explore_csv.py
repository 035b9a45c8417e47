"""The authors' ``explore.csv`` (columns ``name,shape,weight,video_no``), checked against files.

``video_no`` repeats across garments, so rows are matched to sequences by ``name``: either a
frame file name or a sequence stem.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from garnet_viz.data.layout import parse_frame_name
from garnet_viz.data.problems import Problem

EXPLORE_COLUMNS = ("name", "shape", "weight", "video_no")


def _sequence_of(name: str) -> str:
    name = name.strip()
    parsed = parse_frame_name(name if name.endswith(".png") else f"{name}_0001.png")
    if parsed is None:
        parsed = parse_frame_name(name + ".png")
    return parsed.sequence if parsed else name.removesuffix(".png")


def check_explore_csv(root: Path, sequences: pd.DataFrame) -> list[Problem]:
    """Rows of ``root/explore.csv`` that name no file, and sequences that no row covers."""
    path = root / "explore.csv"
    if not path.is_file():
        return []
    try:
        table = pd.read_csv(path, dtype=str)
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as err:
        return [Problem("explore-unreadable", "explore.csv", str(err).strip())]
    missing = [c for c in EXPLORE_COLUMNS if c not in table.columns]
    if missing:
        return [Problem("explore-columns", "explore.csv", f"missing column(s) {missing}")]
    problems = []
    covered = set()
    for line, name in enumerate(table["name"].fillna(""), start=2):
        seq = _sequence_of(name)
        if seq in sequences.index:
            covered.add(seq)
        else:
            problems.append(
                Problem(
                    "explore-row-no-file", f"explore.csv line {line}", f"{name!r} names no file"
                )
            )
    for seq in sequences.index.difference(sorted(covered)):
        problems.append(Problem("explore-no-row", seq, "no explore.csv row covers this sequence"))
    return problems
