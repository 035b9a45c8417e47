"""Eight recorded grasps as ROS bags, for trying import-bag and live --bag without a robot.

Two shapes (towels, jeans) x two garments x two grasps: 100 depth frames each, 160x120
16UC1 millimetres at 15 Hz (a garment lifted and dropped above a table 800 mm away), each
with a bgr8 colour frame 4 ms later, on the authors' topics. Video 01 of each garment is a
ROS 1 .bag, video 02 a zstd-compressed ROS 2 MCAP folder. Beside them, grasps.csv: the
manifest import-bag --manifest reads (bag, sequence, grams).

    python experiments/make_bags.py bags
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from garnet_viz.data.bag_writer import write_bag

GRAMS = {"towels_1": 100, "towels_2": 110, "jeans_1": 530, "jeans_2": 260}
RADIUS = {"towels": 14, "jeans": 26}
RATE = 15.0


def grasp(shape: str, garment: int, video: int, rng: np.random.Generator):
    """The depth and colour frames of one grasp, each with its header stamp in ns."""
    yy, xx = np.mgrid[0:120, 0:160]
    t0 = 1_700_000_000_000_000_000 + video * 10**10
    depth, colour = [], []
    for k in range(100):
        height = 400 + 300 * abs(np.sin(k / 30)) + 20 * garment
        blob = (xx - 80) ** 2 + (yy - 40 - 0.4 * k) ** 2 < (RADIUS[shape] + garment) ** 2
        frame = 800 + rng.normal(0, 2, (120, 160))
        frame[blob] = height + rng.normal(0, 3, blob.sum())
        stamp = t0 + round(k * 1e9 / RATE)
        depth.append((stamp, frame.astype(np.uint16)))
        grey = np.clip(255 - frame / 4, 0, 255).astype(np.uint8)
        colour.append((stamp + 4_000_000, np.dstack([grey] * 3)))
    return depth, colour


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", type=Path, help="the folder written (must not hold the bags)")
    out = parser.parse_args().out
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(0)
    rows = ["bag,sequence,grams"]
    for garment_id, grams in GRAMS.items():
        shape, garment = garment_id.split("_")
        for video in (1, 2):
            name = f"{garment_id}_video_{video:02d}"
            depth, colour = grasp(shape, int(garment), video, rng)
            storage = "ros1" if video == 1 else "mcap"
            path = out / (f"{name}.bag" if storage == "ros1" else name)
            write_bag(path, depth, colour, storage=storage, compressed=storage == "mcap")
            rows.append(f"{path.name},{name},{grams}")
            print(f"wrote {path}")
    (out / "grasps.csv").write_text("\n".join(rows) + "\n")
    print(f"wrote {out / 'grasps.csv'}")


if __name__ == "__main__":
    main()
