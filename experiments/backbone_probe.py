"""What a fold's trained shape network carries for the weight bins, on its held-out garments:
the weight network's own held-out triplet accuracy beside that of linear readers (logistic
regression, trained on the fold's training garments' frames) of the frozen shape backbone's
features, of the garment's silhouette in the stored frame (size in pixels), of both, and of
the shape network's 2-D point with the silhouette; and how often the frozen features tell
a held-out frame's shape. Then two weight maps placed from the shape network's 2-D point
alone: a linear reader of it, and the one-head point reader that ``--set point_heads=1``
fits (batch-all triplets on the bins, a softmax of three outputs as the map, margin 0.2,
150 balanced batches; the mean of three seeds): does a map that can only re-read the shape map
carry to new garments better than a weight network trained on the features?

A probe before a build: if a linear reader of the features the weight head sees scores no
better than the weight network, a new head is unlikely to meet the weight target (0.60 in
every fold); if the silhouette lifts the figure, the features lack size. Each reader's class
probabilities are its map (3-D), so its figure is the same ``triplet_accuracy`` that the
training reports and the weight target is set on. All
frames, and the hanging frames 16-35 alone. Reads the ``cpu`` checkpoints of
``garnet-viz train ROOT --task both`` (a folder with the shape networks alone will do: the
weight network's row is then left out); docs/research/training.md (2026-12-16, 904d0a4,
and 2026-12-17, 1676fed) holds the figures for the simulated databases.

python experiments/backbone_probe.py ROOT CHECKPOINTS --fold 1,2
"""

import argparse
from collections.abc import Callable
from functools import cache
from pathlib import Path

import numpy as np
import torch
from sklearn.decomposition import PCA
from sklearn.linear_model import LogisticRegression
from sklearn.pipeline import make_pipeline
from sklearn.preprocessing import StandardScaler

from garnet_viz.data.folds import Fold, make_folds
from garnet_viz.data.frames import load_frames_parallel
from garnet_viz.data.layout import WEIGHT_BINS, split_garment_id
from garnet_viz.data.probes import HANGING, probe_frames
from garnet_viz.model.checkpoints import checkpoint_name, load_checkpoint
from garnet_viz.model.embeddings import embed_frames
from garnet_viz.model.network import GarNet
from garnet_viz.model.point_reader import fit_point_reader
from garnet_viz.model.triplets import triplet_accuracy
from garnet_viz.pipeline.database import open_database

FEATURE_COMPONENTS = 64
HEAD_SEEDS = 3


@torch.inference_mode()
def features_and_points(
    model: GarNet, frames: np.ndarray, mean: float, std: float
) -> tuple[np.ndarray, np.ndarray]:
    """The flattened feature map the head reads (N, 512 x side x side) and the network's
    point (N, 2), each the mean of the frame's and its mirror image's, as the ``cpu``
    networks average their points: one backbone pass per image serves both."""
    features, points = [], []
    for start in range(0, len(frames), 512):
        x = torch.from_numpy(frames[start : start + 512]).float().div_(255).unsqueeze(1)
        x = (x - mean) / std
        seen, mirrored = model.backbone(x), model.backbone(x.flip(-1))
        features.append(((seen + mirrored) / 2).flatten(1).numpy())
        points.append(((model.head(seen) + model.head(mirrored)) / 2).numpy())
    return np.concatenate(features), np.concatenate(points)


def reader(features: np.ndarray, labels: np.ndarray, train: np.ndarray):
    """A standardised logistic regression fitted on the training rows."""
    model = make_pipeline(StandardScaler(), LogisticRegression(C=0.1, max_iter=3000))
    return model.fit(features[train], labels[train])


def point_head_map(
    points: np.ndarray, bins: np.ndarray, train: np.ndarray, seed: int
) -> np.ndarray:
    """Every frame's point on a weight map that only re-reads the shape map: the class
    probabilities of a one-head ``PointReader`` fitted on the training frames' 2-D shape
    points, as ``--set point_heads=1`` fits it (garnet_viz.model.point_reader)."""
    y = np.array([WEIGHT_BINS.index(b) for b in bins])
    found, _ = fit_point_reader(points[train], y[train], len(WEIGHT_BINS), heads=1, seed=seed)
    with torch.no_grad():
        return found.probabilities(torch.tensor(points, dtype=torch.float32)).numpy()


