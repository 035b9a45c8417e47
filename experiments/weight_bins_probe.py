"""What a database's weight bins leave a network that sees one frame at a time, before any
training: which folds train a bin on one shape or none (the notes `relabel` prints), and
the held-out weight accuracy of a classifier that knows each garment's shape, or its shape
and outline area, and nothing else, trained on each fold's training garments; and, per
fold, the held-out triplet accuracy that classifier's class probabilities would score as
a map on which every frame of a garment sits at its garment's point (the figure of the
weight target, 0.60 in every fold, measured without a network: how far the look of the
garments goes in each fold).

A garment's grams are its area x layers x fabric density; the density is not in a single
depth frame, so these classifiers say how far the look of a garment (shape, size) goes
towards its bin. docs/research/training.md holds the figures for the default simulated database.

python experiments/weight_bins_probe.py datasets/garnet-sim
"""

import argparse
from pathlib import Path

import numpy as np
import pandas as pd
from sklearn.linear_model import LogisticRegression

from garnet_viz.analysis.label_quality import (
    bin_coverage,
    coverage_warnings,
    garment_triplet_accuracy,
    shape_only_triplet_accuracy,
)
from garnet_viz.data.folds import make_folds
from garnet_viz.data.labels import GARMENTS_FILE, read_garments_table
from garnet_viz.data.layout import SHAPES, WEIGHT_BINS, split_garment_id
from garnet_viz.pipeline.database import open_database


def held_out_figures(
    table: pd.DataFrame, features: np.ndarray
) -> tuple[dict[str, float], list[float]]:
    """A logistic regression on ``features`` (one row per garment) trained on each fold's
    other garments: per bin, the share of the folds' test garments it gets right; and per
    fold, ``garment_triplet_accuracy`` of the test garments placed at its class
    probabilities."""
    right: dict[str, list[bool]] = {b: [] for b in WEIGHT_BINS}
    triplets = []
    for fold in make_folds(list(table.index)):
        train, test = table.index.isin(fold.train), table.index.isin(fold.test)
        model = LogisticRegression(C=10, max_iter=2000).fit(
            features[train], table.weight_bin[train]
        )
        truth = table.weight_bin[test]
        for actual, guess in zip(truth, model.predict(features[test]), strict=True):
            right[actual].append(actual == guess)
        points = model.predict_proba(features[test])
        triplets.append(garment_triplet_accuracy(points, truth.to_numpy()))
    return {b: 100 * float(np.mean(v)) for b, v in right.items() if v}, triplets


def main() -> None:
    """Print the folds' bin coverage and the shape-only and shape-and-area figures, for the
    database's current labels (its newest label version, else its own)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path)
    root = parser.parse_args().root
    weight = open_database(root).labels.weight
    for warning in coverage_warnings(bin_coverage(weight, WEIGHT_BINS)) or ["none"]:
        print(f"coverage: {warning}")
    shape_alone = shape_only_triplet_accuracy(weight, WEIGHT_BINS).values()
    print(
        "each test garment at its shape's mix of training bins: held-out triplet accuracy, "
        f"per fold: {' / '.join(f'{v:.3f}' for v in shape_alone)}"
    )
    table = pd.DataFrame(
        [(g, split_garment_id(g)[0], b) for g, b in sorted(weight.items())],
        columns=["garment_id", "shape", "weight_bin"],
    ).set_index("garment_id")
    shape = np.array([[s == t for t in SHAPES] for s in table["shape"]], float)
    rows = {"shape only": shape}
    garments_file = root / GARMENTS_FILE
    if garments_file.is_file() and "area_m2" in (areas := read_garments_table(garments_file)):
        area = areas.area_m2.reindex(table.index).astype(float)
        rows["shape and log area"] = np.c_[shape, 5 * np.log(area)]
    for name, features in rows.items():
        per_bin, triplets = held_out_figures(table, features)
        text = ", ".join(f"{b} {v:.1f}%" for b, v in per_bin.items())
        print(f"{name}: class mean {np.mean(list(per_bin.values())):.1f}% ({text})")
        folds = " / ".join(f"{v:.3f}" for v in triplets)
        print(f"  held-out triplet accuracy at the garments' points, per fold: {folds}")


if __name__ == "__main__":
    main()
