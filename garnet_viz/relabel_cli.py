"""The ``relabel`` subcommand: read or edit the label versions, then report what changed."""

from __future__ import annotations

import argparse

from garnet_viz.data.label_store import (
    LabelStore,
    Version,
    parse_overrides,
    with_overrides,
    with_thresholds,
)
from garnet_viz.data.labels import class_names, label_set_from_table, read_garments_table
from garnet_viz.options import rules_from_args
from garnet_viz.relabel import recompute
from garnet_viz.workflow import label_store, open_database


def _store(args: argparse.Namespace) -> LabelStore:
    """The database's store, holding its own labels as version 1 if it was empty."""
    store = label_store(args.root)
    if store.head() is None:
        labels = open_database(args.root).labels
        store.commit(labels, f"initial labels ({labels.source})")
    return store


def _print_versions(store: LabelStore) -> None:
    head = store.head()
    for number in store.numbers():
        v = store.read(number)
        mark = "*" if number == head else " "
        print(
            f"{mark} v{number}  parent {v.parent}  {v.time}  {v.labels.source:12s}  "
            f"{v.labels.fingerprint}  {v.note}"
        )


def _print_labels(version: Version) -> None:
    print(
        f"version {version.number} ({version.labels.source}, thresholds "
        f"{version.labels.thresholds}): {version.note}"
    )
    for gid, weight_bin in sorted(version.labels.weight.items()):
        grams = version.labels.grams.get(gid)
        print(f"  {gid:14s} {weight_bin:7s}" + (f" {grams:g} g" if grams else ""))


def _edit(store: LabelStore, args: argparse.Namespace) -> Version:
    old = store.current().labels
    if args.thresholds:
        new = with_thresholds(old, [float(t) for t in args.thresholds.split(",")])
    elif args.set:
        new = with_overrides(old, parse_overrides(args.set))
    else:
        new = label_set_from_table(read_garments_table(args.from_table))
    note = args.note or " ".join(
        f"--{k} {v}"
        for k, v in (("thresholds", args.thresholds), ("set", args.set), ("from", args.from_table))
        if v
    )
    return store.commit(new, note)


def relabel_command(args: argparse.Namespace) -> int:
    """Run one relabel action; edits print the recomputed weight results."""
    store = _store(args)
    if args.list:
        _print_versions(store)
        return 0
    if args.show is not None:
        _print_labels(store.read(args.show))
        return 0
    if args.diff:
        rows = store.diff(*args.diff)
        print(f"{len(rows)} garment(s) differ between v{args.diff[0]} and v{args.diff[1]}")
        for gid, a, b in rows:
            print(f"  {gid:14s} {a} -> {b}")
        return 0
    rules = rules_from_args(args)
    if args.suggest:
        _print_suggestions(args, store.current(), rules)
        return 0
    old = store.current()
    new = store.revert(args.revert) if args.revert is not None else _edit(store, args)
    print(f"wrote label version {new.number} (parent {new.parent}): {new.note}")
    if args.no_recompute:
        return 0
    report = recompute(args.root, args.checkpoints, old, new, rules)
    print(f"{len(report.moved)} garment(s) moved bin:")
    print(report.moved.to_string(index=False) if len(report.moved) else "  none")
    print(
        "weight accuracy (%) per bin, before and after (no retraining: the weight "
        "networks' points, new clusters):"
    )
    print(report.accuracy.to_string())
    print(f"{len(report.changed_videos)} video result(s) changed")
    if len(report.changed_videos):
        print(report.changed_videos.to_string(index=False))
    if args.save or args.connect or args.serve or args.spawn:
        from garnet_viz.views import show_relabel

        show_relabel(
            args.root, args.checkpoints, old.labels, new.labels, rules, args, args.sequence
        )
    if args.retrain:
        _retrain(args, report)
    return 0


def _retrain(args: argparse.Namespace, report) -> None:
    from garnet_viz.workflow import train_many

    folds = sorted(int(k) for k in report.after.fold.unique())
    print(
        f"retraining the weight networks of folds {folds} for the new labels "
        "(cpu config: a few minutes per fold) ..."
    )
    for path in train_many(args.root, ["weight"], folds, out=args.checkpoints):
        print(f"wrote {path}")


def _print_suggestions(args: argparse.Namespace, current: Version, rules) -> None:
    from garnet_viz.analysis.label_quality import relabel_suggestions
    from garnet_viz.relabel import weight_results
    from garnet_viz.workflow import load_embeddings

    db = open_database(args.root, current.labels)
    embeddings = load_embeddings(args.root, args.checkpoints, db, check_labels=False)
    per_video = weight_results(embeddings, current.labels, rules)
    table = relabel_suggestions(per_video, current.labels.weight, class_names("weight"))
    print(
        f"labels v{current.number}: garments ranked by how much their held-out decision "
        "votes favour another bin (mean vote share at the stop; a hint, not a verdict)"
    )
    print(table.to_string(index=False))
