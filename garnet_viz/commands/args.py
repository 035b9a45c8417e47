"""Arguments the commands share, with their choices taken from the library's constants,
and their conversion into the library's types, done once at the edge."""

from __future__ import annotations

import argparse
from pathlib import Path

from garnet_viz.analysis.rules import GRIDS, MODES, STOP_RULES, DecisionRules
from garnet_viz.data.layout import MODALITIES
from garnet_viz.data.tasks import task_names
from garnet_viz.errors import UsageError
from garnet_viz.viz.sinks import DEFAULT_GRPC_URL, Sink, default_mode

DEFAULT_CHECKPOINTS = Path("checkpoints")  # where the commands read and write networks
EVERY_TASK = "both"  # kept from when there were two; means every registered task


def add_root(parser: argparse.ArgumentParser, help_text: str = "database root") -> None:
    """The database root, positional."""
    parser.add_argument("root", type=Path, help=help_text)


def add_checkpoints(parser: argparse.ArgumentParser) -> None:
    """``--checkpoints DIR``, where the networks are."""
    parser.add_argument(
        "--checkpoints", type=Path, default=DEFAULT_CHECKPOINTS, help="checkpoint folder"
    )


def add_seed(parser: argparse.ArgumentParser) -> None:
    """``--seed S``: whose networks to use where a checkpoint folder holds several
    training seeds."""
    parser.add_argument(
        "--seed",
        type=int,
        default=None,
        help="use the networks trained with this seed (garnet-viz train --seeds); default: "
        "the config's own seed (42), or the folder's lowest where it has none of that",
    )


def add_seeds(parser: argparse.ArgumentParser) -> None:
    """``--seeds S,T,...``: train one network per seed."""
    parser.add_argument(
        "--seeds",
        type=seeds_arg,
        default=None,
        metavar="S,T,...",
        help="train one network per seed for each task and fold, e.g. --seeds 0,1,2 (default: "
        "the config's own seed, 42); the config's own seed keeps the plain file name, another "
        "adds _seedS; evaluate then reports each seed and their mean and sd",
    )


def seeds_arg(text: str) -> list[int]:
    """``S`` or ``S,T,...``: training seeds."""
    try:
        seeds = [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"seeds {text!r}: expected S or S,T,...") from None
    if any(s < 0 for s in seeds):
        raise argparse.ArgumentTypeError(f"seeds {text!r}: expected seeds of 0 or more")
    return seeds


def add_task(parser: argparse.ArgumentParser, default: str, every: bool = True) -> None:
    """``--task``: a registered task, or (``every``) all of them."""
    choices = (*task_names(), EVERY_TASK, "all") if every else task_names()
    what = "what the networks predict: the garment's shape or its weight bin"
    parser.add_argument(
        "--task",
        choices=choices,
        default=default,
        help=f"{what}; {EVERY_TASK} or all: every task" if every else what,
    )


def tasks_from_arg(text: str) -> list[str]:
    """The tasks a ``--task`` value names."""
    return list(task_names()) if text in (EVERY_TASK, "all") else [text]


def add_modality(parser: argparse.ArgumentParser) -> None:
    """``--modality depth|rgb``."""
    parser.add_argument(
        "--modality",
        choices=MODALITIES,
        default="depth",
        help="the frames the networks read: depth (the method's) or the grey frames of rgb/",
    )


def folds_arg(text: str) -> list[int] | None:
    """``K``, ``K,L`` or ``all`` (None)."""
    if text == "all":
        return None
    try:
        return [int(v) for v in text.split(",")]
    except ValueError:
        raise argparse.ArgumentTypeError(f"folds {text!r}: expected K, K,L or all") from None


def size_arg(text: str) -> tuple[int, int]:
    """``WIDTHxHEIGHT``."""
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size {text!r}: expected WIDTHxHEIGHT") from None
    return width, height


def add_rule_args(parser: argparse.ArgumentParser) -> None:
    """How regions are made and when a video is decided, for every command that decides."""
    parser.add_argument(
        "--mode",
        choices=MODES,
        default="exact",
        help="paper: the authors' regions; exact: true mass, all components",
    )
    parser.add_argument("--level", type=float, default=95.0, help="region mass, percent")
    parser.add_argument(
        "--stop-rule",
        choices=STOP_RULES,
        default="first",
        help="first: stop at the first frame a class holds 80%% (the paper's text; on 60-frame "
        "videos also KCNet-GarNet-ROS's continuous_perception.py); final: the class holding "
        "80%% at the last frame (GarNet's Continuous_Perception.py)",
    )
    parser.add_argument(
        "--paper-grid",
        choices=GRIDS,
        default="fitted",
        help="paper mode's contour grid: fitted to the points; the authors' fixed grid "
        "(x -40..59, y -10..49 in x10 units); or authors-folds, the fixed grid of each fold in "
        "their KCNet-GarNet-ROS code: a fixed grid clips regions reaching past it",
    )

    parser.add_argument(
        "--authors-code",
        choices=sorted(AUTHORS_CODE),
        help="decide as one of the authors' two published files does, setting --mode, --level, "
        "--stop-rule and --paper-grid: kcnet, KCNet-GarNet-ROS continuous_perception.py "
        "early_stop (paper, 94, first, authors-folds); garnet, GarNet Continuous_Perception.py "
        "early_stop (paper, 95, final, authors)",
    )


