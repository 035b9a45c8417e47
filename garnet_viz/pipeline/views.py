"""The views as the commands and app.py open them: computed with the lower layers, logged
by ``garnet_viz.viz`` (which never imports the model), each returned as a ``View``."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np
import pandas as pd

from garnet_viz.analysis.decisions import VideoDecision, decide_video
from garnet_viz.analysis.evaluation import FoldMap, decide_fold
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.data.frames import load_frames
from garnet_viz.data.labels import LabelSet
from garnet_viz.data.tasks import task_names, versioned_task
from garnet_viz.pipeline.database import (
    Database,
    data_kind,
    fold_of_sequence,
    label_version,
)
from garnet_viz.pipeline.evaluation import view_maps
from garnet_viz.viz.blueprints import bounds, folds_layout, sequence_layout
from garnet_viz.viz.recordings import SequenceInput, log_fold_grid, log_sequence_view
from garnet_viz.viz.view import View


def info_markdown(
    db: Database,
    sequence: str,
    decisions: dict[str, VideoDecision],
    maps: dict[str, FoldMap],
    rules: DecisionRules,
) -> str:
    """The sequence view's text panel: garment, grams, bins, truth, predictions, data kind."""
    gid = db.index.sequences.loc[sequence].garment_id
    grams = db.labels.grams.get(gid)
    lines = [
        f"## {sequence}",
        f"**Data: {data_kind(db.index.root)}** ({db.index.root})",
        "",
        f"- garment: {gid}"
        + (f", {grams:g} g" if grams else "")
        + f", weight bin {db.labels.weight.get(gid, 'none')}",
        f"- labels: {label_version(db)}",
        f"- rules: {rules.describe()}",
    ]
    when = "stopped at" if rules.stop_rule == "first" else "decided at"
    for task, decision in decisions.items():
        fold = maps[task]
        truth = fold.classes[db.labels.label(task, gid)]
        predicted = fold.classes[decision.prediction] if decision.prediction >= 0 else "unknown"
        stop = f"{when} frame {decision.stop_frame}" if decision.stop_frame else "no decision"
        lines.append(
            f"- {task} (fold {fold.fold}): truth **{truth}**, predicted **{predicted}**, {stop}"
        )
    return "\n".join(lines)


def sequence_frames(db: Database, sequence: str) -> dict[str, np.ndarray]:
    """The sequence's frames at their stored size, per modality present."""
    frames = {}
    row = db.index.sequences.loc[sequence]
    for modality in ("depth", "rgb"):
        rows = db.index.frames[
            (db.index.frames.sequence == sequence) & (db.index.frames.modality == modality)
        ]
        if not rows.empty:
            paths = list(rows.sort_values("frame").path)
            frames[modality] = load_frames(paths, (int(row.width), int(row.height)))
    return frames


def sequence_view(
    db: Database,
    embeddings: pd.DataFrame,
    sequence: str,
    *,
    tasks: Sequence[str],
    rules: DecisionRules,
    fold: int | None = None,
    modality: str = "depth",
) -> View:
    """One sequence frame by frame on the maps of ``fold`` (default: the fold testing it)."""
    fold = fold or fold_of_sequence(db, sequence)
    maps = view_maps(db, embeddings, tasks, fold, modality, rules)
    has_rgb = "rgb" in db.index.sequences.loc[sequence, "modalities"]

    def log(rec) -> None:
        decisions = {
            t: decide_video(m.regions, m.test_points(sequence), rules) for t, m in maps.items()
        }
        frames = sequence_frames(db, sequence)
        info = info_markdown(db, sequence, decisions, maps, rules)
        seq = SequenceInput(sequence, frames.get("depth"), frames.get("rgb"), info)
        log_sequence_view(rec, seq, maps, decisions, rules)

    return View("sequence", sequence_layout(tasks, has_rgb), log)


def folds_view(
    db: Database,
    embeddings: pd.DataFrame,
    task: str,
    *,
    rules: DecisionRules,
    modality: str = "depth",
    root: str = "",
    name: str | None = None,
) -> View:
    """Every trained fold's map of one task side by side on one scale, with its test
    videos' decisions; its entities under ``root``."""
    chosen = embeddings[(embeddings.task == task) & (embeddings.modality == modality)]
    folds = sorted(int(k) for k in chosen.fold.unique())
    if not folds:
        raise FileNotFoundError(f"no {modality} {task} checkpoint was found to show")
    maps = [view_maps(db, embeddings, [task], k, modality, rules)[task] for k in folds]
    points = np.concatenate([m.train[["x", "y"]].to_numpy() for m in maps])
    info = (
        f"**{task}** maps of folds {', '.join(map(str, folds))} on **{data_kind(db.index.root)}"
        f"** data ({db.index.root}); {rules.describe()}; labels {label_version(db)}. Curves: "
        "share of each class's test videos whose decision point votes right, frame by frame."
    )
    layout = folds_layout(folds, task, bounds(points), root, name)

    def log(rec) -> None:
        log_fold_grid(rec, maps, [decide_fold(m, rules) for m in maps], info, root)

    return View(name or f"{task}: folds", layout, log)


def relabel_views(
    db: Database,
    embeddings: pd.DataFrame,
    old: LabelSet,
    *,
    rules: DecisionRules,
    sequence: str | None = None,
) -> list[View]:
    """The relabelled task's folds under ``db``'s (new) labels at the app's entity paths,
    so an open app view updates in place, then a before / after pair in their own tabs,
    and ``sequence``'s view of that task when given."""
    task = versioned_task().name
    before = dataclasses.replace(db, labels=old)
    views = [
        folds_view(db, embeddings, task, rules=rules),
        folds_view(
            before,
            embeddings,
            task,
            rules=rules,
            root="/relabel/before",
            name=f"{task}: before the relabel",
        ),
        folds_view(
            db,
            embeddings,
            task,
            rules=rules,
            root="/relabel/after",
            name=f"{task}: after the relabel",
        ),
    ]
    if sequence:
        views.insert(0, sequence_view(db, embeddings, sequence, tasks=[task], rules=rules))
    return views


def app_views(
    db: Database, embeddings: pd.DataFrame, sequence: str, *, rules: DecisionRules
) -> list[View]:
    """What ``python app.py`` opens: the sequence with every task, then each task's folds."""
    present = set(embeddings.task)
    tasks = [t for t in task_names() if t in present]
    views = [sequence_view(db, embeddings, sequence, tasks=tasks, rules=rules)]
    return views + [folds_view(db, embeddings, task, rules=rules) for task in tasks]
