"""Screenshots of the web viewer in headless Chromium, to check what a person would see.

Chromium renders Rerun's web viewer with WebGL2 on SwiftShader; a one-shot
``--screenshot`` catches only the loading screen, so the page is driven with Playwright
(Debian's chromium binary, no browser download) and given time to load the recording.
"""

from __future__ import annotations

import base64
import ipaddress
import json
import shutil
import time
from collections.abc import Callable
from pathlib import Path
from urllib.parse import urlsplit

import cv2
import numpy as np

from garnet_viz.data.atomic import write_bytes_atomic
from garnet_viz.viz import entities
from garnet_viz.viz.sinks import free_port, serve_file, stop_server, viewer_url
from garnet_viz.viz.style import PALETTE

CHROMIUM_FLAGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-quic",
    "--no-first-run",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
]


LOCAL_HOSTS = ("127.0.0.1", "localhost")
PAGE_SIZE = (1600, 900)  # the viewport of the pages' screenshots, browser tests and bench
# the viewer's row of fold maps on the workbench and annotation page at PAGE_SIZE, left of
# the 400 px panel: (left, top, right, bottom)
MAPS_BOX = (0, 60, PAGE_SIZE[0] - 400, 420)


def first_map_box(folds: int) -> tuple[int, int, int, int]:
    """Fold 1's map on the screen at PAGE_SIZE: the leftmost of the viewer's row of
    ``folds`` maps."""
    return (8, 100, (MAPS_BOX[2] - MAPS_BOX[0]) // folds - 8, MAPS_BOX[3])


def chromium_path() -> str | None:
    """Debian's chromium, if installed."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def screenshot_recording(
    rrd: Path,
    out: Path,
    wait_s: float = 15.0,
    size: tuple[int, int] = PAGE_SIZE,
    ready: Callable[[Path], bool] | None = None,
    *,
    timeout_s: float = 120.0,
) -> Path:
    """Serve ``rrd`` on 127.0.0.1, open it in headless Chromium, save a PNG of the page
    after ``wait_s``; with ``ready``, again every few seconds until ``ready(out)`` holds
    or ``timeout_s`` has passed (on a slow machine the viewer shows the recording 15-50 s
    after the page opens)."""
    from playwright.sync_api import sync_playwright

    web_port, grpc_port = free_port(), free_port()
    server = serve_file(rrd, "127.0.0.1", web_port, grpc_port)
    try:
        with sync_playwright() as playwright:
            browser = launch(playwright)
            page = local_page(browser, size)
            page.goto(viewer_url("127.0.0.1", web_port, grpc_port))
            time.sleep(wait_s)
            capture_when(page, out, ready or (lambda _: True), timeout_s)
            browser.close()
    finally:
        stop_server(server)
    return out


def colour_share(
    png: Path,
    colour: tuple[int, int, int],
    tolerance: int = 12,
    box: tuple[int, int, int, int] | None = None,
) -> float:
    """Share of the picture's pixels (within ``box`` = x0, y0, x1, y1 if given) within
    ``tolerance`` of an RGB colour."""
    image = cv2.imread(str(png))[:, :, ::-1].astype(int)
    if box is not None:
        x0, y0, x1, y1 = box
        image = image[y0:y1, x0:x1]
    return float((np.abs(image - np.array(colour)).max(axis=2) <= tolerance).mean())


def class_colour_share(png: Path) -> float:
    """Share of the picture in the first five class colours: none on the loading or
    welcome screen, some once the maps, contours and legends are drawn."""
    return sum(colour_share(png, c) for c in PALETTE[:5])


def drawn(png: Path) -> bool:
    """Whether the viewer has drawn the maps: some of the picture is in the class colours
    (the loading and welcome screens have none)."""
    return class_colour_share(png) > 0.001


def settled() -> Callable[[Path], bool]:
    """A test of successive captures: true once the maps are drawn and the picture has
    stopped changing (under 0.2% of its pixels since the last capture), so that a slow
    machine's viewer is not caught with half of the recording drawn."""
    last: list[np.ndarray] = []  # the previous capture, once there is one

    def ready(png: Path) -> bool:
        image = cv2.imread(str(png))
        before = last.pop() if last else None
        last.append(image)
        if before is None or before.shape != image.shape or not drawn(png):
            return False
        return float(np.any(image != before, axis=2).mean()) < 0.002

    return ready


def changed_from(reference: Path, share: float = 0.002) -> Callable[[Path], bool]:
    """A test of captures: true once at least ``share`` of the pixels differ from the
    picture in ``reference`` (the viewer has begun to draw a change)."""
    before = cv2.imread(str(reference))

    def ready(png: Path) -> bool:
        image = cv2.imread(str(png))
        return image.shape != before.shape or float(np.any(image != before, axis=2).mean()) >= share

    return ready


def all_of(*tests: Callable[[Path], bool]) -> Callable[[Path], bool]:
    """A test of captures that holds when every one of ``tests`` holds (each sees every
    capture, so a ``settled()`` among them keeps its history)."""
    return lambda png: all([test(png) for test in tests])


def click_for_selection(page, x: float, y: float, timeout_s: float = 30.0) -> dict | None:
    """Click the page at (x, y) and return the viewer's ``selection_change`` event that the
    page forwards to its server (``POST /api/event``), parsed; None when none comes within
    ``timeout_s`` (a click that changes no selection sends none)."""
    from playwright.sync_api import TimeoutError as PlaywrightTimeout

    def forwarded(request) -> bool:
        return request.method == "POST" and urlsplit(request.url).path == "/api/event"

    try:
        with page.expect_request(forwarded, timeout=timeout_s * 1000) as request:
            page.mouse.click(x, y)
    except PlaywrightTimeout:
        return None
    return json.loads(request.value.post_data_json["event"])


def capture_when(page, out: Path, ready: Callable[[Path], bool], timeout_s: float) -> bool:
    """Capture the page into ``out`` every few seconds until ``ready(out)`` holds (True)
    or ``timeout_s`` has passed (False, the last capture kept)."""
    deadline = time.monotonic() + timeout_s
    capture(page, out)
    while not ready(out):
        if time.monotonic() > deadline:
            return False
        time.sleep(3.0)
        capture(page, out)
    return True


def launch(playwright, *, names: dict[str, str] | None = None):
    """Debian's chromium, headless, with the flags the web viewer renders under; ``names``
    resolves host names to loopback addresses (``{"garnet-lab.test": "127.0.0.2"}``), as
    another machine's name would be, so that a page has a remote origin and every byte
    still goes to 127.0.0.0/8."""
    rules = [f"MAP {name} {address}" for name, address in (names or {}).items()]
    for address in (names or {}).values():
        if not is_loopback_address(address):
            raise ValueError(f"{address}: the browser may reach loopback addresses only")
    extra = [f"--host-resolver-rules={', '.join(rules)}"] if rules else []
    return playwright.chromium.launch(
        executable_path=chromium_path(), args=[*CHROMIUM_FLAGS, *extra]
    )


def is_loopback_address(host: str | None) -> bool:
    """Whether ``host`` is localhost or an address of 127.0.0.0/8 (or ::1)."""
    if host in LOCAL_HOSTS:
        return True
    try:
        return ipaddress.ip_address(host or "").is_loopback
    except ValueError:
        return False


def local_page(browser, size: tuple[int, int], *, names: tuple[str, ...] = ()):
    """A page of ``size`` that may load from 127.0.0.0/8 (and the host ``names`` that
    ``launch`` mapped to it) only.

    The web viewer also asks fonts.googleapis.com, GitHub and Rerun's telemetry. On a
    machine with no network those requests can hang instead of failing, and Playwright's
    screenshot waits for the page's fonts: aborting them at once keeps the tests fast and
    hermetic (the viewer draws with the fonts it bundles).
    """
    page = browser.new_page(viewport={"width": size[0], "height": size[1]})

    def outside(url: str) -> bool:
        host = urlsplit(url).hostname
        return not (is_loopback_address(host) or host in names)

    # a predicate, not "**/*": only the outside requests are intercepted, and the
    # viewer's streaming gRPC-web fetch from the local server goes through untouched
    page.route(outside, lambda route: route.abort())
    return page


def capture(page, out: Path) -> bytes:
    """Save a PNG of the page as it is drawn now, and return its bytes.

    Through the DevTools protocol, not ``page.screenshot``: on a slow 2-core machine the
    viewer redraws on SwiftShader for seconds per frame, and Playwright's screenshot,
    which waits for fonts and a fresh frame, can outlast its timeout where this takes a
    few seconds.
    """
    session = page.context.new_cdp_session(page)
    png = base64.b64decode(session.send("Page.captureScreenshot", {"format": "png"})["data"])
    session.detach()
    write_bytes_atomic(out, png)
    return png


def click_a_training_point(page, fold_map, box, png, tries: int = 4) -> tuple[int, str]:
    """Click the most isolated training point of ``fold_map``, drawn within ``box`` (x0, y0,
    x1, y1 on the screen), found from its map coordinates, and return its index (or that
    of a frame mapped to the very same place) and its garment.

    The viewer picks what it drew under the cursor at its last frame, so a click right
    after the cursor arrives may pick nothing or the cursor's previous place: the click
    is repeated, at most ``tries`` times, until the viewer reports this very point. The
    garments whose points the calibrating clicks hit are left out: the page highlights a
    selected garment over its points, and a click there picks the highlight.
    """
    map_path = entities.fold_map(fold_map.fold, fold_map.task)
    to_screen, hits = calibrate(page, png, map_path, box)
    garments = fold_map.train.garment_id.to_numpy()
    hit = {garments[i["instance"]] for i in hits if i["path"] == entities.map_train(map_path)}
    xy = fold_map.train[["x", "y"]].to_numpy()
    screen = to_screen(xy)
    index = isolated_point(screen, png, box, candidates=~np.isin(garments, list(hit)))
    x, y = screen[index]
    same = set(np.flatnonzero(np.linalg.norm(screen - screen[index], axis=1) < 0.5))
    page.mouse.move(x, y, steps=5)
    seen = []
    for _ in range(tries):
        item = entity_item(click_for_selection(page, x, y))
        seen.append(item)
        if item and item["path"] == entities.map_train(map_path) and item["instance"] in same:
            return item["instance"], str(fold_map.train.garment_id.iloc[item["instance"]])
    raise AssertionError(f"{tries} clicks at ({x:.0f}, {y:.0f}) on point {index}: {seen}")


def calibrate(page, png, map_path: str, box, wanted: int = 2):
    """The map-to-screen transform of one map view, per axis, from clicks on drawn blobs
    of it and the scene positions the viewer reports for them; and the entities those
    clicks hit (``entity_item``s)."""
    screen, scene, hits = [], [], []
    for x, y in drawn_blobs(png, box):
        if screen and min(abs(x - sx) + abs(y - sy) for sx, sy in screen) < 60:
            continue  # a far-apart pair gives the transform to a fraction of a pixel
        item = entity_item(click_for_selection(page, x, y, timeout_s=20))
        if item and item["path"].startswith(map_path) and item["position"]:
            screen.append((x, y))
            scene.append(item["position"][:2])
            hits.append(item)
        if len(screen) == wanted:
            break
    assert len(screen) == wanted, f"clicks on {map_path} gave positions at {screen} only"
    screen_, scene_ = np.array(screen), np.array(scene)
    fits = [np.polyfit(scene_[:, k], screen_[:, k], 1) for k in (0, 1)]
    return lambda xy: np.stack([np.polyval(fits[k], xy[:, k]) for k in (0, 1)], axis=1), hits


def entity_item(event: dict | None) -> dict | None:
    """The first entity of a selection event: its path, instance and scene position."""
    for item in (event or {}).get("items", []):
        if item.get("type") == "entity":
            return {
                "path": "/" + str(item.get("entity_path", "")).lstrip("/"),
                "instance": item.get("instance_id"),
                "position": item.get("position"),
            }
    return None


def drawn_blobs(png, box) -> list[tuple[float, float]]:
    """Centres of small blobs of class colours within ``box`` (points, or bits of contour:
    either reports a position), corners first, so that two are far apart."""
    image = cv2.imread(str(png))[:, :, ::-1].astype(int)
    x0, y0, x1, y1 = box
    part = image[y0:y1, x0:x1]
    centres = []
    for colour in PALETTE[:3]:
        mask = (np.abs(part - np.array(colour)).max(axis=2) <= 40).astype(np.uint8)
        count, _, stats, found = cv2.connectedComponentsWithStats(mask)
        centres += [found[i] + (x0, y0) for i in range(1, count) if 3 <= stats[i][4] <= 60]
    middle = np.array([(x0 + x1) / 2, (y0 + y1) / 2])
    return [tuple(c) for c in sorted(centres, key=lambda c: -np.abs(c - middle).sum())]


def isolated_point(screen: np.ndarray, png, box, candidates: np.ndarray | None = None) -> int:
    """The training point within ``box`` (and among ``candidates``, a mask, if given)
    whose nearest other drawn thing (a point, contour, centre or label) is farthest on
    screen, at least 4 pixels from its centre."""
    image = cv2.imread(str(png))[:, :, ::-1].astype(int)
    drawn = np.abs(image - 255).max(axis=2) > 40  # anything but the white
    x0, y0, x1, y1 = box
    inside = (
        (screen[:, 0] > x0 + 10)
        & (screen[:, 0] < x1 - 10)
        & (screen[:, 1] > y0 + 10)
        & (screen[:, 1] < y1 - 10)
    )
    if candidates is not None:
        inside &= candidates
    gaps = np.linalg.norm(screen[:, None] - screen[None], axis=2)
    gaps[gaps < 0.5] = np.inf  # itself, and the frames mapped to the very same place
    room = np.where(inside, gaps.min(axis=1), -1.0)
    for i in np.flatnonzero(inside):  # the drawn pixel nearest beyond the point's own disc
        x, y = np.round(screen[i]).astype(int)
        offsets = np.hypot(*(np.argwhere(drawn[y - 12 : y + 13, x - 12 : x + 13]) - 12).T)
        room[i] = min(room[i], offsets[offsets > 3].min(initial=12))
    best = int(np.argmax(room))
    assert room[best] >= 4, f"no training point stands alone on the map (best {room[best]:.1f} px)"
    return best
