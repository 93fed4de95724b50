"""Kinematics of the Kinova Gen2 j2n6s300: URDF chain, FK, batched IK, whole-turn shifts, limits.

Everything is float64. pytorch-kinematics (and torch) is imported lazily, on the first call
that needs the chain, so that modules which only read configuration start quickly.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

JOINT_NAMES = tuple(f'j2n6s300_joint_{i}' for i in range(1, 7))
FINGER_NAMES = tuple(f'j2n6s300_joint_finger_{i}' for i in range(1, 4))  # kinova-ros names
TOOL_LINK = 'j2n6s300_end_effector'
TWO_PI = 2.0 * math.pi


class KinematicsError(ValueError):
    """The robot model cannot be loaded or used as asked."""


class IKError(KinematicsError):
    """No valid inverse-kinematics solution for a pose."""


@dataclass(frozen=True)
class Arm:
    """A float64 serial chain from the base to the tool, with its joint position limits (rad)."""

    chain: object
    joint_names: tuple
    lower: np.ndarray
    upper: np.ndarray


@dataclass(frozen=True)
class IKSettings:
    """Tolerances and effort of one IK solve; angles in radians."""

    position_tolerance: float
    rotation_tolerance: float
    iterations: int
    singularity_margin: float


@functools.lru_cache(maxsize=4)
def load_arm(urdf: str) -> Arm:
    """Load the j2n6s300 chain ending at the tool link from a URDF file (cached by path)."""
    path = Path(urdf)
    try:
        text = path.read_bytes()
    except OSError as exc:
        raise KinematicsError(f'cannot read URDF {path}: {exc.strerror}') from None
    import pytorch_kinematics as pk
    import torch

    # The tensors here are tiny (a few hundred 6-vectors): a second intra-op thread only adds
    # hand-over cost (cold planning measured 158 ms with 2 threads, 81 ms with 1).
    torch.set_num_threads(1)
    try:
        chain = pk.build_serial_chain_from_urdf(text, TOOL_LINK).to(dtype=torch.float64)
    except Exception as exc:  # the URDF parser raises many types on bad input
        raise KinematicsError(f'cannot build a chain to {TOOL_LINK} from {path}: {exc}') from None
    names = tuple(chain.get_joint_parameter_names(exclude_fixed=True))
    if names != JOINT_NAMES:
        raise KinematicsError(f'{path}: expected joints {list(JOINT_NAMES)}, found {list(names)}')
    lower, upper = (np.array(v, dtype=np.float64) for v in chain.get_joint_limits())
    if not np.all(upper > lower):
        raise KinematicsError(
            f'{path}: every joint needs a limit with upper > lower '
            '(declare continuous joints revolute with wide limits)'
        )
    lower.flags.writeable = False
    upper.flags.writeable = False
    return Arm(chain=chain, joint_names=names, lower=lower, upper=upper)


def forward(arm: Arm, q) -> np.ndarray:
    """Tool poses (..., 4, 4) in the base frame for joint vectors q (..., 6)."""
    import torch

    q = np.asarray(q, dtype=np.float64)
    flat = torch.from_numpy(np.ascontiguousarray(q.reshape(-1, q.shape[-1])))
    matrices = arm.chain.forward_kinematics(flat).get_matrix().numpy()
    return matrices.reshape(q.shape[:-1] + (4, 4))


def pose(position, rpy) -> np.ndarray:
    """4x4 matrix from a position (m) and URDF roll-pitch-yaw (rad, fixed axes x-y-z)."""
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_euler('xyz', rpy).as_matrix()
    matrix[:3, 3] = position
    return matrix


def rotate_about_tool_axis(matrix: np.ndarray, angles) -> np.ndarray:
    """Poses (len(angles), 4, 4): matrix turned about its own z axis by each angle (rad)."""
    turns = np.repeat(np.eye(4)[None], len(angles), axis=0)
    turns[:, :3, :3] = Rotation.from_euler('z', np.reshape(angles, (-1, 1))).as_matrix()
    return matrix @ turns


def pose_errors(actual: np.ndarray, target: np.ndarray) -> tuple:
    """Position error (m) and rotation error (rad) between poses (..., 4, 4), broadcast."""
    position = np.linalg.norm(actual[..., :3, 3] - target[..., :3, 3], axis=-1)
    chord = np.linalg.norm(actual[..., :3, :3] - target[..., :3, :3], axis=(-2, -1))
    rotation = 2.0 * np.arcsin(np.clip(chord / (2.0 * math.sqrt(2.0)), 0.0, 1.0))
    return position, rotation


def shift_turns(q, reference, lower, upper) -> np.ndarray:
    """Q with each angle moved by whole turns next to reference, in [lower, upper] if it can."""
    q = np.asarray(q, dtype=np.float64)
    reference = np.broadcast_to(np.asarray(reference, dtype=np.float64), q.shape)
    base = np.round((reference - q) / TWO_PI)
    candidates = q[..., None] + TWO_PI * (base[..., None] + np.array([-1.0, 0.0, 1.0]))
    inside = (candidates >= lower[:, None]) & (candidates <= upper[:, None])
    cost = np.abs(candidates - reference[..., None]) + np.where(inside, 0.0, 1e9)
    return np.take_along_axis(candidates, np.argmin(cost, axis=-1)[..., None], axis=-1)[..., 0]


def within_limits(arm: Arm, q) -> np.ndarray:
    """True where every joint of q (..., 6) lies within the arm's position limits."""
    q = np.asarray(q, dtype=np.float64)
    return np.all((q >= arm.lower) & (q <= arm.upper), axis=-1)


