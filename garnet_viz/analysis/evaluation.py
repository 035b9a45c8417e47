"""Evaluation over folds: per-video decisions, the paper's accuracy tables, confusion
matrices, early-stop statistics and the bandwidth (region mass) ablation.

Works on the embeddings table alone (sequence, frame, garment_id, fold, task, modality, x,
y, split) and a map from garment to class index, so relabelling needs no network.
"""

from __future__ import annotations

import dataclasses
import functools
from collections.abc import Callable, Iterable
from dataclasses import dataclass

import numpy as np
import pandas as pd

from garnet_viz.analysis.decisions import UNKNOWN, decide_videos
from garnet_viz.analysis.regions import ConfidenceRegions, confidence_regions
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.errors import UnknownName

METHODS = {"DP": True, "GSP": False}  # method name -> running mean
GarmentLabel = Callable[[str], int]


def map_axis_ratio(points: np.ndarray) -> float:
    """The spread of a map's points along its narrower principal axis over the wider one
    (standard deviations): near 0 a thin streak with the classes in a row, 1 round. Nan
    for fewer than three points."""
    if len(points) < 3:
        return float("nan")
    narrow, wide = np.sqrt(np.clip(np.linalg.eigvalsh(np.cov(np.asarray(points).T)), 0, None))
    return float(narrow / wide) if wide > 0 else float("nan")


@dataclass(frozen=True)
class TestVideo:
    """One test video of a fold: its garment, its points (T, 2) in frame order, its class."""

    sequence: str
    garment_id: str
    points: np.ndarray
    label: int


@dataclass
class FoldMap:
    """One task's similarity map on one fold: training points, regions, test frames."""

    task: str
    fold: int
    modality: str
    regions: ConfidenceRegions
    train: pd.DataFrame  # training frames with their class index in "label"
    test: pd.DataFrame  # test frames in (sequence, frame) order, with "label"

    @property
    def classes(self) -> tuple[str, ...]:
        return self.regions.classes

    @functools.cached_property
    def test_videos(self) -> list[TestVideo]:
        """Every test video in sequence order with its points in frame order, split out of
        the table once (a pandas selection per video was most of a relabel's time)."""
        test = self.test.sort_values(["sequence", "frame"], kind="stable")
        names = test.sequence.to_numpy()
        points = test[["x", "y"]].to_numpy()
        labels, garments = test.label.to_numpy(), test.garment_id.to_numpy()
        starts = np.flatnonzero(np.r_[True, names[1:] != names[:-1]]) if len(names) else []
        ends = np.r_[starts[1:], len(names)] if len(names) else []
        return [
            TestVideo(names[a], garments[a], points[a:b], int(labels[a]))
            for a, b in zip(starts, ends, strict=True)
        ]

    @functools.cached_property
    def _test_sequences(self) -> dict[str, tuple[np.ndarray, int]]:
        """Each test sequence's points in frame order and its class, by name."""
        return {v.sequence: (v.points, v.label) for v in self.test_videos}

    def tests(self, sequence: str) -> bool:
        """Whether ``sequence`` is one of this fold's test videos."""
        return sequence in self._test_sequences

    def _test_sequence(self, sequence: str) -> tuple[np.ndarray, int]:
        try:
            return self._test_sequences[sequence]
        except KeyError:
            raise UnknownName(f"{sequence} is not a test sequence of fold {self.fold}") from None

    def test_points(self, sequence: str) -> np.ndarray:
        """The points (T, 2) of one test sequence, in frame order."""
        return self._test_sequence(sequence)[0].copy()

    def test_label(self, sequence: str) -> int:
        """The class index of one test sequence's garment."""
        return self._test_sequence(sequence)[1]


def _labels(garments: pd.Series, label_of: GarmentLabel) -> np.ndarray:
    codes, names = pd.factorize(garments)
    return np.array([label_of(g) for g in names], dtype=np.int64)[codes]


def _map_regions(train: pd.DataFrame, classes, rules: DecisionRules, fold: int, keep=None):
    return confidence_regions(
        train[["x", "y"]].to_numpy(),
        train.label.to_numpy(),
        classes,
        rules.mode,
        rules.mass,
        seed=rules.resample_seed,
        grid=rules.grid,
        fold=fold,
        keep=keep,
    )


