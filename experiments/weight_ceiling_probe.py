"""How high a map built frame by frame can score against the weight target: the held-out
weight triplet accuracy of readers that are *told* each frame's true shape, beside readers
that must see it.

The weight target (held-out weight triplet accuracy of at least 0.60 in every fold) is scored
frame by frame, and a garment's bin follows from its outline area x layers x fabric
density, the density not shown by a depth frame. So a map can do no better than what a
frame tells of the garment's shape and size. Each reader below is a classifier fitted on the
fold's training garments' frames; its class probabilities are its map, scored by the same
``triplet_accuracy`` as the networks, on all held-out frames and on the hanging frames 16-35:

- readers of the shape alone (a logistic regression on a reading of it): the shape
  probabilities a random forest reads off the silhouette (its share right on the held-out
  frames in the name); the true shape; the true shape while the garment is in the air
  (frames 5-35) and the forest's reading on the table and after the drop;
- a logistic regression on the look (32x32 pixels, PCA 64, and the silhouette), no shape;
- told the shape and more: a logistic regression on the true shape and the frame's
  silhouette, or its look; and on the true shape and the garment's true outline area
  (``garments.csv``, the same for every frame: a perfect reading of size, which no single
  frame gives).

A reader told the true shape is where a map that reads the shape perfectly and nothing
else would land; one told it only in the air, with the forest's reading elsewhere, where a
perfect reader of the lifted garment would. A network passes them only by reading more than
the shape (size, pose), which the readers given the silhouette and the look measure
linearly. No network is needed, only the database. docs/research/training.md (2026-12-17,
68e46d2) holds the figures for three seeds of the simulated database.

python experiments/weight_ceiling_probe.py ROOT [ROOT ...]
"""

import argparse
from pathlib import Path

import numpy as np
from sklearn.decomposition import PCA
from sklearn.ensemble import RandomForestClassifier
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from garnet_viz.data.folds import Fold, make_folds
from garnet_viz.data.labels import GARMENTS_FILE, read_garments_table
from garnet_viz.data.layout import SHAPES, WEIGHT_BINS, split_garment_id
from garnet_viz.data.probes import HANGING, ProbeFrames, probe_frames
from garnet_viz.model.triplets import triplet_accuracy
from garnet_viz.pipeline.database import open_database


def bin_probabilities(x: np.ndarray, bins: np.ndarray, train: np.ndarray, c: float) -> np.ndarray:
    """A standardised logistic regression fitted on the training rows: every row's bin
    probabilities, one column per bin of ``WEIGHT_BINS`` (zero for a bin it never saw)."""
    model = make_pipeline(StandardScaler(), LogisticRegression(C=c, max_iter=3000))
    seen = model.fit(x[train], bins[train]).predict_proba(x)
    out = np.zeros((len(x), len(WEIGHT_BINS)))
    out[:, [WEIGHT_BINS.index(b) for b in model.classes_]] = seen
    return out


def shape_reading_maps(
    probed: ProbeFrames, shapes: np.ndarray, shape: np.ndarray, bins: np.ndarray, train: np.ndarray
) -> dict[str, np.ndarray]:
    """Maps of readers that know a frame's shape and nothing else (a logistic regression on a
    reading of it): the shape probabilities a forest reads off the silhouette (out of bag
    on the training frames; its share right on the held-out frames in the name), the true
    shape, and the true shape while the garment is in the air (frames 5-35) with the
    forest's reading on the table (1-4) and after the drop (36-60)."""
    forest = RandomForestClassifier(
        300, min_samples_leaf=5, oob_score=True, random_state=0, n_jobs=-1
    ).fit(probed.silhouettes[train], shapes[train])
    seen = forest.predict_proba(probed.silhouettes)
    seen[train] = forest.oob_decision_function_
    true = shape[:, [SHAPES.index(c) for c in forest.classes_]]  # in the forest's order
    in_air = ((probed.frame >= 5) & (probed.frame <= HANGING[1]))[:, None]
    right = np.mean(forest.classes_[seen[~train].argmax(1)] == shapes[~train])
    return {
        f"seen: the forest's shape ({right:.0%} right)": bin_probabilities(seen, bins, train, 10),
        "told: the true shape in the air, the forest's on the table": bin_probabilities(
            np.where(in_air, true, seen), bins, train, 10
        ),
        "told: the true shape": bin_probabilities(true, bins, train, 10),
    }


def fold_maps(
    probed: ProbeFrames, shapes: np.ndarray, bins: np.ndarray, log_area: np.ndarray, fold: Fold
) -> dict[str, np.ndarray]:
    """Every frame's point on each reader's map, readers fitted on the fold's training garments."""
    train = np.isin(probed.garment_id, fold.train)
    shape = (shapes[:, None] == np.array(SHAPES)).astype(float)
    silhouette = np.log1p(probed.silhouettes)
    pixels = probed.images.reshape(len(shapes), -1)
    pca = make_pipeline(StandardScaler(), PCA(64, random_state=0)).fit(pixels[train])
    look = np.c_[pca.transform(pixels), silhouette]
    return {
        **shape_reading_maps(probed, shapes, shape, bins, train),
        "seen: the look, no shape": bin_probabilities(look, bins, train, 0.1),
        "told: the true shape + the silhouette": bin_probabilities(
            np.c_[shape, silhouette], bins, train, 0.1
        ),
        "told: the true shape + the look": bin_probabilities(np.c_[shape, look], bins, train, 0.1),
        "told: the true shape + the true area": bin_probabilities(
            np.c_[shape, log_area], bins, train, 10
        ),
    }


def main() -> None:
    """Print, per database and fold, each reader's held-out weight triplet accuracy on all
    frames and on the hanging frames, for the database's current weight labels."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("roots", type=Path, nargs="+")
    for root in parser.parse_args().roots:
        database = open_database(root)
        weight = database.labels.weight
        probed = probe_frames(database.index)
        garments = probed.garment_id
        bins = np.array([weight[g] for g in garments])
        shapes = np.array([split_garment_id(g)[0] for g in garments])
        areas = read_garments_table(root / GARMENTS_FILE).area_m2.astype(float)
        log_area = np.log(areas.reindex(garments).to_numpy())[:, None]
        hanging = (probed.frame >= HANGING[0]) & (probed.frame <= HANGING[1])
        for fold in make_folds(sorted(weight)):
            test = np.isin(garments, fold.test)
            print(f"{root} fold {fold.number}: held-out weight triplet accuracy, all / hanging")
            for name, points in fold_maps(probed, shapes, bins, log_area, fold).items():
                every = triplet_accuracy(points[test], bins[test])
                hung = triplet_accuracy(points[test & hanging], bins[test & hanging])
                print(f"  {name:52s} {every:.3f} / {hung:.3f}", flush=True)


if __name__ == "__main__":
    main()
