"""Screenshots of the web viewer in headless Chromium, to check what a person would see.

Chromium renders Rerun's web viewer with WebGL2 on SwiftShader; a one-shot
``--screenshot`` catches only the loading screen, so the page is driven with Playwright
(Debian's chromium binary, no browser download) and given time to load the recording.
"""

from __future__ import annotations

import shutil
import time
from pathlib import Path

import cv2
import numpy as np

from garnet_viz.viz.sinks import free_port, serve_file, viewer_url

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


def chromium_path() -> str | None:
    """Debian's chromium, if installed."""
    return shutil.which("chromium") or shutil.which("chromium-browser")


def screenshot_recording(
    rrd: Path, out: Path, wait_s: float = 15.0, size: tuple[int, int] = (1600, 900)
) -> Path:
    """Serve ``rrd`` on 127.0.0.1, open it in headless Chromium, save a PNG of the page."""
    from playwright.sync_api import sync_playwright

    web_port, grpc_port = free_port(), free_port()
    server = serve_file(rrd, "127.0.0.1", web_port, grpc_port)
    try:
        time.sleep(2.0)
        with sync_playwright() as playwright:
            browser = playwright.chromium.launch(
                executable_path=chromium_path(), args=CHROMIUM_FLAGS
            )
            page = browser.new_page(viewport={"width": size[0], "height": size[1]})
            page.goto(viewer_url("127.0.0.1", web_port, grpc_port))
            time.sleep(wait_s)
            page.screenshot(path=str(out))
            browser.close()
    finally:
        server.terminate()
        server.wait(timeout=10)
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


def launch(playwright):
    """Debian's chromium, headless, with the flags the web viewer renders under."""
    return playwright.chromium.launch(executable_path=chromium_path(), args=CHROMIUM_FLAGS)
