"""The arm's fetch times: constant, or from a planner (a fake with the planner's signature)."""
from types import SimpleNamespace

import numpy as np
import pytest

from assembly_assist.anticipation.fetch_times import (
    HOME,
    ConstantFetchTimes,
    FetchRefused,
    FetchTime,
    FetchTimeError,
    PlannerFetchTimes,
)
from assembly_assist.anticipation.scheduler import HANDOVER
from assembly_assist.planner.errors import PlanningError


class FakePlanner:
    """``plan(part, start, slot, destination)`` as the fetch planner has it; records the calls.

    The duration depends on where the arm starts, the slot and the destination; the end joints
    name the destination, so the next plan's start tells where the arm was.
    """

    END = {HANDOVER: 1.0, 'tray_1': 2.0, 'tray_2': 3.0}

    def __init__(self):
        self.task = 'toy'
        self.parts = {'a': SimpleNamespace(slots=(0, 1)), 'b': SimpleNamespace(slots=(0,))}
        self.workcell = SimpleNamespace(home=np.zeros(6), tray=(SimpleNamespace(name='tray_1'),
                                                                 SimpleNamespace(name='tray_2')))
        self.calls = []

    def plan(self, part, start=None, slot=None, destination=HANDOVER, staged=None):
        self.calls.append((part, None if start is None else float(start[0]), slot, destination))
        self.staged = staged
        begin = 0.0 if start is None else float(start[0])
        end = np.full(6, self.END[destination])
        duration = 10.0 + begin + slot + self.END[destination]
        return SimpleNamespace(duration=duration, release_time=duration - 2.0,
                               positions=np.array([np.zeros(6), end]))


def test_planner_times_start_where_the_last_fetch_put_its_part_and_are_cached():
    planner = FakePlanner()
    times = PlannerFetchTimes(planner, ('a', 'b'))
    assert times.tray == ('tray_1', 'tray_2')
    assert times.storage_slots('a') == 2 and times.storage_slots('b') == 1
    assert times.fetch(HOME, 'a', 1, 'tray_2') == FetchTime(14.0, 12.0)
    assert planner.calls == [('a', 0.0, 1, 'tray_2')]
    # from the tray slot: the place's joints come from a fetch of the first part type there
    assert times.fetch('tray_2', 'b', 0, HANDOVER) == FetchTime(14.0, 12.0)
    assert planner.calls[1:] == [('a', None, 0, 'tray_2'), ('b', 3.0, 0, HANDOVER)]
    for _ in range(3):
        times.fetch('tray_2', 'b', 0, HANDOVER)
        times.fetch(HOME, 'a', 1, 'tray_2')
    assert len(planner.calls) == 3 and times.planned == 2


def test_planner_times_reject_parts_and_places_the_workcell_lacks():
    with pytest.raises(FetchTimeError, match=r"no storage for parts \['c'\]"):
        PlannerFetchTimes(FakePlanner(), ('a', 'c'))
    with pytest.raises(FetchTimeError, match="unknown place 'floor'"):
        PlannerFetchTimes(FakePlanner(), ('a',)).fetch('floor', 'a', 0, HANDOVER)


def test_constant_times():
    times = ConstantFetchTimes(4.0, tray_slots=2)
    assert times.tray == ('tray_1', 'tray_2')
    assert times.fetch(HOME, 'x', 0, HANDOVER) == FetchTime(4.0, 4.0)
    assert times.storage_slots('x') == 1
    assert ConstantFetchTimes(0.0, 0).tray == ()
    for bad in (-1.0, float('nan'), float('inf')):
        with pytest.raises(FetchTimeError, match='finite number >= 0'):
            ConstantFetchTimes(bad)
    with pytest.raises(FetchTimeError, match='tray slots'):
        ConstantFetchTimes(1.0, -1)


def test_planner_times_are_planned_with_the_staged_parts_and_cached_per_tray():
    planner = FakePlanner()
    times = PlannerFetchTimes(planner, ('a', 'b'))
    first = times.fetch('home', 'a', 0, 'tray_2', (('tray_1', 'b'),))
    assert planner.staged == {'tray_1': 'b'}
    assert times.fetch('home', 'a', 0, 'tray_2', (('tray_1', 'b'),)) == first
    assert len(planner.calls) == 1
    assert times.fetch('home', 'a', 0, 'tray_2', {'tray_1': 'b'}) == first  # a dict alike
    times.fetch('home', 'a', 0, 'tray_2', {'tray_1': 'a'})  # another part there: planned
    assert planner.staged == {'tray_1': 'a'} and len(planner.calls) == 2
    times.fetch('home', 'a', 0, 'tray_2')
    assert planner.staged == {}
    assert len(planner.calls) == 3


def test_a_fetch_the_planner_refuses_is_refused_and_remembered():
    class Refusing(FakePlanner):
        def plan(self, part, start=None, slot=None, destination=HANDOVER, staged=None):
            if part == 'b' and destination == HANDOVER:
                self.calls.append(part)
                raise PlanningError('collision: carried b touches table')
            return super().plan(part, start, slot, destination, staged)

    planner = Refusing()
    times = PlannerFetchTimes(planner, ('a', 'b'))
    for _ in range(2):
        with pytest.raises(FetchRefused, match='carried b touches table'):
            times.fetch('home', 'b', 0, HANDOVER)
    assert planner.calls == ['b']  # planned once
    assert times.fetch('home', 'a', 0, HANDOVER).duration == 11.0
