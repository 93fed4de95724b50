"""Jerk-limited joint trajectories from offline ruckig segments, and timed Cartesian paths.

Free segments (`segment`) are time-optimal and time-synchronised across joints; they may end
moving (ruckig Community honours target_velocity and target_acceleration). Paths (`JointPath`,
`time_path`) are joint curves q(s) from dense IK along a Cartesian curve, s its arc length:
a 1-DOF ruckig profile s(t) per piece times them, and the joints follow by the chain rule
(q' s', q'' s'^2 + q' s''). Every duration is a whole number of sample periods (ruckig's
discrete duration), so concatenated trajectories have uniform samples. The community ruckig
ignores position limits: `check_limits` checks them, and every limit, on the final samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import ruckig
from scipy.interpolate import CubicSpline, PPoly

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
    return segment(start, goal, limits, period)


def segment(
    start: np.ndarray,
    goal: np.ndarray,
    limits: Limits,
    period: float,
    target_velocity=None,
    target_acceleration=None,
    current_velocity=None,
    current_acceleration=None,
) -> ruckig.Trajectory:
    """Time-optimal synchronised segment from start to goal, its duration whole periods.

    target_velocity, target_acceleration: the state at goal; current_velocity,
    current_acceleration: the state at start (None: at rest), so that the segment blends
    into its neighbours without stopping.
    """
    dofs = len(start)
    parameters = ruckig.InputParameter(dofs)
    parameters.current_position = _floats(start)
    parameters.target_position = _floats(goal)
    if current_velocity is not None:
        parameters.current_velocity = _floats(current_velocity)
    if current_acceleration is not None:
        parameters.current_acceleration = _floats(current_acceleration)
    if target_velocity is not None:
        parameters.target_velocity = _floats(target_velocity)
    if target_acceleration is not None:
        parameters.target_acceleration = _floats(target_acceleration)
    parameters.max_velocity = _floats(limits.velocity)
    parameters.max_acceleration = _floats(limits.acceleration)
    parameters.max_jerk = _floats(limits.jerk)
    parameters.duration_discretization = ruckig.DurationDiscretization.Discrete
    return _calculate(parameters, dofs, period)


def _floats(values) -> list:
    """Values as a list of Python floats (what ruckig's parameters take)."""
    return np.asarray(values, dtype=np.float64).tolist()


def _calculate(parameters: ruckig.InputParameter, dofs: int, period: float) -> ruckig.Trajectory:
    """Run ruckig offline on parameters; TrajectoryError unless it succeeds.

    A start beyond a limit (ruckig's braking pre-profile, which the sampling does not follow)
    is a failure too.
    """
    result_segment = ruckig.Trajectory(dofs)
    try:
        result = ruckig.Ruckig(dofs, period).calculate(parameters, result_segment)
    except ruckig.RuckigError as exc:  # invalid input such as NaN
        raise TrajectoryError(f'ruckig rejected the segment: {str(exc).strip()}') from None
    if result not in (ruckig.Result.Working, ruckig.Result.Finished):
        raise TrajectoryError(f'ruckig failed on the segment: {result}')
    if any(p.brake.duration > 0.0 or p.accel.duration > 0.0 for p in result_segment.profiles[0]):
        raise TrajectoryError('ruckig braked first: the segment starts beyond a limit')
    return result_segment


def sample_segment(computed: ruckig.Trajectory, period: float) -> tuple:
    """Positions, velocities, accelerations (n, dof) at t = period, 2 period, ..., duration.

    Evaluates ruckig's seven-phase jerk profiles directly (vectorised), as at_time would.
    """
    count = int(round(computed.duration / period))
    times = period * np.arange(1, count + 1)
    columns = [sample_profile(profile, times) for profile in computed.profiles[0]]
    return tuple(np.stack([column[k] for column in columns], axis=1) for k in range(3))


def sample_profile(profile, times: np.ndarray) -> tuple:
    """Position, velocity and acceleration of one joint's profile at times (s).

    Its seven phases only: `_calculate` refuses a profile with a braking pre-profile.
    """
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


#: Integration steps per sample period of the time warp of `slowed_segment`.
WARP_STEPS = 4


def slowed_segment(
    computed: ruckig.Trajectory, window: tuple, rate: float, ramp: float, period: float
) -> tuple:
    """Samples (positions, velocities, accelerations) of a segment run slower inside a window.

    The segment's own time tau runs at rate dtau/dt = r: 1 outside [window[0] - ramp,
    window[1] + ramp] (clipped to the segment), at most rate on the window, joined by
    smoothstep ramps of length ramp (s of tau). Joints then move along the same curve as the
    segment: q'(tau) r and q''(tau) r^2 + q'(tau) dr/dtau r by the chain rule, so the ends keep
    the segment's states (the blends into its neighbours). The rate on the window is lowered
    below rate, by bisection, until the duration is a whole number of periods; samples at t =
    period, ..., duration, the last exactly at the segment's end. The result keeps no limit by
    construction: the caller checks it (the extra term q' dr/dtau r grows as the ramp shortens).
    """
    end = float(computed.duration)
    first, last = max(0.0, window[0] - ramp), min(end, window[1] + ramp)
    tau = np.linspace(0.0, end, max(2, int(math.ceil(WARP_STEPS * end / period)) + 1))

    into = np.clip((tau - first) / max(window[0] - first, 1e-9), 0.0, 1.0)
    out = np.clip((last - tau) / max(last - window[1], 1e-9), 0.0, 1.0)
    (rising, rise), (falling, fall) = smoothstep(into), smoothstep(out)
    share = np.minimum(rising, falling)  # r = 1 - (1 - low) share
    slope = np.where(
        tau < window[0], rise / max(window[0] - first, 1e-9), -fall / max(last - window[1], 1e-9)
    )
    slope = np.where((tau >= window[0]) & (tau <= window[1]), 0.0, slope)  # d share / d tau
    steps = np.diff(tau) / 2.0  # trapezoids of dt = dtau / r
    weights = np.concatenate([steps, [0.0]]) + np.concatenate([[0.0], steps])

    def elapsed(low: float) -> np.ndarray:
        inverse = 1.0 / (1.0 - (1.0 - low) * share)
        return np.concatenate([[0.0], np.cumsum(steps * (inverse[1:] + inverse[:-1]))])

    def duration(low: float) -> float:  # elapsed(low)[-1], in one product
        return float(weights @ (1.0 / (1.0 - (1.0 - low) * share)))

    count = int(math.ceil(duration(rate) / period - 1e-9))
    low, high = 0.05 * rate, rate
    if duration(low) < count * period:
        raise TrajectoryError('the slowed segment cannot reach a whole number of periods')
    for _ in range(40):
        middle = (low + high) / 2.0
        low, high = (middle, high) if duration(middle) >= count * period else (low, middle)
    clock = elapsed(low)
    at = np.interp(period * np.arange(1, count + 1), clock, tau)
    at[-1] = end
    r = 1.0 - (1.0 - low) * np.interp(at, tau, share)
    dr = -(1.0 - low) * np.interp(at, tau, slope)
    columns = [sample_profile(profile, at) for profile in computed.profiles[0]]
    q, v, a = (np.stack([column[k] for column in columns], axis=1) for k in range(3))
    return q, v * r[:, None], a * (r**2)[:, None] + v * (dr * r)[:, None]


def smoothstep(x: np.ndarray) -> tuple:
    """Quintic 0..1 ramp with zero first and second derivatives at both ends, and its slope."""
    x = np.clip(x, 0.0, 1.0)
    return x**3 * (10.0 - 15.0 * x + 6.0 * x**2), 30.0 * x**2 * (1.0 - x) ** 2


#: Times the meeting speeds of a path's pieces are lowered when ruckig finds no profile.
BOUNDARY_RETRIES = 4
#: Shares of each joint's acceleration and jerk limit given to the chain-rule terms of a path:
#: the curvature term q2 s1^2 and the tangential q1 s2 share the acceleration; q3 s1^3,
#: 3 q2 s1 s2 and q1 s3 share the jerk (qn: n-th derivative of q(s), sn: of s(t)). The
#: maxima of a piece rarely coincide, so the shares add up to more than one and the sampled
#: result is checked. `time_path` tries the sets in order and keeps the first whose samples
#: keep every limit; the last (cautious) one it keeps regardless, and the caller slows it
#: down when it breaks a limit (FetchPlanner does). A bolder set only gives the tangential
#: terms more (acceleration, jerk_mixed), so every set has the same speed limit and can meet
#: blend speeds set by the cautious one. The bolder set kept the limits on 98 % of the bundled
#: cells' lines and made their fetches 0.2-0.45 s faster; giving the tangential term the whole
#: acceleration, half of the lines broke a limit.
CAUTIOUS_SHARES = {'curvature': 0.7, 'acceleration': 0.7, 'jerk_third': 0.6, 'jerk_mixed': 0.6}
PATH_SHARES = (dict(CAUTIOUS_SHARES, acceleration=0.85, jerk_mixed=0.8), CAUTIOUS_SHARES)


@dataclass(frozen=True)
class JointPath:
    """Joint curve q(s) through dense IK knots (K, 6) at arc lengths s (K,) of the tool path."""

    s: np.ndarray
    joints: np.ndarray
    spline: PPoly

    @classmethod
    def through(cls, s: np.ndarray, joints: np.ndarray) -> JointPath:
        """Cubic spline (twice continuously differentiable) through the knots."""
        return cls(s=s, joints=joints, spline=CubicSpline(s, joints, axis=0))

    @classmethod
    def batch(cls, s: np.ndarray, joints: np.ndarray) -> list:
        """`through` for each of joints (C, K, 6) at the same s, the splines solved at once."""
        if not len(joints):
            return []
        together = CubicSpline(s, np.moveaxis(joints, 0, 1), axis=0)  # (K, C, 6)
        return [
            cls(
                s=s,
                joints=joints[i],
                spline=PPoly.construct_fast(np.ascontiguousarray(together.c[:, :, i]), together.x),
            )
            for i in range(len(joints))
        ]

    def shifted(self, shift: np.ndarray) -> JointPath:
        """The same path with every joint moved by shift (6,) (whole turns, say)."""
        coefficients = self.spline.c.copy()
        coefficients[-1] += shift
        return JointPath(
            s=self.s,
            joints=self.joints + shift,
            spline=PPoly.construct_fast(coefficients, self.spline.x),
        )

    @property
    def length(self) -> float:
        """Arc length of the tool path (m)."""
        return float(self.s[-1])

    @cached_property
    def start_derivatives(self) -> tuple:
        """dq/ds and d2q/ds2 (6,) at the start: a segment arriving there needs them (cached)."""
        return self.spline(0.0, 1), self.spline(0.0, 2)


@dataclass(frozen=True)
class PathTiming:
    """Ruckig 1-DOF profiles s(t), one per piece of a path, and their total duration (s)."""

    profiles: tuple
    duration: float


def piece_limits(
    path: JointPath,
    s0: float,
    s1: float,
    limits: Limits,
    cap: float,
    shares: dict = CAUTIOUS_SHARES,
) -> tuple:
    """Speed (m/s), acceleration and jerk along [s0, s1] keeping every joint within limits.

    From the largest |q'|, |q''|, |q'''| over the piece (on a grid twice as dense as the
    knots) and the shares (a set of PATH_SHARES) of each limit; the speed is also at most
    cap (m/s, a Cartesian limit such as the person's zone).
    """
    knots = int(np.searchsorted(path.s, s1) - np.searchsorted(path.s, s0))
    grid = np.linspace(s0, s1, max(8, 2 * knots))
    d1, d2, d3 = (np.abs(path.spline(grid, n)).max(axis=0) + 1e-12 for n in (1, 2, 3))
    speed = min(
        cap,
        float(np.min(limits.velocity / d1)),
        float(np.min(np.sqrt(shares['curvature'] * limits.acceleration / d2))),
        float(np.min(np.cbrt(shares['jerk_third'] * limits.jerk / d3))),
    )
    acceleration = min(
        float(np.min(shares['acceleration'] * limits.acceleration / d1)),
        float(np.min(shares['jerk_mixed'] * limits.jerk / (3.0 * d2 * speed))),
    )
    jerk = float(np.min(shares['jerk_mixed'] * limits.jerk / d1))
    return speed, acceleration, jerk


def time_path(
    path: JointPath,
    pieces: list,
    limits: Limits,
    period: float,
    start_speed: float = 0.0,
    slow: float = 1.0,
    end_speed: float = 0.0,
) -> PathTiming:
    """Time-optimal s(t) along a path from start_speed to end_speed (m/s), a profile per piece.

    pieces: (end arc length, speed cap) in order, the last ending at the path's end. Each
    piece runs within its piece_limits (times slow, slow squared and cubed), never backwards;
    s'' is zero where pieces meet. At a boundary the speed is the smaller of the two pieces'
    speeds, lowered so that each piece can reach the next boundary's speed (a forward and a
    backward pass at the piece's acceleration over its length). The limits come from the
    first set of PATH_SHARES whose sampled path keeps every joint limit, else the last set.
    """
    return PathTimer(path, pieces, limits, period, start_speed, slow, end_speed).timing()


class PathTimer:
    """time_path of one path, its check of the samples deferred until the timing is wanted.

    bound: the duration with the first set of PATH_SHARES that times the path at all, a lower
    bound of time_path's (a bolder set only raises the acceleration and jerk of the pieces)
    that costs no sampling; timing(): time_path's timing, found on first use. Raises
    TrajectoryError, as time_path, when no set times the path.
    """

    def __init__(
        self,
        path: JointPath,
        pieces: list,
        limits: Limits,
        period: float,
        start_speed: float = 0.0,
        slow: float = 1.0,
        end_speed: float = 0.0,
    ):
        """The first timing by PATH_SHARES (the last set's raises TrajectoryError)."""
        self._arguments = (path, pieces, limits, period, start_speed, slow, end_speed)
        self._first = self._timed_from(0)
        self.bound = self._first[1].duration
        self._timing = None

    def timing(self) -> PathTiming:
        """time_path's timing (TrajectoryError if the last set cannot time the path).

        The first set's whose samples keep every joint limit, else the last set's.
        """
        if self._timing is None:
            path, _, limits, period = self._arguments[:4]
            index, timing = self._first
            while index < len(PATH_SHARES) - 1 and not within_joint_limits(
                sample_path(path, timing, period)[1:], limits, period
            ):
                index, timing = self._timed_from(index + 1)
            self._timing = timing
        return self._timing

    def _timed_from(self, start: int) -> tuple:
        """(index, PathTiming) of the first set of PATH_SHARES from start that times the path."""
        for index in range(start, len(PATH_SHARES) - 1):
            try:
                return index, _time_path(*self._arguments, PATH_SHARES[index])
            except TrajectoryError:
                continue
        return len(PATH_SHARES) - 1, _time_path(*self._arguments, PATH_SHARES[-1])


def _time_path(
    path: JointPath,
    pieces: list,
    limits: Limits,
    period: float,
    start_speed: float,
    slow: float,
    end_speed: float,
    shares: dict,
) -> PathTiming:
    """time_path within the piece_limits of one set of shares."""
    bounds = [0.0] + [float(end) for end, _ in pieces]
    caps = [
        piece_limits(path, a, b, limits, cap, shares)
        for a, b, (_, cap) in zip(bounds[:-1], bounds[1:], pieces)
    ]
    caps = [(v * slow, a * slow**2, j * slow**3) for v, a, j in caps]
    if start_speed > caps[0][0] * (1 + 1e-9) or end_speed > caps[-1][0] * (1 + 1e-9):
        raise TrajectoryError('a blend speed exceeds the speed limit of the path')
    speeds = [start_speed] + [min(x[0], y[0]) for x, y in zip(caps[:-1], caps[1:])]
    speeds.append(end_speed)
    lengths = np.diff(bounds)
    for i in range(1, len(speeds)):
        reach = reachable_speed(speeds[i - 1], lengths[i - 1], *caps[i - 1][1:])
        speeds[i] = min(speeds[i], reach)
    for i in range(len(speeds) - 2, -1, -1):
        speeds[i] = min(speeds[i], reachable_speed(speeds[i + 1], lengths[i], *caps[i][1:]))
    if speeds[0] < start_speed * (1 - 1e-9) or speeds[-1] < end_speed * (1 - 1e-9):
        raise TrajectoryError('the path is too short for its blend speeds')
    for _ in range(BOUNDARY_RETRIES):
        try:
            profiles = [
                _path_profile(bounds[i], bounds[i + 1], speeds[i], speeds[i + 1], cap, period)
                for i, cap in enumerate(caps)
            ]
            break
        except TrajectoryError:
            # ruckig finds no profile with a whole number of periods: meet slower inside
            speeds = [speeds[0]] + [0.7 * v for v in speeds[1:-1]] + [speeds[-1]]
    else:
        raise TrajectoryError('ruckig finds no profile along the path')
    return PathTiming(tuple(profiles), float(sum(p.duration for p in profiles)))


def _path_profile(
    s0: float, s1: float, v0: float, v1: float, cap: tuple, period: float
) -> ruckig.Trajectory:
    """1-DOF ruckig profile of s from (s0, v0) to (s1, v1), never backwards, within cap."""
    speed, acceleration, jerk = cap
    parameters = ruckig.InputParameter(1)
    parameters.current_position = [s0]
    parameters.current_velocity = [min(v0, speed)]
    parameters.target_position = [s1]
    parameters.target_velocity = [min(v1, speed)]
    parameters.max_velocity = [speed * (1.0 + 1e-6)]  # ruckig fails starting exactly at it
    parameters.min_velocity = [0.0]
    parameters.max_acceleration = [acceleration]
    parameters.max_jerk = [jerk]
    parameters.duration_discretization = ruckig.DurationDiscretization.Discrete
    return _calculate(parameters, 1, period)


def reachable_speed(speed: float, length: float, acceleration: float, jerk: float) -> float:
    """Highest speed reachable from speed (or lowest, down to 0, mirrored) over length.

    Speed changes by dv in the time T = dv/a + a/j (or 2 sqrt(dv/j) when the acceleration
    limit is not reached) of a jerk-limited ramp, covering (v0 + v1)/2 T; solved by bisection,
    then lowered by 2 % against ruckig's own round-off.
    """

    def distance(change: float) -> float:
        if change >= acceleration**2 / jerk:
            ramp = change / acceleration + acceleration / jerk
        else:
            ramp = 2.0 * math.sqrt(change / jerk)
        return (2.0 * speed + change) / 2.0 * ramp

    low, high = 0.0, 1.0
    while distance(high) < length:
        high *= 2.0
    for _ in range(40):
        middle = (low + high) / 2.0
        low, high = (middle, high) if distance(middle) <= length else (low, middle)
    return speed + 0.98 * low


def sample_path(path: JointPath, timing: PathTiming, period: float) -> tuple:
    """Arc lengths (n,) and joint positions, velocities, accelerations (n, 6) at t = period..end.

    By the chain rule: q(s), q'(s) s', q''(s) s'^2 + q'(s) s''.
    """
    parts = [sample_segment(profile, period) for profile in timing.profiles]
    s, speed, acceleration = (np.concatenate([p[k][:, 0] for p in parts]) for k in range(3))
    if np.any(speed < -1e-9) or np.any(np.diff(s) < -1e-9):
        raise TrajectoryError('a path profile moves backwards')
    s = np.clip(s, 0.0, path.length)
    s[-1] = path.length  # remove round-off at the rest point
    d1, d2 = path.spline(s, 1), path.spline(s, 2)
    return (
        s,
        path.spline(s),
        d1 * speed[:, None],
        d2 * speed[:, None] ** 2 + d1 * acceleration[:, None],
    )


def within_joint_limits(samples: tuple, limits: Limits, period: float) -> bool:
    """Whether samples (positions, velocities, accelerations) keep the limits.

    Velocity, acceleration, and jerk from consecutive accelerations.
    """
    _, velocities, accelerations = samples
    jerk = np.diff(accelerations, axis=0) / period
    return bool(
        np.all(np.abs(velocities) <= limits.velocity)
        and np.all(np.abs(accelerations) <= limits.acceleration)
        and np.all(np.abs(jerk) <= limits.jerk)
    )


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
