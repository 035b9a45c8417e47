"""How far an accuracy can be trusted: Wilson intervals over videos, a bootstrap over test
garments, and the paired comparison of two runs on the same videos.

A fold tests 50 videos of 5 garments, and the videos of one garment are not independent
draws: the unit that generalises is the garment. The Wilson interval treats every video as
its own draw (the spread of the share of videos right, given the garments tested); the
garment bootstrap resamples the test garments within each class, a garment's videos moving
together, so that the spread from garment to garment is in it. Where a class has too few
test garments for that spread to show, no garment interval is given
(``garment_interval_shown``: the one rule every table, ``seeds.csv`` and ``compare``
follow). Pure numpy and scipy.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy.stats import binomtest

from garnet_viz.data.problems import LabelError

LEVEL = 0.95  # the confidence level of every interval the tables report
RESAMPLES = 2000  # bootstrap resamples
SEED = 0  # the bootstrap's seed: the same results give the same intervals
# The fewest test garments (over the folds) a class may have for a garment interval that
# draws on it to be shown (method.md, "How far an accuracy can be trusted").
# Each shape of GarNet's database has 4 test garments over its 4 folds (one per fold): the
# fewest whose bootstrap is shown, so that 1-3 garments, whose resamples take at most 7
# distinct values, never pass for an interval.
MIN_GARMENTS = 4


def garment_interval_shown(
    garments: Iterable[int], *, low: float, high: float, unanimous: bool
) -> bool:
    """Whether a garment bootstrap interval ``low``-``high`` is shown: every class it draws
    garments from has at least ``MIN_GARMENTS`` test garments (``garments``: each such
    class's count), and it has a width as the tables print it (0.1 point) unless
    ``unanimous``, every video of each class's garments scoring alike.

    Each resample's class accuracy is an average of some of the class's k garments'
    accuracies, so the interval never reaches past the lowest and highest of them: with
    k = 2 garments that agree it has zero width while the class's true spread may be
    wide. Garments that agree on a share short of all or none (five at 70% each) are a
    coincidence of ten videos apiece, not a certainty either.
    """
    counts = list(garments)
    if not counts or min(counts) < MIN_GARMENTS or np.isnan(low) or np.isnan(high):
        return False
    return unanimous or f"{low:.1f}" != f"{high:.1f}"


def class_garments(rows: pd.DataFrame, value: str = "correct") -> pd.DataFrame:
    """Per class (``truth``) of per-video ``rows``: ``garments``, its test garments over
    the folds, and ``unanimous``, whether every one of its videos has the same ``value``
    (all right, or all wrong)."""
    grouped = rows.groupby("truth")
    return pd.DataFrame(
        {"garments": grouped.garment_id.nunique(), "unanimous": grouped[value].nunique() <= 1}
    )


def shown_interval(low: float, high: float, classes: pd.DataFrame) -> tuple[float, float]:
    """``low``, ``high`` of a garment bootstrap drawing on ``classes`` (rows of
    ``class_garments``), or nan, nan where ``garment_interval_shown`` says no."""
    shown = garment_interval_shown(
        classes.garments, low=low, high=high, unanimous=bool(classes.unanimous.all())
    )
    return (float(low), float(high)) if shown else (float("nan"), float("nan"))


def too_few_garments(garments: Mapping[str, int]) -> dict[str, int]:
    """The classes of ``garments`` (class -> test garments) with fewer than
    ``MIN_GARMENTS``: those no garment interval can draw on."""
    return {c: int(n) for c, n in garments.items() if n < MIN_GARMENTS}


def interval_settings() -> dict:
    """How the tables' intervals are made, for the results' metadata."""
    return {
        "level": LEVEL,
        "one_fold": "Wilson over the fold's test videos",
        "several_folds": "garment bootstrap (percentile), test garments resampled within "
        "each class; 'videos' columns: Wilson over the test videos",
        "bootstrap_resamples": RESAMPLES,
        "bootstrap_seed": SEED,
        "bootstrap_min_garments": MIN_GARMENTS,  # of each class drawn on, else no interval
    }


def wilson(successes: int, n: int, level: float = LEVEL) -> tuple[float, float]:
    """The Wilson score interval (percent) of ``successes`` right out of ``n``; nan, nan
    for no trials."""
    if n == 0:
        return float("nan"), float("nan")
    ci = binomtest(int(successes), int(n)).proportion_ci(confidence_level=level, method="wilson")
    return 100 * float(ci.low), 100 * float(ci.high)


def mcnemar_exact(a_only: int, b_only: int) -> float:
    """The exact (binomial) McNemar two-sided p-value of ``a_only`` videos right only in
    run A against ``b_only`` right only in run B; 1 when no video differs."""
    if a_only + b_only == 0:
        return 1.0
    return float(binomtest(min(a_only, b_only), a_only + b_only, 0.5).pvalue)


@dataclass(frozen=True)
class GarmentCounts:
    """Per test garment (rows) and fold (columns): videos right and videos, with each
    garment's class: the units a garment bootstrap draws."""

    garments: np.ndarray  # (G,) garment ids
    classes: np.ndarray  # (G,) class name of each garment
    folds: np.ndarray  # (F,) fold numbers
    right: np.ndarray  # (G, F) videos right
    videos: np.ndarray  # (G, F) videos

    @classmethod
    def of(cls, per_video: pd.DataFrame) -> GarmentCounts:
        """From per-video rows of one task, modality and method (``garment_id``,
        ``fold``, ``truth``, ``correct``)."""
        grouped = per_video.groupby(["garment_id", "fold"]).correct
        right = grouped.sum().unstack("fold", fill_value=0)
        videos = grouped.size().unstack("fold", fill_value=0)
        truth = per_video.groupby("garment_id").truth.agg(_one_class)
        return cls(
            right.index.to_numpy(),
            truth.reindex(right.index).to_numpy(),
            right.columns.to_numpy(),
            right.to_numpy(dtype=float),
            videos.reindex_like(right).to_numpy(dtype=float),
        )


def _one_class(truths: pd.Series) -> str:
    """A garment's one class (ValueError naming it if its videos disagree)."""
    if truths.nunique() != 1:
        raise LabelError(f"garment {truths.name} has videos of several classes: {set(truths)}")
    return truths.iloc[0]


def stratified_weights(strata: np.ndarray, resamples: int, rng: np.random.Generator) -> np.ndarray:
    """(resamples, G) how often each of G units is drawn when each stratum's units are
    drawn with replacement, as many as it has: a unit's rows then move together."""
    weights = np.zeros((resamples, len(strata)))
    for stratum in pd.unique(strata):
        members = np.flatnonzero(strata == stratum)
        draws = rng.integers(0, len(members), size=(resamples, len(members)))
        weights[:, members] = (draws[..., None] == np.arange(len(members))).sum(axis=1)
    return weights


def class_accuracies(counts: GarmentCounts, order: list[str], weights: np.ndarray) -> np.ndarray:
    """(R, classes + 1) accuracy (%) of each class in ``order`` and their mean, for R
    weightings of the garments, computed as the tables do: per fold the share of a class's
    test videos right, averaged over the folds that test that class."""
    onehot = (counts.classes[:, None] == np.asarray(order)[None, :]).astype(float)  # (G, C)
    right = np.einsum("rg,gf,gc->rfc", weights, counts.right, onehot)
    videos = np.einsum("rg,gf,gc->rfc", weights, counts.videos, onehot)
    tested = videos > 0
    share = np.divide(right, videos, out=np.zeros_like(right), where=tested)
    per_class = share.sum(axis=1) / tested.sum(axis=1)  # every class keeps its garments
    return 100 * np.column_stack([per_class, per_class.mean(axis=1)])


def garment_bootstrap_draws(
    per_video: pd.DataFrame,
    order: list[str],
    resamples: int = RESAMPLES,
    seed: int = SEED,
) -> np.ndarray:
    """(resamples, classes + 1) the per-class accuracies (%) in ``order`` and their mean,
    each time with every class's test garments drawn again with replacement."""
    counts = GarmentCounts.of(per_video)
    weights = stratified_weights(counts.classes, resamples, np.random.default_rng(seed))
    return class_accuracies(counts, order, weights)


def percentile_interval(draws: np.ndarray, level: float = LEVEL) -> tuple[np.ndarray, np.ndarray]:
    """The central ``level`` percentile interval of each column of ``draws``."""
    tail = 100 * (1 - level) / 2
    low, high = np.percentile(draws, [tail, 100 - tail], axis=0)
    return low, high


def garment_bootstrap(
    per_video: pd.DataFrame,
    order: list[str],
    resamples: int = RESAMPLES,
    seed: int = SEED,
    level: float = LEVEL,
) -> pd.DataFrame:
    """Columns ``low`` and ``high`` (%) of each class in ``order`` and of their mean
    (row ``average``): the percentile interval of the garment bootstrap, where
    ``garment_interval_shown`` allows it (a class row: its own garments; ``average``:
    every class's), else nan. A class of one or two test garments shows little or no
    spread when drawn again, though its spread from garment to garment is unknown, not
    nil."""
    low, high = percentile_interval(
        garment_bootstrap_draws(per_video, order, resamples, seed), level
    )
    found = class_garments(per_video)
    classes = pd.DataFrame(
        {
            "garments": found.garments.reindex(order, fill_value=0),
            "unanimous": found.unanimous.reindex(order, fill_value=False),
        }
    )
    rows = [classes.loc[[c]] for c in order] + [classes]
    bounds = [shown_interval(lo, hi, part) for lo, hi, part in zip(low, high, rows, strict=True)]
    return pd.DataFrame(bounds, index=[*order, "average"], columns=["low", "high"])


def video_wilson(per_video: pd.DataFrame, order: list[str], level: float = LEVEL) -> pd.DataFrame:
    """Columns ``low`` and ``high`` (%): the Wilson interval of each class's test videos
    in ``order`` and (row ``average``) of all of them, every video one draw."""
    rows = {c: per_video[per_video.truth == c].correct for c in order}
    rows["average"] = per_video.correct
    return pd.DataFrame(
        [wilson(int(v.sum()), len(v), level) for v in rows.values()],
        index=list(rows),
        columns=["low", "high"],
    )


@dataclass(frozen=True)
class PairedComparison:
    """Two runs' decisions of the same videos: how many each gets right that the other
    gets wrong, the exact McNemar p-value, and B's accuracy minus A's (percentage points
    of the videos) with its paired garment bootstrap interval."""

    videos: int
    a_right: int
    b_right: int
    a_only: int  # right in A, wrong in B
    b_only: int  # wrong in A, right in B
    p_value: float
    difference: float
    low: float  # nan, with high, where garment_interval_shown says no
    high: float
    garments: int  # the test garments drawn
    fewest_class: str  # the class of fewest test garments
    fewest_garments: int  # its test garments


def paired_comparison(
    pairs: pd.DataFrame,
    resamples: int = RESAMPLES,
    seed: int = SEED,
    level: float = LEVEL,
) -> PairedComparison:
    """The comparison of rows with ``a_correct``, ``b_correct``, ``garment_id`` and
    ``truth`` (the class a garment is drawn within); a garment's videos move together and
    keep their pairing, so the interval holds the garment-to-garment spread; it is nan
    where ``garment_interval_shown`` says no (a class of too few test garments, or a
    width of zero while the videos' gains differ)."""
    a = pairs.a_correct.to_numpy(bool)
    b = pairs.b_correct.to_numpy(bool)
    a_only, b_only = int((a & ~b).sum()), int((~a & b).sum())
    units = pairs.assign(gain=(b.astype(int) - a.astype(int)), one=1)
    garments = units.groupby("garment_id").agg(
        gain=("gain", "sum"), videos=("one", "sum"), truth=("truth", _one_class)
    )
    weights = stratified_weights(garments.truth.to_numpy(), resamples, np.random.default_rng(seed))
    draws = 100 * (weights @ garments.gain.to_numpy()) / (weights @ garments.videos.to_numpy())
    classes = class_garments(units, "gain")
    low, high = shown_interval(*percentile_interval(draws, level), classes)
    return PairedComparison(
        videos=len(pairs),
        a_right=int(a.sum()),
        b_right=int(b.sum()),
        a_only=a_only,
        b_only=b_only,
        p_value=mcnemar_exact(a_only, b_only),
        difference=100 * (b_only - a_only) / len(pairs),
        low=low,
        high=high,
        garments=len(garments),
        fewest_class=str(classes.garments.idxmin()),
        fewest_garments=int(classes.garments.min()),
    )
