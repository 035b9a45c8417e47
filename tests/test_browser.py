"""The served web viewer renders the views in a real browser (headless Chromium)."""

import pytest

from garnet_viz.cli import main
from garnet_viz.viz.browser import chromium_path, class_colour_share, drawn, screenshot_recording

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
    # A smaller window than a screen's: SwiftShader draws every pixel on the CPU.
    png = screenshot_recording(
        rrd, tmp_path / "seq.png", wait_s=3, size=(1024, 576), ready=drawn, timeout_s=150
    )
    assert drawn(png), f"no class colours on screen ({class_colour_share(png):.5f})"
