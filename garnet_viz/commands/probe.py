"""``garnet-viz probe ROOT``: how much of a task the frames carry, without a network."""

from __future__ import annotations

import argparse

from garnet_viz.commands.args import add_modality, add_root, add_task, folds_arg

NAME = "probe"
HELP = "linear pixel probe and silhouette forest on held-out garments (no network)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_root(parser)
    add_task(parser, "shape", every=False)
    parser.add_argument("--fold", type=folds_arg, default=None, help="K, K,L or all (default)")
    add_modality(parser)
    parser.add_argument(
        "--window",
        type=float,
        default=0.0,
        help="the pixel probe on the garment's window, this share of the frame's height "
        "(the cpu networks' 2/3 is 0.6667); default 0: the whole frame",
    )
    parser.add_argument(
        "--by-frame",
        action="store_true",
        help="also print the share of held-out frames right at each frame number, folds pooled",
    )


def run(args: argparse.Namespace) -> int:
    import numpy as np

    from garnet_viz.data.probes import (
        accuracy_by_frame,
        chance_accuracy,
        fold_accuracies,
        held_out_frames,
        probe_frames,
    )
    from garnet_viz.pipeline.database import data_kind, open_database

    db = open_database(args.root)
    folds = [db.fold(k) for k in args.fold] if args.fold else db.folds
    data = probe_frames(db.index, args.modality, args.window)
    labels = np.array([db.labels.label(args.task, g) for g in data.garment_id])
    held_out = held_out_frames(data, labels, folds)  # each probe trained once a fold
    table = fold_accuracies(held_out)
    chance = chance_accuracy(data, labels, folds)
    print(
        f"{args.task} from {args.modality} frames of held-out garments, {data_kind(args.root)} "
        f"data ({args.root}); chance {chance:.0%}; hanging = frames 16-35"
        + (f"; pixels of the garment window {args.window:g}" if args.window else "")
    )
    print(table.to_string())
    if args.by_frame:
        print("held-out frames right by frame number, the folds pooled:")
        print(accuracy_by_frame(held_out).to_string())
    return 0
