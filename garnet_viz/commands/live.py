"""``garnet-viz live ROOT``: decide frames one by one as they arrive."""

from __future__ import annotations

import argparse
from pathlib import Path

from garnet_viz.commands.args import (
    add_bag_args,
    add_checkpoints,
    add_output_args,
    add_rule_args,
    add_task,
    bag_options_from_args,
    chose_output,
    rules_from_args,
    sink_from_args,
    tasks_from_arg,
)

NAME = "live"
HELP = (
    "decide frames one by one as they arrive: a replayed sequence, a watched folder or a "
    "recorded ROS bag"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from garnet_viz.model.configs import RUNTIMES

    parser.add_argument("root", type=Path, help="the database the networks were trained on")
    add_checkpoints(parser)
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--sequence", help="replay this recorded sequence")
    source.add_argument("--watch", type=Path, help="decide PNG frames written into this folder")
    source.add_argument(
        "--bag",
        type=Path,
        nargs="+",
        help="play this recorded grasp (a ROS 1 .bag or its parts, a ROS 2 folder, a .db3 or "
        ".mcap) by its header stamps, frames as import-bag would write them",
    )
    parser.add_argument(
        "--rate",
        type=float,
        default=10.0,
        help="frames per second: --sequence's replay; --bag's frames taken from the bag",
    )
    parser.add_argument(
        "--speed", type=float, default=1.0, help="--bag: 1 real time, 2 twice as fast, 0 at once"
    )
    parser.add_argument(
        "--csv", type=Path, default=None, help="write one row per frame and task to this file"
    )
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
    add_bag_args(parser, live=True)


def run(args: argparse.Namespace) -> int:
    from garnet_viz.data.bag_options import BagOptions
    from garnet_viz.pipeline.database import open_database
    from garnet_viz.pipeline.live import LiveSource, live_session, serving_while_live
    from garnet_viz.pipeline.models import open_networks

    source = LiveSource(
        args.sequence,
        args.watch,
        args.rate,
        args.timeout,
        bag=tuple(args.bag) if args.bag else None,
        bag_options=bag_options_from_args(args) if args.bag else BagOptions(),
        speed=args.speed,
    )
    sink = sink_from_args(args) if chose_output(args) else None
    with serving_while_live(sink, print):  # --serve: serves on after the summary
        db = open_database(args.root)
        fold, frames = source.frames(db, args.fold, print)  # a bad source: before the networks
        perceiver, result = live_session(
            db,
            open_networks(db, args.checkpoints),
            fold,
            frames,
            tasks=tasks_from_arg(args.task),
            rules=rules_from_args(args),
            runtime=args.runtime,
            sink=sink,
            keep_observing=args.keep_observing,
            csv=args.csv,
        )
        for task, (prediction, stop) in result.decisions.items():
            classes = perceiver.tasks[task].map.classes
            name = classes[prediction] if prediction >= 0 else "unknown"
            print(f"{task}: {name}" + (f" (decided at frame {stop})" if stop else " (no decision)"))
        start = "message due" if args.bag else "frame read"
        print(f"latency, {start} to vote: {result.latency_summary()}")
        if args.csv is not None:
            print(f"wrote {args.csv}")
    return 0
