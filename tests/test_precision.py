"""bfloat16 embedding: the same decisions as float32, within a stated point tolerance."""


def test_bf16_embedding_gives_the_same_decisions_on_the_tiny_database(trained_copy):
    from garnet_viz.pipeline.evaluation import precision_agreement

    root, checkpoints = trained_copy
    table = precision_agreement(root, checkpoints)
    assert (table.same_decisions == table.videos).all(), table.differing.to_dict()
    assert (table.max_point_difference > 0).all()  # it did run in another precision
    assert (table.max_difference_of_map_extent < 0.02).all()  # stated tolerance: 2%
    assert len(list((checkpoints / "embeddings").glob("*_bf16.parquet"))) == 1
