"""``garnet-viz relabel ROOT``: read or edit the label versions, then report what changed."""

from __future__ import annotations

import argparse
from collections.abc import Mapping
from pathlib import Path

from garnet_viz.commands.args import (
    add_checkpoints,
    add_output_args,
    add_root,
    add_rule_args,
    chose_output,
    rules_from_args,
    sink_from_args,
)
from garnet_viz.data.label_store import LabelStore, Version, parse_version
from garnet_viz.data.labels import describe_bins

NAME = "relabel"
HELP = "edit weight bins as new label versions and recompute the clusters"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_root(parser)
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
    action.add_argument(
        "--list",
        action="store_true",
        help="every version, * the current one; those never current are marked",
    )
    action.add_argument("--show", metavar="V", help="the labels of version V (3 or v3)")
    action.add_argument(
        "--diff", nargs=2, metavar=("V1", "V2"), help="the garments whose bin differs"
    )
    action.add_argument("--revert", metavar="V", help="a new version equal to V")
    action.add_argument(
        "--suggest",
        action="store_true",
        help="garments whose held-out votes disagree most with their bin",
    )
    parser.add_argument("--note", default="", help="why (kept with the version)")
    add_checkpoints(parser)
    add_rule_args(parser)
    parser.add_argument(
        "--no-recompute", action="store_true", help="write the version without recomputing"
    )
    parser.add_argument(
        "--sequence", default=None, help="with --connect: also re-log this sequence's weight view"
    )
    parser.add_argument(
        "--retrain",
        action="store_true",
        help="also make the weight checkpoints again for the new labels, each with the recipe "
        "it was trained with (a shared map: saved again, seconds; a weight network of its own, "
        "share_map=false: trained again, minutes)",
    )
    add_output_args(parser)


def _print_versions(store: LabelStore) -> None:
    """Every version, the current one marked ``*``, and those never current (written by
    an edit that stopped before HEAD moved to them: no version names them as parent)."""
    versions = store.versions()
    if not versions:
        print(
            f"no label versions in {store.folder} yet: the labels are the database's own; "
            "the first edit stores them as v1"
        )
        return
    head = store.head()
    never = store.never_current(versions)
    for v in versions:
        mark = "*" if v.number == head else " "
        print(
            f"{mark} v{v.number}  parent {v.parent}  {v.time}  {v.labels.source:12s}  "
            f"{v.labels.fingerprint}  {v.note}" + ("  (never current)" if v.number in never else "")
        )
    if never:
        print(
            f"never current: {', '.join(f'v{n}' for n in never)} (an edit stopped after "
            "writing it and before HEAD moved to it: no version names it as its parent; kept)"
        )
    left = store.temporaries()
    if left:
        print(
            f"{len(left)} temporary file(s) of edits that did not finish: "
            "the next edit removes them"
        )


def _print_labels(version: Version) -> None:
    print(f"version {version.number}: {version.note}; bins {describe_bins(version.labels)}")
    for garment, weight_bin in sorted(version.labels.weight.items()):
        grams = version.labels.grams.get(garment)
        print(f"  {garment:14s} {weight_bin:7s}" + (f" {grams:g} g" if grams else ""))
    _print_coverage(version.labels.weight)


def _print_coverage(weight: Mapping[str, str]) -> None:
    from garnet_viz.analysis.label_quality import (
        bin_coverage,
        coverage_warnings,
        shape_only_triplet_accuracy,
    )
    from garnet_viz.data.tasks import versioned_task

    classes = versioned_task().classes
    warnings = coverage_warnings(bin_coverage(weight, classes))
    for warning in warnings:
        print(f"note: {warning}")
    if warnings:
        print(
            "  (a network that sees one frame at a time learns a bin as the look of its garments)"
        )
        scores = " / ".join(
            f"{v:.2f}" for v in shape_only_triplet_accuracy(weight, classes).values()
        )
        print(
            f"  knowing each garment's shape alone gives held-out triplet accuracy {scores} "
            "(per fold); a map beats it only by telling garments of one shape apart"
        )


def _print_diff(store: LabelStore, a: int, b: int) -> None:
    rows = store.diff(a, b)
    print(f"{len(rows)} garment(s) differ between v{a} and v{b}")
    for garment, left, right in rows:
        print(f"  {garment:14s} {left} -> {right}")


