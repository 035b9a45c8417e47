"""The simulated garments: a flat outline, a size and a material per instance, and its grams.

Outlines are unions of rectangles laid on a square grid (the flex's cells). Grams follow from
the outline's area x areal density, doubled for garments with a front and a back (all but
towels). Sizes and densities spread each shape's instances over real ranges, so that gram
bins cut across shapes: a light face towel and a heavy bath towel, a light t-shirt.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from garnet_viz.data.layout import SHAPES, garment_id

# Per shape: (width range m, length range m, areal density range g/m^2, layers).
# Each density range covers the weights of its real fabric and a little beyond (shirting
# 100-140, reaching into jersey; jersey 140-220; knitwear 250-450; denim 300-460; terry
# towelling 300-600 g/m^2). Sizes sit at the small end
# of adult size charts (docs/research/simulator.md, "Variants of version 7", cites two and says why
# real S-XL spreads were not taken).
_RANGES: dict[str, tuple[tuple[float, float], tuple[float, float], tuple[float, float], int]] = {
    "jeans": ((0.36, 0.42), (0.88, 1.00), (280.0, 520.0), 2),
    "shirts": ((0.50, 0.56), (0.72, 0.80), (100.0, 190.0), 2),
    "sweaters": ((0.50, 0.56), (0.60, 0.68), (240.0, 480.0), 2),
    "towels": ((0.40, 0.62), (0.60, 0.95), (250.0, 620.0), 1),
    "t-shirts": ((0.44, 0.50), (0.64, 0.72), (130.0, 250.0), 2),
}
# Bending-spring stiffness per unit mass (1/s^2), the same for every fabric: with it a
# hanging garment keeps some width instead of collapsing to a ribbon. (Stiffness by fabric,
# denim stiff and jersey soft, measured no better on held-out garments: docs/research/simulator.md.)
BENDING = 3000.0
_TARGET_CELLS = 110  # about 130-180 vertices: fast enough for 200 captures in minutes


@dataclass(frozen=True)
class Garment:
    """One simulated garment instance and its material."""

    shape: str
    number: int
    width_m: float
    length_m: float
    density_gsm: float
    layers: int
    edge_damping: float
    drag: float  # quadratic air-drag coefficient, kg/m^3 (0.5 * air density * Cd)
    thickness_m: float
    grey: float  # albedo of the RGB render
    bending: float  # bending-spring stiffness per unit mass, 1/s^2

    @property
    def id(self) -> str:
        return garment_id(self.shape, self.number)

    @property
    def cell(self) -> float:
        """Grid spacing of the flex, chosen from the outline's bounding box."""
        return float(np.sqrt(self.width_m * self.length_m * 1.6 / _TARGET_CELLS))

    def mask(self) -> np.ndarray:
        """Cells (rows top to bottom, columns left to right) that belong to the outline."""
        return outline_mask(self.shape, self.width_m, self.length_m, self.cell)

    @property
    def area_m2(self) -> float:
        return float(self.mask().sum() * self.cell**2)

    @property
    def grams(self) -> float:
        return round(float(self.area_m2 * self.layers * self.density_gsm), 1)

    def row(self) -> dict:
        """The garment's row in ``garments.csv``."""
        row = asdict(self)
        row["garment"] = row.pop("number")
        return {
            "shape": self.shape,
            "garment": self.number,
            "grams": self.grams,
            "area_m2": round(self.area_m2, 4),
            **{k: v for k, v in row.items() if k not in ("shape", "garment")},
        }


def outline_mask(shape: str, width: float, length: float, cell: float) -> np.ndarray:
    """A boolean cell grid of the garment's flat outline; ``width`` is the torso or waist."""
    torso_cols = max(3, round(width / cell))
    rows = max(3, round(length / cell))
    if shape == "towels":
        return np.ones((rows, torso_cols), bool)
    if shape == "jeans":
        cols = torso_cols | 1  # odd, so the gap between the legs is one centred column
        mask = np.ones((rows, cols), bool)
        rise = max(2, round(0.35 * rows))
        mask[rise:, cols // 2] = False
        return mask
    sleeve = {"t-shirts": 0.2, "shirts": 0.55, "sweaters": 0.52}[shape] * length
    sleeve_cols = max(1, round(sleeve / cell))
    sleeve_rows = max(1, round((0.22 if shape == "t-shirts" else 0.18) * rows))
    mask = np.zeros((rows, torso_cols + 2 * sleeve_cols), bool)
    mask[:, sleeve_cols : sleeve_cols + torso_cols] = True
    mask[:sleeve_rows, :] = True
    return mask


def make_garments(per_shape: int = 4, seed: int = 0) -> list[Garment]:
    """``per_shape`` instances of each shape, sizes and densities spread over real ranges.

    Instance sizes and densities take evenly spaced quantiles of each range in shuffled
    orders (seeded), so instances of one shape differ in both and grams spread widely.
    """
    rng = np.random.default_rng(seed)
    garments = []
    for shape in SHAPES:
        (w0, w1), (l0, l1), (d0, d1), layers = _RANGES[shape]
        quantiles = (np.arange(per_shape) + 0.5) / per_shape
        size_q = rng.permutation(quantiles)
        density_q = rng.permutation(quantiles)
        for i in range(per_shape):
            density = d0 + (d1 - d0) * density_q[i]
            thickness = 0.001 + density / 1e6 * 4  # heavier fabrics are thicker
            garments.append(
                Garment(
                    shape=shape,
                    number=i + 1,
                    width_m=round(w0 + (w1 - w0) * size_q[i], 3),
                    length_m=round(l0 + (l1 - l0) * size_q[i], 3),
                    density_gsm=round(density, 1),
                    layers=layers,
                    edge_damping=round(0.002 + density / 1e5, 5),
                    drag=0.9 if shape == "towels" else 0.6,
                    thickness_m=round(thickness, 4),
                    grey=round(float(rng.uniform(0.35, 0.95)), 3),
                    bending=BENDING,
                )
            )
    return garments
