"""Visualisation layer: Rerun logging of maps, decisions and frames, and their blueprints."""
