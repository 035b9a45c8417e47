"""bfloat16 embedding: the decisions of float32 within a stated tolerance."""

import warnings

import pytest
import torch


def test_bf16_embedding_keeps_the_decisions_on_the_tiny_database(trained_copy):
    from trained_fixture import opened

    from garnet_viz.pipeline.evaluation import precision_agreement

    root, checkpoints = trained_copy
    table = precision_agreement(*opened(root, checkpoints))
    # each video counted once, as agreeing or named among those that differ
    assert (table.same_decisions + table.differing.map(len) == table.videos).all()
    # stated tolerance, sharp: every point within 2% of the map's extent (a broken bf16
    # path, wrong weights or layout, moves points by a large part of it)
    assert (table.max_point_difference > 0).all()  # it did run in another precision
    assert (table.max_difference_of_map_extent < 0.02).all()
    # and coarse: at least two thirds of the decisions, both tasks together. This fixture's
    # 3 videos of a garment are near copies and decide together, so agreement moves in
    # steps of 3 of 18 videos; many of its decision points sit on a region's edge. Seen:
    # 15-18 of 18 a task with AMX; 12 and 15 emulated on an AVX2 CPU, points within 0.5%
    # of the extent. On the default database 197-199 and 198-200 of 200 agreed (AMX).
    assert table.same_decisions.sum() >= 2 / 3 * table.videos.sum(), table.differing.to_dict()
    assert len(list((checkpoints / "embeddings").glob("*_bf16.parquet"))) == 4  # per network


def test_bf16_says_so_where_the_cpu_would_emulate_it(monkeypatch):
    from garnet_viz.model.embeddings import warn_if_bf16_is_emulated

    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: False)
    monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: False)
    with pytest.warns(RuntimeWarning, match="emulated and slower than fp32"):
        warn_if_bf16_is_emulated("cpu")
    monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: True)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # native bf16: no warning
        warn_if_bf16_is_emulated("cpu")
