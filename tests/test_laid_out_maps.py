"""The laid-out fixture that the browser tests click on: its maps are where the test put
them, whatever the networks learned on this CPU (checked here, before any browser)."""

import numpy as np
from trained_fixture import PLACE_PITCH, garment_places

from garnet_viz.pipeline.annotation import AnnotationSession


def test_the_laid_out_maps_put_each_garment_on_a_grid_of_its_own(laid_out):
    session = AnnotationSession.open(*laid_out)
    for task in (session.shape, session.weight):
        for fold_map in task.maps:
            train = fold_map.train
            places = garment_places(list(session.db.labels.weight))
            xy = train[["x", "y"]].to_numpy(float)
            gaps = np.linalg.norm(xy[:, None] - xy[None], axis=2)
            np.fill_diagonal(gaps, np.inf)
            assert gaps.min() >= 1 - 1e-6, f"fold {fold_map.fold}: points closer than the grid"
            for garment, rows in train.groupby("garment_id"):
                spread = np.abs(rows[["x", "y"]].to_numpy(float) - places[garment]).max()
                assert spread < PLACE_PITCH / 2, f"{garment} left its place on fold {fold_map.fold}"
