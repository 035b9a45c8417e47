"""The views as the commands and app.py open them: compute with the lower layers, then log.

Kept apart from ``garnet_viz.viz`` (which only logs what it is given) so that the
visualisation layer never imports the model.
"""

from __future__ import annotations

import argparse
import dataclasses
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import rerun as rr

from garnet_viz.analysis.decisions import decide_video
from garnet_viz.analysis.evaluation import DecisionRules
from garnet_viz.data.frames import load_frames
from garnet_viz.data.labels import LabelSet
from garnet_viz.data.synth.database import is_simulated
from garnet_viz.options import rules_from_args
from garnet_viz.viz.blueprints import blueprint, bounds, folds_layout, sequence_layout
from garnet_viz.viz.recordings import SequenceInput, log_fold_grid, log_sequence_view
from garnet_viz.viz.sinks import deliver
from garnet_viz.workflow import (
    Database,
    fold_of_sequence,
    label_store,
    load_embeddings,
    open_database,
    view_maps,
)

APP_ID = "garnet_viz"


def label_version(db: Database) -> str:
    """Which labels a view was computed with: the stored version, source and fingerprint."""
    head = label_store(db.index.root).head()
    stored = f"version v{head}" if head is not None else "not versioned yet"
    return f"{db.labels.source}, {stored}, fingerprint {db.labels.fingerprint}"


def info_markdown(db: Database, sequence: str, decisions: dict, maps: dict) -> str:
    """The sequence view's text panel: garment, grams, bins, truth, predictions, data kind."""
    row = db.index.sequences.loc[sequence]
    gid = row.garment_id
    grams = db.labels.grams.get(gid)
    simulated = is_simulated(db.index.root)
    lines = [
        f"## {sequence}",
        f"**Data: {'SIMULATED (MuJoCo cloth)' if simulated else 'real'}** ({db.index.root})",
        "",
        f"- garment: {gid}"
        + (f", {grams:g} g" if grams else "")
        + f", weight bin {db.labels.bin_of(gid)}",
        f"- labels: {label_version(db)}",
    ]
    for task, decision in decisions.items():
        fold = maps[task]
        truth = fold.classes[db.labels.label(task, gid)]
        predicted = fold.classes[decision.prediction] if decision.prediction >= 0 else "unknown"
        stop = f"frame {decision.stop_frame}" if decision.stop_frame else "no early stop"
        lines.append(
            f"- {task} (fold {fold.fold}, {fold.regions.mode} regions at "
            f"{fold.regions.mass:.0%}): truth **{truth}**, predicted **{predicted}**, "
            f"{stop}"
        )
    return "\n".join(lines)


def sequence_input(db: Database, sequence: str, decisions: dict, maps: dict) -> SequenceInput:
    """Frames at their stored size (both modalities where present) and the info text."""
    frames = {}
    for modality in ("depth", "rgb"):
        rows = db.index.frames[
            (db.index.frames.sequence == sequence) & (db.index.frames.modality == modality)
        ]
        if not rows.empty:
            row = db.index.sequences.loc[sequence]
            frames[modality] = load_frames(
                list(rows.sort_values("frame").path), (int(row.width), int(row.height))
            )
    return SequenceInput(
        sequence,
        frames.get("depth"),
        frames.get("rgb"),
        info_markdown(db, sequence, decisions, maps),
    )


def sequence_logger(
    db: Database,
    embeddings,
    sequence: str,
    tasks: Sequence[str],
    fold: int | None,
    modality: str,
    rules: DecisionRules,
):
    """(layout, log function) of the sequence view, computed from the embeddings."""
    fold = fold or fold_of_sequence(db, sequence)
    maps = view_maps(db, embeddings, tasks, fold, modality, rules)
    has_rgb = "rgb" in db.index.sequences.loc[sequence, "modalities"]

    def log(rec: rr.RecordingStream) -> None:
        decisions = {
            t: decide_video(
                m.regions, m.test_points(sequence), True, rules.min_frame, rules.threshold
            )
            for t, m in maps.items()
        }
        log_sequence_view(rec, sequence_input(db, sequence, decisions, maps), maps, rules)

    return sequence_layout(tasks, has_rgb), log