# What each of the authors' decision files sets (docs/explanation/method.md cites the lines).
AUTHORS_CODE: dict[str, dict[str, object]] = {
    "kcnet": {"mode": "paper", "level": 94.0, "stop_rule": "first", "paper_grid": "authors-folds"},
    "garnet": {"mode": "paper", "level": 95.0, "stop_rule": "final", "paper_grid": "authors"},
}
RULE_DEFAULTS = {"mode": "exact", "level": 95.0, "stop_rule": "first", "paper_grid": "fitted"}


def rules_from_args(args: argparse.Namespace) -> DecisionRules:
    """The decision rules those options name (ValueError naming a bad combination); with
    ``--authors-code``, that file's settings, refusing an option given against them."""
    values = {name: getattr(args, name) for name in RULE_DEFAULTS}
    preset = AUTHORS_CODE.get(getattr(args, "authors_code", None) or "", {})
    for name, wanted in preset.items():
        if values[name] not in (RULE_DEFAULTS[name], wanted):
            flag = "--" + name.replace("_", "-")
            raise UsageError(
                f"--authors-code {args.authors_code} sets {flag} {wanted}, not {values[name]}: "
                f"drop {flag}"
            )
        values[name] = wanted
    return DecisionRules(
        values["mode"],
        values["level"] / 100,
        stop_rule=values["stop_rule"],
        grid=values["paper_grid"],
    )


def add_output_args(parser: argparse.ArgumentParser) -> None:
    """--save / --serve / --connect / --spawn and their ports and bind address."""
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--save", type=Path, help="write the recording to this .rrd file")
    group.add_argument(
        "--serve",
        action="store_true",
        help="serve the web viewer: one port (--web-port) on --bind, opened from its "
        "printed link with the session's token; Rerun's gRPC server on 127.0.0.1",
    )
    group.add_argument(
        "--connect",
        nargs="?",
        const=DEFAULT_GRPC_URL,
        help="send to a running viewer (default URL: the local one)",
    )
    group.add_argument("--spawn", action="store_true", help="spawn a native viewer")
    parser.add_argument(
        "--bind",
        default="127.0.0.1",
        help="address the served viewer's page (and app's workbench page) binds (default "
        "127.0.0.1, this machine only); each opens from its printed link, which carries "
        "its token",
    )
    parser.add_argument(
        "--web-port", type=int, default=9090, help="with --serve: the viewer's page's port"
    )
    parser.add_argument(
        "--grpc-port",
        type=int,
        default=9876,
        help="with --serve: the port of Rerun's gRPC server, on 127.0.0.1",
    )


def chose_output(args: argparse.Namespace) -> bool:
    """Whether the user named a sink (live and relabel log only then)."""
    return bool(args.save or args.connect or args.serve or args.spawn)


def sink_from_args(args: argparse.Namespace) -> Sink:
    """The sink the output options name; with none: spawn with a display, else serve."""
    if args.save:
        mode = "save"
    elif args.connect:
        mode = "connect"
    elif args.serve or args.spawn:
        mode = "serve" if args.serve else "spawn"
    else:
        mode = default_mode()
    return Sink(
        mode,
        path=args.save,
        url=args.connect or DEFAULT_GRPC_URL,
        bind=args.bind,
        web_port=args.web_port,
        grpc_port=args.grpc_port,
    )


def add_bag_args(parser: argparse.ArgumentParser, *, live: bool = False) -> None:
    """What to read from a recorded bag and how to store its depth (``import-bag`` and
    ``live --bag``); ``--rate`` is ``live``'s own there."""
    from garnet_viz.data.bag_options import DEPTH_TOPIC, RGB_TOPIC
    from garnet_viz.data.depth_formats import DEPTH_FORMATS

    bag = parser.add_argument_group("recorded bags")
    bag.add_argument("--depth-topic", default=DEPTH_TOPIC, help="the depth image topic")
    bag.add_argument(
        "--rgb-topic",
        default=RGB_TOPIC,
        help="the colour image topic each depth frame is paired with ('none': depth alone)",
    )
    bag.add_argument(
        "--slop",
        type=float,
        default=0.01,
        help="seconds between a depth and a colour header stamp that still pair "
        "(message_filters' ApproximateTimeSynchronizer, queue 10)",
    )
    if not live:
        bag.add_argument(
            "--rate", type=float, default=10.0, help="frames a second of the sequence written"
        )
    bag.add_argument(
        "--frames", type=int, default=60, help="frames taken from each bag: a sequence's length"
    )
    bag.add_argument(
        "--start",
        type=float,
        default=0.0,
        help="seconds after the bag's first depth message where the sequence starts",
    )
    bag.add_argument(
        "--depth-format",
        choices=DEPTH_FORMATS,
        default="mm16",
        help="mm16: 16-bit PNG millimetres, normalised per frame when read; ros-div3: the "
        "authors' capture node's depth / 3 as uint8 (wraps above 765 mm); minmax: 8-bit "
        "per-frame min-max",
    )


def bag_options_from_args(args: argparse.Namespace):
    """The ``BagOptions`` of the parsed bag arguments."""
    from garnet_viz.data.bag_options import BagOptions

    rgb = None if args.rgb_topic.lower() in ("", "none") else args.rgb_topic
    return BagOptions(
        depth_topic=args.depth_topic,
        rgb_topic=rgb,
        slop_s=args.slop,
        rate=args.rate,
        frames=args.frames,
        start_s=args.start,
        depth_format=args.depth_format,
    )
