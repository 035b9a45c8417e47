"""A recording sampled at the database's frame rate: the message nearest each tick.

The layout's sequences are 60 frames at 10 Hz; a camera publishes at its own rate (30 Hz
is common). Tick ``k`` is at ``first + k / rate``; it takes the message nearest it by
header stamp, within half a period (the one before on a tie). A tick with no message that
near is a gap, yielded as None, so a caller can refuse it (an import) or skip it (a live
run). Read as a stream: each tick is decided as soon as the first message after it arrives,
and reading stops once the last tick is decided.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator

Stamped = tuple[int, object]


def _nearest(before: Stamped | None, after: Stamped | None, tick: int, half: int):
    """The message nearest ``tick``: ``before`` within ``half`` inclusive, ``after``
    within ``half`` exclusive (so that no message serves two ticks), the nearer of the two;
    None when neither is that near."""
    candidates = []
    if before is not None and tick - before[0] <= half:
        candidates.append((tick - before[0], 0, before))
    if after is not None and after[0] - tick < half:
        candidates.append((after[0] - tick, 1, after))
    return min(candidates, key=lambda c: c[:2])[2] if candidates else None


def nearest_to_ticks(
    stamped: Iterable[Stamped],
    first_tick_ns: Callable[[], int],
    period_ns: int,
    count: int,
) -> Iterator[tuple[int, Stamped | None]]:
    """``(k, (stamp, item) or None)`` for ticks ``k = 0 .. count - 1``, from items in
    arrival order; ``first_tick_ns`` is asked once the first item has arrived (the
    recording's first message fixes it). An item whose stamp is not after the previous
    one's is passed over: the ticks need one time line."""
    half = period_ns // 2
    k, first, before, last = 0, None, None, None
    for stamp, item in stamped:
        if last is not None and stamp <= last:
            continue
        last = stamp
        if first is None:
            first = first_tick_ns()
        while k < count and stamp >= first + k * period_ns:
            yield k, _nearest(before, (stamp, item), first + k * period_ns, half)
            k += 1
        if k == count:
            return
        before = (stamp, item)
    while k < count:
        tick = None if first is None else first + k * period_ns
        yield k, None if tick is None else _nearest(before, None, tick, half)
        k += 1
