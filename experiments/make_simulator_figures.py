"""Make docs/images/sim_*.png and print the weight-bin table of docs/explanation/simulator.md.

python experiments/make_simulator_figures.py datasets/garnet-sim
"""

import argparse
from pathlib import Path

from garnet_viz.data.index import index_database
from garnet_viz.data.labels import read_garments_table
from garnet_viz.data.layout import SHAPES
from garnet_viz.data.synth.inspect import contact_sheet, weight_bin_measures, write_image

FRAMES = [3, 12, 22, 32, 37, 38, 40, 50]  # lying, lifting, hanging, held, falling, landed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("root", type=Path)
    parser.add_argument("--out", type=Path, default=Path(__file__).parents[1] / "docs" / "images")
    args = parser.parse_args()
    index = index_database(args.root)
    table = read_garments_table(args.root / "garments.csv")
    args.out.mkdir(parents=True, exist_ok=True)
    shapes = [f"{shape}_1_video_01" for shape in SHAPES]
    write_image(args.out / "sim_shapes.png", contact_sheet(index, shapes, FRAMES))
    towels = table[table["shape"] == "towels"].sort_values("grams")
    light, heavy = towels.index[0], towels.index[-1]
    pair = [f"{light}_video_01", f"{heavy}_video_01"]
    write_image(args.out / "sim_light_heavy.png", contact_sheet(index, pair, FRAMES))
    print(
        f"light vs heavy towel: {light} {towels.grams.iloc[0]:g} g, "
        f"{heavy} {towels.grams.iloc[-1]:g} g"
    )
    measures = weight_bin_measures(index, table.weight_bin)
    summary = measures.groupby("weight_bin")[["hanging_length_px", "swing_px", "fall_frames"]]
    print(summary.agg(["mean", "std"]).round(2).reindex(["light", "medium", "heavy"]).to_string())
    per_shape = measures.groupby(["shape", "weight_bin"])["fall_frames"].mean().unstack()
    print(per_shape.round(2).to_string())


if __name__ == "__main__":
    main()