def _print_report(report) -> None:
    from garnet_viz.analysis.report import interval_cells, interval_note

    print(f"{len(report.moved)} garment(s) moved bin:")
    print(report.moved.to_string(index=False) if len(report.moved) else "  none")
    print(
        "weight accuracy (%) per bin, before and after (no retraining: the weight "
        "maps' points, new clusters):"
    )
    print(interval_cells(report.accuracy).to_string())
    print(interval_note(report.accuracy, "weight", paper=False))
    print(f"{len(report.changed_videos)} video result(s) changed")
    if len(report.changed_videos):
        print(report.changed_videos.to_string(index=False))
    from garnet_viz.pipeline.compare import comparison_summary, format_comparison, paired_videos

    pairs = paired_videos(report.before, report.after)  # depth, decision points
    if len(pairs):
        print("the same videos, paired (depth, decision points):")
        print(format_comparison(comparison_summary(pairs), "the labels before", "the labels after"))


def _new_labels(store: LabelStore, current: Version, args: argparse.Namespace):
    from garnet_viz.pipeline.relabel import LabelEdit, edited_labels

    if args.revert is not None:
        number = parse_version(args.revert)
        return store.read(number).labels, f"revert to version {number}"
    edit = LabelEdit(
        tuple(float(t) for t in args.thresholds.split(",")) if args.thresholds else None,
        tuple(args.set) if args.set else None,
        args.from_table,
        args.note,
    )
    return edited_labels(current.labels, edit), edit.describe()


def run(args: argparse.Namespace) -> int:
    from garnet_viz.pipeline.database import label_store
    from garnet_viz.pipeline.relabel import commit_edit, open_store

    if args.list or args.show is not None or args.diff:  # reading: nothing is written
        store = label_store(args.root)
        store.head()  # a damaged HEAD is reported, whichever version is asked for
        if args.list:
            _print_versions(store)
        elif args.show is not None:
            _print_labels(store.read(parse_version(args.show)))
        else:
            _print_diff(store, *(parse_version(v) for v in args.diff))
        return 0
    rules = rules_from_args(args)
    if args.suggest:
        _print_suggestions(args, rules)
        return 0
    store = open_store(args.root)
    old = store.current()
    labels, note = _new_labels(store, old, args)
    new = commit_edit(store, labels, note, expected_head=old.number)
    if new is None:
        print(f"labels unchanged (the same as the current version v{old.number}): no new version")
        return 0
    print(f"wrote label version {new.number} (parent {new.parent}): {new.note}")
    _print_coverage(new.labels.weight)
    if args.no_recompute:
        return 0
    _recompute(args, old, new, rules)
    return 0


def _recompute(args: argparse.Namespace, old: Version, new: Version, rules) -> None:
    """What the edit from ``old`` to ``new`` changes on the cached points, printed, shown
    (an output option) and trained again (``--retrain``): the database opened once, under
    the new labels, and its networks read once."""
    from garnet_viz.pipeline.database import open_database
    from garnet_viz.pipeline.models import load_embeddings, open_networks
    from garnet_viz.pipeline.relabel import compare

    db = open_database(args.root, new.labels)
    networks = open_networks(db, args.checkpoints)
    embeddings = load_embeddings(db, networks, check_labels=False)  # the cached points
    _print_report(compare(embeddings, old.labels, new.labels, rules))
    if chose_output(args):
        _show(args, db, embeddings, old, rules)
    if args.retrain:
        _retrain(db, networks)


def _show(args: argparse.Namespace, db, embeddings, old: Version, rules) -> None:
    from garnet_viz.pipeline.views import relabel_recordings
    from garnet_viz.viz.view import deliver_recordings

    recordings = relabel_recordings(db, embeddings, old.labels, rules=rules, sequence=args.sequence)
    deliver_recordings(recordings, sink_from_args(args))


def _retrain(db, networks) -> None:
    from garnet_viz.pipeline.relabel import retrain

    print(
        "making the weight checkpoints again for the new labels, each with its own recipe "
        "(a shared map: seconds per fold; a weight network of its own: minutes) ..."
    )
    for path in retrain(db, networks):
        print(f"wrote {path}")


def _print_suggestions(args: argparse.Namespace, rules) -> None:
    from garnet_viz.analysis.label_quality import relabel_suggestions
    from garnet_viz.data.tasks import versioned_task
    from garnet_viz.pipeline.database import open_database
    from garnet_viz.pipeline.models import load_embeddings, open_networks
    from garnet_viz.pipeline.relabel import current_or_own, relabelled_results

    current, labels = current_or_own(args.root)
    db = open_database(args.root, labels)
    embeddings = load_embeddings(db, open_networks(db, args.checkpoints), check_labels=False)
    per_video = relabelled_results(embeddings, labels, rules)
    table = relabel_suggestions(per_video, labels.weight, versioned_task().classes)
    which = f"labels v{current.number}" if current else "the database's own labels (no version yet)"
    print(
        f"{which}: garments ranked by how much their held-out decision "
        "votes favour another bin (mean vote share at the stop; a hint, not a verdict)"
    )
    print(table.to_string(index=False))
