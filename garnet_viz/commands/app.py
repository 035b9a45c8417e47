"""``python app.py`` (also ``garnet-viz app``): data, models, evaluation, then the views.

Each step reuses what an earlier run left (database, checkpoints, embedding cache), so a
second run goes straight to the views.
"""

from __future__ import annotations

import argparse
from collections.abc import Sequence
from pathlib import Path

from garnet_viz.commands.annotate import add_page_args
from garnet_viz.commands.args import (
    DEFAULT_CHECKPOINTS,
    add_output_args,
    add_rule_args,
    rules_from_args,
    sink_from_args,
)
from garnet_viz.data.layout import DEFAULT_ROOT

NAME = "app"
HELP = (
    "GarNet visualisation. With no arguments: simulate the default database into "
    f"{DEFAULT_ROOT} if missing, train the cpu models of fold 1 if missing, evaluate, and "
    "open the views (served on 127.0.0.1 when there is no display)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--root",
        type=Path,
        default=DEFAULT_ROOT,
        help="database root; the authors' real Database/ works too",
    )
    parser.add_argument("--checkpoints", type=Path, default=DEFAULT_CHECKPOINTS)
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--all-folds", action="store_true", help="train and show all folds")
    parser.add_argument("--epochs", type=int, default=None, help="override the cpu config's")
    parser.add_argument(
        "--sequence", default=None, help="show only this test sequence (default: all of them)"
    )
    add_rule_args(parser)
    parser.add_argument("--workers", type=int, default=None, help="simulator processes")
    parser.add_argument("--no-view", action="store_true", help="stop after the evaluation")
    parser.add_argument(
        "--annotate",
        action="store_true",
        help="instead of the views, the annotation page: click a garment, change its weight bin",
    )
    add_output_args(parser)
    add_page_args(parser, viewer_options=False)


def run(args: argparse.Namespace) -> int:
    from garnet_viz.analysis.report import format_report, write_report
    from garnet_viz.data.tasks import task_names
    from garnet_viz.pipeline.database import data_kind, ensure_default_database, open_database
    from garnet_viz.pipeline.evaluation import run_evaluation
    from garnet_viz.pipeline.models import TrainJob, ensure_models

    sink = sink_from_args(args)  # bad output options are refused before any work
    ensure_default_database(args.root, args.workers)
    db = open_database(args.root)
    kind = data_kind(args.root)
    print(
        f"data: {kind}: {args.root}, {len(db.index.sequences)} sequences, "
        f"{len(db.index.problems)} problem(s) (garnet-viz index {args.root} lists them)"
    )
    folds = db.fold_numbers if args.all_folds else db.fold_numbers[:1]
    ensure_models(db, TrainJob(task_names(), folds, epochs=args.epochs, out=args.checkpoints))
    print("[3/4] evaluating (embeddings are cached beside the checkpoints) ...")
    result = run_evaluation(args.root, args.checkpoints, rules_from_args(args), db)
    result = result.only_folds(folds)
    tables = result.tables(ablation=False)  # garnet-viz evaluate has it
    shown = {k: v for k, v in tables.items() if k.startswith("accuracy") or k == "training"}
    print(
        format_report(
            shown,
            f"accuracy (%) on {kind} data, folds {folds}; paper columns are the authors' real data",
        )
    )
    write_report(tables, result.per_video, result.meta(), args.results)
    print(f"      all tables in {args.results}/ (the region-mass ablation: garnet-viz evaluate)")
    if args.annotate:
        _annotate(args, result)
    elif not args.no_view:
        _open_views(result, args.sequence, sink)
    return 0


def _annotate(args: argparse.Namespace, result) -> None:
    from garnet_viz.commands.annotate import serve_session
    from garnet_viz.pipeline.annotation import AnnotationSession

    print("[4/4] opening the annotation page (weight bins) ...")
    session = AnnotationSession(
        args.root, args.checkpoints, result.rules, db=result.db, embeddings=result.embeddings
    )
    serve_session(session, args.bind, args.port, args.grpc_port)


def _open_views(result, sequence: str | None, sink) -> None:
    from garnet_viz.pipeline.views import inspection_recordings
    from garnet_viz.viz.view import deliver_recordings

    recordings = inspection_recordings(
        result.db, result.embeddings, result.per_video, rules=result.rules, made=result.maps
    )
    if sequence is not None:
        recordings = [r for i, r in enumerate(recordings) if i == 0 or r.name == sequence]
        if len(recordings) == 1:
            raise KeyError(f"{sequence!r} is not a test sequence of the shown folds")
    print(
        f"[4/4] opening the views: {len(recordings) - 1} test sequences, each a recording named "
        "by it, and an overview (the videos' table, the folds side by side)"
    )
    path = deliver_recordings(recordings, sink)
    if sink.mode == "save":
        print(f"      saved {path}; open it with: rerun {path}")


def main(argv: Sequence[str] | None = None) -> int:
    """``python app.py``: this command with the app's own program name."""
    from garnet_viz.cli import run_command

    return run_command(__name__, argv, prog="app.py")
