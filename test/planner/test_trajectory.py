"""Ruckig segments, 100 Hz sampling, concatenation and limit validation."""

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assembly_assist.planner import trajectory as paths
from assembly_assist.planner.trajectory import (
    CAUTIOUS_SHARES,
    Goal,
    JointPath,
    Limits,
    TrajectoryError,
    chain_goals,
    check_limits,
    rest_to_rest,
    sample_segment,
    segment,
    slowed_segment,
    time_path,
    within_joint_limits,
)

PERIOD = 0.01
NAMES = tuple(f'j{i}' for i in range(1, 7))
LIMITS = Limits(
    lower=np.full(6, -10.0),
    upper=np.full(6, 10.0),
    velocity=np.array([0.35] * 3 + [0.45] * 3),
    acceleration=np.array([0.8] * 3 + [1.2] * 3),
    jerk=np.array([4.0] * 3 + [6.0] * 3),
)
joints = st.lists(st.floats(-6.0, 6.0), min_size=6, max_size=6).map(np.array)


def test_sampling_matches_ruckig_at_time():
    rng = np.random.default_rng(0)
    for _ in range(10):
        start, goal = rng.uniform(-3, 3, 6), rng.uniform(-3, 3, 6)
        segment = rest_to_rest(start, goal, LIMITS, PERIOD)
        positions, velocities, accelerations = sample_segment(segment, PERIOD)
        times = PERIOD * np.arange(1, len(positions) + 1)
        reference = np.array([segment.at_time(t) for t in times])
        assert np.allclose(positions, reference[:, 0], atol=1e-9)
        assert np.allclose(velocities, reference[:, 1], atol=1e-9)
        assert np.allclose(accelerations, reference[:, 2], atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(start=joints, goal=joints)
def test_segment_is_rest_to_rest_with_whole_periods(start, goal):
    segment = rest_to_rest(start, goal, LIMITS, PERIOD)
    steps = segment.duration / PERIOD
    assert abs(steps - round(steps)) < 1e-6
    if round(steps):
        positions, velocities, accelerations = sample_segment(segment, PERIOD)
        # ruckig's profiles stretched to whole periods end within round-off of the goal: about
        # 1e-8 rad for moves of 1e-7 rad (hypothesis found one), far below the 0.01 degree kept
        assert np.allclose(positions[-1], goal, atol=1e-7)
        assert np.allclose(velocities[-1], 0.0, atol=1e-9) and np.allclose(
            accelerations[-1], 0.0, atol=1e-9
        )


@settings(max_examples=40, deadline=None)
@given(start=joints, goals=st.lists(joints, min_size=1, max_size=4))
def test_chained_goals_are_uniform_valid_and_reach_every_goal(start, goals):
    trajectory = chain_goals(
        start, [Goal(f'g{i}', g) for i, g in enumerate(goals)], LIMITS, PERIOD, NAMES
    )
    check_limits(trajectory, LIMITS)
    assert np.allclose(np.diff(trajectory.times), PERIOD)
    assert trajectory.times[0] == 0.0 and np.allclose(trajectory.positions[0], start)
    for waypoint, goal in zip(trajectory.waypoints, goals):
        assert np.allclose(trajectory.positions[waypoint.index], goal, atol=1e-9)
        assert waypoint.time == pytest.approx(trajectory.times[waypoint.index])
    assert np.allclose(trajectory.positions[-1], goals[-1], atol=1e-9)


def test_segment_joints_are_not_duplicated_and_dwell_holds():
    start = np.zeros(6)
    goals = [
        Goal('a', np.full(6, 0.5)),
        Goal('b', np.full(6, -0.5), dwell=0.3),
        Goal('c', np.full(6, 0.2)),
    ]
    trajectory = chain_goals(start, goals, LIMITS, PERIOD, NAMES)
    steps = np.abs(np.diff(trajectory.positions, axis=0)).max(axis=1)
    b = trajectory.waypoint('b').index
    held = np.zeros(len(steps), dtype=bool)
    held[b : b + 30] = True
    assert np.all(steps[~held] > 0.0), 'a sample repeats at a segment joint'
    assert np.all(steps[held] == 0.0) and trajectory.waypoint('c').index > b + 30


def test_a_goal_equal_to_the_current_state_adds_no_sample():
    start = np.full(6, 0.3)
    trajectory = chain_goals(
        start, [Goal('same', start.copy()), Goal('away', np.zeros(6))], LIMITS, PERIOD, NAMES
    )
    assert trajectory.waypoint('same').index == 0
    assert len(np.unique(trajectory.times)) == len(trajectory.times)


@pytest.fixture()
def trajectory():
    return chain_goals(
        np.zeros(6), [Goal('a', np.array([1.0, -0.5, 0.3, 2.0, -1.0, 0.2]))], LIMITS, PERIOD, NAMES
    )


def test_time_optimal_segment_touches_a_limit(trajectory):
    velocity = np.abs(trajectory.velocities).max(axis=0) / LIMITS.velocity
    acceleration = np.abs(trajectory.accelerations).max(axis=0) / LIMITS.acceleration
    assert max(velocity.max(), acceleration.max()) == pytest.approx(1.0, abs=1e-6)


@pytest.mark.parametrize(
    'field, change, label',
    [
        ('velocities', lambda a: a * 1.5, 'velocity'),
        ('accelerations', lambda a: a * 1.5, 'acceleration'),
        ('positions', lambda a: a + 9.5, 'position'),
        (
            'accelerations',
            lambda a: a + np.where(np.arange(len(a))[:, None] == len(a) // 2, 0.1, 0.0),
            'jerk',
        ),
        (
            'positions',
            lambda a: np.where(np.arange(len(a))[:, None] == 10, np.nan, a),
            'non-finite position',
        ),
        ('times', lambda t: np.where(np.arange(len(t)) == 5, t[4], t), 'strictly increasing'),
    ],
)
def test_check_limits_catches_each_violation(trajectory, field, change, label):
    check_limits(trajectory, LIMITS)
    broken = dataclasses.replace(trajectory, **{field: change(getattr(trajectory, field))})
    with pytest.raises(TrajectoryError, match=label):
        check_limits(broken, LIMITS)


def test_ruckig_rejects_nan_with_a_trajectory_error():
    with pytest.raises(TrajectoryError, match='ruckig'):
        rest_to_rest(np.full(6, np.nan), np.zeros(6), LIMITS, PERIOD)


def test_a_segment_starting_beyond_its_limits_is_refused():
    moving = 0.9 * LIMITS.velocity  # within the limits: blended out of, no braking
    assert segment(np.zeros(6), np.ones(6), LIMITS, PERIOD, current_velocity=moving).duration > 0
    slower = dataclasses.replace(LIMITS, velocity=0.5 * LIMITS.velocity)
    with pytest.raises(TrajectoryError, match='beyond a limit'):
        segment(np.zeros(6), np.ones(6), slower, PERIOD, current_velocity=moving)


def test_slowed_segment_keeps_the_curve_and_the_end_states():
    start, goal = np.zeros(6), np.array([1.0, -0.8, 0.6, 1.5, -1.2, 0.9])
    moving = np.array([0.1, -0.05, 0.02, 0.1, -0.1, 0.05])
    computed = segment(start, goal, LIMITS, PERIOD, target_velocity=moving)
    plain = sample_segment(computed, PERIOD)
    window = (0.4 * computed.duration, 0.6 * computed.duration)
    positions, velocities, accelerations = slowed_segment(computed, window, 0.5, 1.0, PERIOD)
    assert len(positions) > len(plain[0])
    assert np.allclose(positions[-1], goal, atol=1e-12)
    assert np.allclose(velocities[-1], moving, atol=1e-9)  # still blends into what follows
    assert np.allclose(positions[:5], plain[0][:5], atol=1e-6)  # unchanged before the ramp
    # on the segment's own curve: every sample is the segment at some time of its own
    dense = np.array([computed.at_time(t)[0] for t in np.linspace(0, computed.duration, 4001)])
    gaps = np.linalg.norm(positions[:, None] - dense[None], axis=-1).min(axis=1)
    assert gaps.max() < 2e-3
    # at most half the speed inside the window (lowered a little to whole periods)
    middle = computed.at_time(0.5 * computed.duration)
    k = int(np.argmin(np.linalg.norm(positions - middle[0], axis=1)))
    ratio = velocities[k] @ np.array(middle[1]) / (np.array(middle[1]) @ np.array(middle[1]))
    assert 0.45 < ratio <= 0.5 + 1e-3
    steps = np.diff(positions, axis=0) / PERIOD
    assert np.allclose(steps, (velocities[1:] + velocities[:-1]) / 2.0, atol=1e-3)


def bent_path():
    """A joint curve q(s) over a 0.2 m tool path, bent so that the curvature term counts."""
    s = np.linspace(0.0, 0.2, 11)
    slope, bend = (
        np.array([2.0, -1.5, 1.0, 2.5, -2.0, 1.5]),
        np.array([4.0, 3.0, -5.0, 6.0, 2.0, -4.0]),
    )
    return JointPath.through(s, 0.5 + slope * s[:, None] + bend * s[:, None] ** 2)


def test_time_path_keeps_the_bolder_shares_where_the_samples_keep_the_limits():
    path, pieces = bent_path(), [(0.2, np.inf)]
    timing = time_path(path, pieces, LIMITS, PERIOD)
    cautious = paths._time_path(path, pieces, LIMITS, PERIOD, 0.0, 1.0, 0.0, CAUTIOUS_SHARES)
    assert within_joint_limits(paths.sample_path(path, timing, PERIOD)[1:], LIMITS, PERIOD)
    assert timing.duration < cautious.duration - PERIOD / 2


def test_time_path_falls_back_to_the_cautious_shares_when_the_bolder_break_a_limit(monkeypatch):
    path, pieces = bent_path(), [(0.2, np.inf)]
    reckless = dict(CAUTIOUS_SHARES, acceleration=4.0, jerk_mixed=4.0)
    alone = paths._time_path(path, pieces, LIMITS, PERIOD, 0.0, 1.0, 0.0, reckless)
    assert not within_joint_limits(paths.sample_path(path, alone, PERIOD)[1:], LIMITS, PERIOD)
    monkeypatch.setattr(paths, 'PATH_SHARES', (reckless, CAUTIOUS_SHARES))
    timing = time_path(path, pieces, LIMITS, PERIOD)
    cautious = paths._time_path(path, pieces, LIMITS, PERIOD, 0.0, 1.0, 0.0, CAUTIOUS_SHARES)
    assert timing.duration == cautious.duration


def test_a_path_timer_bounds_without_sampling_and_times_as_time_path(monkeypatch):
    """Its bound is the bolder shares' duration, found without sampling the path; its timing,
    sampled once on first use, is time_path's, the cautious one's when the bolder break a
    limit."""
    path, pieces = bent_path(), [(0.2, np.inf)]
    sampled = []
    original = paths.sample_path
    monkeypatch.setattr(paths, 'sample_path', lambda *a: sampled.append(a) or original(*a))
    reckless = dict(CAUTIOUS_SHARES, acceleration=4.0, jerk_mixed=4.0)
    for shares in (paths.PATH_SHARES, (reckless, CAUTIOUS_SHARES)):
        monkeypatch.setattr(paths, 'PATH_SHARES', shares)
        timer = paths.PathTimer(path, pieces, LIMITS, PERIOD)
        bold = paths._time_path(path, pieces, LIMITS, PERIOD, 0.0, 1.0, 0.0, shares[0])
        assert timer.bound == bold.duration and not sampled
        timing = timer.timing()
        assert timer.timing() is timing and len(sampled) == 1
        assert timing.duration == time_path(path, pieces, LIMITS, PERIOD).duration
        assert timer.bound <= timing.duration
        sampled.clear()
    assert timer.bound < timing.duration  # the reckless shares' timing was not kept


def test_splines_solved_at_once_equal_those_solved_one_by_one_and_shift_whole():
    rng = np.random.default_rng(3)
    s, grid = np.linspace(0.0, 0.2, 11), np.linspace(0.0, 0.2, 57)
    joints = rng.normal(size=(4, 11, 6))
    shift = np.array([0.0, 2 * np.pi, 0.0, 0.0, -2 * np.pi, 0.0])
    for one, batched in zip(joints, JointPath.batch(s, joints)):
        alone = JointPath.through(s, one)
        moved = JointPath.through(s, one + shift)
        for n in range(4):
            assert np.array_equal(batched.spline(grid, n), alone.spline(grid, n))
            np.testing.assert_allclose(
                batched.shifted(shift).spline(grid, n), moved.spline(grid, n), atol=1e-8
            )
        assert np.array_equal(batched.shifted(shift).joints, one + shift)
    assert JointPath.batch(s, joints[:0]) == []
