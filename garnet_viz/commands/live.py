"""``garnet-viz live ROOT``: decide frames one by one as they arrive."""

from __future__ import annotations

import argparse
from pathlib import Path

from garnet_viz.commands.args import (
    add_checkpoints,
    add_output_args,
    add_rule_args,
    add_task,
    chose_output,
    rules_from_args,
    sink_from_args,
    tasks_from_arg,
)

NAME = "live"
HELP = "decide frames one by one as they arrive: a replayed sequence or a folder"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from garnet_viz.model.configs import RUNTIMES

    parser.add_argument("root", type=Path, help="the database the networks were trained on")
    add_checkpoints(parser)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--sequence", help="replay this recorded sequence")
    source.add_argument("--watch", type=Path, help="decide PNG frames written into this folder")
    parser.add_argument("--rate", type=float, default=10.0, help="replay frames per second")
    add_task(parser, "both")
    parser.add_argument(
        "--fold",
        type=int,
        default=None,
        help="whose map (default: the fold testing --sequence, else 1)",
    )
    parser.add_argument(
        "--timeout", type=float, default=10.0, help="--watch: stop after this many quiet seconds"
    )
    parser.add_argument(
        "--keep-observing", action="store_true", help="go on after every task has stopped"
    )
    parser.add_argument(
        "--runtime",
        choices=RUNTIMES,
        default="onnx",
        help="network runtime: onnx (fastest for one frame here) or torchscript",
    )
    add_rule_args(parser)
    add_output_args(parser)


def run(args: argparse.Namespace) -> int:
    from garnet_viz.pipeline.live import LiveSource, live_session

    source = LiveSource(args.sequence, args.watch, args.rate, args.timeout)
    perceiver, result = live_session(
        args.root,
        args.checkpoints,
        source,
        tasks=tasks_from_arg(args.task),
        rules=rules_from_args(args),
        fold=args.fold,
        runtime=args.runtime,
        sink=sink_from_args(args) if chose_output(args) else None,
        keep_observing=args.keep_observing,
    )
    for task, (prediction, stop) in result.decisions.items():
        classes = perceiver.tasks[task].map.classes
        name = classes[prediction] if prediction >= 0 else "unknown"
        print(f"{task}: {name}" + (f" (decided at frame {stop})" if stop else " (no decision)"))
    print(f"latency, frame read to vote: {result.latency_summary()}")
    return 0