def fold_maps(
    fold: Fold,
    checkpoints: Path,
    frames_at: Callable[[int, float], np.ndarray],
    silhouettes: np.ndarray,
    labels: dict[str, np.ndarray],
) -> tuple[dict[str, np.ndarray | list[np.ndarray]], float]:
    """Every frame's point on the weight network's map (where the folder has it), on each
    reader's (its class probabilities) and on each seed's head on the shape point, and the
    share of the fold's test frames whose shape a reader of the frozen features tells;
    readers and heads fitted on the fold's training garments' frames."""
    path = checkpoints / checkpoint_name("shape", fold.number, "cpu", "depth")
    shape_net, meta = load_checkpoint(path)
    frames = frames_at(meta["input_size"], meta["garment_window"])
    train = np.isin(labels["garment"], fold.train)
    test = np.isin(labels["garment"], fold.test)
    features, shape_points = features_and_points(shape_net, frames, meta["mean"], meta["std"])
    components = make_pipeline(StandardScaler(), PCA(FEATURE_COMPONENTS, random_state=0))
    features = components.fit(features[train]).transform(features)
    maps: dict[str, np.ndarray | list[np.ndarray]] = {}
    weight_path = checkpoints / checkpoint_name("weight", fold.number, "cpu", "depth")
    if weight_path.exists():
        weight_net, weight_meta = load_checkpoint(weight_path)
        maps["weight network"] = embed_frames(
            weight_net, frames, weight_meta["mean"], weight_meta["std"]
        )
    for name, x in {
        "frozen features": features,
        "frozen features + silhouette": np.c_[features, silhouettes],
        "silhouette": silhouettes,
        "shape point + silhouette": np.c_[shape_points, silhouettes],
        "shape point": shape_points,
    }.items():
        maps[name] = reader(x, labels["bin"], train).predict_proba(x)
    maps["head on the shape point"] = [
        point_head_map(shape_points, labels["bin"], train, seed) for seed in range(HEAD_SEEDS)
    ]
    shapes = labels["shape"]
    right = reader(features, shapes, train).predict(features[test]) == shapes[test]
    return maps, float(right.mean())


def main() -> None:
    """Print, per fold, each reader's held-out weight triplet accuracy (all frames, then
    hanging frames) and the frozen features' held-out shape accuracy."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("root", type=Path)
    parser.add_argument("checkpoints", type=Path)
    parser.add_argument("--fold", default="1,2,3,4", help="folds, e.g. 1,2")
    args = parser.parse_args()
    database = open_database(args.root)
    weight = database.labels.weight
    rows = database.index.frames[database.index.frames.modality == "depth"]
    rows = rows.sort_values(["sequence", "frame"]).reset_index(drop=True)
    paths = list(rows.path)
    probed = probe_frames(database.index)  # the same frames, sorted alike
    garments = probed.garment_id
    assert (garments == rows.garment_id.to_numpy()).all() and (probed.frame == rows.frame).all()
    silhouettes = np.log1p(probed.silhouettes)
    labels = {
        "garment": garments,
        "bin": np.array([weight[g] for g in garments]),
        "shape": np.array([split_garment_id(g)[0] for g in garments]),
    }
    hanging = (probed.frame >= HANGING[0]) & (probed.frame <= HANGING[1])

    @cache
    def frames_at(size: int, window: float) -> np.ndarray:
        return load_frames_parallel(paths, size, window=window)

    wanted = {int(f) for f in args.fold.split(",")}
    for fold in (f for f in make_folds(sorted(weight)) if f.number in wanted):
        maps, shape_right = fold_maps(fold, args.checkpoints, frames_at, silhouettes, labels)
        test = np.isin(garments, fold.test)
        print(f"fold {fold.number}: held-out weight triplet accuracy, all frames / hanging")
        for name, found in maps.items():
            seeds = found if isinstance(found, list) else [found]  # a head's: mean of its seeds
            every = np.mean([triplet_accuracy(p[test], labels["bin"][test]) for p in seeds])
            hung = np.mean(
                [triplet_accuracy(p[test & hanging], labels["bin"][test & hanging]) for p in seeds]
            )
            print(f"  {name:30s} {every:.3f} / {hung:.3f}", flush=True)
        print(f"  held-out frames whose shape the frozen features tell: {shape_right:.1%}")


if __name__ == "__main__":
    main()
