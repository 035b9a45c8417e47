"""The annotation page in a real browser: click a training point of a map, move a garment
to another bin, and see a new label version on disk and the viewer redraw the maps.

Every wait is for a state: the viewer's ready and recording events, its selection events
as the page forwards them, the panel's text, the pictures settling or changing. The point
clicked is chosen from the map's own coordinates (calibrated against the positions the
viewer reports for two clicks), not from a coloured pixel, which may be a contour.
"""

import pytest

from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.database import label_store
from garnet_viz.viz.browser import (
    MAPS_BOX,
    PAGE_SIZE,
    all_of,
    capture_when,
    changed_from,
    chromium_path,
    click_a_training_point,
    colour_share,
    first_map_box,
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
LIGHT, HEAVY = PALETTE[0], PALETTE[2]


@pytest.fixture
def running_session(laid_out_copy):
    root, checkpoints = laid_out_copy
    session = AnnotationSession.open(root, checkpoints)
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
    fold_1 = session.weight.maps[0]
    assert fold_1.fold == 1
    with sync_playwright() as playwright:
        browser = launch(playwright)
        page = local_page(browser, PAGE_SIZE)
        page.goto(server.link)
        page.wait_for_selector("body[data-viewer=ready]", timeout=90_000)
        page.wait_for_function(
            "(document.body.dataset.opened || '').split(' ').includes('annotate')",
            timeout=90_000,
        )
        loaded = tmp_path / "loaded.png"
        assert capture_when(page, loaded, settled(), timeout_s=180), "the maps never settled"
        box = first_map_box(len(session.weight.maps))
        index, clicked = click_a_training_point(page, fold_1, box, loaded)
        page.wait_for_function(
            "g => document.querySelector('#selected-garment')?.innerText === g",
            arg=clicked,
            timeout=30_000,
        )  # the panel shows the garment of the point clicked
        page.click(f"#garment-{garment}")
        page.wait_for_function(
            "g => document.querySelector('#selected-garment')?.innerText === g",
            arg=garment,
            timeout=30_000,
        )
        before, after = tmp_path / "before.png", tmp_path / "after.png"
        assert capture_when(page, before, settled(), timeout_s=120)
        page.select_option("#bin-select", "heavy")
        page.click("#move-bin")
        page.wait_for_selector("body[data-version='2']", timeout=30_000)
        # once the viewer has drawn the new labels and stopped redrawing
        capture_when(page, after, all_of(changed_from(before), settled()), timeout_s=120)
        change = page.inner_text("#change")
        browser.close()
    assert clicked == fold_1.train.garment_id.iloc[index]
    store = label_store(session.root)
    assert store.head() == 2 and store.current().labels.weight[garment] == "heavy"
    assert "v1 -> v2 (towels_1=heavy)" in change
    # the viewer got the new labels: on the maps, light's colour gave way to heavy's
    shares = {
        name: [colour_share(tmp_path / f"{name}.png", c, box=MAPS_BOX) for c in (LIGHT, HEAVY)]
        for name in ("before", "after")
    }
    assert shares["before"][0] > 0.0005, f"no light points on the maps: {shares}"
    assert shares["after"][0] < shares["before"][0], shares
    assert shares["after"][1] > shares["before"][1], shares