def near_singular(q, margin: float) -> np.ndarray:
    """True where q (..., 6) is within margin (rad) of a singular configuration.

    Singular: elbow straight (joint 3 at 180 deg) or wrist folded (joint 5 at 180 or 360 deg).
    """
    q = np.asarray(q, dtype=np.float64)
    elbow = np.abs(np.remainder(q[..., 2], TWO_PI) - math.pi)
    wrist = np.remainder(q[..., 4], math.pi)
    wrist = np.minimum(wrist, math.pi - wrist)
    return (elbow < margin) | (wrist < margin)


def ik_candidates(arm: Arm, targets: np.ndarray, seeds: np.ndarray, settings: IKSettings) -> tuple:
    """Raw batched IK: solutions (T, S, 6) for targets (T, 4, 4) from seeds (S, 6); converged."""
    import pytorch_kinematics as pk
    import torch

    solver = pk.PseudoInverseIK(
        arm.chain,
        retry_configs=torch.from_numpy(np.ascontiguousarray(seeds, dtype=np.float64)),
        max_iterations=settings.iterations,
        pos_tolerance=settings.position_tolerance,
        rot_tolerance=settings.rotation_tolerance,
        enforce_joint_limits=False,  # its turn shifting ignores the seed: done in select_solution
        early_stopping_any_converged=True,
    )
    goal = torch.from_numpy(np.ascontiguousarray(targets, dtype=np.float64))
    result = solver.solve(pk.Transform3d(matrix=goal, dtype=torch.float64))
    return result.solutions.numpy(), result.converged.numpy()


def select_solution(
    arm: Arm,
    targets: np.ndarray,
    solutions: np.ndarray,
    converged: np.ndarray,
    reference: np.ndarray,
    settings: IKSettings,
) -> tuple:
    """Pick the valid solution nearest reference: (joints (6,), target index) or raise IKError.

    Valid: converged, shifted by whole turns next to reference, within limits, away from
    singularities, and reaching its target within the tolerances by our own FK.
    """
    shifted = shift_turns(solutions, reference, arm.lower, arm.upper)
    valid = (
        converged
        & within_limits(arm, shifted)
        & ~near_singular(shifted, settings.singularity_margin)
    )
    if not valid.any():
        raise IKError(
            f'no IK solution within joint limits and away from singularities '
            f'({int(converged.sum())} of {converged.size} attempts converged)'
        )
    index = np.argwhere(valid)
    candidates = shifted[valid]
    position, rotation = pose_errors(forward(arm, candidates), targets[index[:, 0]])
    accurate = (position <= settings.position_tolerance) & (
        rotation <= settings.rotation_tolerance
    )
    if not accurate.any():
        raise IKError('IK solutions miss the pose tolerance when checked by forward kinematics')
    motion = np.where(accurate, np.linalg.norm(candidates - reference, axis=-1), np.inf)
    best = int(np.argmin(motion))
    return candidates[best], int(index[best, 0])


def solve_ik(
    arm: Arm,
    targets: np.ndarray,
    reference: np.ndarray,
    restarts: np.ndarray,
    settings: IKSettings,
) -> tuple:
    """Joints reaching one of targets (T, 4, 4) with the least motion from reference (6,).

    One batched solve over seeds [reference, *restarts] x targets. Returns (joints, target index).
    """
    seeds = np.vstack([np.asarray(reference, dtype=np.float64)[None], restarts])
    solutions, converged = ik_candidates(arm, targets, seeds, settings)
    return select_solution(arm, targets, solutions, converged, reference, settings)


def random_configurations(arm: Arm, count: int, rng: np.random.Generator) -> np.ndarray:
    """Uniform joint vectors within the limits, multi-turn joints within [0, 2 pi]."""
    low = np.maximum(arm.lower, 0.0)
    high = np.minimum(arm.upper, TWO_PI)
    return rng.uniform(low, high, size=(count, len(arm.joint_names)))
