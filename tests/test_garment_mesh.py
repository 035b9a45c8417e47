"""Garment meshes: one layer for towels; front and back joined at the seams, with tubes
and openings where the real garments have them, for the others."""

from collections import Counter

import numpy as np
import pytest

from garnet_viz.data.synth.garments import make_garments
from garnet_viz.data.synth.mesh import garment_mesh

GARMENTS = {g.shape: g for g in make_garments(1)}


def edge_use(triangles: np.ndarray) -> Counter:
    """How many triangles border each edge."""
    counts = Counter()
    for a, b, c in triangles:
        for edge in ((a, b), (b, c), (c, a)):
            counts[tuple(sorted(map(int, edge)))] += 1
    return counts


def boundary_loops(triangles: np.ndarray) -> list[set[int]]:
    """The openings: connected groups of edges that border a single triangle."""
    edges = [e for e, n in edge_use(triangles).items() if n == 1]
    loops: list[set[int]] = []
    for a, b in edges:
        touching = [loop for loop in loops if a in loop or b in loop]
        merged = {a, b}.union(*touching)
        loops = [loop for loop in loops if loop not in touching] + [merged]
    return loops


@pytest.mark.parametrize("shape", ["jeans", "shirts", "sweaters", "t-shirts"])
def test_two_layers_share_only_their_seams_and_every_edge_is_manifold(shape):
    mesh = garment_mesh(GARMENTS[shape])
    counts = np.bincount(mesh.layer, minlength=3)
    assert counts[0] == counts[1] > 0 and counts[2] > 0  # front, back, shared seam vertices
    assert max(edge_use(mesh.triangles).values()) == 2  # a seam joins exactly two faces
    front_only = {int(v) for t in mesh.triangles[: len(mesh.triangles) // 2] for v in t}
    back_only = {int(v) for t in mesh.triangles[len(mesh.triangles) // 2 :] for v in t}
    assert front_only & back_only == set(np.flatnonzero(mesh.layer == 2))


@pytest.mark.parametrize(
    ("shape", "openings"),
    [("jeans", 3), ("shirts", 4), ("sweaters", 4), ("t-shirts", 4)],
)
def test_openings_are_where_the_garment_is_open(shape, openings):
    # jeans: waist and two legs; tops: neck, hem and two sleeve ends. Each opening is a
    # closed loop of boundary edges (a tube's end), everything else is sewn shut.
    loops = boundary_loops(garment_mesh(GARMENTS[shape]).triangles)
    assert len(loops) == openings


def test_a_towel_is_one_open_sheet():
    mesh = garment_mesh(GARMENTS["towels"])
    assert set(mesh.layer) == {0}
    assert len(boundary_loops(mesh.triangles)) == 1  # its whole edge


def test_bending_pairs_stay_within_a_layer():
    mesh = garment_mesh(GARMENTS["shirts"])
    layers = mesh.layer[mesh.bend_pairs]
    assert not ((layers[:, 0] == 0) & (layers[:, 1] == 1)).any()
    assert not ((layers[:, 0] == 1) & (layers[:, 1] == 0)).any()
    lengths = np.linalg.norm(np.diff(mesh.points[mesh.bend_pairs], axis=1)[:, 0, :2], axis=1)
    assert np.allclose(lengths, 2 * GARMENTS["shirts"].cell)
