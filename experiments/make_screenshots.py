"""Screenshots of the views for the README, from the web viewer in headless Chromium.

python experiments/make_screenshots.py datasets/garnet-sim --checkpoints checkpoints
"""

import argparse
import shutil
import tempfile
from pathlib import Path

from garnet_viz.cli import main as garnet_viz
from garnet_viz.viz.browser import (
    PAGE_SIZE,
    capture_when,
    launch,
    local_page,
    screenshot_recording,
    settled,
)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("root", type=Path)
    parser.add_argument("--checkpoints", type=Path, default=Path("checkpoints"))
    parser.add_argument("--sequence", default="shirts_1_video_01")
    parser.add_argument("--out", type=Path, default=Path(__file__).parents[1] / "docs" / "images")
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
            ready=settled(),
            timeout_s=300,
        )
        print(f"wrote {out}")
    out = screenshot_annotation(args.root, args.checkpoints, args.out / "annotate.png", folder)
    print(f"wrote {out}")
    out = screenshot_workbench(args.root, args.checkpoints, args.out / "workbench_videos.png")
    print(f"wrote {out}")


def screenshot_workbench(root: Path, checkpoints: Path, out: Path) -> Path:
    """The workbench's Videos tab at its top (the accuracy table above the list), with
    jeans_1_video_01 open at frame 30."""
    from playwright.sync_api import sync_playwright

    from garnet_viz.pipeline.annotation import AnnotationSession
    from garnet_viz.pipeline.models import open_networks
    from garnet_viz.pipeline.workbench import Workbench
    from garnet_viz.web.server import session_servers

    session = AnnotationSession.open(root, checkpoints)
    workbench = Workbench(session, open_networks(session.db, checkpoints, session.seed))
    with session_servers(session, workbench=workbench) as server, sync_playwright() as pw:
        server.start()
        browser = launch(pw)
        page = local_page(browser, PAGE_SIZE)
        page.goto(f"{server.link}&sequence=jeans_1_video_01&frame=30")
        page.wait_for_function(
            "(document.body.dataset.opened || '').includes('jeans_1_video_01')",
            timeout=180_000,
        )
        page.wait_for_selector("#video-accuracy table", timeout=60_000)
        page.evaluate("document.getElementById('panel').scrollTop = 0")
        if not capture_when(page, out, settled(), timeout_s=300):
            raise TimeoutError(f"the workbench did not settle within 300 s: {out}")
        browser.close()
    return out


def screenshot_annotation(root: Path, checkpoints: Path, out: Path, folder: Path) -> Path:
    """The annotation page with the most doubtful garment selected, on a copy of the
    database (its own labels untouched)."""
    from playwright.sync_api import sync_playwright

    from garnet_viz.pipeline.annotation import AnnotationSession
    from garnet_viz.web.server import session_servers

    copy = folder / "db"
    shutil.copytree(root, copy, ignore=shutil.ignore_patterns("labels"))
    session = AnnotationSession.open(copy, checkpoints)
    garment = session.state().suggestions[0].garment
    with session_servers(session) as page_server, sync_playwright() as playwright:
        page_server.start()
        browser = launch(playwright)
        page = local_page(browser, PAGE_SIZE)
        page.goto(page_server.link)
        page.wait_for_selector("body[data-viewer=ready]", timeout=90_000)
        page.click(f"#suggestion-{garment}")
        page.wait_for_selector("#selected-garment", timeout=30_000)
        page.evaluate("document.getElementById('panel').scrollTop = 0")  # the panel's top
        if not capture_when(page, out, settled(), timeout_s=300):
            raise TimeoutError(f"the annotation page did not settle within 300 s: {out}")
        browser.close()
    return out


if __name__ == "__main__":
    main()
