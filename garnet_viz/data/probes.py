"""How much of a task the frames carry, measured without a network, on held-out garments.

Two probes, trained on a fold's training garments and tested on its test garments, like
GarNet: a linear probe on raw pixels (each depth frame resized to 32x32, PCA to 64
components, logistic regression) and a random forest on 8 silhouette features (height,
width, area, fill, three row widths, top row). If neither beats chance, no network trained
on the same frames will; the simulator is tuned by these figures, not by the network's.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pandas as pd
from sklearn.decomposition import PCA
from sklearn.ensemble import RandomForestClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from garnet_viz.data.folds import Fold
from garnet_viz.data.frames import load_frames_parallel, network_frame
from garnet_viz.data.index import DatabaseIndex

# The "hanging" frames of the maps, 16-35 (1.5-3.4 s; frame N is at (N-1)/10 s): the
# simulated gripper holds the garment at 1 m over all of them since simulator version 7
# (until version 6 it reached 1 m at frame 21, and 16-20 were the end of its lift).
HANGING = (16, 35)
PIXEL_SIZE = 32
PROBES = ("pixels", "silhouette")


@dataclass
class ProbeFrames:
    """Every depth frame of a database, small, with its garment and frame number."""

    images: np.ndarray  # (N, 32, 32) float32 in 0..1
    silhouettes: np.ndarray  # (N, 8)
    garment_id: np.ndarray
    frame: np.ndarray


def silhouette_features(image: np.ndarray) -> np.ndarray:
    """Height, width, area, fill of the bounding box, widths at 25/50/75% of the height
    and the top row, in pixels of the stored frame (zeros for an empty frame)."""
    ys, xs = np.nonzero(image)
    if len(ys) == 0:
        return np.zeros(8)
    top, bottom, left, right = ys.min(), ys.max(), xs.min(), xs.max()
    height, width = bottom - top + 1, right - left + 1
    rows = [top + round(q * (height - 1)) for q in (0.25, 0.5, 0.75)]
    widths = [np.count_nonzero(image[r]) for r in rows]
    return np.array([height, width, len(ys), len(ys) / (height * width), *widths, top], float)


def probe_frames(index: DatabaseIndex, modality: str = "depth", window: float = 0.0) -> ProbeFrames:
    """Load every frame of ``modality`` once: 32x32 pixels and silhouette features.

    ``window`` gives the pixel probe the garment's window a ``cpu`` network sees
    (:func:`garnet_viz.data.frames.garment_window`) instead of the whole frame; the
    silhouette features are always read off the whole stored frame.
    """
    frames = index.frames[index.frames.modality == modality].sort_values(["sequence", "frame"])
    size = (int(index.sequences.width.iloc[0]), int(index.sequences.height.iloc[0]))
    stored = load_frames_parallel(list(frames.path), size)
    small = np.stack([network_frame(f, PIXEL_SIZE, window) for f in stored])
    return ProbeFrames(
        small.astype(np.float32) / 255,
        np.stack([silhouette_features(f) for f in stored]),
        frames.garment_id.to_numpy(),
        frames.frame.to_numpy(),
    )


def _model(probe: str, seed: int):
    if probe == "pixels":
        return make_pipeline(
            StandardScaler(),
            PCA(64, random_state=seed),
            LogisticRegression(max_iter=2000, C=0.1),
        )
    return RandomForestClassifier(300, min_samples_leaf=5, random_state=seed, n_jobs=-1)


def held_out_right(
    data: ProbeFrames, labels: np.ndarray, fold: Fold, probe: str, seed: int = 0
) -> tuple[np.ndarray, np.ndarray]:
    """Train one probe on the fold's training garments; for each held-out frame, whether it
    was right, and its frame number."""
    features = data.images.reshape(len(data.images), -1) if probe == "pixels" else data.silhouettes
    train = np.isin(data.garment_id, fold.train)
    test = np.isin(data.garment_id, fold.test)
    model = _model(probe, seed).fit(features[train], labels[train])
    return model.predict(features[test]) == labels[test], data.frame[test]


def held_out_frames(
    data: ProbeFrames, labels: np.ndarray, folds: Sequence[Fold], probes=PROBES
) -> pd.DataFrame:
    """Each probe trained once per fold: one row per held-out frame (probe, fold, frame,
    right), the table that :func:`fold_accuracies` and :func:`accuracy_by_frame` read."""
    parts = []
    for probe in probes:
        for fold in folds:
            right, frame = held_out_right(data, labels, fold, probe)
            row = {"probe": probe, "fold": str(fold.number), "frame": frame, "right": right}
            parts.append(pd.DataFrame(row))
    return pd.concat(parts, ignore_index=True)


def chance_accuracy(data: ProbeFrames, labels: np.ndarray, folds: Sequence[Fold]) -> float:
    """The accuracy of a uniform guess: 1 over the number of classes the folds' held-out
    garments have (a database of two shapes has chance 1/2, not 1/5)."""
    test = np.isin(data.garment_id, [g for fold in folds for g in fold.test])
    return 1 / max(len(np.unique(labels[test])), 1)


def fold_accuracies(held_out: pd.DataFrame) -> pd.DataFrame:
    """One row per probe and fold, and a mean row per probe; accuracies in 0..1, of all
    held-out frames and of the hanging ones."""
    keys = ["probe", "fold"]
    hanging = held_out.frame.between(*HANGING)
    table = pd.DataFrame(
        {
            "all_frames": held_out.groupby(keys, sort=False).right.mean(),
            "hanging_frames": held_out[hanging].groupby(keys, sort=False).right.mean(),
        }
    ).reset_index()
    means = table.groupby("probe", sort=False)[["all_frames", "hanging_frames"]].mean()
    means = means.reset_index().assign(fold="mean")
    return pd.concat([table, means], ignore_index=True).set_index(keys).round(3)


def accuracy_by_frame(held_out: pd.DataFrame) -> pd.DataFrame:
    """Share of held-out frames right at each frame number, the folds pooled: where in a
    capture (on the table, lifting, hanging, falling) the frames carry the task."""
    table = held_out.groupby(["frame", "probe"]).right.mean().unstack()
    return table[held_out.probe.unique()].rename_axis(columns=None).round(3)


def run_probes(
    data: ProbeFrames, labels: np.ndarray, folds: Sequence[Fold], probes=PROBES
) -> pd.DataFrame:
    """Both probes on every fold, summarised by fold (:func:`fold_accuracies`)."""
    return fold_accuracies(held_out_frames(data, labels, folds, probes))
