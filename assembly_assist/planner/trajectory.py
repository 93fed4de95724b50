"""Jerk-limited joint trajectories: one offline ruckig rest-to-rest segment per pair of waypoints.

Segments are time-optimal and time-synchronised across joints, with durations rounded up to
whole sample periods (ruckig's discrete duration), so that the concatenated trajectory has
uniform samples. The community ruckig ignores position limits: `check_limits` checks them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import ruckig

#: Slack on limit checks, relative, for floating-point round-off in ruckig's profiles.
LIMIT_SLACK = 1e-6


class TrajectoryError(ValueError):
    """A segment cannot be computed, or a trajectory breaks a limit."""


@dataclass(frozen=True)
class Limits:
    """Per-joint limits: position (rad), velocity (rad/s), acceleration (rad/s2), jerk (rad/s3)."""

    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    jerk: np.ndarray


@dataclass(frozen=True)
class Goal:
    """A rest state to reach: joints (rad), optional tool pose (4x4), and how long to stay (s)."""

    name: str
    positions: np.ndarray
    pose: np.ndarray | None = None
    dwell: float = 0.0


@dataclass(frozen=True)
class Waypoint:
    """A goal as reached in a trajectory: arrival time (s) and sample index."""

    name: str
    time: float
    index: int
    positions: np.ndarray
    pose: np.ndarray | None


@dataclass(frozen=True)
class Trajectory:
    """Uniformly sampled trajectory: times (N,), positions, velocities, accelerations (N, dof)."""

    joint_names: tuple
    times: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    accelerations: np.ndarray
    waypoints: tuple
    sample_period: float

    @property
    def duration(self) -> float:
        """Time of the last sample (s)."""
        return float(self.times[-1])

    def waypoint(self, name: str) -> Waypoint:
        """The first waypoint called name."""
        for waypoint in self.waypoints:
            if waypoint.name == name:
                return waypoint
        raise KeyError(name)


def rest_to_rest(
    start: np.ndarray, goal: np.ndarray, limits: Limits, period: float
) -> ruckig.Trajectory:
    """Time-optimal synchronised rest-to-rest segment, its duration a multiple of period."""
    dofs = len(start)
    parameters = ruckig.InputParameter(dofs)
    parameters.current_position = list(map(float, start))
    parameters.target_position = list(map(float, goal))
    parameters.max_velocity = list(map(float, limits.velocity))
    parameters.max_acceleration = list(map(float, limits.acceleration))
    parameters.max_jerk = list(map(float, limits.jerk))
    parameters.duration_discretization = ruckig.DurationDiscretization.Discrete
    segment = ruckig.Trajectory(dofs)
    try:
        result = ruckig.Ruckig(dofs, period).calculate(parameters, segment)
    except ruckig.RuckigError as exc:  # invalid input such as NaN
        raise TrajectoryError(f'ruckig rejected the segment: {str(exc).strip()}') from None
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise TrajectoryError(f'ruckig failed on the segment: {result}')
    return segment


def sample_segment(segment: ruckig.Trajectory, period: float) -> tuple:
    """Positions, velocities, accelerations (n, dof) at t = period, 2 period, ..., duration.

    Evaluates ruckig's seven-phase jerk profiles directly (vectorised), as at_time would.
    """
    count = int(round(segment.duration / period))
    times = period * np.arange(1, count + 1)
    columns = [_sample_profile(profile, times) for profile in segment.profiles[0]]
    return tuple(np.stack([column[k] for column in columns], axis=1) for k in range(3))


def _sample_profile(profile, times: np.ndarray) -> tuple:
    """Position, velocity and acceleration of one joint's profile at times (s)."""
    if profile.brake.duration > 0.0 or profile.accel.duration > 0.0:
        raise TrajectoryError(
            'ruckig returned a braking pre-profile: the segment does not start at rest'
        )
    phase_ends = np.cumsum(profile.t)
    phase = np.minimum(np.searchsorted(phase_ends, times, side='right'), len(profile.t) - 1)
    tau = times - (phase_ends[phase] - np.asarray(profile.t)[phase])
    jerk = np.asarray(profile.j)[phase]
    acc0 = np.asarray(profile.a)[phase]
    vel0 = np.asarray(profile.v)[phase]
    pos0 = np.asarray(profile.p)[phase]
    position = pos0 + tau * (vel0 + tau * (acc0 / 2.0 + tau * jerk / 6.0))
    velocity = vel0 + tau * (acc0 + tau * jerk / 2.0)
    acceleration = acc0 + tau * jerk
    return position, velocity, acceleration


