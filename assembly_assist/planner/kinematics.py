"""Kinematics of the Kinova Gen2 j2n6s300: URDF chain, FK, batched IK, whole-turn shifts, limits.

Everything is float64. pytorch-kinematics (and torch) is imported lazily, on the first call
that needs the chain, so that modules which only read configuration start quickly. It parses
the URDF and runs the batched random-restart IK; forward kinematics, the Jacobian and the
dense IK along Cartesian paths (`follow_path`) are our own numpy code on the joint origins it
parsed (the same transforms, without torch's per-call overhead).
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
    origins: np.ndarray  # (6, 4, 4): fixed transform from the parent frame to each joint
    tool: np.ndarray  # (4, 4): fixed transform from the last joint to the tool link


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
    origins, tool = _fixed_transforms(chain)
    for array in (lower, upper, origins, tool):
        array.flags.writeable = False
    return Arm(
        chain=chain, joint_names=names, lower=lower, upper=upper, origins=origins, tool=tool
    )


def _fixed_transforms(chain) -> tuple:
    """Joint origins (6, 4, 4) and the tool transform (4, 4) of a serial chain, axes z."""
    transforms, current = [], np.eye(4)
    for frame in chain._serial_frames:  # pytorch-kinematics keeps the parsed origins here
        for offset in (frame.joint.offset, frame.link.offset):
            if offset is not None:
                current = current @ offset.get_matrix().numpy()[0]
        if frame.joint.joint_type == 'revolute':
            if not np.allclose(frame.joint.axis.numpy(), [0.0, 0.0, 1.0]):
                raise KinematicsError(f'joint of {frame.name}: only z axes are supported')
            transforms.append(current)
            current = np.eye(4)
    return np.array(transforms), current


def forward(arm: Arm, q) -> np.ndarray:
    """Tool poses (..., 4, 4) in the base frame for joint vectors q (..., 6)."""
    return _frames(arm, q)[1]


def _frames(arm: Arm, q) -> tuple:
    """Joint frames (..., 6, 4, 4) (after each origin, before its turn) and tool poses."""
    q = np.asarray(q, dtype=np.float64)
    cos, sin = np.cos(q)[..., None], np.sin(q)[..., None]
    # Rz(q_i) @ origin_(i+1) for all joints at once (a turn about z mixes the first two rows)
    after = np.broadcast_to(np.concatenate([arm.origins[1:], arm.tool[None]]), q.shape + (4, 4))
    after = after.copy()
    row0, row1 = after[..., 0, :].copy(), after[..., 1, :]
    after[..., 0, :] = cos * row0 - sin * row1
    after[..., 1, :] = sin * row0 + cos * row1
    current = np.broadcast_to(arm.origins[0], q.shape[:-1] + (4, 4))
    joints = [current]
    for i in range(len(arm.origins)):
        current = current @ after[..., i, :, :]
        joints.append(current)
    return np.stack(joints[:-1], axis=-3), current


def jacobian(arm: Arm, q) -> tuple:
    """Geometric Jacobians (..., 6, 6) (linear rows first, base frame) and the tool poses."""
    joints, tool = _frames(arm, q)
    axes = joints[..., :3, 2]
    lever = tool[..., None, :3, 3] - joints[..., :3, 3]
    linear = np.stack(  # axes x lever, written out: np.cross costs more than the rest here
        [
            axes[..., 1] * lever[..., 2] - axes[..., 2] * lever[..., 1],
            axes[..., 2] * lever[..., 0] - axes[..., 0] * lever[..., 2],
            axes[..., 0] * lever[..., 1] - axes[..., 1] * lever[..., 0],
        ],
        axis=-1,
    )
    return np.concatenate([linear, axes], axis=-1).swapaxes(-1, -2), tool


def pose(position, rpy) -> np.ndarray:
    """4x4 matrix from a position (m) and URDF roll-pitch-yaw (rad, fixed axes x-y-z)."""
    matrix = np.eye(4)
    matrix[:3, :3] = Rotation.from_euler('xyz', rpy).as_matrix()
    matrix[:3, 3] = position
    return matrix


def rotate_about_tool_axis(matrix: np.ndarray, angles) -> np.ndarray:
    """Poses (len(angles), 4, 4): matrix turned about its own z axis by each angle (rad)."""
    angles = np.asarray(angles, dtype=np.float64).reshape(-1)
    cos, sin = np.cos(angles), np.sin(angles)
    turns = np.repeat(np.eye(4)[None], len(angles), axis=0)
    turns[:, 0, 0], turns[:, 0, 1], turns[:, 1, 0], turns[:, 1, 1] = cos, -sin, sin, cos
    return matrix @ turns


def tool_turn_sign(arm: Arm) -> float:
    """+1 or -1: turning the tool about its own z axis by a is turning the last joint by sign a.

    Holds when the tool's z axis is the last joint's axis (j2n6s300: the end effector points
    along joint 6, the other way, -1); KinematicsError otherwise.
    """
    axis, offset = arm.tool[:3, 2], arm.tool[:3, 3]
    on_axis = np.allclose(np.abs(axis), [0.0, 0.0, 1.0], atol=1e-6)
    if not (on_axis and np.allclose(offset[:2], 0.0, atol=1e-6)):
        raise KinematicsError(
            f'the tool link {TOOL_LINK} does not lie on the last joint axis: grasp rotations '
            'about the tool axis need it'
        )
    return float(np.sign(axis[2]))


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
    """Raw batched IK: solutions (T, S, 6) for targets (T, 4, 4) from seeds (S, 6); converged.

    pytorch-kinematics' PseudoInverseIK from every seed at once, stopping early when any
    restart of a target converged.
    """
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


def rotation_error(actual: np.ndarray, target: np.ndarray) -> np.ndarray:
    """Rotation vectors (..., 3) turning actual (..., 3, 3) onto target, in the base frame.

    From the skew part of the relative rotation: sin(angle) times the axis, which is the
    rotation vector to first order (enough to steer a Newton step; the tolerances are
    checked on it once it is small).
    """
    relative = target @ actual.swapaxes(-1, -2)
    return 0.5 * np.stack(
        [
            relative[..., 2, 1] - relative[..., 1, 2],
            relative[..., 0, 2] - relative[..., 2, 0],
            relative[..., 1, 0] - relative[..., 0, 1],
        ],
        axis=-1,
    )


#: Damped least-squares steps at most that refine a knot of follow_path: from a predicted
#: knot one or two; more means the path is leaving reach.
KNOT_ITERATIONS = 8
#: A predicted knot further than this from its target (m, rad) is off its path: the path
#: leaves reach, or turns too sharply for its knots (the planner's 2 cm knots miss by 0.5 mm
#: in median, 4 mm at most, in the bundled cells).
PREDICTION_MISS = 1e-2
#: Slack (rad) of follow_path's early tests of the predicted knots (the exact tests follow).
PREDICTION_SLACK = 1e-2
#: Damping of the least-squares steps.
DAMPING = np.eye(6) * 1e-6


def follow_path(
    arm: Arm,
    targets: np.ndarray,
    start: np.ndarray,
    settings: IKSettings,
    max_step: float,
    knots: np.ndarray | None = None,
) -> tuple:
    """Dense IK along paths: joints (C, K, 6) reaching targets (C, K, 4, 4) from start (C, 6).

    The first knot is solved from start; each next knot is predicted by one damped
    least-squares step from the previous knot's prediction (a step that also takes up that
    knot's residual), so the solutions stay on start's branch; then every predicted knot is
    refined at once (`_refine`), in one batch: few Jacobians for many knots. Returns the
    joints and, per path, whether every knot converged within the settings' tolerances,
    stayed within the limits and away from singularities, and moved no joint more than
    max_step (rad) between knots (a larger step means the solution jumped to another branch).

    Each path is solved on its own (its result does not depend on the others in the batch)
    and given up at its first knot whose prediction misses it by PREDICTION_MISS or fails a
    test above by PREDICTION_SLACK (knots must be close enough for one step to come near;
    solving each knot to convergence before the next took 1.4 times as long over the bundled
    cold plans, most of it on paths that fail); the joints of a failed path are undefined.
    knots: the number of knots (C,) of each path (None: all K); a path's joints after its
    last knot repeat its last knot's.
    """
    count, total = targets.shape[:2]
    lengths = np.full(count, total) if knots is None else np.asarray(knots)
    joints = np.empty((count, total, 6))
    q = np.array(start, dtype=np.float64)
    alive = _refine(arm, q, targets[:, 0], settings)
    joints[:, 0] = q
    for k in range(1, total):
        rows = np.flatnonzero(alive & (k < lengths))
        if not len(rows):
            break
        matrix, tool = jacobian(arm, q[rows])
        close = np.abs(_pose_error(tool, targets[rows, k - 1])).max(axis=-1) <= PREDICTION_MISS
        alive[rows[~close]] = False
        rows, matrix, tool = rows[close], matrix[close], tool[close]
        x = q[rows] + _least_squares_step(matrix, _pose_error(tool, targets[rows, k]))
        alive[rows] &= _valid(arm, x, settings, PREDICTION_SLACK) & (
            np.abs(x - q[rows]).max(axis=-1) <= max_step + PREDICTION_SLACK
        )
        q[rows] = x
        joints[rows, k] = x
    inside = np.arange(total) < lengths[:, None]
    solved = inside & alive[:, None]
    refined = joints[solved]
    converged = _refine(arm, refined, targets[solved], settings)
    joints[solved] = refined
    good = np.ones((count, total), dtype=bool)
    good[solved] = converged & _valid(arm, refined, settings, 0.0)
    last = joints[np.arange(count), lengths - 1]
    joints = np.where(inside[..., None], joints, last[:, None])  # after a path's last knot
    ok = alive & good.all(axis=1)
    rows = np.flatnonzero(ok)
    ok[rows] = (np.abs(np.diff(joints[rows], axis=1)) <= max_step).all(axis=(1, 2))
    return joints, ok


def _refine(arm: Arm, x: np.ndarray, targets: np.ndarray, settings: IKSettings) -> np.ndarray:
    """Damped least squares on joints x (N, 6) in place towards targets (N, 4, 4).

    Each row stops within a tenth of the settings' tolerances, or after KNOT_ITERATIONS
    steps (the settings' iterations if fewer); returns whether each row ended within the
    tolerances.
    """
    tight = np.array([settings.position_tolerance, settings.rotation_tolerance])
    converged = np.zeros(len(x), dtype=bool)
    pending = np.arange(len(x))
    steps = min(settings.iterations, KNOT_ITERATIONS)
    for step in range(steps + 1):
        if not len(pending):
            break
        matrix, tool = jacobian(arm, x[pending])
        error = _pose_error(tool, targets[pending])
        sizes = np.stack(
            [np.linalg.norm(error[:, :3], axis=-1), np.linalg.norm(error[:, 3:], axis=-1)],
            axis=-1,
        )
        converged[pending] = (sizes <= tight).all(axis=-1)
        moving = ~(sizes <= 0.1 * tight).all(axis=-1)
        if step == steps:
            break
        pending, matrix, error = pending[moving], matrix[moving], error[moving]
        x[pending] += _least_squares_step(matrix, error)
    return converged


def _pose_error(tool: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """Position and rotation errors (..., 6) from tool poses to goals (..., 4, 4)."""
    position = goal[..., :3, 3] - tool[..., :3, 3]
    return np.concatenate([position, rotation_error(tool[..., :3, :3], goal[..., :3, :3])], -1)


def _least_squares_step(matrix: np.ndarray, error: np.ndarray) -> np.ndarray:
    """Damped least-squares joint steps (N, 6) for Jacobians (N, 6, 6) and errors (N, 6)."""
    square = matrix @ matrix.swapaxes(-1, -2) + DAMPING
    return (matrix.swapaxes(-1, -2) @ np.linalg.solve(square, error[..., None]))[..., 0]


def _valid(arm: Arm, x: np.ndarray, settings: IKSettings, slack: float) -> np.ndarray:
    """True where joints x (N, 6) are finite, within the limits and away from singularities."""
    inside = np.all((x >= arm.lower - slack) & (x <= arm.upper + slack), axis=-1)
    return (
        np.all(np.isfinite(x), axis=-1)
        & inside
        & ~near_singular(x, settings.singularity_margin - slack)
    )
