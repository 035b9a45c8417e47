"""The authors' published similarity maps: one CSV per fold of their networks' points.

LiDuanAtGlasgow/KCNet-GarNet-ROS ships ``src/kcnet_garnet_project/src/garnet_embeddings/
embeddings_no_0K.csv``: columns ``no,x,y,shape_labels,video_labels``, one row per training
frame of fold K's network (5 shapes x 3 training garments x 10 videos x 60 frames), each
video a run of consecutive rows with ``video_labels`` 1-10 within a garment. The files name
no garment: garments are counted in file order, a new one each time a shape's video number
starts again, and numbered as the fold's training garments (all but garment K).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from garnet_viz.data.layout import SHAPES
from garnet_viz.errors import GarnetVizError

PUBLISHED_COLUMNS = ("no", "x", "y", "shape_labels", "video_labels")
# The authors' shape numbers: shape_names = ['pant', 'shirt', 'sweater', 'towel', 'tshirt']
# (label i+1 is shape_names[i]) in KCNet-GarNet-ROS src/kcnet_garnet_project/src/
# continuous_perception.py line 11, as main.py line 245 (shapes = [...]) has them too.
AUTHORS_SHAPES = {1: "jeans", 2: "shirts", 3: "sweaters", 4: "towels", 5: "t-shirts"}
GARMENTS_PER_SHAPE = 4  # in the authors' database; a fold trains on the other three
FOLDS = range(1, GARMENTS_PER_SHAPE + 1)  # fold K tests garment K
MAX_VIDEO = 2**31 - 1  # a video number names a sequence: a whole number that fits 32 bits


class PublishedMapError(GarnetVizError, ValueError):
    """A published file that cannot become a map; the message names the file and line."""


@dataclass
class PublishedMap:
    """One fold's published points as an embeddings table (``split`` all ``train``), and
    the file's rows that are not points (their line numbers in the file)."""

    fold: int
    points: pd.DataFrame
    skipped_rows: list[int]


def fold_of_file(path: Path) -> int | None:
    """The fold a published file is of, from its name (``embeddings_no_03.csv`` -> 3)."""
    found = re.search(r"(\d+)\.csv$", path.name)
    return int(found.group(1)) if found else None


def read_published_map(path: str | Path, fold: int | None = None) -> PublishedMap:
    """Read one published file; ``fold`` defaults to the number in its name. A file without
    the published columns, of a fold outside 1-4, with no point, or with a point whose
    video number is not a whole number from 1 is refused naming the file (and the line);
    rows that are not points (a value missing or not a number, a shape number outside
    1-5) are skipped and listed."""
    path = Path(path)
    fold = fold if fold is not None else fold_of_file(path)
    if fold is None:
        raise PublishedMapError(
            f"{path}: no fold number in the name (embeddings_no_0K.csv): give one"
        )
    if fold not in FOLDS:
        raise PublishedMapError(f"{path}: fold {fold}: the authors' maps are of folds 1-4")
    if path.is_dir():
        raise PublishedMapError(f"{path}: a folder, not a published map's CSV file")
    try:
        table = pd.read_csv(path, dtype=str, keep_default_na=False)
    except (pd.errors.ParserError, UnicodeDecodeError, pd.errors.EmptyDataError) as err:
        raise PublishedMapError(f"{path}: not a CSV file ({_one_line(err)})") from None
    except OSError as err:  # missing, unreadable, or turned into a folder meanwhile
        raise PublishedMapError(f"{path}: cannot be read ({err.strerror or err})") from None
    missing = [c for c in PUBLISHED_COLUMNS if c not in table.columns]
    if missing:
        raise PublishedMapError(
            f"{path}: missing column(s) {', '.join(missing)}: not a published GarNet map "
            f"(expected {','.join(PUBLISHED_COLUMNS)})"
        )
    values = table[list(PUBLISHED_COLUMNS)].apply(pd.to_numeric, errors="coerce")
    good = np.isfinite(values.to_numpy(float)).all(axis=1)
    good &= values.shape_labels.isin(AUTHORS_SHAPES).to_numpy()
    if not good.any():
        raise PublishedMapError(
            f"{path}: no row of its {len(table)} is a point (five numbers, a shape 1-5)"
        )
    _check_videos(path, table.video_labels.to_numpy(), values.video_labels.to_numpy(), good)
    skipped = [int(i) + 2 for i in np.flatnonzero(~good)]  # the header is line 1
    return PublishedMap(fold, _points_table(values[good], fold), skipped)


def _one_line(err: Exception) -> str:
    """An error's message on one line (pandas' parser errors can hold several)."""
    return " ".join(str(err).split())


def _check_videos(path: Path, text: np.ndarray, numbers: np.ndarray, points: np.ndarray) -> None:
    """Refuse the first point row whose video number is not a whole number from 1 to
    ``MAX_VIDEO``: it would be cut (1.5 -> 1) or wrap round (1e20) in the sequence's name."""
    bad = points & ~((numbers >= 1) & (numbers <= MAX_VIDEO) & (numbers == np.floor(numbers)))
    if bad.any():
        i = int(np.argmax(bad))
        raise PublishedMapError(
            f"{path}: line {i + 2}: video number {text[i]!r} is not a whole number "
            f"from 1 to {MAX_VIDEO}"
        )


def _points_table(rows: pd.DataFrame, fold: int) -> pd.DataFrame:
    """The embeddings table of a fold's point rows, in file order."""
    shapes = rows.shape_labels.astype(int).map(AUTHORS_SHAPES).to_numpy()
    videos = rows.video_labels.to_numpy().astype(np.int64)
    run_start = np.r_[True, (shapes[1:] != shapes[:-1]) | (videos[1:] != videos[:-1])]
    garment_number = np.zeros(len(rows), int)  # of its shape, in file order
    frame = np.zeros(len(rows), int)
    last_video: dict[str, int] = {}
    count: dict[str, int] = {}
    for i in range(len(rows)):
        shape = shapes[i]
        if run_start[i]:
            if videos[i] <= last_video.get(shape, 0):  # the video numbers start again
                count[shape] = count.get(shape, 1) + 1
            count.setdefault(shape, 1)
            last_video[shape] = videos[i]
            frame[i] = 1
        else:
            frame[i] = frame[i - 1] + 1
        garment_number[i] = count[shape]
    numbers = _garment_numbers(fold, count)
    ids = [f"{s}_{numbers[s][g - 1]}" for s, g in zip(shapes, garment_number, strict=True)]
    return pd.DataFrame(
        {
            "sequence": [
                f"{garment}_video_{v:02d}" for garment, v in zip(ids, videos, strict=True)
            ],
            "frame": frame,
            "garment_id": ids,
            "fold": fold,
            "task": "shape",
            "modality": "depth",
            "x": rows.x.to_numpy(float),
            "y": rows.y.to_numpy(float),
            "split": "train",
        }
    )


def _garment_numbers(fold: int, count: dict[str, int]) -> dict[str, list[int]]:
    """Per shape, the garment number of its 1st, 2nd, ... garment in the file: the fold's
    training garments (all of the four but ``fold``) where there are three, else 1, 2, ..."""
    training = [g for g in range(1, GARMENTS_PER_SHAPE + 1) if g != fold]
    return {
        s: training if count[s] == len(training) else list(range(1, count[s] + 1))
        for s in count
        if s in SHAPES
    }
