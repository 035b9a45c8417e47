"""A database of maps: the authors' published points of each fold, imported once, opened by
``folds``, ``evaluate`` and ``figures`` like a database of frames with its networks."""

from __future__ import annotations

import hashlib
import json
import multiprocessing
import os
import shutil
import tempfile
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import pandas as pd
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from garnet_viz.analysis.evaluation import (
    FoldDecisions,
    FoldMap,
    clipping_warnings,
    fold_map,
    map_axis_ratio,
)
from garnet_viz.analysis.leave_one_video_out import decide_left_out_videos, lovo_accuracy
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.data.atomic import write_bytes_atomic
from garnet_viz.data.layout import SHAPES, split_garment_id
from garnet_viz.data.published_maps import PublishedMapError, read_published_map
from garnet_viz.errors import MissingFile, UsageError

MAP_FILE = "map.json"
POINTS_FILE = "points.parquet"
REPORT_FILE = "map_report.csv"
DATABASE_FILES = (MAP_FILE, POINTS_FILE, REPORT_FILE)
REPORT_COLUMNS = (
    "fold",
    "videos",
    "points",
    "skipped_rows",
    "axis_ratio",
    "lovo_dp_paper",
    "lovo_dp_exact",
)
REPORT_MODES = ("paper", "exact")
# Below this many points a map's report is made in this process: starting workers would
# take longer than its folds do.
PARALLEL_POINTS = 20_000
# The report decides every video against its class's region refitted without it, and each
# refit evaluates every point of the class (at the paper mode's 1,000 resampled places
# and grid, and binned for the exact mode): a fold's work is, per class, its videos times
# its points. This many (video, point) pairs a fold is what an import decides, minutes a
# fold on this project's 2-core machines (docs/reference/benchmarks.md); the authors'
# files hold 270,000 a fold.
MAX_REFIT_PAIRS = 30_000_000
SEEN_GARMENTS = (
    "the authors' published points of each fold's training garments: every video is "
    "decided by the regions of all the others (seen garments, not the paper's test protocol)"
)


@dataclass
class MapDatabase:
    """Imported maps: every fold's points (an embeddings table) and ``record``, where they
    came from (kind, note, files: the database's ``maps.json``)."""

    root: Path
    points: pd.DataFrame
    record: dict

    @property
    def folds(self) -> list[int]:
        return sorted(int(k) for k in self.points.fold.unique())

    def fold_map(self, fold: int, rules: DecisionRules) -> FoldMap:
        """One fold's shape map with its regions under ``rules``."""
        part = self.points[self.points.fold == fold]
        if part.empty:
            raise UsageError(f"no fold {fold} in {self.root}: folds are {self.folds}")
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
        raise MissingFile(f"no {MAP_FILE} in {root}: import maps with garnet-viz import-map")
    return MapDatabase(
        root, pd.read_parquet(root / POINTS_FILE), json.loads((root / MAP_FILE).read_text())
    )


def import_published_maps(files: Sequence[str | Path], out: str | Path) -> pd.DataFrame:
    """Read the published files into a database of maps at ``out`` with its
    ``map_report.csv``; returns the report (one row per fold). Every file is read and every
    fold's report made before anything is written; the database is then written beside
    ``out`` and moved into place, so a refused import leaves what was there untouched."""
    out = Path(out)
    _check_target(out)
    read = []
    for path in files:  # a fold too large for its report is refused as soon as it is read
        read.append(read_published_map(path))
        check_report_size(path, read[-1].fold, read[-1].points)
    folds = [m.fold for m in read]
    if len(set(folds)) != len(folds):
        raise PublishedMapError(
            f"two files of one fold among {', '.join(map(str, files))}: {folds}"
        )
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
    record = {"kind": "published GarNet maps", "simulated": False, "note": SEEN_GARMENTS}
    record["files"] = sources
    report = map_report(MapDatabase(out, points, record))
    _write_database(
        out,
        {
            POINTS_FILE: points.to_parquet(index=False),
            MAP_FILE: json.dumps(record, indent=2).encode(),
            REPORT_FILE: report.to_csv(index=False).encode(),
        },
    )
    return report


