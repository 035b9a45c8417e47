"""``python app.py`` (also ``garnet-viz app``): data, models, evaluation, then the views.

Each step reuses what an earlier run left (database, checkpoints, embedding cache), so a
second run goes straight to the views. Where a viewer is open while the app works (served,
spawned or connected), the shape views are sent as soon as the shape network is trained,
and sent again with weight once the weight maps are made (the cpu config shares each fold's
shape map: seconds; with ``--set share_map=false`` a weight network trains for minutes): a
fresh clone waits for one network.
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
    add_seed,
    rules_from_args,
    sink_from_args,
)
from garnet_viz.commands.runner import run_command
from garnet_viz.data.layout import DEFAULT_ROOT
from garnet_viz.errors import UnknownName

NAME = "app"
HELP = (
    "GarNet visualisation. With no arguments: simulate the default database into "
    f"{DEFAULT_ROOT} if missing, train the cpu models of fold 1 if missing, evaluate, and "
    "open the views: the native viewer with a display (the shape views open while the weight "
    "maps are made), else the workbench page on 127.0.0.1 (every test video of every fold "
    "with networks, the folds, the annotation; --serve for the web viewer alone)."
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--root",
        type=Path,
        default=DEFAULT_ROOT,
        help="database root; the authors' real Database/ works too",
    )
    parser.add_argument(
        "--checkpoints", type=Path, default=DEFAULT_CHECKPOINTS, help="checkpoint folder"
    )
    parser.add_argument(
        "--results", type=Path, default=Path("results"), help="where the evaluation is written"
    )
    parser.add_argument(
        "--config",
        choices=("cpu", "paper"),
        default="cpu",
        help="the networks to use, trained where missing: cpu (minutes on 2 cores) or paper "
        "(the authors' recipe, hours without a GPU; what import-model writes)",
    )
    parser.add_argument("--all-folds", action="store_true", help="train and show all folds")
    parser.add_argument("--epochs", type=int, default=None, help="override the config's")
    add_seed(parser)  # trained where missing, then shown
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
    from garnet_viz.data.tasks import task_names
    from garnet_viz.pipeline.database import data_kind, ensure_default_database, open_database
    from garnet_viz.pipeline.models import (
        TrainJob,
        ensure_models,
        kept_recipe_notices,
        open_networks,
    )
    from garnet_viz.pipeline.training_view import Building
    from garnet_viz.viz.view import ViewerSession, deliver_recordings

    sink = sink_from_args(args)  # bad output options are refused before any work
    workbench = _opens_workbench(args, sink)
    watched = None if args.no_view or args.annotate or sink.mode == "save" else sink
    building = Building(watched, args.root)
    try:
        ensure_default_database(args.root, args.workers, on_capture=building.capture)
        db = open_database(args.root)
        print(
            f"data: {data_kind(args.root)}: {args.root}, {len(db.index.sequences)} sequences, "
            f"{len(db.index.problems)} problem(s) (garnet-viz index {args.root} lists them)"
        )
        folds = db.fold_numbers if args.all_folds else db.fold_numbers[:1]
        seeds = None if args.seed is None else [args.seed]
        job = TrainJob(
            task_names(), folds, args.config, epochs=args.epochs, out=args.checkpoints, seeds=seeds
        )
        for notice in kept_recipe_notices(db, job):
            print(notice)
        if args.annotate or args.no_view or sink.mode == "save" or workbench:  # one delivery
            ensure_models(db, job, on_epoch=building.epoch)
            building.close(stop_server=True)  # the workbench serves a viewer of its own
            networks = open_networks(db, args.checkpoints, args.seed)  # after any training
            evaluation = _evaluate(args, db, networks, folds)
            result = evaluation.only_folds(folds)
            if workbench:
                _open_workbench(args, evaluation, networks)  # every fold with networks
            elif args.annotate:
                _annotate(args, result)
            elif not args.no_view:
                _report_saved(deliver_recordings(_recordings(result, args.sequence), sink))
            return 0
        with ViewerSession(sink, building.take_server()) as viewer:
            _show_while_training(args, db, job, folds, viewer, building=building)
    finally:
        building.close(stop_server=True)  # a server not handed to the views
    return 0


def _show_while_training(args, db, job, folds, viewer, *, building) -> None:
    """Train the first task's networks, show its views, then train the others and send
    the views again with them: the views open minutes sooner on a fresh clone. The
    networks are read after each training, as what is on disk changed."""
    import dataclasses

    from garnet_viz.pipeline.models import ensure_models, missing_requests, open_networks

    first, *later = job.tasks
    ensure_models(db, dataclasses.replace(job, tasks=[first]), on_epoch=building.epoch)
    pending = [t for t in later if missing_requests(db, dataclasses.replace(job, tasks=[t]))]
    shown = [t for t in job.tasks if t not in pending]
    networks = open_networks(db, args.checkpoints, args.seed)
    result = _evaluate(args, db, networks, folds, shown).only_folds(folds)
    viewer.send(_recordings(result, args.sequence, pending=pending))
    if not pending:
        return
    viewer.announce()
    print(f"      the {', '.join(pending)} views join them once its maps are made")
    ensure_models(db, dataclasses.replace(job, tasks=pending), on_epoch=building.epoch)
    networks = open_networks(db, args.checkpoints, args.seed)  # the networks just trained
    result = _evaluate(args, db, networks, folds).only_folds(folds)
    viewer.send(_recordings(result, args.sequence, only=pending))
    print(f"[4/4] the views now show {', '.join(job.tasks)}")


def _evaluate(args: argparse.Namespace, db, networks, folds, tasks=None):
    """Evaluate ``networks`` (of ``tasks``, default all), print the accuracy tables of the
    shown ``folds`` and write their tables to ``args.results``; returns the evaluation of
    every fold (the workbench shows them all)."""
    from garnet_viz.analysis.report import format_report, write_report
    from garnet_viz.pipeline.database import data_kind
    from garnet_viz.pipeline.evaluation import run_evaluation

    print("[3/4] evaluating (embeddings are cached beside the checkpoints) ...")
    evaluation = run_evaluation(db, networks, rules_from_args(args), tasks=tasks)
    result = evaluation.only_folds(folds)
    tables = result.tables(ablation=False)  # garnet-viz evaluate has it
    shown = {k: v for k, v in tables.items() if k.startswith("accuracy") or k == "training"}
    title = (
        f"accuracy (%) on {data_kind(args.root)} data, folds {folds}; paper columns are the "
        "authors' real data"
    )
    print(format_report(shown, title))
    write_report(tables, result.per_video, result.meta(), args.results)
    print(f"      all tables in {args.results}/ (the region-mass ablation: garnet-viz evaluate)")
    return evaluation


def _opens_workbench(args: argparse.Namespace, sink) -> bool:
    """With no display and no output option the app opens the workbench page: the
    browser is where the views are seen (``--serve`` still serves the web viewer alone)."""
    chosen = args.save or args.connect or args.serve or args.spawn
    return not chosen and sink.mode == "serve" and not (args.no_view or args.annotate)


def _annotate(args: argparse.Namespace, result) -> None:
    """The annotation page on the evaluated database and the shown folds' points."""
    from garnet_viz.commands.annotate import page_options, serve_session

    print("[4/4] opening the annotation page (weight bins) ...")
    session = _session_of(args, result)
    serve_session(session, args.bind, args.port, args.grpc_port, **page_options(args))


