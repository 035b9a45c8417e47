"""``garnet-viz import-map CSV... --out DIR``: the authors' published maps as a database."""

from __future__ import annotations

import argparse
from pathlib import Path

NAME = "import-map"
HELP = (
    "read the authors' published maps (embeddings_no_0K.csv, one per fold) into a database "
    "of maps that folds, evaluate and figures open, and report each fold's map"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("csv", type=Path, nargs="+", help="embeddings_no_01.csv ... _04.csv")
    parser.add_argument("--out", type=Path, required=True, help="the database of maps written")


def run(args: argparse.Namespace) -> int:
    from garnet_viz.pipeline.maps import (
        REPORT_FILE,
        SEEN_GARMENTS,
        import_published_maps,
        open_map_database,
    )

    report = import_published_maps(args.csv, args.out)
    for source in open_map_database(args.out).record["files"]:
        rows = source["skipped_rows"]
        if rows:
            shown = ", ".join(map(str, rows[:5])) + (" ..." if len(rows) > 5 else "")
            print(
                f"{source['file']}: skipped {len(rows)} row(s) that are not points (lines {shown})"
            )
    print(f"{args.out}: {SEEN_GARMENTS}")
    print(report.to_string(index=False))
    print(f"wrote {args.out / REPORT_FILE}")
    return 0
