"""The main job behind ``python app.py``: data, models, evaluation, then the views.

Each step reuses what an earlier run left (database, checkpoints, embedding cache), so a
second run goes straight to the views.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from pathlib import Path

from garnet_viz.analysis.report import evaluation_report, format_report, write_report
from garnet_viz.data.synth.database import (
    SynthConfig,
    is_simulated,
    pending_captures,
    synthesise_database,
)
from garnet_viz.model.checkpoints import checkpoint_name, read_checkpoint
from garnet_viz.model.configs import get_config
from garnet_viz.model.training import TrainRequest, train
from garnet_viz.options import add_rule_args, rules_from_args
from garnet_viz.viz.sinks import add_output_args
from garnet_viz.workflow import (
    Database,
    evaluation_meta,
    label_functions,
    open_database,
    run_evaluation,
    training_table,
)

DEFAULT_ROOT = Path("datasets/garnet-sim")
TASKS = ("shape", "weight")


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="app.py",
        description="GarNet visualisation. With no arguments: simulate the default database "
        f"into {DEFAULT_ROOT} if missing, train the cpu models of fold 1 if missing, "
        "evaluate, and open the views (served on 127.0.0.1 when there is no display).",
    )
    parser.add_argument(
        "--root",
        type=Path,
        default=DEFAULT_ROOT,
        help="database root; the authors' real Database/ works too",
    )
    parser.add_argument("--checkpoints", type=Path, default=Path("checkpoints"))
    parser.add_argument("--results", type=Path, default=Path("results"))
    parser.add_argument("--all-folds", action="store_true", help="train and show all folds")
    parser.add_argument("--epochs", type=int, default=None, help="override the cpu config's")
    parser.add_argument(
        "--sequence",
        default=None,
        help="sequence to show (default: the first test sequence of the first fold)",
    )
    add_rule_args(parser)
    parser.add_argument("--workers", type=int, default=None, help="simulator processes")
    parser.add_argument("--no-view", action="store_true", help="stop after the evaluation")
    add_output_args(parser)
    return parser.parse_args(argv)


def ensure_database(root: Path, workers: int | None) -> None:
    """Make the simulated default database when it is missing or unfinished."""
    if root != DEFAULT_ROOT or pending_captures(root, SynthConfig()) == 0:
        return
    print(
        f"[1/4] simulating the default database into {root} (MuJoCo cloth; about 80 s on "
        "2 cores; resumes if interrupted) ..."
    )
    start = time.perf_counter()
    synthesise_database(root, SynthConfig(), workers)
    print(f"      database ready in {time.perf_counter() - start:.0f} s")


def _reusable(path: Path, db: Database, task: str) -> bool:
    if not path.is_file():
        return False
    meta = read_checkpoint(path)["meta"]
    same_labels = task == "shape" or meta["label_fingerprint"] == db.labels.fingerprint
    return meta["database_fingerprint"] == db.index.fingerprint and same_labels


def ensure_models(db: Database, out: Path, folds: Sequence[int], epochs: int | None) -> None:
    """Train the cpu networks of each task and fold that have no usable checkpoint."""
    config = get_config("cpu", epochs)
    for task in TASKS:
        for k in folds:
            path = out / checkpoint_name(task, k, config.name, "depth")
            if _reusable(path, db, task):
                continue
            print(
                f"[2/4] training {task} fold {k} ({config.name} config: {config.epochs} "
                f"epochs of {config.steps_per_epoch} steps; a few minutes on 2 cores) ..."
            )
            train(db.index, db.labels, TrainRequest(task, db.fold(k), config, out=out))


def main(argv: Sequence[str] | None = None) -> int:
    """Run the main job and say what was done."""
    args = parse_args(argv)
    ensure_database(args.root, args.workers)
    db = open_database(args.root)
    kind = "SIMULATED (MuJoCo cloth)" if is_simulated(args.root) else "real (not simulated)"
    print(
        f"data: {kind}: {args.root}, {len(db.index.sequences)} sequences, "
        f"{len(db.index.problems)} problem(s) (garnet-viz index {args.root} lists them)"
    )
    folds = [f.number for f in db.folds] if args.all_folds else [db.folds[0].number]
    ensure_models(db, args.checkpoints, folds, args.epochs)
    rules = rules_from_args(args)
    print("[3/4] evaluating (embeddings are cached beside the checkpoints) ...")
    db, embeddings, per_video = run_evaluation(args.root, args.checkpoints, rules, db)
    embeddings = embeddings[embeddings.fold.isin(folds)]
    per_video = per_video[per_video.fold.isin(folds)]
    tables = evaluation_report(per_video, embeddings, *label_functions(db), rules)
    training = training_table(db, args.checkpoints, embeddings)
    tables["training"] = training[training.index.get_level_values("fold").isin(folds)]
    print(
        format_report(
            {k: v for k, v in tables.items() if k.startswith("accuracy") or k == "training"},
            f"accuracy (%) on {kind} data, folds {folds}; paper columns are the authors' real data",
        )
    )
    write_report(tables, per_video, evaluation_meta(db, rules), args.results)
    print(f"      all tables in {args.results}/")
    if args.no_view:
        return 0
    from garnet_viz.views import folds_logger, sequence_logger, show

    sequence = args.sequence or sorted(per_video.sequence)[0]
    print(f"[4/4] opening the views: {sequence} frame by frame, and the folds side by side")
    loggers = [sequence_logger(db, embeddings, sequence, TASKS, None, "depth", rules)]
    loggers += [folds_logger(db, embeddings, task, "depth", rules) for task in TASKS]
    path = show(loggers, args, "garnet_viz")
    if args.save:
        print(f"      saved {path}; open it with: rerun {path}")
    return 0
