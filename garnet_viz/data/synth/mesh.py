"""Garment meshes: a flat outline on a grid of cells, made into one layer (a towel) or two
layers joined at the seams (front and back), so that sleeves and legs are tubes and the
body a bag open only where the real garment is: waist and leg ends for jeans; neck, hem
and sleeve ends for shirts, t-shirts and sweaters.

Vertices sit at the corners of the outline's cells. The back layer shares every vertex of
a seam with the front, so a seam edge borders one front and one back triangle and the
surface is closed there; the openings stay boundary edges.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from garnet_viz.data.synth.garments import Garment, outline_mask

LAYER_GAP = 0.004  # metres between the flat front and back at rest


@dataclass(frozen=True)
class GarmentMesh:
    """Vertices (n, 3), triangles (m, 3), each vertex's layer (0 front, 1 back, 2 seam)
    and the bending pairs (vertices two cells apart along a grid line, in one layer)."""

    points: np.ndarray
    triangles: np.ndarray
    layer: np.ndarray
    bend_pairs: np.ndarray

    @property
    def front(self) -> np.ndarray:
        """Vertices a gripper can reach from above: the front layer and the seams."""
        return np.flatnonzero(self.layer != 1)


def _corner_grid(mask: np.ndarray) -> np.ndarray:
    rows, cols = mask.shape
    corner = np.zeros((rows + 1, cols + 1), bool)
    for dr in (0, 1):
        for dc in (0, 1):
            corner[dr : dr + rows, dc : dc + cols] |= mask
    return corner


def _boundary_edges(mask: np.ndarray) -> list[tuple[tuple[int, int], tuple[int, int]]]:
    """Corner-grid edges that border exactly one cell of the outline."""
    padded = np.pad(mask, 1)
    edges = []
    rows, cols = mask.shape
    for r in range(rows + 1):  # horizontal edges between cell rows r-1 and r
        for c in range(cols):
            if padded[r, c + 1] != padded[r + 1, c + 1]:
                edges.append(((r, c), (r, c + 1)))
    for c in range(cols + 1):  # vertical edges between cell columns c-1 and c
        for r in range(rows):
            if padded[r + 1, c] != padded[r + 1, c + 1]:
                edges.append(((r, c), (r + 1, c)))
    return edges


def opening(shape: str, mask: np.ndarray, edge) -> bool:
    """Whether a boundary edge is an opening of the garment (not a seam)."""
    rows, cols = mask.shape
    (r0, c0), (r1, c1) = edge
    if shape == "jeans":
        return r0 == r1 and r0 in (0, rows)  # waist and leg ends
    torso = np.flatnonzero(mask[-1])  # the torso's columns (sleeves end above the hem)
    left, right = torso.min(), torso.max() + 1
    neck = max(2, round((right - left) / 3))  # two cells at least, or it is sewn shut
    neck_left = left + (right - left - neck) // 2
    if r0 == r1 == rows:
        return True  # hem
    if r0 == r1 == 0:
        return neck_left <= min(c0, c1) and max(c0, c1) <= neck_left + neck  # neck
    return c0 == c1 and c0 in (0, cols) and cols > right - left  # sleeve ends


def _grid_pairs(ids: np.ndarray) -> list[tuple[int, int]]:
    pairs = []
    rows, cols = ids.shape
    for r in range(rows):
        for c in range(cols):
            for dr, dc in ((0, 1), (1, 0)):
                r2, c2 = r + 2 * dr, c + 2 * dc
                if (
                    r2 < rows
                    and c2 < cols
                    and min(ids[r, c], ids[r + dr, c + dc], ids[r2, c2]) >= 0
                ):
                    pairs.append((ids[r, c], ids[r2, c2]))
    return pairs


def _layer_triangles(mask: np.ndarray, ids: np.ndarray, flip: bool) -> np.ndarray:
    cr, cc = np.nonzero(mask)
    a, b = ids[cr, cc], ids[cr, cc + 1]
    d, e = ids[cr + 1, cc], ids[cr + 1, cc + 1]
    tri = np.concatenate([np.stack([a, b, e], 1), np.stack([a, e, d], 1)])
    return tri[:, ::-1] if flip else tri


def garment_mesh(garment: Garment, two_layers: bool | None = None) -> GarmentMesh:
    """The garment's mesh, flat on the table, centred; ``two_layers`` defaults to the
    garment's own (every shape but towels)."""
    mask = outline_mask(garment.shape, garment.width_m, garment.length_m, garment.cell)
    corner = _corner_grid(mask)
    front = -np.ones(corner.shape, int)
    front[corner] = np.arange(corner.sum())
    r, c = np.nonzero(corner)
    xy = np.stack([c * garment.cell, -r * garment.cell], axis=1)
    points = [np.c_[xy, np.full(len(xy), LAYER_GAP)]]
    layer = [np.zeros(len(xy), int)]
    back = front
    if two_layers if two_layers is not None else garment.layers == 2:
        seams = np.zeros(corner.shape, bool)
        for edge in _boundary_edges(mask):
            if not opening(garment.shape, mask, edge):
                for v in edge:
                    seams[v] = True
        back = front.copy()
        own = corner & ~seams
        back[own] = len(xy) + np.arange(own.sum())
        br, bc = np.nonzero(own)
        points.append(np.c_[bc * garment.cell, -br * garment.cell, np.zeros(len(br))])
        layer[0][front[seams]] = 2
        layer.append(np.ones(len(br), int))
    points = np.concatenate(points)
    points[:, :2] -= points[:, :2].mean(axis=0)
    triangles = _layer_triangles(mask, front, False)
    pairs = _grid_pairs(front)
    if back is not front:
        triangles = np.concatenate([triangles, _layer_triangles(mask, back, True)])
        pairs += _grid_pairs(back)
    return GarmentMesh(
        points, triangles, np.concatenate(layer), np.array(pairs, int).reshape(-1, 2)
    )
