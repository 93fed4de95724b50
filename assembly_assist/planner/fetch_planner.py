"""Fetch planner: from the current joints to a part's storage slot, to the handover, and home.

A fetch is a chain of Cartesian waypoints (pre_grasp, grasp, lift, carry, handover, retreat)
followed by the home configuration. Their joint solutions depend only on the slot, so they are
solved once per slot (each IK seeded from the previous waypoint's solution, starting at home)
and cached; a plan shifts the cached chain by whole turns next to the start and joins the goals
with ruckig rest-to-rest segments. Every trajectory is validated before it is returned.
Plain Python: no ROS imports here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from assembly_assist.io.resources import ARM_URDF, bundled_path
from assembly_assist.planner import kinematics
from assembly_assist.planner.kinematics import JOINT_NAMES, Arm, IKError
from assembly_assist.planner.trajectory import (
    Goal,
    Limits,
    Trajectory,
    TrajectoryError,
    chain_goals,
    check_limits,
)
from assembly_assist.planner.workcell import PartType, Slot, Workcell, WorkcellError, load_workcell

CARTESIAN_WAYPOINTS = ('pre_grasp', 'grasp', 'lift', 'carry', 'release', 'retreat')
#: A validated trajectory puts the tool within these of every Cartesian waypoint (m, rad).
POSITION_TOLERANCE = 1e-3
ROTATION_TOLERANCE = math.radians(1.0)


class PlanningError(ValueError):
    """A fetch cannot be planned: unknown part, bad start state, unreachable pose, broken limit."""


@dataclass(frozen=True)
class SlotSolution:
    """Joints (6, 6) of one slot's Cartesian waypoints and the tool poses (6, 4, 4) they reach."""

    joints: np.ndarray
    poses: np.ndarray


@dataclass(frozen=True)
class FetchTrajectory(Trajectory):
    """A fetch's trajectory, with the task, part type and slot it serves."""

    task: str = ''
    part: str = ''
    slot: str = ''


