"""Model layer: the GarNet network, its training, checkpoints and embeddings."""
