"""The lower bounds `bench planner` compares fetches with (no ROS)."""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest

from assembly_assist.bench.planner import (
    jerk_limited_bound,
    leg_travels,
    lower_bound,
    print_breakdown,
    print_fetches,
    print_handover_chained,
)
from assembly_assist.planner.errors import PlanningError
from assembly_assist.planner.fetch_planner import FetchPlanner
from assembly_assist.planner.trajectory import rest_to_rest, sample_segment


@pytest.fixture(scope='module')
def planner():
    return FetchPlanner.from_files(task='shelf_game')


@pytest.fixture(scope='module')
def refusing(planner):
    """The shelf game's planner with a check refusing every fetch to tray_3."""

    def no_tray_3(trajectory):
        if trajectory.destination == 'tray_3':
            raise PlanningError('carried part comes within 9.8 mm of person (test)')

    return FetchPlanner(planner.workcell, planner.arm, 'shelf_game', checks=[no_tray_3])


def with_positions(planner, positions, grasp, release):
    """A planned fetch's trajectory with other positions and its rests at grasp and release."""
    planned = planner.plan('short_column', slot=0)
    return dataclasses.replace(
        planned,
        times=planner.workcell.sample_period * np.arange(len(positions)),
        positions=positions,
        waypoints=tuple(
            dataclasses.replace(planned.waypoint(name), index=k)
            for name, k in (('grasp', grasp), ('release', release))
        ),
    )


def test_every_fetch_takes_at_least_its_floor_and_the_floor_at_least_the_bound(planner):
    start = None
    for destination in ('handover', 'tray_1'):
        fetch = planner.plan('short_column', start, slot=0, destination=destination)
        bound = lower_bound(fetch, planner.limits.velocity)
        floor = jerk_limited_bound(fetch, planner.limits)
        assert bound < floor <= fetch.duration + 1e-9
        start = fetch.positions[-1]


def test_the_floor_of_a_time_optimal_single_joint_move_is_its_duration(planner):
    """One joint from rest to rest at its limits: the floor is exact, the bound is not."""
    limits = planner.limits
    start = planner.workcell.home
    goal = start + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.2])
    period = planner.workcell.sample_period
    moved = sample_segment(rest_to_rest(start, goal, limits, period), period)[0]
    positions = np.vstack([start[None], moved])
    count = len(positions)
    # three legs: the move, then rests at the 'grasp' and the 'release' (the last two samples)
    positions = np.vstack([positions, positions[-1:], positions[-1:]])
    fetch = with_positions(planner, positions, count - 1, count)
    travels = leg_travels(fetch)
    assert travels[0] == pytest.approx([0, 0, 0, 0, 0, 1.2])
    assert np.allclose(travels[1:], 0.0)
    duration = (count - 1) * period
    assert jerk_limited_bound(fetch, limits) == pytest.approx(duration + 2 * period, abs=period)
    assert lower_bound(fetch, limits.velocity) == pytest.approx(
        1.2 / limits.velocity[5] + 2 * period
    )


def test_the_fetch_tables_report_a_refused_fetch_and_go_on(refusing, capsys):
    """A check refusing every fetch to tray_3: a row with the reason, the other rows as usual."""
    print_fetches(refusing)
    print_breakdown(refusing)
    lines = capsys.readouterr().out.splitlines()
    refused = [line for line in lines if 'refused: ' in line]
    slots = sum(len(spec.slots) for spec in refusing.parts.values())
    assert len(refused) == slots + len(refusing.parts)  # each slot's tray_3, each part's
    assert all('tray_3' in line and '9.8 mm of person (test)' in line for line in refused)
    assert f'all {4 * slots} fetches ({slots} refused)' in '\n'.join(lines)
    assert sum(' tray_2 ' in line and 'chained' in line for line in lines) == slots


def test_a_joint_that_turns_back_is_bounded_by_its_speed_and_acceleration_only(planner):
    """Out and back within a leg: the floor counts the distance both ways at v and a, which no
    motion within those limits beats, and stays below the jerk-limited moves that made it."""
    limits = planner.limits
    start = planner.workcell.home
    period = planner.workcell.sample_period
    away = start + np.array([0.0, 0.0, 0.0, 0.0, 0.0, 0.6])
    out = sample_segment(rest_to_rest(start, away, limits, period), period)[0]
    back = sample_segment(rest_to_rest(away, start, limits, period), period)[0]
    positions = np.vstack([start[None], out, back, back[-1:], back[-1:]])
    count = len(positions)
    fetch = with_positions(planner, positions, count - 2, count - 1)
    v, a = limits.velocity[5], limits.acceleration[5]
    assert v * v / a < 1.2  # it reaches full speed over the 1.2 rad
    floor = jerk_limited_bound(fetch, limits)
    assert floor == pytest.approx(1.2 / v + v / a + 2 * period)
    assert floor < (len(out) + len(back)) * period


def test_the_handover_after_another_fetch_counts_every_slot_and_its_refusals(refusing, capsys):
    """From each tray slot's retreat and the handover's: a refused fetch before counts once."""
    print_handover_chained(refusing)
    [line] = capsys.readouterr().out.splitlines()
    slots = sum(len(spec.slots) for spec in refusing.parts.values())
    under, planned = map(int, re.search(r'(\d+) of (\d+) under', line).groups())
    assert planned == 3 * slots and line.endswith(f'({slots} refused)')
    assert 0 < under <= planned
