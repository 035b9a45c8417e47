"""garnet_viz: visualise, train, evaluate and relabel GarNet with Rerun."""

__version__ = "0.3.0"
