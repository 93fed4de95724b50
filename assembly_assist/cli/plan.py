"""`assembly_assist plan PART`: plan one fetch offline, write it as JSON and optionally plot it."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from assembly_assist.planner.fetch_planner import FetchPlanner, FetchTrajectory, PlanningError
from assembly_assist.planner.kinematics import KinematicsError
from assembly_assist.planner.workcell import WorkcellError

FORMAT = 'assembly_assist.fetch_plan/1'


def run(args) -> int:
    """Plan args.part from args.from_joints (or home); write args.out and args.plot. Exit code."""
    try:
        start = parse_joints(args.from_joints)
        planner = FetchPlanner.from_files(args.workcell, args.urdf, args.task)
        trajectory = planner.plan(args.part, start)
        Path(args.out).write_text(json.dumps(plan_document(trajectory), indent=1) + '\n')
        if args.plot:
            plot(trajectory, args.plot)
    except (PlanningError, WorkcellError, KinematicsError) as exc:
        print(f'assembly_assist plan: error: {exc}', file=sys.stderr)
        return 1
    except OSError as exc:
        print(
            f'assembly_assist plan: error: cannot write {exc.filename or args.out}: '
            f'{exc.strerror}',
            file=sys.stderr,
        )
        return 1
    print(
        f'{trajectory.part} from slot {trajectory.slot} to {trajectory.destination}: '
        f'{trajectory.duration:.2f} s (release at {trajectory.release_time:.2f} s), '
        f'{len(trajectory.times)} points -> {args.out}'
    )
    return 0


def parse_joints(text: str | None) -> list | None:
    """Six comma-separated joint angles (rad) as floats; None stays None (start at home)."""
    if text is None:
        return None
    try:
        values = [float(item) for item in text.split(',')]
    except ValueError:
        raise PlanningError(
            f'--from must be 6 comma-separated numbers (rad), got {text!r}'
        ) from None
    if len(values) != 6 or not all(math.isfinite(v) for v in values):
        raise PlanningError(f'--from must be 6 finite comma-separated numbers (rad), got {text!r}')
    return values


def plan_document(trajectory: FetchTrajectory) -> dict:
    """JSON-ready fetch: joints, every point, the fingers, the waypoints and their tool poses."""
    return {
        'format': FORMAT,
        'task': trajectory.task,
        'part': trajectory.part,
        'slot': trajectory.slot,
        'destination': trajectory.destination,
        'release_time': trajectory.release_time,
        'joint_names': list(trajectory.joint_names),
        'sample_period': trajectory.sample_period,
        'duration': trajectory.duration,
        'points': [
            {
                'time': float(t),
                'positions': p.tolist(),
                'velocities': v.tolist(),
                'accelerations': a.tolist(),
            }
            for t, p, v, a in zip(
                trajectory.times,
                trajectory.positions,
                trajectory.velocities,
                trajectory.accelerations,
            )
        ],
        'fingers': {
            'joint_names': list(trajectory.finger_names),
            'positions': trajectory.fingers.tolist(),
        },
        'waypoints': [
            {
                'name': w.name,
                'time': w.time,
                'index': w.index,
                'positions': w.positions.tolist(),
                'pose': pose_document(w.pose),
            }
            for w in trajectory.waypoints
        ],
    }


def pose_document(matrix: np.ndarray) -> dict:
    """A tool pose as position (m) and quaternion (x, y, z, w) in the base frame."""
    return {
        'frame': 'j2n6s300_link_base',
        'position': matrix[:3, 3].tolist(),
        'quaternion_xyzw': Rotation.from_matrix(matrix[:3, :3]).as_quat().tolist(),
    }


def plot(trajectory: FetchTrajectory, path: str) -> None:
    """Joint positions and velocities over time, waypoints marked, saved as an image."""
    import matplotlib

    matplotlib.use('Agg')
    from matplotlib import pyplot

    figure, (top, bottom) = pyplot.subplots(2, 1, sharex=True, figsize=(10, 6))
    for j, name in enumerate(trajectory.joint_names):
        top.plot(trajectory.times, trajectory.positions[:, j], label=name.replace('j2n6s300_', ''))
        bottom.plot(trajectory.times, trajectory.velocities[:, j])
    for axis in (top, bottom):
        for waypoint in trajectory.waypoints:
            axis.axvline(waypoint.time, color='0.8', linewidth=0.8, zorder=0)
    for waypoint in trajectory.waypoints:
        top.annotate(
            waypoint.name,
            (waypoint.time, 1.0),
            xycoords=('data', 'axes fraction'),
            rotation=90,
            va='top',
            ha='right',
            fontsize=7,
        )
    top.set_ylabel('position (rad)')
    bottom.set_ylabel('velocity (rad/s)')
    bottom.set_xlabel('time (s)')
    top.legend(loc='lower right', fontsize=7, ncol=3)
    top.set_title(f'fetch {trajectory.part} ({trajectory.slot}), {trajectory.duration:.2f} s')
    figure.tight_layout()
    figure.savefig(path, dpi=100)
    pyplot.close(figure)
