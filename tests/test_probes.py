"""The probes measure what frames carry: they find a class drawn into the pixels and stay
at chance on frames that carry none, always on held-out garments."""

import numpy as np

from garnet_viz.data.folds import make_folds
from garnet_viz.data.probes import (
    ProbeFrames,
    accuracy_by_frame,
    chance_accuracy,
    held_out_frames,
    run_probes,
    silhouette_features,
)

GARMENTS = [f"{s}_{g}" for s in ("jeans", "towels") for g in (1, 2, 3, 4)]


def frames_with(rng, informative: bool, from_frame: int = 1) -> tuple[ProbeFrames, np.ndarray]:
    """40 frames per garment; the class is a tall or a wide blob (from ``from_frame`` on),
    or noise only."""
    images, sil, gids, frame, labels = [], [], [], [], []
    for gid in GARMENTS:
        label = int(gid.startswith("towels"))
        for f in range(1, 41):
            image = (rng.random((32, 32)) < 0.05).astype(np.float32)
            if informative and f >= from_frame:
                h, w = (20, 6) if label == 0 else (6, 20)
                y, x = rng.integers(2, 32 - max(h, w) - 1, 2)
                image[y : y + h, x : x + w] = 1.0
            images.append(image)
            sil.append(silhouette_features((image * 255).astype(np.uint8)))
            gids.append(gid)
            frame.append(f)
            labels.append(label)
    data = ProbeFrames(np.stack(images), np.stack(sil), np.array(gids), np.array(frame))
    return data, np.array(labels)


def test_probes_find_a_visible_class_and_not_an_invisible_one():
    rng = np.random.default_rng(0)
    folds = make_folds(GARMENTS)[:2]
    seen = run_probes(*frames_with(rng, True), folds)
    unseen = run_probes(*frames_with(rng, False), folds)
    for probe in ("pixels", "silhouette"):
        assert seen.loc[(probe, "mean"), "hanging_frames"] >= 0.95
        assert 0.25 <= unseen.loc[(probe, "mean"), "all_frames"] <= 0.75  # chance is 0.5


def test_accuracy_by_frame_shows_where_in_the_capture_the_class_is_visible():
    folds = make_folds(GARMENTS)[:2]
    data, labels = frames_with(np.random.default_rng(1), True, from_frame=21)
    by_frame = accuracy_by_frame(held_out_frames(data, labels, folds))
    assert list(by_frame.index) == list(range(1, 41))  # every frame number, folds pooled
    for probe in ("pixels", "silhouette"):
        assert by_frame.loc[21:, probe].mean() >= 0.95  # the blob frames
        assert 0.2 <= by_frame.loc[:20, probe].mean() <= 0.8  # noise only: chance is 0.5


def test_chance_counts_only_the_classes_the_held_out_garments_have():
    data, labels = frames_with(np.random.default_rng(2), False)
    folds = make_folds(GARMENTS)[:2]
    assert chance_accuracy(data, labels, folds) == 0.5  # jeans and towels
    one_class = np.zeros_like(labels)
    assert chance_accuracy(data, one_class, folds) == 1.0


def test_silhouette_features_of_a_rectangle():
    image = np.zeros((20, 30), np.uint8)
    image[5:15, 10:16] = 200
    height, width, area, fill, *widths, top = silhouette_features(image)
    assert (height, width, area, fill, top) == (10, 6, 60, 1.0, 5)
    assert widths == [6, 6, 6]


def test_probe_command_reads_the_garment_window_only_for_the_pixels(tmp_path, capsys):
    from fake_database import make_fake_database

    from garnet_viz.cli import main
    from garnet_viz.data.frames import load_frame, network_frame
    from garnet_viz.data.index import index_database
    from garnet_viz.data.probes import probe_frames

    root = make_fake_database(tmp_path / "db", shapes=("jeans", "towels"), garments=2, frames=40)
    index = index_database(root)
    whole, windowed = probe_frames(index), probe_frames(index, window=0.5)
    assert np.array_equal(whole.silhouettes, windowed.silhouettes)  # always the whole frame
    first = index.frames[index.frames.modality == "depth"].sort_values(["sequence", "frame"])
    expected = network_frame(load_frame(first.path.iloc[0]), 32, 0.5).astype(np.float32) / 255
    assert np.array_equal(windowed.images[0], expected)
    assert not np.array_equal(whole.images, windowed.images)
    assert main(["probe", str(root), "--fold", "1", "--window", "0.5", "--by-frame"]) == 0
    out = capsys.readouterr().out
    assert "pixels of the garment window 0.5" in out and "silhouette" in out
    assert "by frame number" in out
    assert "chance 50%" in out  # two shapes in the database, not GarNet's five
