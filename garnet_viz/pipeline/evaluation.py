"""Evaluating a database's networks: per-video results, the training table, the maps a
view shows, and what the results were computed from."""

from __future__ import annotations

import hashlib
import json
import sys
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from garnet_viz.analysis.evaluation import (
    FoldMap,
    clipping_warnings,
    evaluate_maps,
    fold_map,
    fold_maps,
    map_axis_ratio,
)
from garnet_viz.analysis.label_quality import shape_only_triplet_accuracy
from garnet_viz.analysis.report import ABLATION_MASSES, evaluation_report
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.analysis.statistics import interval_settings
from garnet_viz.data.atomic import write_text_atomic
from garnet_viz.data.labels import class_names
from garnet_viz.data.synth.database import is_simulated, simulator_mismatch
from garnet_viz.data.tasks import versioned_task
from garnet_viz.errors import MissingFile
from garnet_viz.model.checkpoint_meta import CheckpointMeta
from garnet_viz.model.checkpoints import FILE_DIGESTS, file_digest
from garnet_viz.model.configs import PRECISIONS
from garnet_viz.model.provenance import library_versions, machine
from garnet_viz.model.triplets import triplet_accuracy
from garnet_viz.pipeline.database import Database
from garnet_viz.pipeline.models import Networks, load_embeddings


def label_functions(db: Database):
    """(classes_of(task), label_of(task)(garment_id)) for the database's current labels."""

    def label_of(task: str):
        return lambda garment: db.labels.label(task, garment)

    return class_names, label_of


@dataclass
class Evaluation:
    """Everything one evaluation computed, and from what."""

    db: Database
    embeddings: pd.DataFrame
    per_video: pd.DataFrame
    rules: DecisionRules
    warnings: list[str]
    maps: dict[tuple[str, int, str], FoldMap]  # (task, fold, modality): regions made once
    checkpoints: list[tuple[Path, CheckpointMeta]]  # (path, metadata) of the networks, read once

    @property
    def seed(self) -> int | None:
        """The training seed of the networks evaluated (one seed an evaluation)."""
        return self.checkpoints[0][1].seed if self.checkpoints else None

    def only_folds(self, folds: Sequence[int]) -> Evaluation:
        """The same evaluation restricted to some folds."""
        keep = self.embeddings.fold.isin(folds)
        return Evaluation(
            self.db,
            self.embeddings[keep],
            self.per_video[self.per_video.fold.isin(folds)],
            self.rules,
            self.warnings,
            {key: m for key, m in self.maps.items() if key[1] in folds},
            [(p, m) for p, m in self.checkpoints if m.fold in folds],
        )

    def tables(self, *, ablation: bool = True) -> dict[str, pd.DataFrame]:
        """The report's tables, with each network's training figures; ``ablation=False``
        leaves out the region-mass ablation (seven more evaluations)."""
        masses = ABLATION_MASSES if ablation else ()
        tables = evaluation_report(
            self.per_video, self.embeddings, *label_functions(self.db), self.rules, masses=masses
        )
        tables["training"] = training_table(self.db, self.checkpoints, self.embeddings)
        return tables

    def meta(self) -> dict:
        """What the results were computed from: data, labels, rules, warnings, and what
        computed them: the machine, its kernel level, the library versions, the networks'
        files. The kernel level is remembered beside the networks' embeddings cache, so
        that an evaluation on cached points does not import torch to say it."""
        db = self.db
        folder = self.checkpoints[0][0].parent / "embeddings" if self.checkpoints else None
        return {
            "root": str(db.index.root),
            "simulated": is_simulated(db.index.root),
            "simulator_mismatch": simulator_mismatch(db.index.root),
            "database_fingerprint": db.index.fingerprint,
            "labels": db.labels.source,
            "label_fingerprint": db.labels.fingerprint,
            **self.rules.as_dict(),
            "seed": self.seed,
            "warnings": self.warnings,
            "intervals": interval_settings(),
            "machine": machine(folder / KERNEL_MEMO if folder else None),
            "versions": library_versions(),
            "database_digest": db.index.digest,
            "checkpoints": checkpoint_records(self.checkpoints),
        }


def checkpoint_records(checkpoints: Sequence[tuple[Path, CheckpointMeta]]) -> list[dict]:
    """Per network used: its file, the SHA-256 of its bytes (remembered beside its
    embeddings cache) and the CPU kernel level that trained it."""
    return [
        {
            "path": str(path),
            "sha256": file_digest(path, path.parent / "embeddings" / FILE_DIGESTS),
            "kernels": meta.kernels,
        }
        for path, meta in checkpoints
    ]


