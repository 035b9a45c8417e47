"""Pairing by header stamp as message_filters' ApproximateTimeSynchronizer does, and the
message nearest each tick of the database's frame rate."""

from garnet_viz.data.frame_ticks import nearest_to_ticks
from garnet_viz.data.stamp_sync import ApproximateSync, synchronised

MS = 1_000_000


def pairs(messages, slop_ms=10, queue_size=10):
    """(depth stamp, rgb stamp) in ms of ``(topic, stamp ms)`` messages."""
    found = synchronised(((t, s * MS, f"{t}@{s}") for t, s in messages), slop_ms * MS, queue_size)
    return [(d[0] // MS, r[0] // MS) for d, r in found]


def test_a_depth_frame_pairs_with_the_nearest_colour_frame_below_the_slop():
    assert pairs([(0, 0), (1, 3), (1, 5)]) == [(0, 3)]
    assert pairs([(1, 3), (1, 7), (0, 6)]) == [(6, 7)]  # nearest, whichever came first
    assert pairs([(0, 0), (1, 10)]) == []  # exactly the slop does not pair, as ROS's "<"
    assert pairs([(0, 0), (1, 9)]) == [(0, 9)]


def test_a_paired_message_leaves_both_queues():
    # the second depth frame at 4 ms cannot take the colour frame the first one took
    assert pairs([(0, 0), (1, 2), (0, 4), (1, 20)]) == [(0, 2)]


def test_past_the_queue_size_the_oldest_message_is_dropped():
    depth_then_colour = [(0, k) for k in range(0, 110, 10)] + [(1, 0)]
    assert pairs(depth_then_colour) == []  # the depth frame at 0 ms had left the queue
    assert pairs(depth_then_colour, queue_size=11) == [(0, 0)]


def test_a_stamp_that_jumps_back_drops_the_later_ones_queued():
    sync = ApproximateSync(10 * MS)
    sync.add(0, 50 * MS, "late")
    sync.add(0, 20 * MS, "earlier")  # the clock went back: 50 ms is dropped
    assert sync.add(1, 48 * MS, "rgb") is None
    assert sync.add(1, 22 * MS, "rgb2")[0] == (20 * MS, "earlier")


def ticks(stamps_ms, period_ms=100, count=4, first_ms=0):
    found = nearest_to_ticks(
        ((s * MS, s) for s in stamps_ms), lambda: first_ms * MS, period_ms * MS, count
    )
    return [None if item is None else item[1] for _, item in found]


def test_each_tick_takes_the_nearest_message_the_earlier_on_a_tie():
    assert ticks([0, 33, 67, 100, 133, 167, 200, 233, 267, 300]) == [0, 100, 200, 300]
    assert ticks([10, 90, 160, 235, 310]) == [10, 90, 235, 310]
    assert ticks([0, 80, 120], count=2) == [0, 80]  # 80 and 120 are as near 100


def test_no_message_serves_two_ticks_and_a_gap_is_none():
    # 150 is half way between two ticks: it serves the later one only
    assert ticks([0, 150, 300], count=4) == [0, None, 150, 300]
    assert ticks([0, 100], count=4) == [0, 100, None, None]  # the recording ended


def test_ticks_start_where_asked_and_reading_stops_once_they_are_decided():
    read = []

    def stream():
        for s in range(0, 2000, 33):
            read.append(s)
            yield s * MS, s

    found = list(nearest_to_ticks(stream(), lambda: 500 * MS, 100 * MS, 3))
    assert [item[1] for _, item in found] == [495, 594, 693]
    assert read[-1] == 726  # the first message after the last tick, and no further
