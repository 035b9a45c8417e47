"""``garnet-viz import-bag BAG... --out ROOT --sequence NAME`` (or ``--manifest FILE``):
recorded ROS bags as sequences of a database."""

from __future__ import annotations

import argparse
from pathlib import Path

from garnet_viz.commands.args import add_bag_args, bag_options_from_args
from garnet_viz.errors import UsageError

NAME = "import-bag"
HELP = (
    "write recorded ROS bags (ROS 1 .bag, ROS 2 .db3 or .mcap) as sequences of a database "
    "in the authors' layout, which every other command opens"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "bag",
        type=Path,
        nargs="*",
        help="one recording: a ROS 1 .bag (or the parts of a split one), a ROS 2 bag folder, "
        "or a .db3 or .mcap file",
    )
    parser.add_argument("--out", type=Path, required=True, help="the database root (made)")
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--sequence", help="the sequence's name: {shape}_{garment}_video_{VV}")
    which.add_argument(
        "--manifest",
        type=Path,
        help="a CSV of many bags: columns bag, sequence, and optionally start and grams",
    )
    parser.add_argument("--grams", type=float, default=None, help="--sequence: the garment's grams")
    parser.add_argument(
        "--replace", action="store_true", help="replace sequences of those names already there"
    )
    add_bag_args(parser)


def run(args: argparse.Namespace) -> int:
    from garnet_viz.data.bag_import import BagImport, import_bags
    from garnet_viz.data.bag_manifest import read_manifest

    if args.manifest is not None:
        if args.bag or args.grams is not None:
            raise UsageError("--manifest names the bags and grams: give no BAG or --grams")
        requests = read_manifest(args.manifest)
    elif not args.bag:
        raise UsageError("--sequence needs the bag to import")
    else:
        requests = [BagImport(tuple(args.bag), args.sequence, grams=args.grams)]
    written = import_bags(requests, args.out, bag_options_from_args(args), replace=args.replace)
    print(f"wrote {len(written)} sequence(s) into {args.out}")
    return 0
