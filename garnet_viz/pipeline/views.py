"""The views as the commands and app.py open them: computed with the lower layers, logged
by ``garnet_viz.viz`` (which never imports the model), each returned as a ``View``."""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from garnet_viz.analysis.decisions import VideoDecision, decide_video
from garnet_viz.analysis.evaluation import FoldMap, decide_fold
from garnet_viz.analysis.rules import DecisionRules
from garnet_viz.data.frames import load_frames
from garnet_viz.data.labels import LabelSet
from garnet_viz.data.tasks import task_names, versioned_task
from garnet_viz.errors import MissingFile
from garnet_viz.pipeline.database import (
    Database,
    data_kind,
    fold_of_sequence,
    label_version,
)
from garnet_viz.pipeline.evaluation import view_maps
from garnet_viz.pipeline.maps import MapDatabase, left_out_decisions
from garnet_viz.pipeline.models import seed_text
from garnet_viz.viz import entities
from garnet_viz.viz.blueprints import (
    bounds,
    folds_layout,
    index_layout,
    sequence_layout,
    side_by_side,
)
from garnet_viz.viz.logging import log_text
from garnet_viz.viz.recordings import SequenceInput, log_fold_grid, log_sequence_view
from garnet_viz.viz.view import OVERVIEW, OVERVIEW_APP_ID, Recording, View


def info_markdown(
    db: Database,
    sequence: str,
    decisions: dict[str, VideoDecision],
    maps: dict[str, FoldMap],
    rules: DecisionRules,
) -> str:
    """The sequence view's text panel: garment, grams, bins, truth, predictions, data kind."""
    garment = db.index.sequences.loc[sequence].garment_id
    grams = db.labels.grams.get(garment)
    lines = [
        f"## {sequence}",
        f"**Data: {data_kind(db.index.root)}** ({db.index.root})",
        "",
        f"- garment: {garment}"
        + (f", {grams:g} g" if grams else "")
        + f", weight bin {db.labels.weight.get(garment, 'none')}",
        f"- labels: {label_version(db)}",
        f"- rules: {rules.describe()}",
    ]
    networks = seed_text(next(iter(maps.values())).train) if maps else ""
    if networks:
        lines.append(f"- {networks}")
    when = "stopped at" if rules.stop_rule == "first" else "decided at"
    for task, decision in decisions.items():
        fold = maps[task]
        truth = fold.classes[db.labels.label(task, garment)]
        predicted = fold.classes[decision.prediction] if decision.prediction >= 0 else "unknown"
        stop = f"{when} frame {decision.stop_frame}" if decision.stop_frame else "no decision"
        lines.append(
            f"- {task} (fold {fold.fold}): truth **{truth}**, predicted **{predicted}**, {stop}"
        )
    return "\n".join(lines)


def sequence_frames(db: Database, sequence: str) -> tuple[np.ndarray | None, list[bytes] | None]:
    """The sequence's depth frames, decoded at their stored size (8-bit, as the networks
    see them), and its grey frames' stored PNG bytes, logged as they are."""
    frames = db.index.frames[db.index.frames.sequence == sequence].sort_values("frame")
    paths = {modality: list(rows.path) for modality, rows in frames.groupby("modality")}
    row = db.index.sequences.loc[sequence]
    depth = paths.get("depth")
    rgb = paths.get("rgb")
    return (
        None if depth is None else load_frames(depth, (int(row.width), int(row.height))),
        None if rgb is None else [Path(path).read_bytes() for path in rgb],
    )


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
    return sequence_view_on(
        db, sequence, view_maps(db, embeddings, tasks, fold, modality, rules=rules), rules
    )


def sequence_view_on(
    db: Database,
    sequence: str,
    maps: dict[str, FoldMap],
    rules: DecisionRules,
    only: Sequence[str] | None = None,
    *,
    root: str = "",
    title: str = "",
    frames: bool = True,
) -> View:
    """One sequence frame by frame on maps already made (shared by many sequences).
    ``only``: log just these tasks' maps, points and votes, and the text, not the frames:
    to complete a view a viewer already shows (its layout still has every task).
    ``root``, ``title``, ``frames``: the entities' prefix, the views' title and whether
    the frames are logged and shown (``sequence_layout``), for two runs in one recording."""
    row = db.index.sequences.loc[sequence]
    has_rgb = "rgb" in row["modalities"]
    with_frames = frames and only is None

    def log(rec) -> None:
        decisions = {
            t: decide_video(m.regions, m.test_points(sequence), rules) for t, m in maps.items()
        }
        depth, rgb_png = sequence_frames(db, sequence) if with_frames else (None, None)
        info = info_markdown(db, sequence, decisions, maps, rules)
        if title:
            info = f"**{title}**\n\n{info}"
        seq = SequenceInput(sequence, depth, rgb_png, info)
        logged = list(maps) if only is None else list(only)
        log_sequence_view(
            rec,
            seq,
            {t: maps[t] for t in logged},
            {t: decisions[t] for t in logged},
            rules,
            root=root,
        )

    layout = sequence_layout(list(maps), has_rgb, root=root, title=title, frames=frames)
    return View("sequence", layout, log)


