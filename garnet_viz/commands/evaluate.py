"""``garnet-viz evaluate ROOT``: the paper's tables and more, written as CSV and JSON."""

from __future__ import annotations

import argparse
from pathlib import Path

from garnet_viz.commands.args import (
    add_checkpoints,
    add_root,
    add_rule_args,
    add_seed,
    rules_from_args,
)

NAME = "evaluate"
HELP = "accuracy tables, confusions, early stops and the region-mass ablation"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    add_root(parser)
    add_checkpoints(parser)
    add_rule_args(parser)
    add_seed(parser)
    parser.add_argument(
        "--resample-seeds",
        type=int,
        default=1,
        metavar="N",
        help="paper mode: decide again with the regions' 1,000-point resample drawn with seeds "
        "0..N-1 (the authors' is unseeded) and report each fold's range of DP accuracy, in "
        "resample_seeds.csv (default 1: seed 0 alone)",
    )
    parser.add_argument(
        "--out", type=Path, default=Path("results"), help="folder for the CSV and JSON files"
    )


def run(args: argparse.Namespace) -> int:
    from garnet_viz.analysis.report import format_report, write_report
    from garnet_viz.pipeline.database import data_kind, open_database
    from garnet_viz.pipeline.evaluation import run_evaluation
    from garnet_viz.pipeline.maps import is_map_database
    from garnet_viz.pipeline.models import open_networks
    from garnet_viz.pipeline.spread import check_resample_seeds

    rules = rules_from_args(args)
    check_resample_seeds(rules, args.resample_seeds)
    if is_map_database(args.root):
        return _evaluate_published(args)
    db = open_database(args.root)
    networks = open_networks(db, args.checkpoints, args.seed)
    result = run_evaluation(db, networks, rules)
    tables = result.tables()
    header = (
        f"GarNet evaluation on {data_kind(db.index.root)} data ({db.index.root}), "
        f"{result.rules.describe()}, networks of seed {result.seed}, labels "
        f"{db.labels.source}; paper columns: the authors' real data"
    )
    print(format_report(tables, header))
    provenance = {**result.meta(), "resample_seeds": list(range(args.resample_seeds))}
    if provenance["simulator_mismatch"]:
        print(f"note: {provenance['simulator_mismatch']}")
    out = write_report(tables, result.per_video, provenance, args.out)
    _write_spreads(result, networks, args, out)
    print(f"wrote {out}")
    return 0


def _write_spreads(result, networks, args: argparse.Namespace, out: Path) -> None:
    """seeds.csv where the folder holds several training seeds, resample_seeds.csv where
    several resample seeds were asked for; each printed, and one a run before this left
    removed (it would stand beside results it was not computed with)."""
    from garnet_viz.analysis.report import few_garments_note
    from garnet_viz.analysis.spread import SUMMARY_SEEDS
    from garnet_viz.data.atomic import write_text_atomic
    from garnet_viz.pipeline.spread import (
        RESAMPLE_FILE,
        SEEDS_FILE,
        resample_accuracies,
        resample_range,
        seed_accuracies,
    )

    for name in (SEEDS_FILE, RESAMPLE_FILE):
        (out / name).unlink(missing_ok=True)
    seeds = seed_accuracies(result, networks)
    if seeds is not None:
        summary = seeds[seeds.seed.isin(SUMMARY_SEEDS)]
        table = summary.pivot_table(
            index=["task", "modality", "fold", "method"],
            columns="seed",
            values="accuracy",
            sort=False,
        ).reindex(columns=list(SUMMARY_SEEDS))  # a blank interval keeps its column
        print(f"\n== training seeds: accuracy (%) over seeds ({SEEDS_FILE} has each) ==")
        print(table.to_string(na_rep=""))
        few = few_garments_note(result.per_video, "the seeds' sd")
        print(
            "mean low-high: 95% garment bootstrap of the seeds' mean, each test video's "
            f"correctness averaged over the seeds (over the folds only){'; ' + few if few else ''}"
        )
        write_text_atomic(out / SEEDS_FILE, seeds.to_csv(index=False))
    if args.resample_seeds > 1:
        spread = resample_accuracies(result, args.resample_seeds)
        print(
            f"\n== paper mode's resample: DP accuracy (%) over resample seeds "
            f"0..{args.resample_seeds - 1} =="
        )
        print(resample_range(spread).to_string())
        write_text_atomic(out / RESAMPLE_FILE, spread.to_csv(index=False))


def _evaluate_published(args: argparse.Namespace) -> int:
    """Imported maps: each video decided by the regions of all the others, per fold."""
    import json
    import sys

    from garnet_viz.data.atomic import write_text_atomic
    from garnet_viz.model.provenance import library_versions, machine
    from garnet_viz.pipeline.maps import evaluate_published, open_map_database
    from garnet_viz.pipeline.spread import (
        RESAMPLE_FILE,
        check_resample_seeds,
        published_resample_accuracies,
        resample_range,
    )

    maps = open_map_database(args.root)
    rules = rules_from_args(args)
    check_resample_seeds(rules, args.resample_seeds)
    per_video, table, warnings = evaluate_published(maps, rules)
    for line in warnings:
        print(f"warning: {line}", file=sys.stderr)
    print(
        f"{maps.record['kind']} ({args.root}): {maps.record['note']}; {rules.describe()}\n"
        "shape, decision points, % of videos right (leave one video out):"
    )
    print(table.to_string())
    args.out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out / "per_video.csv", per_video.to_csv(index=False))
    write_text_atomic(args.out / "accuracy_shape_lovo.csv", table.to_csv())
    provenance = {"root": str(args.root), **maps.record, **rules.as_dict(), "warnings": warnings}
    provenance["resample_seeds"] = list(range(args.resample_seeds))
    provenance["machine"], provenance["versions"] = machine(), library_versions()
    write_text_atomic(args.out / "evaluation.json", json.dumps({"meta": provenance}, indent=1))
    if args.resample_seeds > 1:
        spread = published_resample_accuracies(maps, rules, args.resample_seeds, per_video)
        print("decision points, % right over the resample seeds:")
        print(resample_range(spread).to_string())
        write_text_atomic(args.out / RESAMPLE_FILE, spread.to_csv(index=False))
    print(f"wrote {args.out}")
    return 0