def run_evaluation(
    db: Database,
    networks: Networks,
    rules: DecisionRules = DecisionRules(),
    *,
    tasks: Sequence[str] | None = None,
) -> Evaluation:
    """Per-video results of the open database's ``networks`` (one training seed's; of
    ``tasks``, default all); a region clipped by the authors' fixed grid is reported on
    stderr and kept in the results' meta."""
    chosen = networks.of_tasks(tasks)
    embeddings = load_embeddings(db, chosen)
    maps = fold_maps(embeddings, *label_functions(db), rules)
    warnings = clipping_warnings(maps)
    for line in warnings:
        print(f"warning: {line}", file=sys.stderr)
    per_video = evaluate_maps(maps, rules)
    return Evaluation(db, embeddings, per_video, rules, warnings, maps, list(chosen.checkpoints))


def map_source(meta: CheckpointMeta) -> str:
    """Where a checkpoint's map comes from, in a few words: its own network, another
    task's map shared as it is, or heads placed on that map (so that no view shows a
    shared map as if a network had learnt it)."""
    source = Path(meta.backbone_from or "").name.split("_fold")[0]
    if meta.share_map:
        return f"the {source} map"
    if meta.point_heads:
        return f"{meta.point_heads} head(s) on the {source} map"
    if meta.imported_from:
        return f"the authors' network ({Path(meta.imported_from['file']).name})"
    return "its own network"


def map_notes(checkpoints: Sequence[tuple[Path, CheckpointMeta]]) -> dict[str, str]:
    """Per task whose maps are not its own networks' (a shared map, a point reader), a
    sentence for its views saying what its map is."""
    notes = {}
    for _, meta in checkpoints:
        task, source, config = meta.task, map_source(meta), meta.config
        if meta.share_map:
            notes[task] = (
                f"The {task} map of each fold is {source} of that fold ({config} config): no "
                f"{task} network was trained; the {task} classes' regions are drawn on it."
            )
        elif meta.point_heads:
            notes[task] = (
                f"The {task} map of each fold is placed by {source} of that fold ({config} config)."
            )
    return notes


TRIPLET_MEMO = "triplet_accuracies.json"
KERNEL_MEMO = "kernel_levels.json"  # torch's kernel level, by what decides it


class TripletAccuracyMemo:
    """Exact triplet accuracies kept beside the embeddings cache, keyed by the digest of the
    points and labels they were counted on: the same cached points give the same figure, so
    a second start does not count millions of triplets again (tens of seconds of a four-fold
    start: the research record's performance page). A memo that cannot be read is rebuilt."""

    def __init__(self, path: Path | None) -> None:
        self.path = path
        self.known: dict[str, float] = {}
        self.changed = False
        if path is not None and path.is_file():
            try:
                self.known = {k: float(v) for k, v in json.loads(path.read_text()).items()}
            except (OSError, ValueError, AttributeError):
                self.known = {}

    def __call__(self, points: np.ndarray, labels: np.ndarray) -> float:
        """The triplet accuracy of ``points`` under ``labels``, counted once."""
        digest = hashlib.sha256()
        for array in (np.ascontiguousarray(points, np.float64), np.asarray(labels, np.int64)):
            digest.update(str(array.shape).encode())
            digest.update(array.tobytes())
        key = digest.hexdigest()
        if key not in self.known:
            self.known[key] = float(triplet_accuracy(points, labels))
            self.changed = True
        return self.known[key]

    def save(self) -> None:
        """Write what was counted (where there is a folder and something new)."""
        if self.path is None or not self.changed:
            return
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            write_text_atomic(self.path, json.dumps(self.known, indent=0))
        except OSError:
            pass  # a read-only folder: counting each time is only slower


