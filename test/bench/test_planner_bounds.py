"""The lower bounds `bench planner` compares fetches with (no ROS)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from assembly_assist.bench.planner import jerk_limited_bound, leg_travels, lower_bound
from assembly_assist.planner.fetch_planner import FetchPlanner
from assembly_assist.planner.trajectory import rest_to_rest, sample_segment


@pytest.fixture(scope='module')
def planner():
    return FetchPlanner.from_files(task='shelf_game')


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
    planned = planner.plan('short_column', slot=0)
    fetch = dataclasses.replace(
        planned,
        times=period * np.arange(len(positions)),
        positions=positions,
        waypoints=tuple(
            dataclasses.replace(planned.waypoint(name), index=k)
            for name, k in (('grasp', count - 1), ('release', count))
        ),
    )
    travels = leg_travels(fetch)
    assert travels[0] == pytest.approx([0, 0, 0, 0, 0, 1.2])
    assert np.allclose(travels[1:], 0.0)
    duration = (count - 1) * period
    assert jerk_limited_bound(fetch, limits) == pytest.approx(duration + 2 * period, abs=period)
    assert lower_bound(fetch, limits.velocity) == pytest.approx(
        1.2 / limits.velocity[5] + 2 * period
    )
