"""`assembly_assist bench planner`: planning times, IK success and fetch durations."""

from __future__ import annotations

import math
import time

import numpy as np
from tqdm import tqdm

from assembly_assist.io.resources import ARM_URDF, bundled_path
from assembly_assist.planner import kinematics
from assembly_assist.planner.fetch_planner import FetchPlanner
from assembly_assist.planner.kinematics import IKError, IKSettings
from assembly_assist.planner.workcell import load_workcell

COLD_RUNS = 20
WARM_RUNS = 200
IK_POSES = 1000
IK_SETTINGS = IKSettings(
    position_tolerance=1e-3,
    rotation_tolerance=math.radians(1.0),
    iterations=40,
    singularity_margin=0.0,
)
TRAC_IK = 'TRAC-IK (published, Jaco2, 1e-5 tolerance): 99.78 % success, 0.41 ms mean'


def run(args=None) -> int:
    """Print the planner benchmark; args are ignored. Exit code 0."""
    cell = load_workcell()
    started = time.perf_counter()
    arm = kinematics.load_arm(str(bundled_path(ARM_URDF)))
    print(f'URDF chain load (incl. torch import): {time.perf_counter() - started:.2f} s')
    slots = sum(len(part.slots) for parts in cell.tasks.values() for part in parts.values())
    for task in cell.tasks:
        started = time.perf_counter()
        planner = FetchPlanner(cell, arm, task)
        print(
            f'\nplanner build (IK of all {slots} slots of the workcell): '
            f'{time.perf_counter() - started:.2f} s'
        )
        print(
            f'task {task}: planning time from home (ms), {COLD_RUNS} cold / {WARM_RUNS} warm runs'
        )
        print(
            f'  {"part":<14}{"cold med":>9}{"cold p99":>9}{"warm med":>9}{"warm p99":>9}'
            '   fetch duration per slot (s)'
        )
        for part, spec in planner.parts.items():
            cold, warm = plan_times(planner, part)
            durations = ' '.join(
                f'{planner.plan(part, slot=i).duration:.1f}' for i in range(len(spec.slots))
            )
            print(
                f'  {part:<14}{np.median(cold):9.1f}{np.percentile(cold, 99):9.1f}'
                f'{np.median(warm):9.1f}{np.percentile(warm, 99):9.1f}   {durations}'
            )
    success, times, batched = ik_benchmark(arm, planner.restarts)
    print(
        f'\nIK on {IK_POSES} random reachable poses (FK of random in-limit configurations), '
        f'1 mm / 1 deg, {1 + len(planner.restarts)} seeds:'
    )
    print(
        f'  one pose per call: {100 * success:.2f} % success, {1e3 * np.mean(times):.2f} ms mean, '
        f'{1e3 * np.median(times):.2f} ms median'
    )
    print(
        f'  all poses in one batched call: {100 * batched[0]:.2f} % success, '
        f'{1e3 * batched[1] / IK_POSES:.3f} ms per pose'
    )
    print(f'  {TRAC_IK}')
    return 0


def plan_times(planner: FetchPlanner, part: str) -> tuple:
    """Planning times (ms) of a fetch of part from home (slot 0), slot IK uncached and cached."""
    spec = planner.parts[part]
    key = (planner.task, part, spec.slots[0].name)
    cold, warm = [], []
    for _ in tqdm(range(COLD_RUNS), desc=f'{part} cold', leave=False, disable=None):
        planner.cache.pop(key)
        started = time.perf_counter()
        planner.plan(part, slot=0)
        cold.append(1e3 * (time.perf_counter() - started))
    for _ in tqdm(range(WARM_RUNS), desc=f'{part} warm', leave=False, disable=None):
        started = time.perf_counter()
        planner.plan(part, slot=0)
        warm.append(1e3 * (time.perf_counter() - started))
    return np.array(cold), np.array(warm)


def ik_benchmark(arm, restarts: np.ndarray) -> tuple:
    """Single-pose IK success and per-call times (s); (success, total time) of one batched call."""
    rng = np.random.default_rng(1)
    targets = kinematics.forward(arm, kinematics.random_configurations(arm, IK_POSES, rng))
    reference = kinematics.random_configurations(arm, 1, rng)[0]
    solved, times = 0, []
    for target in tqdm(targets, desc='IK', leave=False, disable=None):
        started = time.perf_counter()
        try:
            kinematics.solve_ik(arm, target[None], reference, restarts, IK_SETTINGS)
            solved += 1
        except IKError:
            pass
        times.append(time.perf_counter() - started)
    started = time.perf_counter()
    seeds = np.vstack([reference[None], restarts])
    solutions, converged = kinematics.ik_candidates(arm, targets, seeds, IK_SETTINGS)
    shifted = kinematics.shift_turns(solutions, reference, arm.lower, arm.upper)
    position, rotation = kinematics.pose_errors(kinematics.forward(arm, shifted), targets[:, None])
    good = (
        converged
        & kinematics.within_limits(arm, shifted)
        & (position <= IK_SETTINGS.position_tolerance)
        & (rotation <= IK_SETTINGS.rotation_tolerance)
    )
    batched = (float(good.any(axis=1).mean()), time.perf_counter() - started)
    return solved / IK_POSES, np.array(times), batched