def fold_map(
    fold_points: pd.DataFrame,
    classes: tuple[str, ...],
    label_of: GarmentLabel,
    rules: DecisionRules,
) -> FoldMap:
    """Regions from the training rows of one (task, fold, modality) slice of embeddings."""
    labelled = fold_points.assign(label=_labels(fold_points.garment_id, label_of))
    train = labelled[labelled.split == "train"]
    test = labelled[labelled.split == "test"].sort_values(["sequence", "frame"])
    first = fold_points.iloc[0]
    regions = _map_regions(train, classes, rules, int(first.fold))
    return FoldMap(first.task, int(first.fold), first.modality, regions, train, test)


def relabel_fold_map(fold: FoldMap, label_of: GarmentLabel, rules: DecisionRules) -> FoldMap:
    """The same map's frames under other labels, with their regions, made with the
    map's own ``rules``: what a relabel changes, without selecting the fold's rows out of
    the embeddings again, and redrawing only the regions of classes whose members moved."""
    train = fold.train.assign(label=_labels(fold.train.garment_id, label_of))
    test = fold.test.assign(label=_labels(fold.test.garment_id, label_of))
    old, new = fold.train.label.to_numpy(), train.label.to_numpy()
    moved = set(old[old != new]) | set(new[old != new])
    keep = {k: r for k, r in enumerate(fold.regions.regions) if k not in moved}
    regions = _map_regions(train, fold.classes, rules, fold.fold, keep)
    return FoldMap(fold.task, fold.fold, fold.modality, regions, train, test)


def fold_maps(
    embeddings: pd.DataFrame,
    classes_of: Callable[[str], tuple[str, ...]],
    label_of: Callable[[str], GarmentLabel],
    rules: DecisionRules = DecisionRules(),
) -> dict[tuple[str, int, str], FoldMap]:
    """The map of every (task, fold, modality) in an embeddings table."""
    return {
        key: fold_map(part, classes_of(key[0]), label_of(key[0]), rules)
        for key, part in embeddings.groupby(["task", "fold", "modality"])
    }


def decide_test_videos(fold: FoldMap, rules: DecisionRules) -> pd.DataFrame:
    """One row per test video and method: truth, prediction, stop frame, shares at stop."""
    classes, videos = fold.classes, fold.test_videos
    by_method = {
        method: decide_videos(fold.regions, [v.points for v in videos], rules, running_mean=mean)
        for method, mean in METHODS.items()
    }
    rows = []
    for i, video in enumerate(videos):
        for method, decided in by_method.items():
            d = decided[i]
            at = (d.stop_frame or len(video.points)) - 1
            rows.append(
                {
                    "sequence": video.sequence,
                    "garment_id": video.garment_id,
                    "method": method,
                    "truth": classes[video.label],
                    "prediction": classes[d.prediction] if d.prediction != UNKNOWN else "unknown",
                    "correct": d.prediction == video.label,
                    "stop_frame": d.stop_frame,
                    "n_frames": len(video.points),
                    **{f"share_{c}": float(d.shares[at, k]) for k, c in enumerate(classes)},
                }
            )
    return pd.DataFrame(rows)


@dataclass
class FoldDecisions:
    """Every test video of one fold decided by its decision points, cut to the shortest
    video's length so they line up frame by frame (the folds view's curves)."""

    truths: np.ndarray  # (V,) class index, the videos in sequence-name order
    decision_points: np.ndarray  # (T, V, 2)
    votes: np.ndarray  # (T, V)

    def correct_share(self, k: int) -> np.ndarray:
        """(T,) share of class ``k``'s test videos whose decision point votes ``k``."""
        return (self.votes[:, self.truths == k] == k).mean(axis=1)


