"""`assembly_assist bench planner`: planning times, fetch durations against a bound, IK success."""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np
from tqdm import tqdm

from assembly_assist.io.resources import ARM_URDF, bundled_path
from assembly_assist.planner import kinematics
from assembly_assist.planner.collision import CollisionChecker, CollisionError
from assembly_assist.planner.errors import PlanningError
from assembly_assist.planner.fetch_planner import HANDOVER, FetchPlanner, FetchTrajectory
from assembly_assist.planner.kinematics import IKError, IKSettings
from assembly_assist.planner.trajectory import Limits, rest_to_rest
from assembly_assist.planner.workcell import load_workcell

COLD_RUNS = 10
WARM_RUNS = 100
IK_POSES = 1000
RANDOM_STARTS = 20
#: The planner's own tolerances (1 mm, 1 degree) and TRAC-IK's published one (1e-5 m).
IK_TOLERANCES = ((1e-3, math.radians(1.0)), (1e-5, 1e-5))
TRAC_IK = 'TRAC-IK (published, Jaco2, 1e-5 tolerance): 99.78 % success, 0.41 ms mean'
#: Targets of issue 10: the release reached this soon (s), the fetch within this of its bound.
RELEASE_TARGET = 10.0
RATIO_TARGET = 1.25


def run(args=None) -> int:
    """Print the planner benchmark; args are ignored. Exit code 0."""
    cell = load_workcell()
    started = time.perf_counter()
    arm = kinematics.load_arm(str(bundled_path(ARM_URDF)))
    print(f'URDF chain load (incl. torch import): {time.perf_counter() - started:.2f} s')
    for task in cell.tasks:
        started = time.perf_counter()
        planner = FetchPlanner(cell, arm, task, (CollisionChecker(arm, cell, task),))
        print(
            f'\nplanner build for {task} (candidates of every slot of the workcell to the '
            f'handover; every plan below includes the collision check): '
            f'{time.perf_counter() - started:.2f} s'
        )
        print_planning_times(planner)
        print_fetches(planner)
        print_handover_chained(planner)
        print_breakdown(planner)
        print_random_starts(planner)
    print_ik(arm, planner.restarts)
    return 0


def print_planning_times(planner: FetchPlanner) -> None:
    """Cold (slot uncached, then its part too) and warm planning times of each part's fetch."""
    print(
        f'task {planner.task}: planning time from home to the handover (ms), '
        f'{COLD_RUNS} cold / {WARM_RUNS} warm runs; cold: the slot uncached (the release side '
        "that its part's slots share kept), part cold: that too"
    )
    print(
        f'  {"part":<14}{"cold med":>9}{"cold p99":>9}{"part med":>9}{"part p99":>9}'
        f'{"warm med":>9}{"warm p99":>9}'
    )
    for part in planner.parts:
        cold, part_cold, warm = plan_times(planner, part)
        print(
            f'  {part:<14}{np.median(cold):9.1f}{np.percentile(cold, 99):9.1f}'
            f'{np.median(part_cold):9.1f}{np.percentile(part_cold, 99):9.1f}'
            f'{np.median(warm):9.1f}{np.percentile(warm, 99):9.1f}'
        )


def plan_times(planner: FetchPlanner, part: str) -> tuple:
    """Planning times (ms) from home (slot 0): the slot uncached, its part too, all cached."""
    spec = planner.parts[part]
    slot = spec.slots[0].name
    times = {'cold': [], 'part': [], 'warm': []}
    for kind in ('cold', 'part'):
        for _ in tqdm(range(COLD_RUNS), desc=f'{part} {kind}', leave=False, disable=None):
            planner.grasps.pop((planner.task, part, slot))
            for key in [k for k in planner.cache if k[:3] == (planner.task, part, slot)]:
                planner.cache.pop(key)
            if kind == 'part':
                for key in [k for k in planner.releases if k[:2] == (planner.task, part)]:
                    planner.releases.pop(key)
            started = time.perf_counter()
            planner.plan(part, slot=0)
            times[kind].append(1e3 * (time.perf_counter() - started))
    for _ in tqdm(range(WARM_RUNS), desc=f'{part} warm', leave=False, disable=None):
        started = time.perf_counter()
        planner.plan(part, slot=0)
        times['warm'].append(1e3 * (time.perf_counter() - started))
    return tuple(np.array(times[kind]) for kind in ('cold', 'part', 'warm'))


