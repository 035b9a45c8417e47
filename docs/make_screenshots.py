"""Screenshots of the views for the README, from the web viewer in headless Chromium.

python docs/make_screenshots.py datasets/garnet-sim --checkpoints checkpoints
"""

import argparse
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))  # the browser driver

from browser import screenshot_recording  # noqa: E402

from garnet_viz.cli import main as garnet_viz  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("root", type=Path)
    parser.add_argument("--checkpoints", type=Path, default=Path("checkpoints"))
    parser.add_argument("--sequence", default="shirts_1_video_01")
    parser.add_argument("--out", type=Path, default=Path(__file__).parent / "images")
    args = parser.parse_args()
    folder = Path(tempfile.mkdtemp())
    common = [str(args.root), "--checkpoints", str(args.checkpoints)]
    garnet_viz(
        ["view", *common, "--sequence", args.sequence, "--save", str(folder / "sequence.rrd")]
    )
    garnet_viz(["folds", *common, "--task", "shape", "--save", str(folder / "folds.rrd")])
    for name in ("sequence", "folds"):
        out = screenshot_recording(folder / f"{name}.rrd", args.out / f"view_{name}.png", wait_s=20)
        print(f"wrote {out}")


if __name__ == "__main__":
    main()
