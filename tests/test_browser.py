"""The served web viewer renders the views in a real browser (headless Chromium)."""

import pytest
from browser import chromium_path, class_colour_share, screenshot_recording

from garnet_viz.cli import main

pytestmark = pytest.mark.skipif(
    chromium_path() is None, reason="Debian's chromium is not installed (see README)"
)


@pytest.mark.slow
def test_served_sequence_view_renders_data(trained, tmp_path):
    pytest.importorskip("playwright")
    root, checkpoints = trained
    rrd = tmp_path / "seq.rrd"
    assert (
        main(
            [
                "view",
                str(root),
                "--checkpoints",
                str(checkpoints),
                "--sequence",
                "towels_1_video_01",
                "--save",
                str(rrd),
            ]
        )
        == 0
    )
    # The loading screen has none of the class colours; the rendered maps, contours and
    # legends draw them. Turbo-coloured depth pixels show the frame view rendered too.
    png = screenshot_recording(
        rrd, tmp_path / "seq.png", wait_s=15, ready=lambda png: class_colour_share(png) > 0.001
    )
    class_pixels = class_colour_share(png)
    assert class_pixels > 0.001, f"no class colours on screen ({class_pixels:.5f})"