def folds_logger(
    db: Database,
    embeddings,
    task: str,
    modality: str,
    rules: DecisionRules,
    root: str = "",
    name: str | None = None,
):
    """(layout, log function) of the fold grid of one task, its entities under ``root``."""
    chosen = embeddings[(embeddings.task == task) & (embeddings.modality == modality)]
    folds = sorted(int(k) for k in chosen.fold.unique())
    if not folds:
        raise FileNotFoundError(f"no {modality} {task} checkpoint was found to show")
    maps = [view_maps(db, embeddings, [task], k, modality, rules)[task] for k in folds]
    points = np.concatenate([m.train[["x", "y"]].to_numpy() for m in maps])
    data = "SIMULATED (MuJoCo cloth)" if is_simulated(db.index.root) else "real"
    info = (
        f"**{task}** maps of folds {', '.join(map(str, folds))} on **{data}** data "
        f"({db.index.root}); {rules.mode} regions at {rules.mass:.0%}; labels "
        f"{label_version(db)}. Curves: share of each "
        "class's test videos whose decision point votes right, frame by frame."
    )
    layout = folds_layout(folds, task, bounds(points), root, name)
    return layout, lambda rec: log_fold_grid(rec, maps, rules, info, root)


def show(loggers: Sequence[tuple], args: argparse.Namespace, name: str):
    """Log the views into one recording (tabs when several) and deliver it."""
    rec = rr.RecordingStream(APP_ID, recording_id=name)

    def log_all(rec: rr.RecordingStream) -> None:
        for _, log in loggers:
            log(rec)

    return deliver(rec, args, blueprint(*(layout for layout, _ in loggers)), log_all)


def show_sequence(
    root,
    checkpoints: Path,
    sequence: str,
    tasks: Sequence[str],
    fold: int | None,
    modality: str,
    rules: DecisionRules,
    args: argparse.Namespace,
) -> Path | None:
    """The sequence view, to the sink chosen in ``args``; returns the .rrd if one."""
    db = open_database(root)
    embeddings = load_embeddings(root, checkpoints, db)
    logger = sequence_logger(db, embeddings, sequence, tasks, fold, modality, rules)
    return show([logger], args, sequence)


def show_folds(
    root,
    checkpoints: Path,
    task: str,
    modality: str,
    rules: DecisionRules,
    args: argparse.Namespace,
) -> Path | None:
    """Every trained fold's map of one task side by side, on one shared scale."""
    db = open_database(root)
    embeddings = load_embeddings(root, checkpoints, db)
    return show([folds_logger(db, embeddings, task, modality, rules)], args, f"folds-{task}")


def show_relabel(
    root,
    checkpoints: Path,
    old: LabelSet,
    new: LabelSet,
    rules: DecisionRules,
    args: argparse.Namespace,
    sequence: str | None = None,
) -> Path | None:
    """The weight folds (and ``sequence``'s weight map and votes) under the new labels at
    the app's entity paths, so an open app view updates in place, and a before / after
    pair of grids in their own tabs."""
    db = open_database(root, new)
    embeddings = load_embeddings(root, checkpoints, db, check_labels=False)
    before = dataclasses.replace(db, labels=old)
    loggers = [
        folds_logger(db, embeddings, "weight", "depth", rules),
        folds_logger(
            before,
            embeddings,
            "weight",
            "depth",
            rules,
            "/relabel/before",
            "weight: before the relabel",
        ),
        folds_logger(
            db, embeddings, "weight", "depth", rules, "/relabel/after", "weight: after the relabel"
        ),
    ]
    if sequence:
        weight_view = sequence_logger(db, embeddings, sequence, ["weight"], None, "depth", rules)
        loggers.insert(0, weight_view)
    return show(loggers, args, APP_ID)


def run_live_command(args: argparse.Namespace, tasks: list[str]) -> int:
    """``garnet-viz live``: replay or watch, log each frame, print each task's decision."""
    from garnet_viz.live import build_perceiver, frames_in_folder, frames_of_sequence, run_live

    rules = rules_from_args(args)
    if args.serve:
        raise ValueError("live streams frame by frame: use --connect, --spawn or --save FILE")
    watched = frames_in_folder(args.watch, args.timeout) if args.watch is not None else None
    db = open_database(args.root)
    if watched is not None:
        fold, frames = args.fold or 1, watched
    else:
        fold = args.fold or fold_of_sequence(db, args.sequence)
        frames = frames_of_sequence(db.index.frame_paths(args.sequence), args.rate)
    perceiver = build_perceiver(
        args.root, args.checkpoints, tasks, fold, "depth", rules, db, args.runtime
    )
    rec = None
    if args.save or args.connect or args.serve or args.spawn:
        rec = rr.RecordingStream(APP_ID, recording_id="live")
        if args.save:
            rec.save(args.save)
        elif args.connect:
            rec.connect_grpc(args.connect)
        else:
            rec.spawn()
    results = run_live(perceiver, frames, rec, args.keep_observing)
    for task, (prediction, stop) in results.items():
        classes = perceiver.tasks[task].map.classes
        name = classes[prediction] if prediction >= 0 else "unknown"
        print(f"{task}: {name}" + (f" (stopped at frame {stop})" if stop else " (no stop)"))
    if rec is not None:
        rec.flush()
    return 0
