"""The ``garnet-viz`` command line: thin wrappers over the library, one subcommand each."""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from garnet_viz.data.problems import DatabaseError, LabelError
from garnet_viz.options import add_rule_args, rules_from_args

COMMANDS: dict[str, tuple[str, Callable[[argparse.ArgumentParser], None]]] = {}


def command(name: str, help_text: str):
    """Register ``add_arguments`` for subcommand ``name``; it sets ``run`` as a default."""

    def register(add_arguments):
        COMMANDS[name] = (help_text, add_arguments)
        return add_arguments

    return register


@command("index", "summarise a database and report every problem found")
def _index(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("root", type=Path, help="database root holding depth/ (and rgb/)")
    parser.add_argument("--json", type=Path, help="also write the report as JSON here")

    def run(args: argparse.Namespace) -> int:
        from garnet_viz.data.index import index_database
        from garnet_viz.data.report import format_report, index_report

        report = index_report(index_database(args.root))
        print(format_report(report))
        if args.json:
            args.json.write_text(json.dumps(report, indent=2))
            print(f"wrote {args.json}")
        return 0

    parser.set_defaults(run=run)


def _size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(f"size {text!r}: expected WIDTHxHEIGHT") from None
    return width, height


@command("synth", "write a simulated database (MuJoCo cloth) in the authors' layout")
def _synth(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("out", type=Path, help="database root to write (resumed if present)")
    parser.add_argument("--garments-per-shape", type=int, default=4)
    parser.add_argument("--captures", type=int, default=10, help="videos per garment")
    parser.add_argument("--frames", type=int, default=60, help="frames per video (10 Hz)")
    parser.add_argument("--size", type=_size, default=(160, 120), help="WIDTHxHEIGHT")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, default=None, help="processes (all cores)")
    parser.add_argument("--bins", choices=("grams", "paper"), default="grams")
    parser.add_argument("--depth-bits", type=int, choices=(8, 16), default=8)

    def run(args: argparse.Namespace) -> int:
        from garnet_viz.data.synth.database import SynthConfig, synthesise_database

        config = SynthConfig(
            args.garments_per_shape,
            args.captures,
            args.frames,
            args.size,
            args.seed,
            args.bins,
            args.depth_bits,
        )
        root = synthesise_database(args.out, config, args.workers)
        print(f"wrote a simulated database to {root}; check it with: garnet-viz index {root}")
        return 0

    parser.set_defaults(run=run)


def _folds_arg(text: str) -> list[int] | None:
    return None if text == "all" else [int(v) for v in text.split(",")]


@command("train", "train GarNet for a task and fold(s) on the fold's training garments")
def _train(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("root", type=Path)
    parser.add_argument("--task", choices=("shape", "weight", "both"), default="shape")
    parser.add_argument("--fold", type=_folds_arg, default=[1], help="K, K,L or all")
    parser.add_argument("--config", choices=("cpu", "paper"), default="cpu")
    parser.add_argument("--modality", choices=("depth", "rgb"), default="depth")
    parser.add_argument("--epochs", type=int, default=None)
    parser.add_argument("--device", default="cpu", help="cpu or cuda")
    parser.add_argument("--out", type=Path, default=Path("checkpoints"))
    parser.add_argument(
        "--backbone-weights",
        type=Path,
        default=None,
        help="a torchvision-format ResNet-18 state dict on disk",
    )
    parser.add_argument(
        "--freeze",
        action="store_true",
        help="freeze the backbone except conv1 (with --backbone-weights)",
    )

    def run(args: argparse.Namespace) -> int:
        from garnet_viz.workflow import train_many

        for path in train_many(
            args.root,
            _tasks(args.task),
            args.fold,
            args.config,
            args.modality,
            args.epochs,
            args.device,
            args.out,
            args.backbone_weights,
            args.freeze,
        ):
            print(f"wrote {path}")
        return 0

    parser.set_defaults(run=run)


def _tasks(text: str) -> list[str]:
    return ["shape", "weight"] if text == "both" else [text]


@command("embed", "compute and cache the similarity point of every frame")
def _embed(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("root", type=Path)
    parser.add_argument("--checkpoints", type=Path, default=Path("checkpoints"))
    parser.add_argument("--out", type=Path, default=None, help="also write the table (CSV)")

    def run(args: argparse.Namespace) -> int:
        from garnet_viz.workflow import load_embeddings

        table = load_embeddings(args.root, args.checkpoints)
        print(table.groupby(["task", "fold", "modality", "split"]).size().to_string())
        if args.out:
            table.to_csv(args.out, index=False)
            print(f"wrote {args.out}")
        return 0

    parser.set_defaults(run=run)


@command("evaluate", "accuracy tables, confusions, early stops and the region-mass ablation")
def _evaluate(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("root", type=Path)
    parser.add_argument("--checkpoints", type=Path, default=Path("checkpoints"))
    add_rule_args(parser)
    parser.add_argument("--out", type=Path, default=Path("results"))

    def run(args: argparse.Namespace) -> int:
        from garnet_viz.analysis.report import evaluation_report, format_report, write_report
        from garnet_viz.workflow import (
            evaluation_meta,
            label_functions,
            run_evaluation,
            training_table,
        )

        rules = rules_from_args(args)
        db, embeddings, per_video = run_evaluation(args.root, args.checkpoints, rules)
        tables = evaluation_report(per_video, embeddings, *label_functions(db), rules)
        tables["training"] = training_table(db, args.checkpoints, embeddings)
        meta = evaluation_meta(db, rules)
        data = "SIMULATED data" if meta["simulated"] else "real data"
        print(
            format_report(
                tables,
                f"GarNet evaluation on {data} ({db.index.root}), "
                f"{args.mode} regions at {args.level:g}%, labels "
                f"{db.labels.source}; paper columns: the authors' real data",
            )
        )
        print(f"wrote {write_report(tables, per_video, meta, args.out)}")
        return 0

    parser.set_defaults(run=run)


def _view_args(parser: argparse.ArgumentParser, task_default: str) -> None:
    from garnet_viz.viz.sinks import add_output_args

    parser.add_argument("root", type=Path)
    parser.add_argument("--checkpoints", type=Path, default=Path("checkpoints"))
    parser.add_argument("--task", choices=("shape", "weight", "both"), default=task_default)
    parser.add_argument("--modality", choices=("depth", "rgb"), default="depth")
    add_rule_args(parser)
    add_output_args(parser)


@command("view", "one sequence frame by frame: frames, maps, decision points, votes")
def _view(parser: argparse.ArgumentParser) -> None:
    _view_args(parser, "both")
    parser.add_argument("--sequence", required=True, help="e.g. shirts_2_video_03")
    parser.add_argument(
        "--fold",
        type=int,
        default=None,
        help="the fold whose map to use (default: the one testing it)",
    )

    def run(args: argparse.Namespace) -> int:
        from garnet_viz.views import show_sequence

        rules = rules_from_args(args)
        show_sequence(
            args.root,
            args.checkpoints,
            args.sequence,
            _tasks(args.task),
            args.fold,
            args.modality,
            rules,
            args,
        )
        return 0

    parser.set_defaults(run=run)


@command("folds", "the folds' maps side by side, with their test videos' decisions")
def _folds(parser: argparse.ArgumentParser) -> None:
    _view_args(parser, "shape")
    parser.add_argument("--sequence", default=None, help="also show this sequence's view")

    def run(args: argparse.Namespace) -> int:
        from garnet_viz.views import show_folds

        if args.task == "both":
            raise ValueError("folds shows one task at a time: --task shape or --task weight")
        rules = rules_from_args(args)
        show_folds(args.root, args.checkpoints, args.task, args.modality, rules, args)
        return 0

    parser.set_defaults(run=run)


@command("bench", "measure the project's speed figures and write them as JSON")
def _bench(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quick", action="store_true", help="small inputs, about a minute")
    parser.add_argument("--out", type=Path, default=Path("bench.json"))

    def run(args: argparse.Namespace) -> int:
        from garnet_viz.bench import write_benchmarks

        document = write_benchmarks(args.out, args.quick)
        for f in document["figures"]:
            print(
                f"{f['name']:40s} {f['median']:12.4g} {f['unit']} (min {f['min']:.4g}, "
                f"max {f['max']:.4g}, n={f['repeats']})"
            )
        print(f"wrote {args.out}")
        return 0

    parser.set_defaults(run=run)


@command("relabel", "edit weight bins as new label versions and recompute the clusters")
def _relabel(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("root", type=Path)
    action = parser.add_mutually_exclusive_group(required=True)
    action.add_argument("--thresholds", help="new gram thresholds, e.g. 175,300")
    action.add_argument(
        "--set", nargs="+", metavar="GARMENT=BIN", help="bins by hand, e.g. towels_3=medium"
    )
    action.add_argument(
        "--from",
        dest="from_table",
        type=Path,
        help="a garments table (shape,garment,grams,weight_bin)",
    )
    action.add_argument("--list", action="store_true", help="every version")
    action.add_argument("--show", type=int, metavar="V", help="the labels of version V")
    action.add_argument("--diff", type=int, nargs=2, metavar=("V1", "V2"))
    action.add_argument("--revert", type=int, metavar="V", help="a new version equal to V")
    action.add_argument(
        "--suggest",
        action="store_true",
        help="garments whose held-out votes disagree most with their bin",
    )
    parser.add_argument("--note", default="", help="why (kept with the version)")
    parser.add_argument("--checkpoints", type=Path, default=Path("checkpoints"))
    add_rule_args(parser)
    parser.add_argument("--no-recompute", action="store_true")
    parser.add_argument(
        "--sequence",
        default=None,
        help="with --connect: also re-log this sequence's weight map and votes",
    )
    parser.add_argument(
        "--retrain",
        action="store_true",
        help="also retrain the weight networks for the new labels (minutes)",
    )
    from garnet_viz.viz.sinks import add_output_args

    add_output_args(parser)

    def run(args: argparse.Namespace) -> int:
        from garnet_viz.relabel_cli import relabel_command

        return relabel_command(args)

    parser.set_defaults(run=run)


@command("live", "decide frames one by one as they arrive: a replayed sequence or a folder")
def _live(parser: argparse.ArgumentParser) -> None:
    from garnet_viz.viz.sinks import add_output_args

    parser.add_argument("root", type=Path, help="the database the networks were trained on")
    parser.add_argument("--checkpoints", type=Path, default=Path("checkpoints"))
    source = parser.add_mutually_exclusive_group(required=True)
    source.add_argument("--sequence", help="replay this recorded sequence")
    source.add_argument("--watch", type=Path, help="decide PNG frames written into this folder")
    parser.add_argument("--rate", type=float, default=10.0, help="replay frames per second")
    parser.add_argument("--task", choices=("shape", "weight", "both"), default="both")
    parser.add_argument(
        "--fold",
        type=int,
        default=None,
        help="whose map (default: the fold testing --sequence, else 1)",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=10.0,
        help="--watch: stop after this many seconds without a new frame",
    )
    parser.add_argument(
        "--keep-observing", action="store_true", help="go on after every task has stopped"
    )
    parser.add_argument(
        "--runtime",
        choices=("onnx", "torchscript"),  # garnet_viz.model.inference.RUNTIMES
        default="onnx",
        help="network runtime: onnx (fastest for one frame here) or torchscript",
    )
    add_rule_args(parser)
    add_output_args(parser)

    def run(args: argparse.Namespace) -> int:
        from garnet_viz.views import run_live_command

        return run_live_command(args, _tasks(args.task))

    parser.set_defaults(run=run)


def build_parser() -> argparse.ArgumentParser:
    """The parser with every registered subcommand."""
    parser = argparse.ArgumentParser(prog="garnet-viz", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    for name, (help_text, add_arguments) in COMMANDS.items():
        add_arguments(sub.add_parser(name, help=help_text, description=help_text))
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point: parse, run, and turn the library's errors into one clear line."""
    args = build_parser().parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except (DatabaseError, LabelError, FileNotFoundError, ValueError, KeyError) as err:
        message = err.args[0] if isinstance(err, KeyError) and err.args else err
        print(f"garnet-viz {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
