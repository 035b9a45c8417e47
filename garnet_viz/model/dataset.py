"""The frames a fold trains, validates and tests on, loaded once at the network's size.

Validation holds out whole videos of the training garments (the last video of each), never
frames of one video on both sides as the original's random 20% split did; or, for choosing
a recipe, whole training garments (one per class, ``validation="garments"``), so that it
measures how a network carries to a garment it has not seen. Frames are kept as uint8 at
the input size: 9,000 frames are 37 MB at 64x64 and 590 MB at 256x256.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from garnet_viz.data.folds import Fold, validation_fold
from garnet_viz.data.frames import load_frames_parallel
from garnet_viz.data.index import DatabaseIndex
from garnet_viz.data.labels import LabelSet
from garnet_viz.data.problems import DatabaseError
from garnet_viz.errors import UsageError
from garnet_viz.model.configs import VALIDATIONS


@dataclass
class SplitFrames:
    """Frames (N, H, W) uint8, their class labels, and one row per frame."""

    frames: np.ndarray
    labels: np.ndarray
    table: pd.DataFrame


def frame_table(index: DatabaseIndex, sequences, modality: str) -> pd.DataFrame:
    """One row per frame of these sequences (sequence, frame, garment_id, path), in order."""
    rows = index.frames[(index.frames.modality == modality) & index.frames.sequence.isin(sequences)]
    if rows.empty:
        raise DatabaseError(f"no {modality} frames for the requested sequences in {index.root}")
    return rows.sort_values(["sequence", "frame"])[["sequence", "frame", "garment_id", "path"]]


def split_sequences(
    index: DatabaseIndex, fold: Fold, validation: str = "videos", label_of=None
) -> dict[str, list[str]]:
    """Train, validation and test sequence keys. Validation is the last video of each
    training garment (``"videos"``), or every video of the garments
    ``validation_fold(fold, label_of)`` holds out (``"garments"``)."""
    seqs = index.sequences
    if validation == "garments":
        inner = validation_fold(fold, label_of)
        return {
            "train": list(seqs.index[seqs.garment_id.isin(inner.train)]),
            "val": list(seqs.index[seqs.garment_id.isin(inner.test)]),
            "test": list(seqs.index[seqs.garment_id.isin(fold.test)]),
        }
    if validation != "videos":
        raise UsageError(f"validation {validation!r}: expected one of {VALIDATIONS}")
    train = seqs[seqs.garment_id.isin(fold.train)]
    last_video = train.groupby("garment_id").video.transform("max")
    is_val = (train.video == last_video) & (
        train.groupby("garment_id").video.transform("count") > 1
    )
    return {
        "train": list(train.index[~is_val]),
        "val": list(train.index[is_val]),
        "test": list(seqs.index[seqs.garment_id.isin(fold.test)]),
    }


def load_split(
    index: DatabaseIndex,
    sequences,
    modality: str,
    size: int,
    task: str,
    *,
    labels: LabelSet,
    window: float = 0.0,
) -> SplitFrames:
    """Frames and labels of these sequences, at ``size`` x ``size``: the whole frame, or
    with ``window`` the garment's window (``garnet_viz.data.frames.garment_window``)."""
    table = frame_table(index, sequences, modality).reset_index(drop=True)
    frames = load_frames_parallel(list(table.path), size, window=window)
    garment_labels = {g: labels.label(task, g) for g in table.garment_id.unique()}
    return SplitFrames(
        frames, table.garment_id.map(garment_labels).to_numpy(np.int64, copy=True), table
    )
