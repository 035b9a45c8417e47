"""Data layer: the GarNet database layout, its index, labels, folds, frames and simulator."""
