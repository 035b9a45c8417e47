"""A database of maps: the authors' published points of each fold, imported once, opened by
``folds``, ``evaluate`` and ``figures`` like a database of frames with its networks."""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from garnet_viz.analysis.evaluation import (
    FoldDecisions,
    FoldMap,
    clipping_warnings,
    fold_map,
    map_axis_ratio,
)
from garnet_viz.analysis.leave_one_video_out import decide_left_out_videos, lovo_accuracy
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.data.atomic import write_bytes_atomic, write_text_atomic
from garnet_viz.data.layout import SHAPES, split_garment_id
from garnet_viz.data.published_maps import read_published_map

MAP_FILE = "map.json"
POINTS_FILE = "points.parquet"
REPORT_FILE = "map_report.csv"
REPORT_COLUMNS = (
    "fold",
    "videos",
    "points",
    "skipped_rows",
    "axis_ratio",
    "lovo_dp_paper",
    "lovo_dp_exact",
)
SEEN_GARMENTS = (
    "the authors' published points of each fold's training garments: every video is "
    "decided by the regions of all the others (seen garments, not the paper's test protocol)"
)


@dataclass
class MapDatabase:
    """Imported maps: every fold's points (an embeddings table) and where they came from."""

    root: Path
    points: pd.DataFrame
    meta: dict

    @property
    def folds(self) -> list[int]:
        return sorted(int(k) for k in self.points.fold.unique())

    def fold_map(self, fold: int, rules: DecisionRules) -> FoldMap:
        """One fold's shape map with its regions under ``rules``."""
        part = self.points[self.points.fold == fold]
        if part.empty:
            raise ValueError(f"no fold {fold} in {self.root}: folds are {self.folds}")
        return fold_map(part, SHAPES, shape_index, rules)


def shape_index(garment_id: str) -> int:
    """The shape class of a garment id (``towels_2`` -> 3)."""
    return SHAPES.index(split_garment_id(garment_id)[0])


def is_map_database(root: str | Path) -> bool:
    """Whether ``root`` holds imported maps (``import-map``) rather than frames."""
    return (Path(root) / MAP_FILE).is_file()


def open_map_database(root: str | Path) -> MapDatabase:
    """The imported maps at ``root``."""
    root = Path(root)
    if not is_map_database(root):
        raise FileNotFoundError(f"no {MAP_FILE} in {root}: import maps with garnet-viz import-map")
    return MapDatabase(
        root, pd.read_parquet(root / POINTS_FILE), json.loads((root / MAP_FILE).read_text())
    )


def import_published_maps(files: Sequence[str | Path], out: str | Path) -> pd.DataFrame:
    """Read the published files into a database of maps at ``out`` and write its
    ``map_report.csv``; returns the report (one row per fold)."""
    out = Path(out)
    read = [read_published_map(path) for path in files]
    folds = [m.fold for m in read]
    if len(set(folds)) != len(folds):
        raise ValueError(f"two files of one fold among {', '.join(map(str, files))}: {folds}")
    sources = [
        {
            "file": str(path),
            "sha256": hashlib.sha256(Path(path).read_bytes()).hexdigest(),
            "fold": m.fold,
            "points": len(m.points),
            "skipped_rows": m.skipped_rows,
        }
        for path, m in zip(files, read, strict=True)
    ]
    points = pd.concat([m.points for m in read], ignore_index=True)
    out.mkdir(parents=True, exist_ok=True)
    buffer = points.to_parquet(index=False)
    write_bytes_atomic(out / POINTS_FILE, buffer)
    meta = {"kind": "published GarNet maps", "simulated": False, "note": SEEN_GARMENTS}
    meta["files"] = sources
    write_text_atomic(out / MAP_FILE, json.dumps(meta, indent=2))
    report = map_report(MapDatabase(out, points, meta))
    write_text_atomic(out / REPORT_FILE, report.to_csv(index=False))
    return report


def left_out_decisions(
    maps: MapDatabase, rules: DecisionRules, folds: Sequence[int] | None = None
) -> dict[int, tuple[FoldMap, pd.DataFrame, FoldDecisions]]:
    """Per fold: its map, each video decided by the regions of the others, and those
    decisions frame by frame."""
    found = {}
    for fold in folds or maps.folds:
        fold_map_ = maps.fold_map(fold, rules)
        per_video, decisions = decide_left_out_videos(fold_map_, rules)
        found[fold] = (fold_map_, per_video, decisions)
    return found


def map_report(maps: MapDatabase, rules: DecisionRules = DecisionRules()) -> pd.DataFrame:
    """One row per fold: videos, points, the file's skipped rows, how two-dimensional the
    map is (the smaller over the larger principal axis), and the leave-one-video-out
    decision-point accuracy (%) under each mode (the other rules as given)."""
    skipped = {s["fold"]: len(s["skipped_rows"]) for s in maps.meta["files"]}
    rows = []
    for fold in maps.folds:
        part = maps.points[maps.points.fold == fold]
        row = {
            "fold": fold,
            "videos": part.sequence.nunique(),
            "points": len(part),
            "skipped_rows": skipped.get(fold, 0),
            "axis_ratio": round(map_axis_ratio(part[["x", "y"]].to_numpy()), 3),
        }
        for mode in ("paper", "exact"):
            moded = DecisionRules(**{**rules.as_dict(), "mode": mode, "grid": "fitted"})
            (_, per_video, _) = left_out_decisions(maps, moded, [fold])[fold]
            row[f"lovo_dp_{mode}"] = round(lovo_accuracy(per_video), 1)
        rows.append(row)
    return pd.DataFrame(rows, columns=REPORT_COLUMNS)


def evaluate_published(
    maps: MapDatabase, rules: DecisionRules
) -> tuple[pd.DataFrame, pd.DataFrame, list[str]]:
    """Every video of every fold decided by the regions of all the others: the per-video
    table; per fold and shape the share decided right (%), with the mean of the folds; and
    a warning per class whose region a fixed contour grid clips."""
    decided = left_out_decisions(maps, rules)
    per_video = pd.concat([found[1] for found in decided.values()], ignore_index=True)
    warnings = clipping_warnings({(m.task, m.fold, m.modality): m for m, _, _ in decided.values()})
    right = per_video.assign(correct=per_video.correct * 100.0)
    table = right.pivot_table(index="fold", columns="truth", values="correct", aggfunc="mean")
    table = table.reindex(columns=[s for s in SHAPES if s in table.columns])
    table["average"] = table.mean(axis=1)
    table.loc["mean"] = table.mean()
    return per_video, table.round(1), warnings
