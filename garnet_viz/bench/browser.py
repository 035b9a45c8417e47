"""The workbench page in headless Chromium, as a user goes through the videos: how long a
click on a video takes to show that sequence in the viewer, and the browser's memory after
many sequences opened one after another (the page closes the recording shown before).

Headless Chromium draws Rerun's viewer with SwiftShader, a software rasteriser: on a 2-core
machine one viewer frame of a sequence (two maps of 12,000 points, two frames, two curves)
takes seconds, so these figures are those of a GPU-less browser, not of a desktop's.
"""

from __future__ import annotations

import os
import time
from pathlib import Path

import cv2
import numpy as np

from garnet_viz.bench.measure import _children, default_database_checkpoints, figure
from garnet_viz.pipeline.database import DEFAULT_ROOT


def _picture(page, clip: dict) -> np.ndarray:
    """The viewer's part of the page as the browser draws it next (a screenshot waits for
    the next drawn frame)."""
    png = page.screenshot(clip=clip, timeout=180_000)
    return cv2.imdecode(np.frombuffer(png, np.uint8), cv2.IMREAD_COLOR)


def _class_colours(image: np.ndarray) -> float:
    from garnet_viz.viz.style import PALETTE

    rgb = image[:, :, ::-1].astype(int)
    return sum(float((np.abs(rgb - np.array(c)).max(axis=2) <= 12).mean()) for c in PALETTE[:5])


def _drawn_after(page, clip: dict, before: np.ndarray, timeout_s: float) -> np.ndarray | None:
    """The first picture of the viewer that differs from ``before`` and shows the maps'
    class colours: the new sequence drawn. None when none came within ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        image = _picture(page, clip)
        if (
            image.shape == before.shape
            and np.any(image != before)
            and _class_colours(image) > 0.002
        ):
            return image
    return None


def _settled(page, clip: dict, timeout_s: float) -> bool:
    """Whether the viewer's picture stops changing (the sequence played to its end and
    drawn whole) within ``timeout_s``."""
    deadline, last = time.monotonic() + timeout_s, _picture(page, clip)
    while time.monotonic() < deadline:
        time.sleep(1.0)
        image = _picture(page, clip)
        if np.array_equal(image, last) and _class_colours(image) > 0.002:
            return True
        last = image
    return False


def browser_memory_mb(pid: int) -> float:
    """The proportional set size (shared pages split among their users) of the Chromium
    processes under ``pid``, in MB."""
    total_kb = 0
    for child in _children(pid):
        try:
            if "chrom" not in os.path.basename(os.readlink(f"/proc/{child}/exe")):
                continue
            rollup = Path(f"/proc/{child}/smaps_rollup").read_text()
        except OSError:  # a process that ended meanwhile
            continue
        line = next((x for x in rollup.splitlines() if x.startswith("Pss:")), None)
        total_kb += int(line.split()[1]) if line else 0
    return total_kb / 1024


def _open(page, name: str) -> None:
    page.click(f"tr[data-sequence='{name}']")
    if page.inner_text("#open-sequence") != name:
        raise RuntimeError(f"the page did not open {name}")


def _visit(page, clip: dict, names: list[str], opens: int) -> tuple[list[float], int]:
    """Open each video in turn, each drawn before the next click: the seconds from click
    to drawn of the first ``opens``, and how many were never drawn."""
    samples, missed, before = [], 0, _picture(page, clip)
    for i, name in enumerate(names):
        start = time.perf_counter()
        _open(page, name)
        drawn = _drawn_after(page, clip, before, 180.0)
        if drawn is None:
            missed += 1
            continue
        if i < opens:
            samples.append(time.perf_counter() - start)
        before = drawn
    return samples, missed


def bench_workbench_browser(opens: int = 10, visits: int = 60) -> list[dict] | None:
    """Click to drawn for the first ``opens`` videos of the list (median), then more videos
    one after another, each drawn before the next click, to ``visits`` in all; the
    browser's memory then, with the last one drawn whole. None without Chromium,
    Playwright, or the default database's networks."""
    from garnet_viz.viz.browser import PAGE_SIZE, chromium_path, launch, local_page

    checkpoints = default_database_checkpoints()
    if not checkpoints or chromium_path() is None or not Path("/proc").is_dir():
        return None
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        return None
    from garnet_viz.pipeline.annotation import AnnotationSession
    from garnet_viz.pipeline.models import open_networks
    from garnet_viz.pipeline.workbench import Workbench
    from garnet_viz.web.server import session_servers

    session = AnnotationSession.open(DEFAULT_ROOT, checkpoints[0].parent)
    workbench = Workbench(session, open_networks(session.db, checkpoints[0].parent, session.seed))
    videos = workbench.videos()
    names = [v.sequence for v in videos][:visits]
    with session_servers(session, workbench=workbench) as server, sync_playwright() as pw:
        server.start()
        browser = launch(pw)
        page = local_page(browser, PAGE_SIZE)
        page.goto(server.link)
        page.wait_for_selector("body[data-viewer=ready]", timeout=180_000)
        page.wait_for_selector("body[data-videos]", timeout=60_000)
        x, y, width, height = page.eval_on_selector(
            "#viewer",
            "e => {const r = e.getBoundingClientRect(); return [r.x, r.y, r.width, r.height]}",
        )
        clip = {"x": x, "y": y, "width": width, "height": min(height, PAGE_SIZE[1] - y)}
        samples, missed = _visit(page, clip, names, opens)
        whole = _settled(page, clip, 180.0)
        memory = browser_memory_mb(os.getpid())
        browser.close()
    inputs = {"root": str(DEFAULT_ROOT), "folds": sorted({v.fold for v in videos})}
    return [
        figure(
            "workbench_open_sequence_s",
            "s",
            samples,
            **inputs,
            viewport=PAGE_SIZE,
            not_drawn=missed,
        ),
        figure(
            f"workbench_memory_after_{len(names)}_mb",  # the full run: 60
            "MB",
            [memory],
            **inputs,
            sequences_opened=len(names),
            last_drawn_whole=whole,
            not_drawn=missed,
        ),
    ]
