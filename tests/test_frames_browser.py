"""The frames behind the maps' points in a real browser: a click on a training point shows
that very frame in the panel, and a link with ``?sequence=NAME&frame=K`` opens the
sequence with its time cursor on frame K, the nearest training frames beside it.

Every wait is for a state of the page (the viewer's events as the page records them, the
panel's elements), never a fixed sleep."""

import cv2
import numpy as np
import pytest
from trained_fixture import workbench_of

from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.page_state import page_json
from garnet_viz.viz.browser import (
    PAGE_SIZE,
    capture_when,
    chromium_path,
    click_a_training_point,
    first_map_box,
    launch,
    local_page,
    settled,
)
from garnet_viz.web.server import session_servers

pytestmark = [
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed"),
    pytest.mark.slow,
]

DECODED = """img => {
    const canvas = document.createElement("canvas");
    canvas.width = img.naturalWidth;
    canvas.height = img.naturalHeight;
    const context = canvas.getContext("2d");
    context.drawImage(img, 0, 0);
    const data = context.getImageData(0, 0, canvas.width, canvas.height).data;
    return {width: canvas.width, height: canvas.height, rgba: Array.from(data)};
}"""


def test_a_click_on_a_training_point_shows_that_frames_depth_image(laid_out, tmp_path):
    pytest.importorskip("playwright")
    from playwright.sync_api import sync_playwright

    session = AnnotationSession.open(*laid_out)
    fold_1 = session.weight.maps[0]
    with session_servers(session) as server, sync_playwright() as playwright:
        server.start()
        browser = launch(playwright)
        page = local_page(browser, PAGE_SIZE)
        page.goto(server.link)
        page.wait_for_function(
            "(document.body.dataset.opened || '').split(' ').includes('annotate')",
            timeout=90_000,
        )
        loaded = tmp_path / "loaded.png"
        assert capture_when(page, loaded, settled(), timeout_s=180), "the maps never settled"
        box = first_map_box(len(session.weight.maps))
        index, _ = click_a_training_point(page, fold_1, box, loaded)
        row = fold_1.train.iloc[index]
        shown = f"{row.sequence}:{int(row.frame)}"
        page.wait_for_function("p => document.body.dataset.point === p", arg=shown, timeout=30_000)
        image = page.wait_for_selector("#point-depth", timeout=10_000)
        page.wait_for_function("img => img.complete && img.naturalWidth > 0", arg=image)
        decoded = image.evaluate(DECODED)
        text = page.inner_text("#point")
        browser.close()
    file = session.db.index.frame_paths(row.sequence)[int(row.frame) - 1]
    expected = cv2.imread(str(file))[:, :, ::-1]
    pixels = np.array(decoded["rgba"], np.uint8).reshape(decoded["height"], decoded["width"], 4)
    assert np.array_equal(pixels[:, :, :3], expected)
    weight_bin = session.version.labels.weight[row.garment_id]
    assert f"garment {row.garment_id}" in text and f"weight bin {weight_bin}" in text


def test_a_link_with_a_frame_opens_the_sequence_at_that_frame_with_its_nearest_frames(
    trained,
):
    pytest.importorskip("playwright")
    from playwright.sync_api import sync_playwright

    root, checkpoints = trained
    session = AnnotationSession.open(root, checkpoints)
    workbench = workbench_of(session, checkpoints)
    sequence = page_json(workbench.videos())[0]["sequence"]
    with session_servers(session, workbench=workbench) as server, sync_playwright() as playwright:
        server.start()
        browser = launch(playwright)
        page = local_page(browser, PAGE_SIZE)
        page.goto(f"{server.link}&sequence={sequence}&frame=12")
        page.wait_for_function(
            "s => document.body.dataset.frameOf === s && document.body.dataset.frame === '12'",
            arg=sequence,
            timeout=120_000,
        )
        page.wait_for_function(
            "() => document.querySelectorAll('#nearest-list figure').length === 8",
            timeout=30_000,
        )
        caption = page.inner_text("#nearest-of")
        address = page.evaluate("location.search")
        browser.close()
    assert caption == f"nearest {sequence} at frame 12"
    assert f"sequence={sequence}" in address