def lower_bound(trajectory: FetchTrajectory, velocity: np.ndarray) -> float:
    """Lower bound (s) of a fetch along its own path (issue 10's).

    For each leg between the places where the hand rests (start, grasp, release, end), the
    slowest joint's summed travel over the leg at the velocity limit, plus the time at rest
    (the samples where no joint moves).
    """
    return sum(max(travel / velocity) for travel in leg_travels(trajectory)) + resting_time(
        trajectory
    )


def jerk_limited_bound(trajectory: FetchTrajectory, limits: Limits) -> float:
    """Tighter lower bound (s): each leg's slowest joint from rest to rest within its limits.

    A joint that moves one way over a leg between rests (D in all) needs at least the
    time-optimal rest-to-rest time over D within its velocity, acceleration and jerk limits
    (ruckig, one joint). One that turns back is bounded without its jerk limit: its speed
    |q'| starts and ends at 0, stays within v and changes no faster than a, so covering D
    takes at least D / v + v / a (2 sqrt(D / a) if it never reaches v); at a turn its
    acceleration need not be zero, so the jerk-limited time of D would not bound it. Plus the
    time at rest, as in lower_bound.
    """
    total = resting_time(trajectory)
    for travel, monotone in zip(leg_travels(trajectory), leg_monotone(trajectory)):
        total += max(
            rest_to_rest(np.zeros(1), travel[j : j + 1], joint_limits(limits, j), 1e-4).duration
            if monotone[j]
            else trapezoid_time(travel[j], limits.velocity[j], limits.acceleration[j])
            for j in range(len(travel))
        )
    return total


def trapezoid_time(distance: float, velocity: float, acceleration: float) -> float:
    """Shortest time (s) to cover distance from rest to rest within velocity and acceleration."""
    if distance >= velocity**2 / acceleration:
        return distance / velocity + velocity / acceleration
    return 2.0 * math.sqrt(distance / acceleration)


def joint_limits(limits: Limits, joint: int) -> Limits:
    """The limits of one joint, as a one-joint Limits."""
    return Limits(
        *(np.atleast_1d(getattr(limits, f.name)[joint]) for f in dataclasses.fields(Limits))
    )


def leg_travels(trajectory: FetchTrajectory) -> list:
    """Each joint's summed travel (rad) per leg between rests: start, grasp, release, end."""
    steps = np.abs(np.diff(trajectory.positions, axis=0))
    return [steps[first:last].sum(axis=0) for first, last in legs(trajectory)]


def leg_monotone(trajectory: FetchTrajectory) -> list:
    """Per leg, whether each joint moves one way only (6,) over it."""
    steps = np.diff(trajectory.positions, axis=0)
    return [
        np.all(steps[first:last] >= 0.0, axis=0) | np.all(steps[first:last] <= 0.0, axis=0)
        for first, last in legs(trajectory)
    ]


def legs(trajectory: FetchTrajectory) -> list:
    """(first, last) sample indices of the legs between rests: start, grasp, release, end."""
    rests = [0] + [trajectory.waypoint(n).index for n in ('grasp', 'release')]
    rests.append(len(trajectory.times) - 1)
    return list(zip(rests[:-1], rests[1:]))


def resting_time(trajectory: FetchTrajectory) -> float:
    """Time (s) of the samples where no joint moves."""
    steps = np.abs(np.diff(trajectory.positions, axis=0))
    return float(np.all(steps == 0.0, axis=1).sum()) * trajectory.sample_period