def decide_fold(fold: FoldMap, rules: DecisionRules) -> FoldDecisions:
    """The decision points and votes of every test video of a fold."""
    videos = fold.test_videos
    n = min(len(v.points) for v in videos)
    decided = decide_videos(fold.regions, [v.points[:n] for v in videos], rules)
    return FoldDecisions(
        np.array([v.label for v in videos]),
        np.stack([d.points for d in decided], axis=1),
        np.stack([d.votes for d in decided], axis=1),
    )


def clipping_warnings(maps: dict[tuple[str, int, str], FoldMap]) -> list[str]:
    """One line per class whose training points reach past a fixed contour grid (the
    authors' grid), since that clips its region and so changes its votes."""
    return [
        f"{m.task} fold {m.fold} ({m.modality}): {count} training point(s) of {name!r} lie "
        "outside the authors' contour grid; its region is clipped there"
        for m in maps.values()
        for name, count in m.regions.clipped().items()
    ]


def evaluate_maps(maps: dict[tuple[str, int, str], FoldMap], rules: DecisionRules) -> pd.DataFrame:
    """Per-video results of every fold map."""
    results = [
        decide_test_videos(m, rules).assign(task=m.task, fold=m.fold, modality=m.modality)
        for m in maps.values()
    ]
    table = pd.concat(results, ignore_index=True)
    first = ["task", "modality", "fold", "method"]
    return table[first + [c for c in table.columns if c not in first]]


def evaluate(
    embeddings: pd.DataFrame,
    classes_of: Callable[[str], tuple[str, ...]],
    label_of: Callable[[str], GarmentLabel],
    rules: DecisionRules = DecisionRules(),
) -> pd.DataFrame:
    """Per-video results of every (task, fold, modality) in the embeddings table."""
    return evaluate_maps(fold_maps(embeddings, classes_of, label_of, rules), rules)


def accuracy_table(per_video: pd.DataFrame, task: str, classes: tuple[str, ...]) -> pd.DataFrame:
    """Per-category accuracy (%) averaged over folds, with the category average, laid out
    like the paper's Tables I and II: one column per modality and method."""
    part = per_video[per_video.task == task]
    by_fold = part.groupby(["modality", "method", "fold", "truth"]).correct.mean()
    mean = by_fold.groupby(["modality", "method", "truth"]).mean().unstack(["modality", "method"])
    mean = mean.reindex([c for c in classes if c in mean.index]) * 100
    mean.loc["average"] = mean.mean()
    mean.columns = [f"{m} {k}" for m, k in mean.columns]
    return mean.round(1)


def confusion(
    per_video: pd.DataFrame, task: str, modality: str, method: str, classes: tuple[str, ...]
) -> pd.DataFrame:
    """Counts of truth (rows) against prediction (columns, with unknown), over all folds."""
    part = per_video[
        (per_video.task == task) & (per_video.modality == modality) & (per_video.method == method)
    ]
    table = pd.crosstab(part.truth, part.prediction)
    return table.reindex(index=list(classes), columns=[*classes, "unknown"], fill_value=0)


def stop_statistics(per_video: pd.DataFrame) -> pd.DataFrame:
    """Mean early-stop frame (of the videos that stopped) and the share stopped early."""
    grouped = per_video.groupby(["task", "modality", "method"])
    return pd.DataFrame(
        {
            "mean_stop_frame": grouped.stop_frame.mean().round(1),
            "stopped_before_last_frame": grouped.apply(
                lambda g: float((g.stop_frame.notna() & (g.stop_frame < g.n_frames)).mean())
            ).round(3),
            "videos": grouped.size(),
        }
    )


def mass_ablation(
    embeddings: pd.DataFrame,
    classes_of,
    label_of,
    masses: Iterable[float],
    rules: DecisionRules = DecisionRules(),
) -> pd.DataFrame:
    """Average category accuracy (%) of each task, modality and method at each region mass."""
    rows = []
    for mass in masses:
        per_video = evaluate(
            embeddings,
            classes_of,
            label_of,
            dataclasses.replace(rules, mass=mass),
        )
        for task in per_video.task.unique():
            average = accuracy_table(per_video, task, classes_of(task)).loc["average"]
            rows += [
                {"mass": mass, "task": task, "column": c, "accuracy": v} for c, v in average.items()
            ]
    return pd.DataFrame(rows)