class FetchPlanner:
    """Plans fetches of the part types of one task of a workcell for one arm.

    Building it solves (and caches) the IK of every slot of every task of the workcell, so a
    slot the arm cannot reach fails here with a WorkcellError naming it. `next_slot[part]` is
    the index of the slot the next fetch of that part takes (in turn, wrapping around).
    """

    def __init__(self, workcell: Workcell, arm: Arm, task: str | None = None):
        """Planner for task (None: the workcell's default task)."""
        self.workcell = workcell
        self.arm = arm
        self.task = task or workcell.default_task
        if self.task not in workcell.tasks:
            raise WorkcellError(
                f"unknown task '{self.task}' (workcell {workcell.path} has "
                f'{", ".join(sorted(workcell.tasks))})'
            )
        self.parts = workcell.tasks[self.task]
        self.limits = Limits(
            lower=arm.lower,
            upper=arm.upper,
            velocity=workcell.velocity,
            acceleration=workcell.acceleration,
            jerk=workcell.jerk,
        )
        self.restarts = kinematics.random_configurations(
            arm, workcell.ik_restarts, np.random.default_rng(workcell.random_seed)
        )
        if not kinematics.within_limits(arm, workcell.home):
            raise WorkcellError(f'workcell {workcell.path}: home is outside the joint limits')
        self.cache = {}
        self.next_slot = {name: 0 for name in self.parts}
        for task, parts in workcell.tasks.items():
            for part in parts.values():
                for slot in part.slots:
                    try:
                        self.slot_solution(task, part, slot)
                    except PlanningError as exc:
                        raise WorkcellError(
                            f'workcell {workcell.path}: task {task}: {exc}'
                        ) from None

    @classmethod
    def from_files(
        cls, workcell: str | None = None, urdf: str | None = None, task: str | None = None
    ) -> FetchPlanner:
        """Planner from a workcell YAML and a URDF (None: the bundled files)."""
        cell = load_workcell(workcell)
        arm = kinematics.load_arm(str(urdf or bundled_path(ARM_URDF)))
        return cls(cell, arm, task)

    def slot_solution(self, task: str, part: PartType, slot: Slot) -> SlotSolution:
        """The cached IK chain of a slot, solved from home on first use."""
        key = (task, part.name, slot.name)
        if key not in self.cache:
            self.cache[key] = self.solve_slot(part, slot, self.workcell.home)
        return self.cache[key]

    def solve_slot(self, part: PartType, slot: Slot, reference: np.ndarray) -> SlotSolution:
        """IK of the slot's waypoints, each seeded by the previous solution (first: reference)."""
        grasps = grasp_poses(part, slot)
        handover = self.workcell.handover
        # (name, target alternatives, whether it keeps the tool rotation chosen at the pre-grasp)
        stages = [
            ('pre_grasp', translated(grasps, -part.approach_distance * grasps[:, :3, 2]), False),
            ('grasp', grasps, True),
            ('lift', translated(grasps, np.array([0.0, 0.0, part.lift_height])), True),
            ('carry', translated(handover.pose[None], handover.approach), False),
            ('release', handover.pose[None], False),
            ('retreat', translated(handover.pose[None], handover.retreat), False),
        ]
        joints, poses = [], []
        previous, rotation = np.asarray(reference, dtype=np.float64), 0
        for name, targets, keeps_rotation in stages:
            if keeps_rotation:
                targets = targets[rotation : rotation + 1]
            try:
                previous, chosen = kinematics.solve_ik(
                    self.arm, targets, previous, self.restarts, self.workcell.ik
                )
            except IKError as exc:
                raise PlanningError(
                    f"slot '{slot.name}' of part '{part.name}': {name} pose unreachable: {exc}"
                ) from None
            if name == 'pre_grasp':
                rotation = chosen
            joints.append(previous)
            poses.append(targets[chosen])
        return SlotSolution(joints=np.array(joints), poses=np.array(poses))

    def plan(self, part: str, start=None, slot: int | None = None) -> FetchTrajectory:
        """Validated trajectory fetching one part of this type, from start joints (None: home).

        slot: index into the part's slots; None takes the next one in turn and advances it.
        Raises PlanningError, and returns nothing, when the fetch cannot be planned.
        """
        spec = self._part_type(part)
        begin = self._start_state(start)
        index = self.next_slot[part] if slot is None else self._slot_index(spec, slot)
        chosen = spec.slots[index]
        solution = self.slot_solution(self.task, spec, chosen)
        joints = solution.joints + (
            kinematics.shift_turns(solution.joints[0], begin, self.arm.lower, self.arm.upper)
            - solution.joints[0]
        )
        if not kinematics.within_limits(self.arm, joints).all():
            solution = self.solve_slot(spec, chosen, begin)  # turns too far from the cached chain
            joints = solution.joints
        goals = [
            Goal(name, q, target, self._dwell(name))
            for name, q, target in zip(CARTESIAN_WAYPOINTS, joints, solution.poses)
        ]
        home = kinematics.shift_turns(
            self.workcell.home, joints[-1], self.arm.lower, self.arm.upper
        )
        goals.append(Goal('home', home, kinematics.forward(self.arm, home)))
        try:
            trajectory = chain_goals(
                begin, goals, self.limits, self.workcell.sample_period, JOINT_NAMES
            )
        except TrajectoryError as exc:
            raise PlanningError(f'fetch of {part}: {exc}') from None
        trajectory = FetchTrajectory(
            **{f.name: getattr(trajectory, f.name) for f in fields(Trajectory)},
            task=self.task,
            part=part,
            slot=chosen.name,
        )
        self.validate(trajectory)
        if slot is None:
            self.next_slot[part] = (index + 1) % len(spec.slots)
        return trajectory

    def validate(self, trajectory: Trajectory) -> None:
        """Raise PlanningError unless the trajectory keeps every limit and reaches every waypoint.

        Reaching: the sample at each waypoint equals its joints, and the tool is within 1 mm and
        1 degree of the waypoint's pose; a fetch must include the handover.
        """
        try:
            check_limits(trajectory, self.limits)
        except TrajectoryError as exc:
            raise PlanningError(f'invalid trajectory: {exc}') from None
        names = [w.name for w in trajectory.waypoints]
        if 'release' not in names:
            raise PlanningError('invalid trajectory: it has no release waypoint')
        at = np.array([trajectory.positions[w.index] for w in trajectory.waypoints])
        if not np.allclose(at, [w.positions for w in trajectory.waypoints], rtol=0.0, atol=1e-9):
            raise PlanningError('invalid trajectory: a waypoint is not on the trajectory')
        posed = [i for i, w in enumerate(trajectory.waypoints) if w.pose is not None]
        position, rotation = kinematics.pose_errors(
            kinematics.forward(self.arm, at[posed]),
            np.array([trajectory.waypoints[i].pose for i in posed]),
        )
        for i, p, r in zip(posed, position, rotation):
            if p > POSITION_TOLERANCE or r > ROTATION_TOLERANCE:
                raise PlanningError(
                    f'invalid trajectory: tool misses {names[i]} by {p * 1e3:.2f} mm, '
                    f'{math.degrees(r):.2f} deg'
                )

    def _part_type(self, part: str) -> PartType:
        """The part type called part, or PlanningError."""
        if not isinstance(part, str) or part not in self.parts:
            raise PlanningError(
                f"unknown part '{part}' for task {self.task} (known: {', '.join(self.parts)})"
            )
        return self.parts[part]

    def _start_state(self, start) -> np.ndarray:
        """Start joints as float64 (None: home); PlanningError unless 6 finite in-limit values."""
        if start is None:
            return np.array(self.workcell.home)
        try:
            begin = np.asarray(start, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise PlanningError(f'start joint state is not numeric: {start!r}') from None
        if begin.shape != (len(JOINT_NAMES),):
            raise PlanningError(
                f'start joint state has {begin.size} values, expected {len(JOINT_NAMES)}'
            )
        if not np.all(np.isfinite(begin)):
            raise PlanningError('start joint state contains NaN or infinite values')
        outside = (begin < self.arm.lower) | (begin > self.arm.upper)
        if outside.any():
            j = int(np.argmax(outside))
            raise PlanningError(
                f'start joint {JOINT_NAMES[j]} = {begin[j]:.4f} rad is outside its limits '
                f'[{self.arm.lower[j]:.4f}, {self.arm.upper[j]:.4f}]'
            )
        return begin

    def _slot_index(self, spec: PartType, slot) -> int:
        """Slot checked as an index into spec.slots."""
        if (
            isinstance(slot, bool)
            or not isinstance(slot, (int, np.integer))
            or not 0 <= slot < len(spec.slots)
        ):
            raise PlanningError(
                f'slot index {slot!r} out of range for {spec.name} (0..{len(spec.slots) - 1})'
            )
        return int(slot)

    def _dwell(self, waypoint: str) -> float:
        """Time at rest at a waypoint (s): fingers closing at the grasp, the person taking it."""
        return {'grasp': self.workcell.grasp_dwell, 'release': self.workcell.handover.dwell}.get(
            waypoint, 0.0
        )


def grasp_poses(part: PartType, slot: Slot) -> np.ndarray:
    """Top-down grasp poses (R, 4, 4) of a slot, one per allowed tool rotation."""
    point = slot.position + np.array([0.0, 0.0, part.grasp_height])
    return kinematics.rotate_about_tool_axis(
        kinematics.pose(point, [math.pi, 0.0, slot.yaw]), part.tool_rotations
    )


def translated(poses: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """Poses (..., 4, 4) moved by offset (..., 3) in the base frame."""
    moved = np.array(poses, dtype=np.float64)
    moved[..., :3, 3] += offset
    return moved