def print_fetches(planner: FetchPlanner) -> None:
    """Each fetch from home and chained from the previous one: duration, release, bound.

    A fetch the planner refuses is a row with its reason; the next one starts where the arm
    still is.
    """
    destinations = [HANDOVER] + [slot.name for slot in planner.workcell.tray]
    width = 2 + max(len(slot.name) for spec in planner.parts.values() for slot in spec.slots)
    print(
        f'task {planner.task}: fetches (s); bound: slowest joint per leg at the velocity '
        f'limit plus rest; targets: release < {RELEASE_TARGET:.0f} s, ratio <= {RATIO_TARGET}; '
        'floor: slowest joint per leg from rest to rest within its limits (no jerk limit '
        'where it turns back), plus rest'
    )
    print(
        f'  {"part":<14}{"slot":<{width}}{"to":<10}{"from":<8}{"duration":>9}{"release":>9}'
        f'{"bound":>8}{"ratio":>7}{"floor":>8}{"/floor":>7}'
    )
    ratios, releases, floors, gaps, refused = [], [], [], [], 0
    for part, spec in planner.parts.items():
        for i, slot in enumerate(spec.slots):
            start, origin = None, 'home'
            for destination in destinations:
                row = f'  {part:<14}{slot.name:<{width}}{destination:<10}{origin:<8}'
                try:
                    trajectory = planner.plan(part, start, slot=i, destination=destination)
                except PlanningError as error:
                    print(f'{row}  refused: {error}')
                    refused += 1
                    continue
                bound = lower_bound(trajectory, planner.limits.velocity)
                floor = jerk_limited_bound(trajectory, planner.limits)
                ratios.append(trajectory.duration / bound)
                floors.append(trajectory.duration / floor)
                gaps.append(floor / bound)
                releases.append(trajectory.release_time)
                print(
                    f'{row}{trajectory.duration:9.2f}{trajectory.release_time:9.2f}'
                    f'{bound:8.2f}{ratios[-1]:7.2f}{floor:8.2f}{floors[-1]:7.2f}'
                )
                start, origin = trajectory.positions[-1], 'chained'
    if not ratios:
        print(f'  all {refused} fetches refused')
        return
    releases, ratios, floors, gaps = (np.array(x) for x in (releases, ratios, floors, gaps))
    print(
        f'  all {len(ratios) + refused} fetches ({refused} refused): release '
        f'{releases.min():.2f}..{releases.max():.2f} s '
        f'(median {np.median(releases):.2f}; {np.mean(releases < RELEASE_TARGET):.0%} under '
        f'{RELEASE_TARGET:.0f} s), ratio {ratios.min():.2f}..{ratios.max():.2f} (median '
        f'{np.median(ratios):.2f}; {np.mean(ratios <= RATIO_TARGET):.0%} within {RATIO_TARGET}), '
        f'to the floor {floors.min():.2f}..{floors.max():.2f} (median {np.median(floors):.2f})'
    )
    print(
        f'  floor / bound {gaps.min():.2f}..{gaps.max():.2f}: along its own path, no timing '
        f'brings {np.mean(gaps > RATIO_TARGET):.0%} of the fetches within {RATIO_TARGET} of it'
    )


def print_handover_chained(planner: FetchPlanner) -> None:
    """Releases at the handover when the fetch starts where the last one ended.

    For every slot: from the retreat of a fetch of it to each tray slot and to the handover,
    as a request that follows a staged part starts (the table above starts them from home).
    """
    releases, refused = [], 0
    for part, spec in planner.parts.items():
        for i in range(len(spec.slots)):
            for before in [slot.name for slot in planner.workcell.tray] + [HANDOVER]:
                try:
                    start = planner.plan(part, slot=i, destination=before).positions[-1]
                    releases.append(planner.plan(part, start, slot=i).release_time)
                except PlanningError:
                    refused += 1
    if not releases:
        print(f'  handover after another fetch: all {refused} refused')
        return
    releases = np.array(releases)
    print(
        f'  handover after another fetch of the slot (from a tray slot or the handover): '
        f'release {releases.min():.2f}..{releases.max():.2f} s, '
        f'{int(np.sum(releases < RELEASE_TARGET))} of {len(releases)} under '
        f'{RELEASE_TARGET:.0f} s ({refused} refused)'
    )


#: Pieces of a fetch between consecutive waypoints (the dwells at the grasp and the release
#: count with the piece after them).
PIECES = ('to pre_grasp', 'approach', 'lift', 'carry', 'place', 'withdraw', 'retreat')


def breakdown(trajectory: FetchTrajectory, velocity: np.ndarray) -> list:
    """(duration, bound) (s) of each of PIECES: the bound is its slowest joint at full speed."""
    marks = [0] + [w.index for w in trajectory.waypoints]
    found = []
    for first, last in zip(marks[:-1], marks[1:]):
        travel = np.abs(np.diff(trajectory.positions[first : last + 1], axis=0)).sum(axis=0)
        found.append(((last - first) * trajectory.sample_period, float(np.max(travel / velocity))))
    return found


