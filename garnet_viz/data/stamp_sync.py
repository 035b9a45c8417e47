"""Pairing depth and colour messages by header stamp, as ROS's Python
``message_filters.ApproximateTimeSynchronizer`` does in the authors' capture node
(``queue_size=10, slop=0.01``).

Written here because message_filters is part of ROS and not installable on its own. The
rules are those of ros_comm's ``utilities/message_filters/src/message_filters/__init__.py``
(``ApproximateTimeSynchronizer.add``), in integer nanoseconds: each arriving message is
queued by its stamp (queued stamps later than it are dropped, as the node drops a clock
that jumps back; past ``queue_size`` the oldest is dropped); the other topic's queued
stamps within ``slop`` of it are tried nearest first, and the first whose distance is
below ``slop`` makes a pair, which leaves both queues.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field


@dataclass
class ApproximateSync:
    """Two topics' messages in, pairs out, in arrival order."""

    slop_ns: int
    queue_size: int = 10
    queues: tuple[dict, dict] = field(default_factory=lambda: ({}, {}))

    def add(self, topic: int, stamp_ns: int, item) -> tuple[tuple[int, object], ...] | None:
        """Queue ``item`` of topic 0 or 1; the pair ``((stamp, item0), (stamp, item1))`` it
        completes, or None."""
        mine, other = self.queues[topic], self.queues[1 - topic]
        mine[stamp_ns] = item
        while max(mine) > stamp_ns:
            del mine[max(mine)]
        while len(mine) > self.queue_size:
            del mine[min(mine)]
        # nearest first; equally near ones in the order they were queued, as sorted() keeps
        near = sorted(
            (s for s in other if abs(s - stamp_ns) <= self.slop_ns), key=_distance(stamp_ns)
        )
        if not near or abs(near[0] - stamp_ns) >= self.slop_ns:
            return None
        partner = near[0]
        pair = [(stamp_ns, mine.pop(stamp_ns)), (partner, other.pop(partner))]
        return tuple(pair) if topic == 0 else tuple(reversed(pair))


def _distance(stamp_ns: int):
    return lambda s: abs(s - stamp_ns)


def synchronised(
    messages: Iterable[tuple[int, int, object]], slop_ns: int, queue_size: int = 10
) -> Iterator[tuple[tuple[int, object], tuple[int, object]]]:
    """Pairs ``((stamp0, item0), (stamp1, item1))`` from ``(topic, stamp, item)`` in
    arrival order, topic 0 or 1."""
    sync = ApproximateSync(slop_ns, queue_size)
    for topic, stamp, item in messages:
        pair = sync.add(topic, stamp, item)
        if pair is not None:
            yield pair