def paired_sequence_view(
    sequence: str,
    runs: Sequence[tuple[Database, dict[str, FoldMap], str, str]],
    rules: DecisionRules,
) -> View:
    """One sequence on the maps of several runs, side by side on one time line: per run
    (its database, its maps, its entities' root, its title) the sequence view under that
    root, the frames logged once, with the first."""
    views = [
        sequence_view_on(db, sequence, maps, rules, root=root, title=title, frames=i == 0)
        for i, (db, maps, root, title) in enumerate(runs)
    ]

    def log(rec) -> None:
        for view in views:
            view.log(rec)

    return View("sequence", side_by_side(*(v.layout for v in views), name=sequence), log)


def folds_view(
    db: Database,
    embeddings: pd.DataFrame,
    task: str,
    *,
    rules: DecisionRules,
    modality: str = "depth",
    root: str = "",
    name: str | None = None,
    made: dict | None = None,
    note: str = "",
) -> View:
    """Every trained fold's map of one task side by side (each on its own scale: each
    fold's network has its own coordinates), with its test videos' decisions; its
    entities under ``root``. ``made``: maps already made, by
    (task, fold, modality); ``note``: what the maps are, where not the task's own networks
    (``garnet_viz.pipeline.evaluation.map_notes``)."""
    chosen = embeddings[(embeddings.task == task) & (embeddings.modality == modality)]
    folds = sorted(int(k) for k in chosen.fold.unique())
    if not folds:
        raise MissingFile(f"no {modality} {task} checkpoint was found to show")
    maps = [
        _fold_maps(db, embeddings, [task], k, modality, rules=rules, made=made)[task] for k in folds
    ]
    networks = f"; {seed_text(chosen)}" if seed_text(chosen) else ""
    info = (
        f"**{task}** maps of folds {', '.join(map(str, folds))} on **{data_kind(db.index.root)}"
        f"** data ({db.index.root}); {rules.describe()}; labels {label_version(db)}{networks}. "
        "Curves: share of each class's test videos whose decision point votes right, frame by "
        "frame." + (f" **{note}**" if note else "")
    )
    # each fold's network has its own coordinates: each map on its own scale
    scales = [bounds(m.train[["x", "y"]].to_numpy()) for m in maps]
    layout = folds_layout(folds, task, scales, root, name)

    def log(rec) -> None:
        log_fold_grid(rec, maps, [decide_fold(m, rules) for m in maps], info, root)

    return View(name or f"{task}: folds", layout, log)


def published_folds_view(maps: MapDatabase, rules: DecisionRules) -> View:
    """The imported maps of every fold side by side, each video's decision points against
    the regions of all the other videos (the maps hold seen garments only)."""
    decided = left_out_decisions(maps, rules)
    folds = sorted(decided)
    fold_maps_ = [decided[k][0] for k in folds]
    files = ", ".join(Path(s["file"]).name for s in maps.record["files"])
    info = (
        f"**shape** maps of folds {', '.join(map(str, folds))}: **{maps.record['kind']}** "
        f"({files}; real data): {maps.record['note']}. {rules.describe()}. Curves: share of "
        "each class's videos whose decision point votes right, frame by frame."
    )
    scales = [bounds(m.train[["x", "y"]].to_numpy()) for m in fold_maps_]
    layout = folds_layout(folds, "shape", scales, "", None)

    def log(rec) -> None:
        log_fold_grid(rec, fold_maps_, [decided[k][2] for k in folds], info)

    return View("shape: published maps", layout, log)


def relabel_recordings(
    db: Database,
    embeddings: pd.DataFrame,
    old: LabelSet,
    *,
    rules: DecisionRules,
    sequence: str | None = None,
) -> list[Recording]:
    """The relabelled task's folds under ``db``'s (new) labels at the overview's entity
    paths, so an open app view updates in place, then a before / after pair in their own
    tabs; and ``sequence``'s recording again under the new labels when given."""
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
    recordings = [Recording(OVERVIEW, views, OVERVIEW_APP_ID)]
    if sequence:
        tasks = [t for t in task_names() if t in set(embeddings.task)]
        view = sequence_view(db, embeddings, sequence, tasks=tasks, rules=rules)
        recordings.append(Recording(sequence, [view]))
    return recordings