def print_breakdown(planner: FetchPlanner) -> None:
    """Where the time goes: each piece of the first slot's fetches from home, against its bound."""
    print(
        f'task {planner.task}: pieces of the fetches from home (slot 0), duration / bound (s); '
        'lift and withdraw include the dwell before them'
    )
    print(f'  {"part":<14}{"to":<10}' + ''.join(f'{name:>14}' for name in PIECES))
    destinations = [HANDOVER] + [slot.name for slot in planner.workcell.tray]
    for part in planner.parts:
        for destination in destinations:
            try:
                trajectory = planner.plan(part, slot=0, destination=destination)
            except PlanningError as error:
                print(f'  {part:<14}{destination:<10}  refused: {error}')
                continue
            pieces = breakdown(trajectory, planner.limits.velocity)
            print(
                f'  {part:<14}{destination:<10}'
                + ''.join(f'{f"{d:.2f} / {b:.2f}":>14}' for d, b in pieces)
            )


def print_random_starts(planner: FetchPlanner) -> None:
    """Fetch durations from random start configurations (the chain chosen from each)."""
    rng = np.random.default_rng(2)
    margin = planner.workcell.ik.singularity_margin
    starts = [
        q
        for q in kinematics.random_configurations(planner.arm, 4 * RANDOM_STARTS, rng)
        if not kinematics.near_singular(q, margin)
    ][:RANDOM_STARTS]
    part = next(iter(planner.parts))
    durations, times, refused, at_start = [], [], 0, 0
    for start in starts:
        begun = time.perf_counter()
        try:
            durations.append(planner.plan(part, start, slot=0).duration)
        except PlanningError as exc:
            refused += 1
            # a random start may itself touch the table, the rack or the arm
            at_start += isinstance(exc, CollisionError) and exc.time == 0.0
            continue
        times.append(1e3 * (time.perf_counter() - begun))
    print(
        f'task {planner.task}: {part} from {len(starts)} random starts ({refused} refused by '
        f'a check, {at_start} of them where the arm starts): duration '
        f'{min(durations):.2f}..{max(durations):.2f} s (median {np.median(durations):.2f}), '
        f'planning {np.median(times):.1f} ms median'
    )


def print_ik(arm, restarts: np.ndarray) -> None:
    """IK success and time on random reachable poses, at 1 mm / 1 deg and at 1e-5."""
    for position, rotation in IK_TOLERANCES:
        settings = IKSettings(
            position_tolerance=position,
            rotation_tolerance=rotation,
            iterations=40,
            singularity_margin=0.0,
        )
        success, times, batched = ik_benchmark(arm, restarts, settings)
        print(
            f'\nIK on {IK_POSES} random reachable poses (FK of random in-limit configurations), '
            f'{position:g} m / {math.degrees(rotation):.3g} deg, {1 + len(restarts)} seeds:'
        )
        print(
            f'  one pose per call: {100 * success:.2f} % success, '
            f'{1e3 * np.mean(times):.2f} ms mean, {1e3 * np.median(times):.2f} ms median'
        )
        print(
            f'  all poses in one batched call: {100 * batched[0]:.2f} % success, '
            f'{1e3 * batched[1] / IK_POSES:.3f} ms per pose'
        )
    print(f'  {TRAC_IK}')


def ik_benchmark(arm, restarts: np.ndarray, settings: IKSettings) -> tuple:
    """Single-pose IK success and per-call times (s); (success, total time) of one batched call."""
    rng = np.random.default_rng(1)
    targets = kinematics.forward(arm, kinematics.random_configurations(arm, IK_POSES, rng))
    reference = kinematics.random_configurations(arm, 1, rng)[0]
    solved, times = 0, []
    for target in tqdm(targets, desc='IK', leave=False, disable=None):
        started = time.perf_counter()
        try:
            kinematics.solve_ik(arm, target[None], reference, restarts, settings)
            solved += 1
        except IKError:
            pass
        times.append(time.perf_counter() - started)
    started = time.perf_counter()
    seeds = np.vstack([reference[None], restarts])
    solutions, converged = kinematics.ik_candidates(arm, targets, seeds, settings)
    shifted = kinematics.shift_turns(solutions, reference, arm.lower, arm.upper)
    position, rotation = kinematics.pose_errors(kinematics.forward(arm, shifted), targets[:, None])
    good = (
        converged
        & kinematics.within_limits(arm, shifted)
        & (position <= settings.position_tolerance)
        & (rotation <= settings.rotation_tolerance)
    )
    batched = (float(good.any(axis=1).mean()), time.perf_counter() - started)
    return solved / IK_POSES, np.array(times), batched
