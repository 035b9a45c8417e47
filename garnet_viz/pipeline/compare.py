"""Two runs on the same test videos: two checkpoint folders, two label versions, or both,
decided video by video and compared pairwise (McNemar's exact test and a paired garment
bootstrap of the difference of accuracy).

Two accuracies on the same 50 videos are not two independent draws: most videos are
decided alike by both runs, and only the videos where they differ say which is better.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import pandas as pd

from garnet_viz.analysis.evaluation import FoldMap, evaluate_maps, fold_maps
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.analysis.statistics import LEVEL, MIN_GARMENTS, paired_comparison
from garnet_viz.data.atomic import write_text_atomic
from garnet_viz.data.label_store import parse_version
from garnet_viz.errors import UsageError
from garnet_viz.pipeline.database import Database, label_store
from garnet_viz.pipeline.evaluation import label_functions
from garnet_viz.pipeline.models import Networks, load_embeddings, open_networks

PAIR_KEYS = ["task", "fold", "sequence"]
PAIR_COLUMNS = [
    *PAIR_KEYS,
    "garment_id",
    "truth",
    "b_truth",
    "a_prediction",
    "b_prediction",
    "a_correct",
    "b_correct",
]


@dataclass(frozen=True)
class Run:
    """What decides the videos: a checkpoint folder, a label version (None: the
    database's current labels) and a training seed of the folder's networks (None: the
    folder's default, ``chosen_seed``)."""

    checkpoints: Path
    labels: str | None = None
    seed: int | None = None

    def describe(self) -> str:
        """The run in a few words, as the summary names it."""
        labels = f"labels v{parse_version(self.labels)}" if self.labels else "current labels"
        seed = "" if self.seed is None else f", seed {self.seed}"
        return f"{self.checkpoints}{seed}, {labels}"


class OpenedRun(NamedTuple):
    """A run's database under its labels, its checkpoints' embeddings, the map of every
    (task, fold, modality) they embed, and its networks."""

    db: Database
    embeddings: pd.DataFrame
    maps: dict[tuple[str, int, str], FoldMap]
    networks: Networks


def open_run(db: Database, run: Run, rules: DecisionRules) -> OpenedRun:
    """The run's networks, embeddings and maps on the open database, under the run's
    labels: its own copy of ``db`` with them (the index and folds shared), so that a
    later change of ``db``'s labels (an annotation edit) leaves the run as it was
    opened. A named label version accepts weight networks trained on other labels, as a
    relabel does: the clusters, not the networks, follow the labels."""
    named = bool(run.labels)
    store = label_store(db.index.root)
    labels = store.read(parse_version(run.labels)).labels if named else db.labels
    db = dataclasses.replace(db, labels=labels)
    networks = open_networks(db, run.checkpoints, run.seed)
    embeddings = load_embeddings(db, networks, check_labels=not named)
    maps = fold_maps(embeddings, *label_functions(db), rules)
    return OpenedRun(db, embeddings, maps, networks)


def decided_videos(db: Database, run: Run, rules: DecisionRules) -> pd.DataFrame:
    """Per-video results (as ``evaluate``'s per_video table) of one run."""
    return evaluate_maps(open_run(db, run, rules).maps, rules)


def paired_videos(
    a: pd.DataFrame, b: pd.DataFrame, *, modality: str = "depth", method: str = "DP"
) -> pd.DataFrame:
    """One row per test video and task decided by both per-video tables (``modality``
    and ``method`` of each): ``PAIR_COLUMNS``, ``truth`` being A's and ``b_truth`` B's
    (they differ where a label version moved the garment). Empty when none is shared."""
    chosen = [t[(t.modality == modality) & (t.method == method)] for t in (a, b)]
    both = chosen[0].merge(chosen[1], on=[*PAIR_KEYS, "garment_id"], suffixes=("_a", "_b"))
    pairs = pd.DataFrame(
        {
            **{k: both[k] for k in [*PAIR_KEYS, "garment_id"]},
            "truth": both.truth_a,
            "b_truth": both.truth_b,
            "a_prediction": both.prediction_a,
            "b_prediction": both.prediction_b,
            "a_correct": both.correct_a.astype(bool),
            "b_correct": both.correct_b.astype(bool),
        },
        columns=PAIR_COLUMNS,
    )
    return pairs.sort_values(PAIR_KEYS, kind="stable").reset_index(drop=True)


def comparison_summary(pairs: pd.DataFrame) -> pd.DataFrame:
    """Per task: videos, each run's right, A only / B only right, the exact McNemar
    p-value, and B's accuracy minus A's (points) with its paired garment bootstrap
    interval (garments drawn within A's classes; nan where a class has too few test
    garments, ``garment_interval_shown``), the test garments and A's class of fewest."""
    rows = {
        task: dataclasses.asdict(paired_comparison(part))
        for task, part in pairs.groupby("task", sort=True)
    }
    return pd.DataFrame.from_dict(rows, orient="index").rename_axis("task")


def format_comparison(summary: pd.DataFrame, a: str, b: str) -> str:
    """The summary as text, naming the two runs."""
    shown = pd.DataFrame(
        {
            "videos": summary.videos,
            "A right": summary.a_right,
            "B right": summary.b_right,
            "A only": summary.a_only,
            "B only": summary.b_only,
            "McNemar p": summary.p_value.map(lambda p: f"{p:.3g}"),
            f"B - A, points ({LEVEL:.0%})": [
                difference_text(d, lo, hi)
                for d, lo, hi in zip(summary.difference, summary.low, summary.high, strict=True)
            ],
        },
        index=summary.index,
    )
    blank = interval_blank_note(summary)
    return (
        f"A: {a}\nB: {b}\n"
        "A only: videos A gets right and B wrong; B only: the reverse; McNemar p: exact, "
        "two-sided; B - A: accuracy over the videos, with a paired bootstrap of the test "
        f"garments within each class{'; ' + blank if blank else ''}\n"
        f"{shown.to_string()}"
    )


def difference_text(difference: float, low: float, high: float) -> str:
    """B - A as the summary prints it: ``+2.0 (-1.5 to +6.0)``, or ``+2.0`` alone where the
    interval is blank."""
    if pd.isna(low) or pd.isna(high):
        return f"{difference:+.1f}"
    return f"{difference:+.1f} ({low:+.1f} to {high:+.1f})"


def interval_blank_note(summary: pd.DataFrame) -> str:
    """Why a task's paired interval in ``summary`` is blank, or "" where none is: a class
    of fewer than ``MIN_GARMENTS`` test garments (naming it, per task), or garments whose
    gains agree while their videos' do not."""
    blank = summary[summary.low.isna()]
    if blank.empty:
        return ""
    few = blank[blank.fewest_garments < MIN_GARMENTS]
    named = [f"{t}: {r.fewest_class} {r.fewest_garments}" for t, r in few.iterrows()]
    parts = []
    if named:
        parts.append(
            f"a class of fewer than {MIN_GARMENTS} test garments ({', '.join(named)}): so few "
            "cannot show the spread from garment to garment, which McNemar's p, every video "
            "one draw, leaves out"
        )
    if len(few) < len(blank):
        parts.append("garments whose gains agree while their videos' do not")
    return f"no interval for {' or '.join(parts)}"


def write_pairs(pairs: pd.DataFrame, out: str | Path) -> Path:
    """``out/compare.csv``: one row per test video and task."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "compare.csv"
    write_text_atomic(path, pairs.to_csv(index=False))
    return path


def compare_runs(
    db: Database,
    a: Run,
    b: Run,
    rules: DecisionRules = DecisionRules(),
    *,
    modality: str = "depth",
    method: str = "DP",
) -> pd.DataFrame:
    """The paired rows of two runs on the open database (ValueError when they decide no
    test video in common)."""
    pairs = paired_videos(
        decided_videos(db, a, rules),
        decided_videos(db, b, rules),
        modality=modality,
        method=method,
    )
    if pairs.empty:
        raise UsageError(
            f"no {modality} test video is decided by both {a.describe()} and {b.describe()}"
        )
    return pairs
