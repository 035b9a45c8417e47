"""``garnet-viz view ROOT --sequence S``: one sequence frame by frame."""

from __future__ import annotations

import argparse

from garnet_viz.commands.args import (
    add_checkpoints,
    add_modality,
    add_output_args,
    add_root,
    add_rule_args,
    add_seed,
    add_task,
    rules_from_args,
    sink_from_args,
    tasks_from_arg,
)

NAME = "view"
HELP = "one sequence frame by frame: frames, maps, decision points, votes"


def add_view_arguments(parser: argparse.ArgumentParser, task_default: str) -> None:
    """What every view command takes: the data, networks, task, rules and sink."""
    add_root(parser)
    add_checkpoints(parser)
    add_seed(parser)
    add_task(parser, task_default)
    add_modality(parser)
    add_rule_args(parser)
    add_output_args(parser)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_view_arguments(parser, "both")
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--sequence", help="e.g. shirts_2_video_03")
    which.add_argument(
        "--all", action="store_true", help="every test sequence, each a recording, and an index"
    )
    parser.add_argument(
        "--fold", type=int, default=None, help="whose map to use (default: the fold testing it)"
    )


def run(args: argparse.Namespace) -> int:
    from garnet_viz.pipeline.database import open_database
    from garnet_viz.pipeline.models import load_embeddings, open_networks
    from garnet_viz.pipeline.views import sequence_view
    from garnet_viz.viz.view import deliver

    rules, sink = rules_from_args(args), sink_from_args(args)
    if args.all:
        return _all(args, rules, sink)
    db = open_database(args.root)
    embeddings = load_embeddings(db, open_networks(db, args.checkpoints, args.seed))
    view = sequence_view(
        db,
        embeddings,
        args.sequence,
        tasks=tasks_from_arg(args.task),
        rules=rules,
        fold=args.fold,
        modality=args.modality,
    )
    deliver([view], sink, args.sequence)
    return 0


def _all(args: argparse.Namespace, rules, sink) -> int:
    from garnet_viz.pipeline.database import open_database
    from garnet_viz.pipeline.evaluation import map_notes, run_evaluation
    from garnet_viz.pipeline.models import open_networks
    from garnet_viz.pipeline.views import inspection_recordings
    from garnet_viz.viz.view import deliver_recordings

    db = open_database(args.root)
    result = run_evaluation(db, open_networks(db, args.checkpoints, args.seed), rules)
    tasks = set(tasks_from_arg(args.task))
    embeddings = result.embeddings[
        result.embeddings.task.isin(tasks) & (result.embeddings.modality == args.modality)
    ]
    recordings = inspection_recordings(
        result.db,
        embeddings,
        result.per_video,
        rules=rules,
        modality=args.modality,
        made=result.maps,
        notes=map_notes(result.checkpoints),
    )
    deliver_recordings(recordings, sink)
    print(f"{len(recordings) - 1} test sequences, each a recording, and the overview")
    return 0
