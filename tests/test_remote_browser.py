"""The workbench as a browser on another machine sees it: the server bound to 0.0.0.0 and
opened at an address that to Rerun's server is a foreign origin (127.0.0.2, and a host name
that is no secure context), with the printed link's token. The maps come through the
page's own port, a sequence opens, an edit goes through; without the token the page, the
API and the viewer's stream are 403; Rerun's server listens on 127.0.0.1 alone.

Every byte goes to 127.0.0.0/8: the host name is mapped to 127.0.0.2 in the browser."""

from urllib.parse import urlsplit

import pytest
from test_server import listening
from trained_fixture import workbench_of

from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.database import label_store
from garnet_viz.pipeline.page_state import page_json
from garnet_viz.viz.browser import (
    MAPS_BOX,
    PAGE_SIZE,
    capture_when,
    chromium_path,
    class_colour_share,
    colour_share,
    launch,
    local_page,
    settled,
)
from garnet_viz.viz.style import PALETTE
from garnet_viz.web.proxy import READ_MESSAGES
from garnet_viz.web.server import session_servers

pytestmark = [
    pytest.mark.skipif(chromium_path() is None, reason="Debian's chromium is not installed"),
    pytest.mark.slow,
]
REMOTE_NAME = "garnet-lab.test"  # a name as a lab machine's: no secure context over http
HEAVY = PALETTE[2]


@pytest.fixture
def open_workbench(trained_copy):
    root, checkpoints = trained_copy
    session = AnnotationSession.open(root, checkpoints)
    workbench = workbench_of(session, checkpoints)
    with session_servers(session, bind="0.0.0.0", workbench=workbench) as page:
        page.start()
        yield workbench, page


def opened(page, name: str, timeout_ms: int = 120_000) -> None:
    """Wait until the viewer has opened recording ``name`` (its ``recording_open``)."""
    page.wait_for_function(
        "name => (document.body.dataset.opened || '').split(' ').includes(name)",
        arg=name,
        timeout=timeout_ms,
    )


def test_from_a_foreign_origin_the_maps_come_through_the_page_and_need_its_token(
    open_workbench, tmp_path
):
    pytest.importorskip("playwright")
    from playwright.sync_api import sync_playwright

    workbench, server = open_workbench
    port = server.server_address[1]
    grpc_port = int(server.upstream.rsplit(":", 1)[1])
    assert listening(grpc_port) == ["0100007F"]  # ss -ltn: Rerun's server on 127.0.0.1 alone
    remote = f"http://127.0.0.2:{port}"
    streams = []
    with sync_playwright() as playwright:
        browser = launch(playwright, names={REMOTE_NAME: "127.0.0.2"})
        page = local_page(browser, PAGE_SIZE)
        page.on("response", lambda r: streams.append(r) if READ_MESSAGES in r.url else None)
        page.goto(f"{remote}/?token={server.token}")
        page.wait_for_selector("body[data-viewer=ready]", timeout=120_000)
        assert "token" not in page.url  # the address dropped it: the cookie holds it now
        page.click("#tabs button[data-tab=annotate]")
        opened(page, "annotate")  # the session's recording, streamed through the page
        assert streams and {(urlsplit(r.url).netloc, r.status) for r in streams} == {
            (f"127.0.0.2:{port}", 200)
        }
        before = tmp_path / "annotate.png"
        assert capture_when(page, before, settled(), timeout_s=180), "the maps never settled"
        assert class_colour_share(before) > 0.002
        page.click("#garment-towels_1")
        page.wait_for_selector("#selected-garment:text-is('towels_1')", timeout=30_000)
        page.select_option("#bin-select", "heavy")
        page.click("#move-bin")
        page.wait_for_selector("body[data-version='2']", timeout=60_000)
        after = tmp_path / "after.png"  # the relabel drawn: it came through the stream too
        heavy_before = colour_share(before, HEAVY, box=MAPS_BOX)
        assert capture_when(
            page,
            after,
            lambda png: colour_share(png, HEAVY, box=MAPS_BOX) > heavy_before,
            timeout_s=180,
        )
        page.click("#tabs button[data-tab=videos]")
        chosen = page_json(workbench.videos())[0]["sequence"]
        page.click(f"tr[data-sequence='{chosen}']")  # its recording: /rrd/, with the cookie
        opened(page, chosen)
        assert capture_when(page, tmp_path / "sequence.png", settled(), timeout_s=180)
        page.close()  # its viewer would keep drawing on the two cores beside the next

        stranger = browser.new_context()  # the same addresses, without the token
        assert stranger.new_page().goto(f"{remote}/").status == 403
        assert stranger.request.get(f"{remote}/api/state").status == 403
        stream = stranger.request.post(
            f"{remote}{READ_MESSAGES}",
            data=b"\0\0\0\0\0",
            headers={"Content-Type": "application/grpc-web+proto", "Origin": remote},
        )
        assert stream.status == 403
        stranger.close()

        insecure = local_page(browser, PAGE_SIZE, names=(REMOTE_NAME,))  # no secure context
        insecure.goto(f"http://{REMOTE_NAME}:{port}/?token={server.token}")
        assert insecure.evaluate("window.isSecureContext") is False
        insecure.wait_for_selector("body[data-viewer=ready]", timeout=180_000)  # the shim's
        opened(insecure, "annotate", timeout_ms=180_000)
        browser.close()
    assert listening(grpc_port) == ["0100007F"]
    store = label_store(workbench.session.root)
    assert store.head() == 2 and store.current().labels.weight["towels_1"] == "heavy"
