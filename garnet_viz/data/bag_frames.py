"""A recorded grasp as the database's frames: a bag's depth messages, each paired with its
colour message by header stamp (:mod:`garnet_viz.data.stamp_sync`), the pair nearest each
tick of the database's frame rate (:mod:`garnet_viz.data.frame_ticks`).

Both ``import-bag`` and ``live --bag`` read a bag through :func:`sampled_frames`, so a live
run sees the frames an import writes. Messages are decoded only once chosen.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

from garnet_viz.data.bag_options import BagOptions
from garnet_viz.data.bag_reader import Bag, bag_messages, image_connections
from garnet_viz.data.frame_ticks import nearest_to_ticks
from garnet_viz.data.problems import BagError
from garnet_viz.data.stamp_sync import synchronised

NS = 1_000_000_000


@dataclass
class BagFrame:
    """One chosen frame: its number (from 1), its depth message's header stamp, that
    stamp's seconds after the bag's first depth message, and the two messages."""

    frame: int
    stamp_ns: int
    since_first_s: float
    depth: object
    rgb: object | None
    where: str


@dataclass
class Timeline:
    """What the reading saw of the depth topic: its first and last stamps and count."""

    first_ns: int | None = None
    last_ns: int | None = None
    depth_messages: int = 0

    def span(self) -> str:
        if self.first_ns is None:
            return "the depth topic has no message"
        seconds = (self.last_ns - self.first_ns) / NS
        return f"read {self.depth_messages} depth messages over {seconds:.2f} s"


def _tagged(bag: Bag, options: BagOptions, timeline: Timeline):
    """(0 for depth or 1 for rgb, stamp, message) in the bag's order."""
    connections = image_connections(bag, options.depth_topic, "depth")
    if options.rgb_topic:
        connections += image_connections(bag, options.rgb_topic, "rgb")
    for topic, stamp, message in bag_messages(bag, connections):
        if topic == options.depth_topic:
            if timeline.first_ns is None:
                timeline.first_ns = stamp
            timeline.last_ns = max(stamp, timeline.last_ns or stamp)
            timeline.depth_messages += 1
            yield 0, stamp, message
        else:
            yield 1, stamp, message


def _pairs(bag: Bag, options: BagOptions, timeline: Timeline):
    """(depth stamp, (depth message, rgb message or None)) in arrival order."""
    tagged = _tagged(bag, options, timeline)
    if not options.rgb_topic:
        return ((stamp, (message, None)) for _, stamp, message in tagged)
    pairs = synchronised(tagged, round(options.slop_s * NS))
    return ((depth[0], (depth[1], rgb[1])) for depth, rgb in pairs)


def sampled_frames(
    bag: Bag, options: BagOptions, timeline: Timeline | None = None
) -> Iterator[tuple[int, BagFrame | None]]:
    """``(frame number, BagFrame or None for a gap)`` for frames 1 .. ``options.frames``;
    ``timeline`` (filled as the bag is read) says what the depth topic held."""
    timeline = timeline if timeline is not None else Timeline()
    period = round(NS / options.rate)
    ticks = nearest_to_ticks(
        _pairs(bag, options, timeline),
        lambda: timeline.first_ns + round(options.start_s * NS),
        period,
        options.frames,
    )
    for k, found in ticks:
        if found is None:
            yield k + 1, None
            continue
        stamp, (depth, rgb) = found
        since = (stamp - timeline.first_ns) / NS
        where = f"{bag.name}: {options.depth_topic} at {since:.3f} s"
        yield k + 1, BagFrame(k + 1, stamp, since, depth, rgb, where)


def too_few_frames(bag: Bag, options: BagOptions, missing: list[int], timeline: Timeline):
    """The BagError of a bag that does not fill the frames asked."""
    paired = f" (paired with rgb within {options.slop_s:g} s)" if options.rgb_topic else ""
    first = options.start_s + (missing[0] - 1) / options.rate
    return BagError(
        f"{bag.name}: {options.frames - len(missing)} of the {options.frames} frames asked "
        f"({options.rate:g} Hz from {options.start_s:g} s): no depth message{paired} within "
        f"half a frame of {first:.2f} s, nor of {len(missing) - 1} later tick(s); "
        f"{timeline.span()}"
    )