def chain_goals(
    start: np.ndarray, goals: list, limits: Limits, period: float, joint_names: tuple
) -> Trajectory:
    """Trajectory from rest at start through each goal in turn, one rest-to-rest segment each.

    The first sample is start at t = 0; segment joints appear once; a dwell holds the goal.
    """
    start = np.asarray(start, dtype=np.float64)
    parts = [(start[None], np.zeros((1, len(start))), np.zeros((1, len(start))))]
    count = 1
    current = start
    waypoints = []
    for goal in goals:
        samples = sample_segment(rest_to_rest(current, goal.positions, limits, period), period)
        if len(samples[0]):
            samples[0][-1] = goal.positions  # remove round-off at the rest point
            parts.append(samples)
            count += len(samples[0])
        waypoints.append(
            Waypoint(
                goal.name, (count - 1) * period, count - 1, np.asarray(goal.positions), goal.pose
            )
        )
        hold = int(round(goal.dwell / period))
        if hold:
            parts.append(
                (
                    np.repeat(goal.positions[None], hold, axis=0),
                    np.zeros((hold, len(start))),
                    np.zeros((hold, len(start))),
                )
            )
            count += hold
        current = np.asarray(goal.positions, dtype=np.float64)
    positions, velocities, accelerations = (
        np.concatenate([p[k] for p in parts]) for k in range(3)
    )
    return Trajectory(
        joint_names=tuple(joint_names),
        times=period * np.arange(count),
        positions=positions,
        velocities=velocities,
        accelerations=accelerations,
        waypoints=tuple(waypoints),
        sample_period=period,
    )


def check_limits(trajectory: Trajectory, limits: Limits) -> None:
    """Raise TrajectoryError unless all samples are finite, within limits, times increasing."""
    arrays = {
        'time': trajectory.times,
        'position': trajectory.positions,
        'velocity': trajectory.velocities,
        'acceleration': trajectory.accelerations,
    }
    for label, values in arrays.items():
        if not np.all(np.isfinite(values)):
            raise TrajectoryError(f'trajectory has a non-finite {label}')
    shape = trajectory.positions.shape
    if (
        len(trajectory.times) < 1
        or shape != (len(trajectory.times), len(trajectory.joint_names))
        or trajectory.velocities.shape != shape
        or trajectory.accelerations.shape != shape
    ):
        raise TrajectoryError('trajectory arrays disagree in shape')
    if np.any(np.diff(trajectory.times) <= 0.0):
        raise TrajectoryError('trajectory times are not strictly increasing')
    jerks = np.diff(trajectory.accelerations, axis=0) / np.diff(trajectory.times)[:, None]
    _check_bound('position', trajectory, trajectory.positions, limits.lower, limits.upper)
    for label, values, bound in (
        ('velocity', trajectory.velocities, limits.velocity),
        ('acceleration', trajectory.accelerations, limits.acceleration),
        ('jerk', jerks, limits.jerk),
    ):
        _check_bound(label, trajectory, values, -bound, bound)


def _check_bound(
    label: str, trajectory: Trajectory, values: np.ndarray, low: np.ndarray, high: np.ndarray
) -> None:
    """Raise TrajectoryError at the first sample and joint outside [low, high] (with slack)."""
    slack = LIMIT_SLACK * np.maximum(np.abs(low), np.abs(high))
    outside = (values < low - slack) | (values > high + slack)
    if outside.any():
        sample, joint = np.argwhere(outside)[0]
        raise TrajectoryError(
            f'{label} limit broken by {trajectory.joint_names[joint]} at '
            f't={trajectory.times[sample]:.2f} s: {values[sample, joint]:.4f} '
            f'outside [{low[joint]:.4f}, {high[joint]:.4f}]'
        )
