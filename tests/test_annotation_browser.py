"""The annotation page in a real browser: click a training point of a map, move a garment
to another bin, and see a new label version on disk and the viewer redraw the maps.

Every wait is for a state: the viewer's ready and recording events, its selection events
as the page forwards them, the panel's text, the pictures settling or changing. The point
clicked is chosen from the map's own coordinates (calibrated against the positions the
viewer reports for two clicks), not from a coloured pixel, which may be a contour.
"""

import cv2
import numpy as np
import pytest

from garnet_viz.pipeline.annotation import AnnotationSession
from garnet_viz.pipeline.database import label_store
from garnet_viz.viz import entities
from garnet_viz.viz.browser import (
    all_of,
    capture_when,
    changed_from,
    chromium_path,
    click_for_selection,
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
MAPS = (0, 60, SIZE[0] - 400, 420)  # the viewer's row of four maps, left of the panel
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
    fold_1 = session.weight.maps[0]
    assert fold_1.fold == 1
    with sync_playwright() as playwright:
        browser = launch(playwright)
        page = local_page(browser, SIZE)
        page.goto(server.url)
        page.wait_for_selector("body[data-viewer=ready]", timeout=90_000)
        page.wait_for_function(
            "(document.body.dataset.opened || '').split(' ').includes('annotate')",
            timeout=90_000,
        )
        loaded = tmp_path / "loaded.png"
        assert capture_when(page, loaded, settled(), timeout_s=180), "the maps never settled"
        index, clicked = click_a_training_point(page, fold_1, len(session.weight.maps), loaded)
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
        name: [colour_share(tmp_path / f"{name}.png", c, box=MAPS) for c in (LIGHT, HEAVY)]
        for name in ("before", "after")
    }
    assert shares["before"][0] > 0.0005, f"no light points on the maps: {shares}"
    assert shares["after"][0] < shares["before"][0], shares
    assert shares["after"][1] > shares["before"][1], shares


def click_a_training_point(page, fold_map, folds: int, png, tries: int = 4) -> tuple[int, str]:
    """Click fold 1's most isolated training point, found from its map coordinates, and
    return its index (or that of a frame mapped to the very same place) and its garment.

    The viewer picks what it drew under the cursor at its last frame, so a click right
    after the cursor arrives may pick nothing or the cursor's previous place: the click
    is repeated, at most ``tries`` times, until the viewer reports this very point.
    """
    map_path = entities.fold_map(fold_map.fold, fold_map.task)
    box = (8, 100, (MAPS[2] - MAPS[0]) // folds - 8, MAPS[3])  # fold 1's map, leftmost
    to_screen = calibrate(page, png, map_path, box)
    xy = fold_map.train[["x", "y"]].to_numpy()
    screen = to_screen(xy)
    index = isolated_point(screen, png, box)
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
    of it and the scene positions the viewer reports for them."""
    screen, scene = [], []
    for x, y in drawn_blobs(png, box):
        if screen and min(abs(x - sx) + abs(y - sy) for sx, sy in screen) < 60:
            continue  # a far-apart pair gives the transform to a fraction of a pixel
        item = entity_item(click_for_selection(page, x, y, timeout_s=20))
        if item and item["path"].startswith(map_path) and item["position"]:
            screen.append((x, y))
            scene.append(item["position"][:2])
        if len(screen) == wanted:
            break
    assert len(screen) == wanted, f"clicks on fold 1's map gave positions at {screen} only"
    screen_, scene_ = np.array(screen), np.array(scene)
    fits = [np.polyfit(scene_[:, k], screen_[:, k], 1) for k in (0, 1)]
    return lambda xy: np.stack([np.polyval(fits[k], xy[:, k]) for k in (0, 1)], axis=1)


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


def isolated_point(screen: np.ndarray, png, box) -> int:
    """The training point within ``box`` whose nearest other drawn thing (a point, contour,
    centre or label) is farthest on screen, at least 4 pixels from its centre."""
    image = cv2.imread(str(png))[:, :, ::-1].astype(int)
    drawn = np.abs(image - 255).max(axis=2) > 40  # anything but the white
    x0, y0, x1, y1 = box
    inside = (
        (screen[:, 0] > x0 + 10)
        & (screen[:, 0] < x1 - 10)
        & (screen[:, 1] > y0 + 10)
        & (screen[:, 1] < y1 - 10)
    )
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