def video_index(per_video: pd.DataFrame, tasks: Sequence[str]) -> pd.DataFrame:
    """One row per test video (decision points): truth, prediction, stop frame and the
    winning share per task, the videos with a wrong prediction first."""
    dp = per_video[per_video.method == "DP"]
    parts = []
    for task in tasks:
        part = dp[dp.task == task].set_index(["sequence", "fold"])
        shares = part.filter(like="share_").max(axis=1)
        parts.append(
            pd.DataFrame(
                {
                    f"{task} truth": part.truth,
                    f"{task} predicted": part.prediction,
                    f"{task} stop": part.stop_frame.astype("Int64"),
                    f"{task} share": shares.round(2),
                    f"{task} right": part.correct,
                }
            )
        )
    table = pd.concat(parts, axis=1).reset_index()
    table["wrong"] = ~table[[f"{t} right" for t in tasks]].all(axis=1)
    table = table.sort_values(["wrong", "fold", "sequence"], ascending=[False, True, True])
    return table.drop(columns=[f"{t} right" for t in tasks])


def _fold_maps(db, embeddings, tasks, fold, modality, *, rules, made) -> dict[str, FoldMap]:
    """Each task's map of one fold: from ``made`` where it holds them, else made now."""
    if made is not None and all((t, fold, modality) in made for t in tasks):
        return {t: made[(t, fold, modality)] for t in tasks}
    return view_maps(db, embeddings, tasks, fold, modality, rules=rules)


def markdown_table(table: pd.DataFrame) -> str:
    """A table as Markdown (pandas needs the tabulate package for this)."""
    cells = [[str(c) for c in table.columns]]
    cells += [["" if pd.isna(v) else str(v) for v in row] for row in table.itertuples(index=False)]
    lines = ["| " + " | ".join(row) + " |" for row in cells]
    return "\n".join([lines[0], "| " + " | ".join("---" for _ in table.columns) + " |", *lines[1:]])


def index_view(
    db: Database, table: pd.DataFrame, rules: DecisionRules, pending: Sequence[str] = ()
) -> View:
    """The per-video table to pick a recording from (each sequence is a recording named
    by it in the viewer's list); ``pending``: tasks whose networks are still training."""
    waiting = (
        f"**{', '.join(pending)}: the network is training or its map is being made; its "
        "maps, curves and columns join these views when it is done.**\n\n"
        if pending
        else ""
    )
    text = (
        f"## Test videos, wrong predictions first\n**Data: {data_kind(db.index.root)}** "
        f"({db.index.root}); {rules.describe()}. Pick a sequence by its name in the "
        "viewer's recording list.\n\n" + waiting + markdown_table(table)
    )
    return View("videos", index_layout(), lambda rec: log_text(rec, entities.VIDEO_INDEX, text))


def inspection_recordings(
    db: Database,
    embeddings: pd.DataFrame,
    per_video: pd.DataFrame,
    *,
    rules: DecisionRules,
    modality: str = "depth",
    made: dict | None = None,
    pending: Sequence[str] = (),
    only: Sequence[str] | None = None,
    notes: Mapping[str, str] | None = None,
) -> list[Recording]:
    """What ``python app.py`` opens: an overview recording (the video index and each task's
    folds side by side), then one recording per test sequence of the shown folds, named by
    the sequence, each on the maps of the fold that tests it (made once per fold).
    ``pending``: tasks still training, named in the index; ``only``: log just these tasks
    (and the texts), every layout whole: to complete views a viewer already shows;
    ``notes``: per task, what its maps are where not its own networks'."""
    present = set(embeddings.task)
    tasks = [t for t in task_names() if t in present]
    per_video = per_video[per_video.modality == modality]
    overview = [index_view(db, video_index(per_video, tasks), rules, pending)]
    for task in tasks:
        note = (notes or {}).get(task, "")
        view = folds_view(db, embeddings, task, rules=rules, made=made, note=note)
        already_shown = only is not None and task not in only
        overview.append(dataclasses.replace(view, log=_nothing) if already_shown else view)
    recordings = [Recording(OVERVIEW, overview, OVERVIEW_APP_ID)]
    for fold in sorted(int(k) for k in embeddings.fold.unique()):
        maps = _fold_maps(db, embeddings, tasks, fold, modality, rules=rules, made=made)
        sequences = sorted(next(iter(maps.values())).test.sequence.unique())
        recordings += [
            Recording(s, [sequence_view_on(db, s, maps, rules, only)]) for s in sequences
        ]
    return recordings


def _nothing(rec) -> None:
    """A view's logging when the viewer already holds its data."""
