"""A recorded bag played as a live stream: the frames ``import-bag`` would write, each
delivered when its header stamp comes round (``speed`` 1: real time; 2: twice as fast; 0:
as fast as they can be read), as arrays, never through a PNG file.

A frame's latency counts from the moment it is due, so it holds the decoding and the
depth format's conversion as well as the network: the time from the camera's message to
its vote, less the transport a robot adds. Gaps (a tick with no paired frame near it)
are skipped and reported at the end.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

from garnet_viz.data.bag_frames import NS, BagFrame, Timeline, sampled_frames
from garnet_viz.data.bag_images import depth_mm
from garnet_viz.data.bag_options import BagOptions
from garnet_viz.data.bag_reader import Bag, image_connections, open_bag
from garnet_viz.data.depth_formats import stored_depth
from garnet_viz.data.live_frames import LiveFrame
from garnet_viz.errors import UsageError


def play_bag(
    paths: Sequence[str | Path],
    options: BagOptions,
    *,
    speed: float = 1.0,
    report: Callable[[str], None] = print,
) -> Iterator[LiveFrame]:
    """The bag's frames as they play. The bag is opened and its topics checked at the
    call (BagError naming it), not at the first frame."""
    if speed < 0:
        raise UsageError(f"--speed {speed:g}: 1 is real time, 0 as fast as possible")
    stack = contextlib.ExitStack()
    bag = stack.enter_context(open_bag(paths))
    try:
        image_connections(bag, options.depth_topic, "depth")
        if options.rgb_topic:
            image_connections(bag, options.rgb_topic, "rgb")
    except BaseException:
        stack.close()
        raise
    return _play(bag, stack, options, speed, report)


def _due(frame: BagFrame, first: tuple[int, float], speed: float) -> float:
    """When a frame is due on the ``time.perf_counter()`` clock: its stamp's distance from
    the first frame's, at ``speed``, after the first frame's delivery."""
    stamp, wall = first
    return wall + (frame.stamp_ns - stamp) / NS / speed


def _play(
    bag: Bag,
    stack: contextlib.ExitStack,
    options: BagOptions,
    speed: float,
    report: Callable[[str], None],
) -> Iterator[LiveFrame]:
    timeline, gaps, first = Timeline(), 0, None
    with stack:
        for _, frame in sampled_frames(bag, options, timeline):
            if frame is None:
                gaps += 1
                continue
            now = time.perf_counter()
            first = first or (frame.stamp_ns, now)
            due = _due(frame, first, speed) if speed > 0 else now
            time.sleep(max(0.0, due - now))
            image = stored_depth(depth_mm(frame.depth, frame.where), options.depth_format)
            yield LiveFrame(frame.where, frame.since_first_s, image=image, due=due)
    if gaps:
        report(
            f"{bag.name}: {gaps} of the {options.frames} frames asked had no depth message "
            f"near their tick and were skipped ({timeline.span()})"
        )
