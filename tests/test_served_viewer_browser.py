"""The served web viewer (``--serve``) as a browser on another machine sees it: bound to
0.0.0.0 and opened at 127.0.0.2 (a foreign origin to Rerun's server) with the printed
link's token, it draws what is sent to Rerun's server, through the page's own port.

Every byte goes to 127.0.0.0/8."""

import numpy as np
import pytest

from garnet_viz.viz.browser import PAGE_SIZE, capture_when, chromium_path, drawn, launch, local_page
from garnet_viz.viz.sinks import Sink, free_port, served_url, start_server
from garnet_viz.viz.style import PALETTE

pytestmark = [
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed"),
    pytest.mark.slow,
]


def test_the_served_viewer_draws_what_is_sent_through_its_one_port(tmp_path):
    pytest.importorskip("playwright")
    import rerun as rr
    from playwright.sync_api import sync_playwright

    sink = Sink("serve", bind="0.0.0.0", web_port=free_port(), grpc_port=free_port())
    server = start_server(sink)
    try:
        rec = rr.RecordingStream("served_test", recording_id="served_test")
        rec.connect_grpc(served_url(sink))
        grid = np.stack(np.meshgrid(np.arange(20), np.arange(10)), -1).reshape(-1, 2)
        colours = np.array([PALETTE[k % 3] for k in range(len(grid))], dtype=np.uint8)
        rec.log("points", rr.Points2D(grid.astype(np.float32), colors=colours, radii=0.4))
        rec.flush()
        with sync_playwright() as playwright:
            browser = launch(playwright)
            page = local_page(browser, PAGE_SIZE)
            page.goto(server.link.replace("127.0.0.1", "127.0.0.2"))
            page.wait_for_selector("body[data-viewer=ready]", timeout=120_000)
            page.wait_for_function(
                "(document.body.dataset.opened || '').split(' ').includes('served_test')",
                timeout=120_000,
            )
            assert "token" not in page.url
            assert capture_when(page, tmp_path / "served.png", drawn, timeout_s=120)
            browser.close()
        rec.disconnect()
    finally:
        server.terminate()
        server.wait(10)
