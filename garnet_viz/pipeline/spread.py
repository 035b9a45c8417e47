"""The spread of an evaluation's accuracy over seeds: the networks' training seeds (one
evaluation per seed a checkpoint folder holds) and paper mode's resample seeds (the same
networks, each fold's regions drawn again)."""

from __future__ import annotations

import dataclasses

import pandas as pd

from garnet_viz.analysis.evaluation import evaluate_maps, fold_maps
from garnet_viz.analysis.spread import (
    accuracy_range,
    category_accuracies,
    seed_mean_interval,
    with_seed_summary,
)
from garnet_viz.data.labels import class_names
from garnet_viz.errors import UsageError
from garnet_viz.pipeline.evaluation import Evaluation, label_functions
from garnet_viz.pipeline.models import Networks, load_embeddings, open_networks

SEEDS_FILE = "seeds.csv"
RESAMPLE_FILE = "resample_seeds.csv"


def seed_accuracies(evaluation: Evaluation, networks: Networks) -> pd.DataFrame | None:
    """Per task, modality, fold (and ``all`` folds) and method, the accuracy of each
    training seed in the folder of ``networks`` (the ones ``evaluation`` used) and their
    mean and sd (``seed`` ``mean``, ``sd``), on the folds every seed has networks for, and
    over the folds the mean's garment bootstrap interval (``mean low``, ``mean high``:
    ``seed_mean_interval``); None where the folder holds one seed. The seed
    ``evaluation`` used is not evaluated again."""
    db = evaluation.db
    seeds = networks.seeds
    if len(seeds) < 2:
        return None
    tasks = {m.task for _, m in evaluation.checkpoints}
    results = {}
    for seed in seeds:
        if seed == evaluation.seed:
            results[seed] = evaluation.per_video
            continue
        others = open_networks(db, networks.folder, seed).of_tasks(tasks)
        if not others.checkpoints:
            continue
        embeddings = load_embeddings(db, others)
        maps = fold_maps(embeddings, *label_functions(db), evaluation.rules)
        results[seed] = evaluate_maps(maps, evaluation.rules)
    shared = _shared_folds(results.values())
    results = {seed: _only(per_video, shared) for seed, per_video in results.items()}
    tables = [
        category_accuracies(per_video, class_names).assign(seed=seed)
        for seed, per_video in results.items()
    ]
    summary = with_seed_summary(pd.concat(tables, ignore_index=True))
    return pd.concat([summary, seed_mean_interval(results, class_names)], ignore_index=True)


def _shared_folds(tables) -> set[tuple]:
    """The (task, modality, fold) that every per-video table has."""
    keys = [set(t[["task", "modality", "fold"]].itertuples(index=False, name=None)) for t in tables]
    return set.intersection(*keys)


def _only(per_video: pd.DataFrame, keys: set[tuple]) -> pd.DataFrame:
    rows = per_video[["task", "modality", "fold"]].itertuples(index=False, name=None)
    return per_video[[key in keys for key in rows]]


def check_resample_seeds(rules, count: int) -> None:
    """Refuse a count of resample seeds the rules cannot use (exact mode draws none)."""
    if count < 1:
        raise UsageError(f"--resample-seeds {count}: expected 1 or more")
    if count > 1 and rules.mode != "paper":
        raise UsageError(
            f"--resample-seeds {count}: only paper mode resamples (the level of its regions "
            "comes from 1,000 points drawn from each class's density); exact mode computes "
            "the level and draws nothing: add --mode paper or --authors-code"
        )


def resample_accuracies(evaluation: Evaluation, count: int) -> pd.DataFrame:
    """(task, modality, fold, resample_seed, accuracy): the DP accuracy of each fold (and
    ``all`` folds) with paper mode's regions resampled with seeds 0 to ``count`` - 1; the
    evaluation's own seed is not decided again."""
    check_resample_seeds(evaluation.rules, count)
    tables = []
    for seed in range(count):
        rules = dataclasses.replace(evaluation.rules, resample_seed=seed)
        if rules == evaluation.rules:
            per_video = evaluation.per_video
        else:
            per_video = evaluate_maps(
                fold_maps(evaluation.embeddings, *label_functions(evaluation.db), rules), rules
            )
        dp = category_accuracies(per_video[per_video.method == "DP"], class_names)
        tables.append(dp.drop(columns="method").assign(resample_seed=seed))
    table = pd.concat(tables, ignore_index=True)
    return table[["task", "modality", "fold", "resample_seed", "accuracy"]]


def resample_range(table: pd.DataFrame) -> pd.DataFrame:
    """Per task, modality and fold: the lowest and highest DP accuracy over the seeds."""
    ranged = accuracy_range(table.assign(method="DP"), "resample_seed")
    return ranged.droplevel("method")


def published_resample_accuracies(
    maps, rules, count: int, per_video: pd.DataFrame | None = None
) -> pd.DataFrame:
    """The same table as ``resample_accuracies`` for a database of imported maps: each
    fold's leave-one-video-out class-mean DP accuracy (and the folds' mean, fold ``all``)
    with paper mode's regions resampled with seeds 0 to ``count`` - 1 (the authors' level
    comes from an unseeded resample, so their own code's answer moves with it).
    ``per_video``: the rules' own seed's decisions, when already made."""
    from garnet_viz.pipeline.maps import evaluate_published, lovo_table

    check_resample_seeds(rules, count)
    rows = []
    for seed in range(count):
        seeded = dataclasses.replace(rules, resample_seed=seed)
        if seeded == rules and per_video is not None:
            table = lovo_table(per_video)
        else:
            table = evaluate_published(maps, seeded)[1]
        for fold, accuracy in table["average"].items():
            rows.append(
                {
                    "task": "shape",
                    "modality": "depth",
                    "fold": "all" if fold == "mean" else int(fold),
                    "resample_seed": seed,
                    "accuracy": float(accuracy),
                }
            )
    return pd.DataFrame(rows)