def refit_pairs(points: pd.DataFrame) -> int:
    """The (left-out video, point) pairs a fold's report refits: per class (shape), its
    videos times its points."""
    shapes = points.garment_id.str.rpartition("_")[0]
    per_class = points.groupby(shapes).agg(videos=("sequence", "nunique"), points=("x", "size"))
    return int((per_class.videos * per_class.points).sum())


def check_report_size(path: str | Path, fold: int, points: pd.DataFrame) -> None:
    """Refuse, naming the file, a fold whose report would refit more than
    ``MAX_REFIT_PAIRS`` (video, point) pairs: it would run for longer than an import
    does, and the work grows with the square of a fold's size."""
    pairs = refit_pairs(points)
    if pairs > MAX_REFIT_PAIRS:
        videos = points.sequence.nunique()
        raise PublishedMapError(
            f"{path}: fold {fold}: {videos} videos of {len(points)} points; its report decides "
            "every video against its class's region refitted without it, "
            f"{pairs / 1e6:.0f} million (video, point) pairs, more than the "
            f"{MAX_REFIT_PAIRS / 1e6:.0f} million an import decides (about 2 minutes a fold "
            "on one core): import a map of fewer videos or points"
        )


def _check_target(out: Path) -> None:
    """Refuse to replace a folder that is not a database of maps, or one holding files an
    import did not write: replacing it would lose them."""
    if not out.exists():
        return
    if not out.is_dir():
        raise PublishedMapError(f"{out}: not a folder: choose another --out")
    found = sorted(p.name for p in out.iterdir())
    if found and not is_map_database(out):
        raise PublishedMapError(
            f"{out}: not a database of maps (no {MAP_FILE}): choose another --out"
        )
    others = [name for name in found if name not in DATABASE_FILES]
    if others:
        raise PublishedMapError(
            f"{out}: holds {', '.join(others)} besides the maps: move them or choose another --out"
        )


def _write_database(out: Path, files: dict[str, bytes]) -> None:
    """Write ``files`` into a new folder beside ``out``, then move it into place; the old
    folder, renamed aside first, is removed once the new one is in place (and put back if
    the move fails)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    new = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.new."))
    old = None
    try:
        new.chmod(0o777 & ~_umask())
        for name, data in files.items():
            write_bytes_atomic(new / name, data)
        if out.exists():
            old = Path(tempfile.mkdtemp(dir=out.parent, prefix=f".{out.name}.old."))
            os.replace(out, old)  # an empty folder is replaced by the rename
        try:
            os.replace(new, out)
        except BaseException:
            if old is not None:
                os.replace(old, out)
                old = None
            raise
    except BaseException:
        shutil.rmtree(new, ignore_errors=True)
        raise
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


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


def map_report(
    maps: MapDatabase, rules: DecisionRules = DecisionRules(), workers: int | None = None
) -> pd.DataFrame:
    """One row per fold: videos, points, the file's skipped rows, how two-dimensional the
    map is (the smaller over the larger principal axis), and the leave-one-video-out
    decision-point accuracy (%) under each mode (the other rules as given). The folds and
    modes are decided in ``workers`` processes (default: one per core, for maps of
    ``PARALLEL_POINTS`` points or more), with the same results as one."""
    skipped = {s["fold"]: len(s["skipped_rows"]) for s in maps.record["files"]}
    files = {s["fold"]: s["file"] for s in maps.record["files"]}
    tasks = [(fold, mode) for fold in maps.folds for mode in REPORT_MODES]
    jobs = [(_fold_only(maps, fold), fold, _in_mode(rules, mode)) for fold, mode in tasks]
    accuracy = {}
    for (fold, mode), found in zip(tasks, _run(_lovo_accuracy, jobs, workers), strict=True):
        if isinstance(found, ValueError):  # a class too small or too flat for a region
            raise PublishedMapError(f"{files.get(fold, maps.root)}: fold {fold}: {found}")
        accuracy[fold, mode] = found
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
        rows.append(row | {f"lovo_dp_{mode}": accuracy[fold, mode] for mode in REPORT_MODES})
    return pd.DataFrame(rows, columns=REPORT_COLUMNS)


def _fold_only(maps: MapDatabase, fold: int) -> MapDatabase:
    """The maps with one fold's points: what a worker needs to decide that fold."""
    return MapDatabase(maps.root, maps.points[maps.points.fold == fold], maps.record)


