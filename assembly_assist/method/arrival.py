"""Inputs put back in the order they were sent, and counted when lost (the ROS shell feeds them).

The two action topics have no common order in DDS: a secondary action published right after a
primary one may be taken first. ``ArrivalOrder`` holds inputs and releases them in the order of
their source timestamps (the publisher's clock). Each topic delivers its messages in the order
they were sent (DDS keeps a publisher's order), so an input sent at S is safe to release once
every topic has delivered one sent at S or later (its watermark); an input still waiting when
the topics fall silent is released ``window`` after it arrived, by ``tick``, called
periodically, which releases nothing while inputs keep coming (they may still be queued in the
middleware, and are taken first). The number held is bounded (``capacity``: when full, the
oldest is released at once). An input that arrives after a later-sent one was released cannot
be put back and is taken at once (counted ``late``). With a window of 0, every input is taken
on arrival.

``SequenceGaps`` counts what the middleware dropped, from the publication sequence numbers of
one topic (consecutive per publisher); see its docstring for what it can and cannot see.
"""
from __future__ import annotations

import heapq
import itertools
from dataclasses import dataclass, field


@dataclass(order=True)
class _Held:
    stamp: int
    number: int
    arrival: int = field(compare=False)
    item: object = field(compare=False)


class ArrivalOrder:
    """Inputs of several topics released in source-timestamp order after a window.

    Parameters
    ----------
    kinds : tuple
        The topics (any hashable names) whose watermarks release inputs.
    window_ns : int
        How long an input is held after it arrived at most, once input stops (0: released on
        arrival).
    capacity : int
        At most this many inputs are held; one more releases the oldest at once.
    """

    def __init__(self, kinds: tuple, window_ns: int, capacity: int):
        if window_ns < 0 or capacity < 1:
            raise ValueError(f'window {window_ns} ns and capacity {capacity}: '
                             'use a window >= 0 and a capacity >= 1')
        self.window_ns = window_ns
        self.capacity = capacity
        self._watermark = dict.fromkeys(kinds, -1)
        self._pushed = False
        self._held: list[_Held] = []
        self._numbers = itertools.count()
        self._released_stamp: int | None = None
        self._released_number = -1
        self.reordered = 0          # inputs released after one that arrived later
        self.late = 0               # inputs that arrived after a later-sent one was released

    def __len__(self) -> int:
        return len(self._held)

    def push(self, item, kind, stamp: int, arrival: int) -> list:
        """Hold ``item`` of topic ``kind`` sent at ``stamp`` (ns); what is due now, in order.

        ``arrival`` (ns) is when it arrived, for ``tick``.
        """
        self._pushed = True
        self._watermark[kind] = max(self._watermark[kind], stamp)
        if self._released_stamp is not None and stamp < self._released_stamp:
            self.late += 1
            return [item]
        heapq.heappush(self._held, _Held(stamp, next(self._numbers), arrival, item))
        due = self._release(min(self._watermark.values()))
        if self.window_ns == 0:
            due += self.flush()
        while len(self._held) > self.capacity:
            due += self._release(self._held[0].stamp)
        return due

    def tick(self, now: int) -> list:
        """The held inputs due at ``now`` (ns, the arrival clock), in send order.

        Called periodically. Nothing is due if an input was pushed since the last tick;
        otherwise the inputs held for a whole window are, and every input sent before them.
        """
        if self._pushed:
            self._pushed = False
            return []
        ready = [held.stamp for held in self._held if held.arrival + self.window_ns <= now]
        return self._release(max(ready)) if ready else []

    def flush(self) -> list:
        """Every held input, in send order (before a reset, or when the node stops)."""
        return self._release(max(held.stamp for held in self._held)) if self._held else []

    def _release(self, stamp: int) -> list:
        released = []
        while self._held and self._held[0].stamp <= stamp:
            released.append(heapq.heappop(self._held))
        for held in released:
            self.reordered += held.number < self._released_number
            self._released_number = max(self._released_number, held.number)
            self._released_stamp = held.stamp
        return [held.item for held in released]


class SequenceGaps:
    """The messages a topic lost, from the publication sequence numbers of what it received.

    A publisher numbers its messages 1, 2, 3, ...; a jump (5 after 2) means the ones between
    were dropped. A number not above the last one is taken as a new publisher (``ros2 topic pub
    --once`` makes one per message), whose count starts anew. What it cannot see: messages lost
    before the first one received from a publisher, and the gaps of two publishers on one topic
    at once (their numbers interleave; the count is then a guess).
    """

    def __init__(self):
        self._last: int | None = None
        self.lost = 0

    def add(self, sequence: int | None) -> int:
        """Count a message numbered ``sequence`` (None: unknown); how many it shows lost."""
        if sequence is None:
            return 0
        gap = sequence - self._last - 1 if self._last is not None and sequence > self._last else 0
        self._last = sequence
        self.lost += gap
        return gap
