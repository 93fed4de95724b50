"""The fetch queue and its timing: which part the arm fetches next, and when a fetch is over.

Plain Python, no ROS: the node turns its clock into seconds and its joint states into vectors,
and the status messages come from what these return. Time is whatever clock the caller uses, in
seconds; only differences matter.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PREDICTED, REQUESTED = 'prediction', 'request'
DONE, FAILED = 'done', 'failed'


def queue_fetches(queue: list, parts: list, source: str, supersede: bool) -> tuple:
    """The fetch queue after parts arrive from source (PREDICTED or REQUESTED); what it dropped.

    Entries are (part, source). With supersede, a predicted step replaces the predicted fetches
    still waiting: each prediction is of the person's next step only, so the older ones are stale
    by the time the arm is free. Requested fetches are never dropped.
    """
    replaces = supersede and source == PREDICTED
    dropped = [part for part, origin in queue if replaces and origin == PREDICTED]
    kept = [(part, origin) for part, origin in queue if not (replaces and origin == PREDICTED)]
    return kept + [(part, source) for part in parts], dropped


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
    """How an executing fetch ended: DONE or FAILED, why it failed, where the arm is to be."""

    state: str
    reason: str = ''
    end: np.ndarray | None = None  # the final point when done; None (unknown) when failed


@dataclass(frozen=True, eq=False)  # holds arrays: compare fields, not instances
class ActiveFetch:
    """A fetch being executed, started at time started (s).

    It is done once its duration has elapsed and the arm is at its final point (every joint
    within tolerance, rad); it fails timeout s after the duration if the arm is not there.
    """

    part: str
    slot: str
    duration: float
    final: np.ndarray
    started: float
    tolerance: float
    timeout: float

    @classmethod
    def of(cls, trajectory, started: float, tolerance: float, timeout: float) -> ActiveFetch:
        """The active fetch of a planned FetchTrajectory started at time started (s)."""
        return cls(
            trajectory.part,
            trajectory.slot,
            float(trajectory.duration),
            np.array(trajectory.positions[-1], dtype=np.float64),
            float(started),
            float(tolerance),
            float(timeout),
        )

    def check(self, now: float, joints) -> Outcome | None:
        """The outcome at time now (s) given the latest joints; None while still executing.

        Without joint states (joints None: no arm feedback) the arm counts as arrived.
        """
        elapsed = now - self.started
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
