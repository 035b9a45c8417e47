"""The workbench in a real browser: the page lists every test video, a click on a row opens
that sequence in the viewer, a link opens a given one, and a relabel in the Annotate tab
still stores a new version."""

import pytest
from trained_fixture import workbench_of

from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.database import label_store
from garnet_viz.pipeline.page_state import page_json
from garnet_viz.viz.browser import (
    PAGE_SIZE,
    capture_when,
    chromium_path,
    class_colour_share,
    launch,
    local_page,
    settled,
)
from garnet_viz.web.server import session_servers

pytestmark = [
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed"),
    pytest.mark.slow,
]


@pytest.fixture
def running_workbench(trained_copy):
    root, checkpoints = trained_copy
    session = AnnotationSession.open(root, checkpoints)
    workbench = workbench_of(session, checkpoints)
    with session_servers(session, workbench=workbench) as page:
        page.start()
        yield workbench, page


def test_a_row_opens_its_sequence_and_the_annotate_tab_still_relabels(running_workbench, tmp_path):
    pytest.importorskip("playwright")
    from playwright.sync_api import sync_playwright

    workbench, server = running_workbench
    videos = page_json(workbench.videos())
    with sync_playwright() as playwright:
        browser = launch(playwright)
        page = local_page(browser, PAGE_SIZE)
        page.goto(server.link)
        page.wait_for_selector("body[data-viewer=ready]", timeout=90_000)
        page.wait_for_selector("body[data-videos]", timeout=30_000)
        listed = page.eval_on_selector_all(
            "tr[data-sequence]", "rows => rows.map(r => r.dataset.sequence)"
        )
        assert listed == [v["sequence"] for v in videos]  # every test video, wrong first
        chosen = videos[-1]["sequence"]
        page.click(f"tr[data-sequence='{chosen}']")
        assert page.inner_text("#open-sequence") == chosen
        page.wait_for_function(  # the viewer has opened that sequence's recording
            "name => (document.body.dataset.opened || '').split(' ').includes(name)",
            arg=chosen,
            timeout=90_000,
        )
        opened = capture_when(page, tmp_path / "sequence.png", settled(), timeout_s=120)
        assert opened and class_colour_share(tmp_path / "sequence.png") > 0.002
        page.keyboard.press("k")  # the previous video
        assert page.inner_text("#open-sequence") == videos[-2]["sequence"]
        page.goto(server.url + f"?sequence={videos[0]['sequence']}")  # a link to one
        page.wait_for_selector("body[data-open-sequence]", timeout=90_000)
        assert page.inner_text("#open-sequence") == videos[0]["sequence"]
        page.click("#tabs button[data-tab=annotate]")
        page.click("#garment-towels_1")
        page.wait_for_selector("#selected-garment", timeout=30_000)
        page.select_option("#bin-select", "heavy")
        page.click("#move-bin")
        page.wait_for_selector("body[data-version='2']", timeout=30_000)
        browser.close()
    store = label_store(workbench.session.root)
    assert store.head() == 2 and store.current().labels.weight["towels_1"] == "heavy"
