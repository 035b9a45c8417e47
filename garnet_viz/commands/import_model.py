"""``garnet-viz import-model FILE --task T --fold K``: an authors' model file as a checkpoint."""

from __future__ import annotations

import argparse
from pathlib import Path

from garnet_viz.commands.args import add_modality, add_task
from garnet_viz.errors import UsageError

NAME = "import-model"
HELP = (
    "read an authors' model file (a whole pickled TripletNet or a state dict) without "
    "running its code, into a checkpoint the other commands use"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", type=Path, help="the authors' .pth file (e.g. no_01.pth)")
    add_task(parser, "shape", every=False)
    parser.add_argument("--fold", type=int, required=True, help="the fold it was trained for")
    add_modality(parser)
    parser.add_argument(
        "--out",
        type=Path,
        default=Path("checkpoints/authors"),
        help="checkpoint folder written (one network per task, fold and modality in a folder)",
    )


def run(args: argparse.Namespace) -> int:
    from garnet_viz.model.authors import import_authors_model
    from garnet_viz.model.checkpoints import read_checkpoint_meta

    if not 1 <= args.fold <= 4:
        raise UsageError(f"fold {args.fold}: the authors' folds are 1-4")
    path = import_authors_model(args.file, args.task, args.fold, args.modality, args.out)
    meta = read_checkpoint_meta(path)
    source, size = meta.imported_from, meta.input_size
    print(
        f"wrote {path}: {args.task} fold {args.fold} ({args.modality}, paper config, "
        f"{size}x{size} frames, as its head was made for; the authors' normalisation) "
        f"from {source['format']} {args.file} "
        f"(sha256 {source['sha256'][:16]}...)"
    )
    print(
        f"use it with --checkpoints {args.out} (garnet-viz evaluate ROOT --checkpoints {args.out})"
    )
    return 0