def _open_workbench(args: argparse.Namespace, evaluation, networks) -> None:
    """The whole workbench on the evaluated database: every fold with networks, not only
    the folds shown, from the points and networks the evaluation read."""
    from garnet_viz.commands.annotate import page_options, serve_session
    from garnet_viz.pipeline.workbench import Workbench

    print("[4/4] opening the workbench (every test video, the folds, the annotation) ...")
    session = _session_of(args, evaluation)
    workbench = Workbench(session, networks)
    serve_session(session, args.bind, args.port, args.grpc_port, workbench, **page_options(args))


def _session_of(args: argparse.Namespace, evaluation):  # noqa: ANN202 (an AnnotationSession)
    """The annotation session on what the evaluation read and made: its database, points
    and maps (made under the store's labels: not made again)."""
    from garnet_viz.pipeline.annotation import AnnotationSession

    return AnnotationSession.open(
        args.root,
        args.checkpoints,
        evaluation.rules,
        db=evaluation.db,
        embeddings=evaluation.embeddings,
        made=evaluation.maps,
    )


def _recordings(result, sequence: str | None, pending=(), only=None) -> list:
    """The app's recordings of an evaluation (one sequence's and the overview, if asked)."""
    from garnet_viz.pipeline.evaluation import map_notes
    from garnet_viz.pipeline.views import inspection_recordings

    recordings = inspection_recordings(
        result.db,
        result.embeddings,
        result.per_video,
        rules=result.rules,
        made=result.maps,
        notes=map_notes(result.checkpoints),
        pending=pending,
        only=only,
    )
    if sequence is not None:
        recordings = [r for i, r in enumerate(recordings) if i == 0 or r.name == sequence]
        if len(recordings) == 1:
            raise UnknownName(f"{sequence!r} is not a test sequence of the shown folds")
    if only is None:
        print(
            f"[4/4] opening the views: {len(recordings) - 1} test sequences, each a recording "
            "named by it, and an overview (the videos' table, the folds side by side)"
        )
    return recordings


def _report_saved(path) -> None:
    if path is not None:
        print(f"      saved {path}; open it with: rerun {path}")


def main(argv: Sequence[str] | None = None) -> int:
    """``python app.py``: this command with the app's own program name."""
    return run_command(__name__, argv, prog="app.py")