def _in_mode(rules: DecisionRules, mode: str) -> DecisionRules:
    """The rules in ``mode`` on the fitted grid (the report's, whatever grid was asked)."""
    return DecisionRules(**{**rules.as_dict(), "mode": mode, "grid": "fitted"})


def _lovo_accuracy(maps: MapDatabase, fold: int, rules: DecisionRules) -> float | ValueError:
    """One fold's leave-one-video-out accuracy under ``rules``, or the error that stopped
    it (returned, so that every fold's error reaches the report in fold order)."""
    try:
        (_, per_video, _) = left_out_decisions(maps, rules, [fold])[fold]
    except ValueError as err:
        return ValueError(str(err))
    return round(lovo_accuracy(per_video), 1)


def _run(work, jobs: list[tuple], workers: int | None) -> list:
    """``work(*job)`` of every job, in order: in a pool of forked processes where there
    are cores and enough points to pay for starting them, else here."""
    if workers is None:
        cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else 1
        points = sum(len(job[0].points) for job in jobs) // len(REPORT_MODES)
        workers = cores if points >= PARALLEL_POINTS else 1
    workers = min(workers, len(jobs))
    # a progress bar on a terminal (none where stderr is not one), a fold and mode at a time
    bar = tqdm(
        total=len(jobs),
        desc="leave-one-video-out report",
        unit="fold-mode",
        leave=False,
        disable=None,
    )
    with bar:
        if workers <= 1 or "fork" not in multiprocessing.get_all_start_methods():
            return [_ticked(bar, work(*job)) for job in jobs]
        # Forked workers start at once and never run the caller's script again (as spawned
        # ones would, one without a ``__main__`` guard included).
        fork = multiprocessing.get_context("fork")
        with ProcessPoolExecutor(workers, mp_context=fork, initializer=_one_thread) as pool:
            return [_ticked(bar, r) for r in pool.map(work, *zip(*jobs, strict=True))]


def _ticked(bar: tqdm, result):
    """``result``, one more job shown done on the progress bar."""
    bar.update(1)
    return result


def _one_thread() -> None:
    """A worker's numerical libraries on one thread: the workers share out the cores."""
    threadpool_limits(1)


def evaluate_published(
    maps: MapDatabase, rules: DecisionRules
) -> tuple[pd.DataFrame, pd.DataFrame, list[str]]:
    """Every video of every fold decided by the regions of all the others: the per-video
    table; per fold and shape the share decided right (%), with the mean of the folds; and
    a warning per class whose region a fixed contour grid clips."""
    decided = left_out_decisions(maps, rules)
    per_video = pd.concat([found[1] for found in decided.values()], ignore_index=True)
    warnings = clipping_warnings({(m.task, m.fold, m.modality): m for m, _, _ in decided.values()})
    return per_video, lovo_table(per_video), warnings


def lovo_table(per_video: pd.DataFrame) -> pd.DataFrame:
    """Per fold and shape the share of videos decided right (%), the class mean of each
    fold (``average``) and the mean of the folds (row ``mean``)."""
    right = per_video.assign(correct=per_video.correct * 100.0)
    table = right.pivot_table(index="fold", columns="truth", values="correct", aggfunc="mean")
    table = table.reindex(columns=[s for s in SHAPES if s in table.columns])
    table["average"] = table.mean(axis=1)
    table.loc["mean"] = table.mean()
    return table.round(1)
