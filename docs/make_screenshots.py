"""Screenshots of the views for the README, from the web viewer in headless Chromium.

python docs/make_screenshots.py datasets/garnet-sim --checkpoints checkpoints
"""

import argparse
import shutil
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np

sys.path.insert(0, str(Path(__file__).parents[1] / "tests"))  # the browser driver

from browser import (  # noqa: E402
    capture,
    class_colour_share,
    launch,
    local_page,
    screenshot_recording,
)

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
        out = screenshot_recording(
            folder / f"{name}.rrd",
            args.out / f"view_{name}.png",
            wait_s=20,
            ready=_settled(),
            timeout_s=300,
        )
        print(f"wrote {out}")
    out = screenshot_annotation(args.root, args.checkpoints, args.out / "annotate.png", folder)
    print(f"wrote {out}")


def _settled() -> Callable[[Path], bool]:
    """A test of successive captures: true once the class colours are on screen and the
    picture has stopped changing (under 0.2% of its pixels since the last capture), so
    that a slow machine's viewer is not caught with half of the recording drawn."""
    last: list[np.ndarray] = []  # the previous capture, once there is one

    def ready(png: Path) -> bool:
        image = cv2.imread(str(png))
        before = last.pop() if last else None
        last.append(image)
        if before is None or before.shape != image.shape or class_colour_share(png) <= 0.001:
            return False
        return float(np.any(image != before, axis=2).mean()) < 0.002

    return ready


def screenshot_annotation(root: Path, checkpoints: Path, out: Path, folder: Path) -> Path:
    """The annotation page with the most doubtful garment selected, on a copy of the
    database (its own labels untouched)."""
    from playwright.sync_api import sync_playwright

    from garnet_viz.pipeline.annotation import AnnotationSession
    from garnet_viz.web.server import session_servers

    copy = folder / "db"
    shutil.copytree(root, copy, ignore=shutil.ignore_patterns("labels"))
    session = AnnotationSession(copy, checkpoints)
    garment = session.state()["suggestions"][0]["garment"]
    with session_servers(session) as page_server, sync_playwright() as playwright:
        page_server.start()
        browser = launch(playwright)
        page = local_page(browser, (1600, 900))
        page.goto(page_server.url)
        page.wait_for_selector("body[data-viewer=ready]", timeout=90_000)
        page.click(f"#suggestion-{garment}")
        page.wait_for_selector("#selected-garment", timeout=30_000)
        time.sleep(15)
        capture(page, out)
        browser.close()
    return out


if __name__ == "__main__":
    main()