def training_table(
    db: Database, checkpoints: list[tuple[Path, CheckpointMeta]], embeddings: pd.DataFrame
) -> pd.DataFrame:
    """Per task, modality and fold of the (path, metadata) ``checkpoints`` that have points
    in ``embeddings``: training seconds and epochs, and triplet accuracy on the training
    frames, on the validation videos or garments (last epoch) and on the held-out garments
    (0.5 is chance): how well each network generalises, beside its cost; and how
    two-dimensional its map of the training frames is (``map_axis_ratio``). For the weight
    bins also the held-out figure a map would get that knew each garment's shape and nothing
    else (``shape_alone_triplet_accuracy``): where the bins leave a fold's test garments
    with a bin none of their shape's training garments has, the network's figure is read
    against that, not against 1."""
    versioned = versioned_task()
    shape_alone = shape_only_triplet_accuracy(db.labels.weight, versioned.classes, folds=db.folds)
    folder = checkpoints[0][0].parent / "embeddings" if checkpoints else None
    memo = TripletAccuracyMemo(folder / TRIPLET_MEMO if folder else None)
    rows = []
    for _, meta in checkpoints:
        part = embeddings[
            (embeddings.task == meta.task)
            & (embeddings.fold == meta.fold)
            & (embeddings.modality == meta.modality)
        ]
        if part.empty:
            continue
        label = part.garment_id.map(lambda garment, task=meta.task: db.labels.label(task, garment))
        points = {s: part.loc[part.split == s, ["x", "y"]].to_numpy() for s in ("train", "test")}
        accuracy = {
            split: memo(points[split], label[part.split == split].to_numpy()) for split in points
        }
        rows.append(
            {
                "task": meta.task,
                "modality": meta.modality,
                "fold": meta.fold,
                "config": meta.config,
                "input_size": meta.input_size,
                "map": map_source(meta),
                "epochs": meta.epochs,
                "train_seconds": round(meta.train_seconds, 1),
                "train_triplet_accuracy": round(accuracy["train"], 3),
                "validation": meta.validation,
                "val_triplet_accuracy": _last_validation(meta),
                "held_out_triplet_accuracy": round(accuracy["test"], 3),
                "shape_alone_triplet_accuracy": (
                    round(shape_alone[meta.fold], 3) if meta.task == versioned.name else None
                ),
                "map_axis_ratio": round(map_axis_ratio(points["train"]), 2),
            }
        )
    memo.save()
    if not rows:
        return pd.DataFrame(index=pd.MultiIndex.from_tuples([], names=["task", "modality", "fold"]))
    return pd.DataFrame(rows).set_index(["task", "modality", "fold"]).sort_index()


def _last_validation(meta: CheckpointMeta) -> float | None:
    """The last epoch's validation triplet accuracy; None for a network trained elsewhere
    (an imported one records no epochs)."""
    history = meta.history or []
    return round(history[-1]["val_triplet_accuracy"], 3) if history else None


def view_maps(
    db: Database,
    embeddings: pd.DataFrame,
    tasks: Sequence[str],
    fold: int,
    modality: str,
    *,
    rules: DecisionRules,
) -> dict[str, FoldMap]:
    """Each task's map on one fold, refusing tasks or folds that were not trained."""
    classes_of, label_of = label_functions(db)
    maps = {}
    for task in tasks:
        part = embeddings[
            (embeddings.task == task)
            & (embeddings.fold == fold)
            & (embeddings.modality == modality)
        ]
        if part.empty:
            raise MissingFile(
                f"no {modality} checkpoint for {task}, fold {fold}: "
                f"train it with garnet-viz train --task {task} --fold {fold}"
            )
        maps[task] = fold_map(part, classes_of(task), label_of(task), rules)
    return maps


def precision_agreement(
    db: Database, networks: Networks, rules: DecisionRules = DecisionRules()
) -> pd.DataFrame:
    """Per task: test videos, how many get the same (prediction, stop frame) from decision
    points when every frame is embedded in bfloat16 as in float32 (regions included), and
    the largest point difference: the check behind offering bf16."""
    tables = {p: load_embeddings(db, networks, precision=p) for p in PRECISIONS}
    results = {
        p: evaluate_maps(fold_maps(t, *label_functions(db), rules), rules)
        for p, t in tables.items()
    }
    keys = ["task", "modality", "fold", "method", "sequence"]
    both = results["fp32"].merge(results["bf16"], on=keys, suffixes=("_fp32", "_bf16"))
    both = both[both.method == "DP"]
    same = (both.prediction_fp32 == both.prediction_bf16) & (
        both.stop_frame_fp32.fillna(-1) == both.stop_frame_bf16.fillna(-1)
    )
    difference = (tables["fp32"][["x", "y"]] - tables["bf16"][["x", "y"]]).abs().max(axis=1)
    spread = tables["fp32"].groupby("task")[["x", "y"]].agg(lambda v: v.max() - v.min()).max(axis=1)
    rows = []
    for task, part in both.assign(same=same).groupby("task"):
        worst = float(difference[tables["fp32"].task == task].max())
        rows.append(
            {
                "task": task,
                "videos": len(part),
                "same_decisions": int(part.same.sum()),
                "max_point_difference": round(worst, 5),
                "max_difference_of_map_extent": round(worst / float(spread[task]), 5),
                "differing": list(part.sequence[~part.same]),
            }
        )
    return pd.DataFrame(rows).set_index("task")
