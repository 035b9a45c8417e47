"""How much an accuracy moves with what should not matter: the training seed of the
networks, or the seed of paper mode's resample. One accuracy a row, per fold and over the
folds, and the summary of each row group across seeds."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pandas as pd

from garnet_viz.analysis.evaluation import accuracy_table
from garnet_viz.analysis.statistics import garment_bootstrap

KEYS = ["task", "modality", "fold", "method"]
OVER_FOLDS = "all"  # the fold of a row over every fold
# the seed column of the summary rows: with_seed_summary's and seed_mean_interval's
SUMMARY_SEEDS = ("mean", "sd", "mean low", "mean high")


def category_accuracies(
    per_video: pd.DataFrame, classes_of: Callable[[str], tuple[str, ...]]
) -> pd.DataFrame:
    """(task, modality, fold, method, accuracy): the average category accuracy (%) of each
    fold, and over the folds (fold ``all``), as the accuracy tables' ``average`` row."""
    rows = []
    for task, part in per_video.groupby("task"):
        classes = classes_of(task)
        folds = [(int(k), group) for k, group in part.groupby("fold")]
        for fold, group in [*folds, (OVER_FOLDS, part)]:
            average = accuracy_table(group, task, classes).loc["average"]
            for column, value in average.items():
                modality, method = column.split(" ")
                rows.append(
                    {
                        "task": task,
                        "modality": modality,
                        "fold": fold,
                        "method": method,
                        "accuracy": float(value),
                    }  # fmt: skip
                )
    return pd.DataFrame(rows, columns=[*KEYS, "accuracy"])


def with_seed_summary(table: pd.DataFrame, seed: str = "seed") -> pd.DataFrame:
    """``table`` (KEYS, ``seed``, accuracy) with two rows more per group of KEYS: ``seed``
    ``mean`` and ``sd`` (the sample standard deviation, ddof 1: the seeds are a sample of
    the seeds one might have used; nan for one seed)."""
    summary = []
    for key, group in table.groupby(KEYS, sort=False):
        values = group.accuracy.to_numpy(float)
        sd = float(np.std(values, ddof=1)) if len(values) > 1 else float("nan")
        for name, value in (("mean", float(np.mean(values))), ("sd", sd)):
            summary.append({**dict(zip(KEYS, key, strict=True)), seed: name, "accuracy": value})
    both = pd.concat([table.astype({seed: object}), pd.DataFrame(summary)], ignore_index=True)
    return both[[*KEYS, seed, "accuracy"]].round({"accuracy": 2})


def seed_mean_interval(
    per_video: dict, classes_of: Callable[[str], tuple[str, ...]]
) -> pd.DataFrame:
    """Rows (KEYS, ``seed``, accuracy) for fold ``all``: ``mean low`` and ``mean high``,
    the 95% garment bootstrap of the seeds' mean. Each test video's correctness is
    averaged over the seeds (``per_video``: seed -> per-video table, the same videos
    each), and the test garments are drawn again within each class with their videos, so
    that the interval holds the garment-to-garment spread that no number of seeds
    removes; it holds the ``mean`` row's accuracy (the mean of the seeds' tables, which
    are rounded to 0.1). Both nan where ``garment_interval_shown`` says no (a class of
    too few test garments, or a width of zero while the videos' means differ)."""
    keys = ["task", "modality", "method", "fold", "sequence", "garment_id", "truth"]
    both = pd.concat(list(per_video.values()), ignore_index=True)
    mean = both.groupby(keys, as_index=False).correct.mean()
    rows = []
    for (task, modality, method), part in mean.groupby(["task", "modality", "method"]):
        order = [c for c in classes_of(task) if (part.truth == c).any()]
        bounds = garment_bootstrap(part, order).loc["average"]
        for name in ("low", "high"):
            rows.append(
                {
                    "task": task,
                    "modality": modality,
                    "fold": OVER_FOLDS,
                    "method": method,
                    "seed": f"mean {name}",
                    "accuracy": round(float(bounds[name]), 2),
                }
            )
    return pd.DataFrame(rows, columns=[*KEYS, "seed", "accuracy"])


def accuracy_range(table: pd.DataFrame, seed: str = "resample_seed") -> pd.DataFrame:
    """Per group of KEYS, the lowest and highest accuracy over the seeds and the seeds
    that gave them."""
    grouped = table.groupby(KEYS, sort=False).accuracy
    low, high = grouped.idxmin(), grouped.idxmax()
    return pd.DataFrame(
        {
            "low": grouped.min(),
            "high": grouped.max(),
            "spread": grouped.max() - grouped.min(),
            f"low {seed}": table.loc[low, seed].to_numpy(),
            f"high {seed}": table.loc[high, seed].to_numpy(),
        }
    ).round(2)
