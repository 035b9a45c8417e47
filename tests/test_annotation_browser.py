"""The annotation page in a real browser: select a garment in the panel, move it to
another bin, and see a new label version on disk and the viewer redraw the maps."""

import time

import cv2
import numpy as np
import pytest

from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.database import label_store
from garnet_viz.viz.browser import (
    capture_when,
    chromium_path,
    colour_share,
    launch,
    local_page,
    settled,
)
from garnet_viz.viz.style import PALETTE
from garnet_viz.web.server import session_servers

pytestmark = [
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed"),
    pytest.mark.slow,
]
SIZE = (1600, 900)
MAPS = (0, 60, SIZE[0] - 400, 420)  # the viewer's row of maps, left of the panel
LIGHT, HEAVY = PALETTE[0], PALETTE[2]


@pytest.fixture
def running_session(trained_copy):
    root, checkpoints = trained_copy
    session = AnnotationSession(root, checkpoints)
    with session_servers(session) as page:
        page.start()
        yield session, page


def test_moving_a_garment_in_the_page_stores_a_version_and_redraws_the_maps(
    running_session, tmp_path
):
    pytest.importorskip("playwright")
    from playwright.sync_api import sync_playwright

    session, server = running_session
    garment = "towels_1"  # light, 90 g
    assert session.version.labels.weight[garment] == "light"
    with sync_playwright() as playwright:
        browser = launch(playwright)
        page = local_page(browser, SIZE)
        page.goto(server.url)
        page.wait_for_selector("body[data-viewer=ready]", timeout=90_000)
        clicked = click_a_drawn_point(page, tmp_path / "loaded.png")
        page.click(f"#garment-{garment}")
        page.wait_for_selector("#selected-garment", timeout=30_000)
        assert page.inner_text("#selected-garment") == garment
        # each picture once the viewer has drawn the change and stopped redrawing
        time.sleep(2)
        capture_when(page, tmp_path / "before.png", settled(), timeout_s=60)
        page.select_option("#bin-select", "heavy")
        page.click("#move-bin")
        page.wait_for_selector("body[data-version='2']", timeout=30_000)
        time.sleep(2)
        capture_when(page, tmp_path / "after.png", settled(), timeout_s=60)
        change = page.inner_text("#change")
        browser.close()
    assert clicked in session.version.labels.weight  # a click on the canvas chose a garment
    store = label_store(session.root)
    assert store.head() == 2 and store.current().labels.weight[garment] == "heavy"
    assert "v1 -> v2 (towels_1=heavy)" in change
    # the viewer got the new labels: on the maps, light's colour gave way to heavy's
    shares = {
        name: [colour_share(tmp_path / f"{name}.png", c, box=MAPS) for c in (LIGHT, HEAVY)]
        for name in ("before", "after")
    }
    assert shares["before"][0] > 0.0005, f"no light points on the maps: {shares}"
    assert shares["after"][0] < shares["before"][0], shares
    assert shares["after"][1] > shares["before"][1], shares


def click_a_drawn_point(page, png, tries: int = 3) -> str:
    """Click a point on the maps once the viewer has drawn them and stopped redrawing
    (software rendering: 15-60 s), and return the garment the panel then shows. A click
    the viewer drops while it is still busy is tried again, at most ``tries`` times, as a
    person would click again."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    for _ in range(tries):
        capture_when(page, png, settled(), timeout_s=120)
        x, y = a_drawn_point(png)
        page.mouse.move(x - 20, y - 20)
        page.mouse.move(x, y, steps=5)  # the viewer picks what the cursor hovers
        time.sleep(1.5)
        page.mouse.click(x, y)
        try:
            page.wait_for_selector("#selected-garment", timeout=20_000)
        except PlaywrightTimeout:
            continue
        return page.inner_text("#selected-garment")
    raise AssertionError(f"{tries} clicks on drawn points selected no garment")


def a_drawn_point(png) -> tuple[float, float]:
    """The centre of the most isolated small blob of a class colour on the maps (a point, not
    a contour), as a person would click a point standing alone rather than one on a
    contour or among others, where the viewer may pick the line instead."""
    image = cv2.imread(str(png))[:, :, ::-1].astype(int)
    x0, y0, x1, y1 = MAPS
    box = image[y0:y1, x0:x1]
    drawn = (np.abs(box - 255).max(axis=2) > 40).astype(np.uint8)  # anything but the white
    crowding = cv2.boxFilter(drawn, cv2.CV_32F, (21, 21), normalize=False)
    candidates = []
    for colour in PALETTE[:3]:
        mask = (np.abs(box - np.array(colour)).max(axis=2) <= 40).astype(np.uint8)
        count, _, stats, centres = cv2.connectedComponentsWithStats(mask)
        for i in range(1, count):
            _, _, width, height, area = stats[i]
            if 4 <= area <= 40 and width <= 8 and height <= 8:
                x, y = centres[i]
                candidates.append((crowding[int(y), int(x)] - area, x + x0, y + y0))
    if not candidates:
        raise AssertionError(f"no drawn point found on the maps of {png}")
    _, x, y = min(candidates)
    return float(x), float(y)
