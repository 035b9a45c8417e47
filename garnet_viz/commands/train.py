"""``garnet-viz train ROOT``: train GarNet on a fold's training garments."""

from __future__ import annotations

import argparse
from pathlib import Path

from garnet_viz.commands.args import (
    DEFAULT_CHECKPOINTS,
    add_modality,
    add_output_args,
    add_root,
    add_seeds,
    add_task,
    chose_output,
    folds_arg,
    sink_from_args,
    tasks_from_arg,
)

NAME = "train"
HELP = "train GarNet for a task and fold(s) on the fold's training garments"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from garnet_viz.model.configs import CONFIGS, VALIDATIONS
    from garnet_viz.model.provenance import KERNELS

    add_root(parser)
    add_task(parser, "shape")
    parser.add_argument("--fold", type=folds_arg, default=[1], help="K, K,L or all")
    parser.add_argument(
        "--config",
        choices=sorted(CONFIGS),
        default="cpu",
        help="the training recipe: cpu (minutes on 2 cores) or paper (the authors' recipe)",
    )
    add_modality(parser)
    parser.add_argument("--epochs", type=int, default=None, help="override the config's")
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    parser.add_argument(
        "--out", type=Path, default=DEFAULT_CHECKPOINTS, help="checkpoint folder written"
    )
    parser.add_argument(
        "--backbone-weights", type=Path, help="a torchvision-format ResNet-18 state dict on disk"
    )
    parser.add_argument(
        "--validation",
        choices=VALIDATIONS,
        default="videos",
        help="validate on the last video of each training garment (default), or hold one "
        "training garment per class out of training and validate on it (to choose a recipe)",
    )
    parser.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="KEY=VALUE",
        type=setting_arg,
        help="change one setting of the config, e.g. --set input_size=96 --set scale=0.1",
    )
    add_seeds(parser)
    parser.add_argument(
        "--freeze",
        action="store_true",
        help="freeze the backbone as loaded by --backbone-weights: all of it but conv1, "
        "and conv1 too where the config's frozen_stem is set (cpu)",
    )
    parser.add_argument(
        "--kernels",
        choices=KERNELS,
        default="default",
        help="torch's CPU kernels: its own choice for this CPU (default; AVX-512 where the "
        "CPU has it), or avx2, which every CPU with AVX2 runs, for networks that must be "
        "the same across machines (slower where AVX-512 is there); the checkpoint records "
        "the level",
    )
    add_output_args(parser)  # with one: each epoch's map, loss and validation, on "epoch"


def setting_arg(text: str) -> tuple[str, str]:
    """``KEY=VALUE``."""
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"setting {text!r}: expected KEY=VALUE")
    return key.strip(), value.strip()


def run(args: argparse.Namespace) -> int:
    from garnet_viz.pipeline.database import open_database
    from garnet_viz.pipeline.models import TrainJob, train_many
    from garnet_viz.pipeline.training_view import EpochRecorder

    if args.validation == "garments" and args.out.resolve() == DEFAULT_CHECKPOINTS.resolve():
        raise SystemExit(
            "garnet-viz train: error: --validation garments trains a trial network on fewer "
            f"garments; give it its own --out DIR so that the networks in {DEFAULT_CHECKPOINTS}/, "
            "which the views and the evaluation use, are not replaced"
        )

    job = TrainJob(
        tasks_from_arg(args.task),
        args.fold,
        config=args.config,
        modality=args.modality,
        epochs=args.epochs,
        device=args.device,
        out=args.out,
        backbone_weights=args.backbone_weights,
        freeze=args.freeze,
        validation=args.validation,
        overrides=dict(args.set),
        seeds=args.seeds,
    )
    recorder = EpochRecorder(sink_from_args(args)) if chose_output(args) else None
    try:
        paths = train_many(open_database(args.root), job, on_epoch=recorder)
    finally:
        if recorder is not None:
            recorder.close()
    for path in paths:
        print(f"wrote {path}")
    return 0
