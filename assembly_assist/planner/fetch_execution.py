"""The timing of a fetch in motion: when its part is released and when it is over.

Plain Python, no ROS: the node turns its clock into seconds and its joint states into vectors,
and the status messages come from what these return. Time is whatever clock the caller uses, in
seconds; only differences matter. Which fetch comes next is the scheduler's
(``assembly_assist.anticipation.scheduler``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

RELEASED, DONE, FAILED = 'released', 'done', 'failed'
#: Characters of a user's text echoed into a status or a log line; the rest is elided.
ECHO_CHARS = 64


def shorten(text: str) -> str:
    """Text as put into a status value: itself, or its first ECHO_CHARS characters and a note."""
    if len(text) <= ECHO_CHARS:
        return text
    return f'{text[:ECHO_CHARS]}... ({len(text)} characters)'


def echo(text: str) -> str:
    """Text as quoted in a message or a log line: repr-quoted, at most ECHO_CHARS characters."""
    if len(text) <= ECHO_CHARS:
        return repr(text)
    return f'{text[:ECHO_CHARS]!r}... ({len(text)} characters)'


def near(joints, target, tolerance: float) -> bool:
    """Whether every joint of joints is within tolerance (rad) of target."""
    return bool(np.max(np.abs(np.asarray(joints) - np.asarray(target))) <= tolerance)


def start_joints(last_end, joints, tolerance: float):
    """Where the next fetch starts; None means the planner's home.

    The last fetch's end if the arm is there (or no joint state came), else the latest joint
    state, else home (no fetch done and no joint state). Starting from the planned end rather
    than the measured joints keeps consecutive plans exact when the arm followed the last one.
    """
    if joints is None:
        return last_end
    if last_end is not None and near(joints, last_end, tolerance):
        return last_end
    return joints


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields, not instances
class Outcome:
    """What happened to an executing fetch: RELEASED, DONE or FAILED, why it failed, the end.

    ``end`` is the final point when done (where the next fetch starts), None otherwise.
    """

    state: str
    reason: str = ''
    end: np.ndarray | None = None  # the final point when done; None (unknown) when failed


@dataclass(eq=False)  # holds arrays, changes when released: compare fields, not instances
class ActiveFetch:
    """A fetch being executed, started at time started (s); ``released`` once its part is down.

    Its part is released at ``release`` s after the start (the fingers open at the handover or
    the tray slot: FetchTrajectory.release_time); it is done once its duration has elapsed and
    the arm is at its final point (every joint within tolerance, rad); it fails timeout s after
    the duration if the arm is not there. A trajectory without a release (the way home) is done
    like a fetch and never released.
    """

    part: str
    slot: str
    destination: str
    duration: float
    release: float | None
    final: np.ndarray
    started: float
    tolerance: float
    timeout: float
    released: bool = False

    @classmethod
    def of(cls, trajectory, started: float, tolerance: float, timeout: float) -> ActiveFetch:
        """The active fetch of a planned FetchTrajectory started at time started (s)."""
        return cls(
            trajectory.part,
            trajectory.slot,
            trajectory.destination,
            float(trajectory.duration),
            float(trajectory.release_time),
            np.array(trajectory.positions[-1], dtype=np.float64),
            float(started),
            float(tolerance),
            float(timeout),
        )

    @classmethod
    def homing(cls, trajectory, started: float, tolerance: float, timeout: float) -> ActiveFetch:
        """The way home (a plain Trajectory) as a motion of part '' that releases nothing."""
        return cls(
            '',
            '',
            'home',
            float(trajectory.duration),
            None,
            np.array(trajectory.positions[-1], dtype=np.float64),
            float(started),
            float(tolerance),
            float(timeout),
        )

    def check(self, now: float, joints) -> Outcome | None:
        """What happened by time now (s) given the latest joints; None while nothing new.

        RELEASED once, when the release time has passed; then DONE or FAILED. Without joint
        states (joints None: no arm feedback) the arm counts as arrived.
        """
        elapsed = now - self.started
        if self.release is not None and not self.released and elapsed >= self.release:
            self.released = True
            return Outcome(RELEASED)
        if elapsed < self.duration:
            return None
        if joints is None or near(joints, self.final, self.tolerance):
            return Outcome(DONE, end=self.final)
        if elapsed >= self.duration + self.timeout:
            return Outcome(
                FAILED,
                reason=f'the arm did not reach the final point within {self.timeout:.1f} s '
                'after the trajectory ended',
            )
        return None
