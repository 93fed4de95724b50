"""The fetch planner, the workcell file and the plan CLI (no ROS)."""

import argparse
import dataclasses
import json
import math
import time

import numpy as np
import pytest
import yaml

from assembly_assist.cli import plan as plan_cli
from assembly_assist.interfaces import HANDOVER
from assembly_assist.io.resources import bundled_path
from assembly_assist.planner import fetch_planner, kinematics
from assembly_assist.planner.collision import CollisionChecker, CollisionError
from assembly_assist.planner.fetch_planner import (
    CARTESIAN_WAYPOINTS,
    CHECKED_TRIES,
    KNOT_SPACING,
    MIN_RETREAT,
    ZONE_MARGIN,
    FetchPlanner,
    PlanningError,
    carry_estimate,
)
from assembly_assist.planner.trajectory import TrajectoryError
from assembly_assist.planner.workcell import WorkcellError, load_workcell

BUNDLED_TASKS = {
    'shelf_game': {'long_column', 'short_column', 'shelf'},
    'bookcase': {'long_board', 'short_board', 'connector', 'shelf'},
}


@pytest.fixture(scope='module')
def planner():
    return FetchPlanner.from_files()


@pytest.fixture()
def fresh(planner):
    """The module planner with its slot counters reset after the test."""
    yield planner
    for part in planner.next_slot:
        planner.next_slot[part] = 0


def bundled_yaml():
    return yaml.safe_load(bundled_path('config/workcell.yaml').read_text())


def write_yaml(tmp_path, data):
    path = tmp_path / 'workcell.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


def test_bundled_workcell_declares_the_bundled_tasks():
    cell = load_workcell()
    assert {task: set(parts) for task, parts in cell.tasks.items()} == BUNDLED_TASKS
    assert np.all(cell.velocity < [0.628] * 3 + [0.838] * 3)
    for parts in cell.tasks.values():
        assert all(len(part.slots) >= 2 for part in parts.values())


def test_every_fetch_is_valid_and_ends_at_rest_after_the_retreat(planner, fresh):
    handover = planner.workcell.handover.pose
    for part in planner.parts:
        trajectory = planner.plan(part)
        assert [w.name for w in trajectory.waypoints] == list(CARTESIAN_WAYPOINTS)
        assert np.all(np.diff(trajectory.times) > 0)
        assert (
            trajectory.positions.shape
            == trajectory.velocities.shape
            == trajectory.accelerations.shape
        )
        release = trajectory.waypoint('release')
        position, rotation = kinematics.pose_errors(
            kinematics.forward(planner.arm, release.positions), handover
        )
        assert position <= 1e-3
        assert trajectory.release_time == pytest.approx(release.time)
        assert trajectory.destination == 'handover'
        assert np.allclose(trajectory.positions[0], planner.workcell.home)
        assert np.allclose(trajectory.positions[-1], trajectory.waypoint('retreat').positions)
        assert np.allclose(trajectory.velocities[[0, -1]], 0.0, atol=1e-9)
        assert np.all(np.abs(trajectory.velocities) <= planner.workcell.velocity * (1 + 1e-6))
        assert np.all(kinematics.within_limits(planner.arm, trajectory.positions))


def test_the_hand_rests_only_at_grasp_and_release(planner, fresh):
    trajectory = planner.plan('long_column', slot=0)
    speed = np.abs(trajectory.velocities).max(axis=1)
    for name in ('lift', 'carry'):
        assert speed[trajectory.waypoint(name).index] > 1e-3
    for name in ('grasp', 'release'):
        waypoint = trajectory.waypoint(name)
        assert speed[waypoint.index] == pytest.approx(0.0, abs=1e-9)
    grasp = trajectory.waypoint('grasp').index
    held = int(round(planner.workcell.gripper.closing_time / trajectory.sample_period))
    assert np.all(speed[grasp : grasp + held + 1] < 1e-9)


def test_lines_tilt_and_speed_near_the_person_hold_at_every_sample(planner, fresh):
    safety = planner.workcell.safety
    for destination in ('handover', 'tray_2'):
        trajectory = planner.plan('shelf', slot=0, destination=destination)
        tools = kinematics.forward(planner.arm, trajectory.positions)
        for first, last in (('pre_grasp', 'grasp'), ('grasp', 'lift'), ('carry', 'release')):
            a, b = trajectory.waypoint(first), trajectory.waypoint(last)
            points = tools[a.index : b.index + 1, :3, 3]
            line = b.pose[:3, 3] - a.pose[:3, 3]
            along = (points - a.pose[:3, 3]) @ line / (line @ line)
            off = points - a.pose[:3, 3] - along[:, None] * line
            assert np.linalg.norm(off, axis=1).max() <= 2e-3
        grasp, release = (trajectory.waypoint(n).index for n in ('grasp', 'release'))
        down = -tools[grasp : release + 1, 2, 2]
        assert np.degrees(np.arccos(np.clip(down, -1, 1))).max() <= 20.0
        speed = np.linalg.norm(np.diff(tools[:, :3, 3], axis=0), axis=1) / 0.01
        near = (
            np.linalg.norm(tools[:, None, :3, 3] - planner.zones[None], axis=-1)
            <= safety.person_radius
        ).any(axis=1)
        assert speed[near[1:]].max() <= safety.person_max_speed * (1 + 1e-6)


def test_tray_destination_puts_the_part_down_at_the_slot(planner, fresh):
    for tray in planner.workcell.tray:
        trajectory = planner.plan('short_column', slot=1, destination=tray.name)
        spec = planner.parts['short_column']
        tool = kinematics.forward(planner.arm, trajectory.waypoint('release').positions)
        assert np.allclose(tool[:3, 3], tray.position + [0, 0, spec.grasp_height], atol=1e-3)
        assert tool[2, 2] == pytest.approx(-1.0, abs=1e-3)
        grasp = kinematics.forward(planner.arm, trajectory.waypoint('grasp').positions)
        # the part turns about the vertical by the slot yaws' difference, up to a half turn
        turn = math.atan2(tool[1, 0], tool[0, 0]) - math.atan2(grasp[1, 0], grasp[0, 0])
        expected = tray.yaw - spec.slots[1].yaw
        assert abs(math.remainder(turn - expected, math.pi)) < 1e-2
        assert trajectory.destination == tray.name
        retreat = kinematics.forward(planner.arm, trajectory.waypoint('retreat').positions)
        assert retreat[2, 3] > tool[2, 3]


def test_after_a_release_the_hand_rises_straight_off_the_part_then_retreats(planner, fresh):
    withdraw = planner.workcell.gripper.withdraw
    for part, destination in (('long_column', 'handover'), ('shelf', 'tray_1')):
        trajectory = planner.plan(part, slot=0, destination=destination)
        spec = planner.parts[part]
        release, withdrawn = trajectory.waypoint('release'), trajectory.waypoint('withdrawn')
        top = spec.size[2] - spec.grasp_height  # the part's top above the grasp point
        rise = withdrawn.pose[:3, 3] - release.pose[:3, 3]
        assert np.allclose(rise, [0.0, 0.0, max(top, 0.0) + withdraw])
        tools = kinematics.forward(planner.arm, trajectory.positions)
        up = tools[release.index : withdrawn.index + 1, :3, 3] - release.pose[:3, 3]
        assert np.abs(up[:, :2]).max() <= 2e-3  # straight up: the fingers do not drag it
        assert np.all(np.diff(up[:, 2]) >= -1e-6)
        speed = np.abs(trajectory.velocities).max(axis=1)
        assert speed[withdrawn.index] > 1e-3  # passed moving, into the retreat
        assert trajectory.waypoint('retreat').index == len(trajectory.times) - 1
    bent = trajectory.positions.copy()
    bent[release.index + 1 : withdrawn.index, 0] += 0.02  # joint 1 swings the hand aside
    with pytest.raises(PlanningError, match='release to withdrawn leaves its line'):
        planner.validate(dataclasses.replace(trajectory, positions=bent))
    twisted = trajectory.positions.copy()
    twisted[release.index + 1 : withdrawn.index, 5] += 0.1  # joint 6 turns the open hand
    with pytest.raises(PlanningError, match='the hand turns .* as it withdraws'):
        planner.validate(dataclasses.replace(trajectory, positions=twisted))


def test_every_carry_waypoint_raised_or_not_keeps_the_part_out_of_the_zones():
    """The bookcase's boards at the handover: raised by via_raise as they were found, their
    nearest carry waypoints came 0.18 m from the handover, inside its zone."""
    planner = FetchPlanner.from_files(task='bookcase')
    clear = planner.workcell.safety.person_radius + ZONE_MARGIN
    for name, spec in planner.parts.items():
        slot = spec.slots[0]
        hull = fetch_planner.part_hull(
            fetch_planner.part_corners(spec, slot, fetch_planner.grasp_poses(spec, slot)[:1])
        )
        for destination in planner.destinations:
            for raise_by in (0.0, planner.workcell.safety.via_raise):
                lines = planner.served_lines('bookcase', spec, slot, destination, raise_by)
                for candidate in (c for line in lines for c in line.timed):
                    carry = candidate.poses['carry'][:3, 3] + hull
                    gaps = np.linalg.norm(carry[:, None] - planner.zones[None], axis=-1)
                    assert gaps.min() >= clear - 1e-9, (name, destination, raise_by)


def test_the_retreat_heads_for_its_waypoint_and_stops_just_out_of_the_zones(planner, fresh):
    clear = planner.workcell.safety.person_radius + ZONE_MARGIN
    lengths = {}
    fetches = (('shelf', 'handover'), ('shelf', 'tray_2'), ('long_column', 'tray_1'))
    for part, destination in fetches:
        trajectory = planner.plan(part, slot=0, destination=destination)
        end = kinematics.forward(planner.arm, trajectory.positions[-1])[:3, 3]
        way = end - trajectory.waypoint('withdrawn').pose[:3, 3]
        towards = planner.destinations[destination].retreat  # the configured direction
        assert np.allclose(np.cross(way, towards), 0.0, atol=1e-5) and way @ towards > 0.0
        assert np.linalg.norm(end - planner.zones, axis=1).min() >= clear - 1e-3  # outside
        lengths[part, destination] = length = float(np.linalg.norm(way))
        if length > MIN_RETREAT + 1e-3:  # a step shorter would stop in a zone
            back = end - KNOT_SPACING / 4 * way / length
            assert np.linalg.norm(back - planner.zones, axis=1).min() < clear
    # above a long column on the tray the hand is out of the zones once withdrawn; above the
    # handover it is deep in its zone
    assert lengths['long_column', 'tray_1'] == pytest.approx(MIN_RETREAT, abs=1e-3)
    assert lengths['shelf', 'handover'] > MIN_RETREAT + 0.1


def test_unknown_destination_names_the_valid_ones(planner, fresh):
    with pytest.raises(PlanningError, match="unknown destination 'table'.*handover, tray_1"):
        planner.plan('shelf', destination='table')


def test_fingers_open_close_at_the_grasp_and_open_at_the_release(planner, fresh):
    trajectory = planner.plan('shelf', slot=0)
    gripper = planner.workcell.gripper
    fingers = trajectory.fingers
    assert fingers.shape == (len(trajectory.times), 3)
    assert trajectory.finger_names == tuple(f'j2n6s300_joint_finger_{i}' for i in (1, 2, 3))
    grasp, release = trajectory.waypoint('grasp'), trajectory.waypoint('release')
    closing = int(round(gripper.closing_time / trajectory.sample_period))
    assert np.allclose(fingers[: trajectory.waypoint('pre_grasp').index + 1], gripper.open)
    assert np.allclose(fingers[grasp.index + closing : release.index + 1], gripper.closed)
    assert np.allclose(fingers[release.index + closing :], gripper.open)
    lift = trajectory.waypoint('lift').index
    assert lift >= grasp.index + closing  # the arm leaves only once the fingers are closed


def test_consecutive_fetches_chain_without_going_home(planner, fresh):
    first = planner.plan('long_column', slot=0)
    second = planner.plan('shelf', first.positions[-1], slot=0)
    assert np.allclose(second.positions[0], first.positions[-1])
    home = planner.plan_home(second.positions[-1])
    assert np.allclose(home.positions[-1], planner.workcell.home, atol=1e-9) or np.allclose(
        np.remainder(home.positions[-1] - planner.workcell.home, kinematics.TWO_PI), 0.0
    )
    assert np.allclose(home.velocities[[0, -1]], 0.0, atol=1e-9)
    assert home.waypoints[-1].name == 'home'


def test_plan_home_refuses_a_bad_start(planner):
    with pytest.raises(PlanningError, match='has 3 values'):
        planner.plan_home([1.0, 2.0, 3.0])


#: Joints where link 3 lies on the table (from random_configurations, rounded).
ON_THE_TABLE = [2.0, 5.11, 2.98, 4.36, 0.67, 0.66]


def test_a_fetch_from_a_start_in_collision_names_the_start(planner, fresh):
    """Not the first refused chain's later sample: no fetch from there could pass."""
    with pytest.raises(CollisionError, match='link_3 touches table at t = 0.00 s') as caught:
        planner.plan('long_column', ON_THE_TABLE, slot=0)
    assert caught.value.time == 0.0
    assert planner.next_slot['long_column'] == 0  # nothing changed


def test_a_start_whose_fastest_candidates_are_refused_gets_a_later_one(planner, fresh):
    """From here the fastest candidates bring a finger within 6.2 mm of the long column beside
    the short one; one offered later serves (with CHECKED_TRIES 6 the fetch was refused)."""
    start = [3.25, 3.58, 5.18, 2.75, 5.61, 3.86]
    trajectory = planner.plan('short_column', start, slot=0)
    planner.validate(trajectory)
    for check in planner.checks:
        check(trajectory)


def test_refusals_of_faster_chains_are_hints_to_the_next_and_change_no_fetch(planner):
    """The long column's fastest chains are refused for one pair (it passes a short column in
    the rack): each plan hands the refusals that stand at every tool rotation to the next
    chains' checks, and plans the fetch it plans without them."""

    class Recording(CollisionChecker):
        def __init__(self, *args, use_hints=True):
            super().__init__(*args)
            self.hints, self.use_hints = [], use_hints

        def judge_range(self, trajectory, first, last, hints=()):
            self.hints += list(hints)
            return super().judge_range(trajectory, first, last, hints if self.use_hints else ())

    fetches = []
    for use_hints in (True, False):
        check = Recording(planner.arm, planner.workcell, 'shelf_game', use_hints=use_hints)
        fresh = FetchPlanner(planner.workcell, planner.arm, 'shelf_game', checks=[check])
        fetches.append(fresh.plan('long_column', slot=0))
        assert check.hints and all(check.holds_when_turned(hint) for hint in check.hints)
    hinted, plain = fetches
    np.testing.assert_array_equal(hinted.positions, plain.positions)
    np.testing.assert_array_equal(hinted.times, plain.times)


def test_the_chain_is_chosen_for_the_shortest_fetch_from_the_actual_start(planner, fresh):
    rng = np.random.default_rng(3)
    spec = planner.parts['long_column']
    checked = 0
    for start in kinematics.random_configurations(planner.arm, 8, rng):
        if kinematics.near_singular(start, 0.2):
            continue
        try:
            trajectory = planner.plan('long_column', start, slot=0)
        except CollisionError as error:  # a random start in or next to the arm, table or rack
            assert error.time < trajectory_start_bound(planner, start)  # the free segment
            continue
        checked += 1
        candidates = planner.candidates(planner.task, spec, spec.slots[0], 'handover')
        shifts, valid = planner._turns(candidates, start, planner.rotation_turns(spec))
        totals = []
        for r, i in zip(*np.nonzero(valid)):  # every tool rotation of every chain
            for entry, fixed in candidates[i].durations.items():
                try:
                    free = planner._free_segment(start, candidates[i], shifts[r, i], entry)
                except ValueError:
                    continue
                totals.append(free.duration + fixed)
        # the plan is the best estimate, up to the slowing its sampled paths needed
        assert trajectory.duration >= min(totals) - 1e-6
        assert trajectory.duration <= min(totals) * 1.5
    assert checked >= 2


def trajectory_start_bound(planner, start):
    """Time (s) by which any free segment from start has reached some candidate's pre-grasp."""
    spec = planner.parts['long_column']
    candidates = planner.candidates(planner.task, spec, spec.slots[0], 'handover')
    pre = np.array([c.paths[0].joints[0] for c in candidates])
    shifted = kinematics.shift_turns(pre, start, planner.arm.lower, planner.arm.upper)
    return 3.0 * float(np.max(np.abs(shifted - start) / planner.limits.velocity))


def test_start_a_turn_away_is_not_unwound(planner, fresh):
    start = planner.workcell.home + kinematics.TWO_PI * np.array([-1, 0, 0, 0, 0, 0])
    trajectory = planner.plan('shelf', start, slot=0)
    from_home = planner.plan('shelf', slot=0)
    assert trajectory.duration == pytest.approx(from_home.duration)
    assert np.allclose(trajectory.positions - from_home.positions, start - planner.workcell.home)


def carry_height(arm, trajectory):
    lift, release = (trajectory.waypoint(n).index for n in ('lift', 'release'))
    return kinematics.forward(arm, trajectory.positions[lift:release])[:, 2, 3].min()


def test_a_refusing_check_gets_other_chains_then_a_raised_carry(planner, fresh):
    cell = load_workcell()
    arm = planner.arm
    usual = carry_height(arm, planner.plan('short_column', slot=0))
    calls = []

    def low_carry(trajectory):
        """Refuse a sample of the carry below the usual one's lowest + 1/2 via_raise."""
        calls.append(trajectory)
        height = carry_height(arm, trajectory)
        if height < usual + cell.safety.via_raise / 2:
            raise PlanningError(f'carry too low ({height:.3f} m): link tool hits fake_box')

    planner = FetchPlanner(cell, arm, 'shelf_game', checks=[low_carry])
    trajectory = planner.plan('short_column', slot=0)
    # the next fastest chains, those of the next carry waypoint, then the raised ones
    assert 2 <= len(calls) <= 3 * CHECKED_TRIES
    assert trajectory is calls[-1]
    assert all(carry_height(arm, t) < usual + cell.safety.via_raise / 2 for t in calls[:-1])
    assert carry_height(arm, trajectory) > carry_height(arm, calls[0]) + cell.safety.via_raise / 2

    def never(trajectory):
        raise PlanningError('link j2n6s300_link_3 hits obstacle table')

    planner.checks = (never,)
    with pytest.raises(PlanningError, match='link_3 hits obstacle table'):
        planner.plan('short_column', slot=0)
    assert planner.next_slot['short_column'] == 0
    # the refusal is the reason given, also where the raised carry finds no chain at all
    for slot in range(len(planner.parts['shelf'].slots)):
        for tray in planner.workcell.tray:
            with pytest.raises(PlanningError, match='link_3 hits obstacle table'):
                planner.plan('shelf', slot=slot, destination=tray.name)


class Over:
    """A check that refuses nothing and says every refusal may be passed over."""

    def __call__(self, trajectory):
        pass

    def passes_over(self, error):
        return True


def test_when_every_try_is_refused_the_first_tries_refusal_is_the_error(planner):
    arm, via = planner.arm, planner.workcell.safety.via_raise
    unchecked = FetchPlanner(planner.workcell, arm, 'shelf_game')
    refusing = FetchPlanner(planner.workcell, arm, 'shelf_game')
    for part in ('short_column', 'long_column'):  # the next waypoint first, the raised first
        usual = carry_height(arm, unchecked.plan(part, slot=0))

        def refuse(trajectory, usual=usual):
            """A different reason for the raised chains and for the others."""
            raised = carry_height(arm, trajectory) > usual + via / 2
            raise PlanningError('link j2n6s300_link_3 hits ' + ('raised_box' if raised else 'box'))

        refusing.checks = (refuse, *([] if part == 'short_column' else [Over()]))
        with pytest.raises(PlanningError, match='hits box$'):
            refusing.plan(part, slot=0)


def carry_point(arm, trajectory):
    return kinematics.forward(arm, trajectory.positions[trajectory.waypoint('carry').index])[:3, 3]


class FirstWaypointRefused:
    """Refuses the chains of the first carry waypoint (as found without checks), not raised.

    passes_over: what the check answers to the planner's question after the refusal.
    """

    def __init__(self, arm, first, passes_over):
        self.arm, self.first, self.over = arm, first, passes_over

    def __call__(self, trajectory):
        point = carry_point(self.arm, trajectory)
        if np.allclose(point, self.first, atol=1e-3):
            raise PlanningError('link j2n6s300_link_3 hits obstacle fake_box')

    def passes_over(self, error):
        return self.over


def test_after_a_refusal_the_raised_carry_comes_first_when_a_check_says_it_may_pass_over():
    cell = load_workcell()
    arm = FetchPlanner.from_files().arm
    first = carry_point(arm, FetchPlanner(cell, arm, 'shelf_game').plan('long_column', slot=0))
    points = {}
    for over in (False, True):
        check = FirstWaypointRefused(arm, first, over)
        trajectory = FetchPlanner(cell, arm, 'shelf_game', [check]).plan('long_column', slot=0)
        points[over] = carry_point(arm, trajectory)
    assert not np.allclose(points[False][:2], first[:2], atol=1e-3)  # the next waypoint
    assert points[False][2] == pytest.approx(first[2], abs=1e-3)
    assert points[True][:2] == pytest.approx(first[:2], abs=1e-3)  # the same, raised
    assert points[True][2] == pytest.approx(first[2] + cell.safety.via_raise, abs=1e-3)


def test_a_candidate_whose_lines_break_a_limit_gives_way_to_the_next(monkeypatch):
    usual = FetchPlanner.from_files().plan('short_column', slot=0)
    planner = FetchPlanner.from_files()
    sampled = FetchPlanner._fixed_samples
    broken = []

    def first_breaks(self, candidate, entry):
        """The first candidate asked for breaks a joint limit on a line, at every entry speed."""
        if not broken or candidate is broken[0]:
            broken[:1] = [candidate]
            raise TrajectoryError('a Cartesian line cannot be timed within the limits')
        return sampled(self, candidate, entry)

    monkeypatch.setattr(FetchPlanner, '_fixed_samples', first_breaks)
    trajectory = planner.plan('short_column', slot=0)
    planner.validate(trajectory)
    assert trajectory.duration >= usual.duration
    assert not broken[0].samples

    def always_breaks(self, candidate, entry):
        raise TrajectoryError('a Cartesian line cannot be timed within the limits')

    monkeypatch.setattr(FetchPlanner, '_fixed_samples', always_breaks)
    with pytest.raises(PlanningError, match='cannot be timed within the limits'):
        planner.plan('short_column', slot=1)


def test_carry_estimate_counts_joint_1_turning_past_the_release_and_back(planner):
    lift, release = np.array([0.05, -0.5, 0.1]), np.array([0.47, 0.34, 0.02])
    between = np.array([0.4, 0.0, 0.3])  # azimuth between the lift's and the release's
    beyond = np.array([0.1, 0.4, 0.3])  # the same distance from the release, farther round
    assert np.linalg.norm(between - release) == pytest.approx(
        np.linalg.norm(beyond - release), abs=0.05
    )
    quick = carry_estimate(lift, between, release, planner.limits, 0.2)
    assert carry_estimate(lift, beyond, release, planner.limits, 0.2) > quick + 1.0


def test_a_tray_fetch_also_tries_the_quickest_carry_waypoint_not_only_the_nearest(monkeypatch):
    far = max(load_workcell().tray, key=lambda slot: slot.position[1]).name  # from the rack
    quickest = FetchPlanner.from_files().plan('short_column', slot=0, destination=far)
    monkeypatch.setattr(fetch_planner, 'PLACE_LINES', 2)
    monkeypatch.setattr(fetch_planner, 'NEAREST', 2)  # the nearest two, as before
    monkeypatch.setattr(fetch_planner, 'carry_estimate', lambda *args: 0.0)  # nearest order
    nearest = FetchPlanner.from_files().plan('short_column', slot=0, destination=far)
    # the nearest clear points lie beyond the far slot as seen from the rack: joint 1 turns past
    # (11.64 against 12.04 s; 1 s and more before the raised carry was found out of the zones)
    assert quickest.release_time < nearest.release_time - 0.3


class RangeCheck:
    """A range check that records its calls and refuses the fixed parts of refused grasps."""

    def __init__(self, refuse_all=False):
        self.calls, self.refused, self.refuse_all = [], [], refuse_all

    def __call__(self, trajectory):
        raise AssertionError('a range check is not called on the whole fetch')

    def check_range(self, trajectory, first, last):
        pre = trajectory.waypoint('pre_grasp').index
        fixed = (first, last) == (pre, len(trajectory.times) - 1)
        self.calls.append((trajectory, first, fixed))
        if not fixed:
            assert (first, last) == (0, pre)  # the free segment
            return
        grasp = np.remainder(trajectory.waypoint('grasp').positions, kinematics.TWO_PI)
        if not self.refused:
            self.refused.append(grasp)
        if self.refuse_all or any(np.allclose(grasp, g) for g in self.refused):
            raise PlanningError(f'fixed part refused from t = {trajectory.times[first]:.2f} s')


def test_a_range_check_judges_each_fixed_part_once(planner, fresh):
    check = RangeCheck()
    ranged = FetchPlanner(planner.workcell, planner.arm, 'shelf_game', checks=[check])
    first = ranged.plan('short_column', slot=0)
    assert {fixed for _, _, fixed in check.calls} == {True, False}
    # the fixed parts are judged alone, from their pre-grasp
    assert all(t.waypoint('pre_grasp').index == 0 for t, _, fixed in check.calls if fixed)
    grasp = np.remainder(first.waypoint('grasp').positions, kinematics.TWO_PI)
    assert not np.allclose(grasp, check.refused[0])  # the fastest was refused
    check.calls.clear()
    again = ranged.plan('short_column', slot=0)
    # the refused chain is skipped unchecked, the accepted one's fixed part not checked again
    assert [(t is again, fixed) for t, _, fixed in check.calls] == [(True, False)]
    assert np.array_equal(again.positions, first.positions)


def test_a_remembered_refusal_names_the_time_on_the_refused_fetch(planner, fresh):
    check = RangeCheck(refuse_all=True)
    ranged = FetchPlanner(planner.workcell, planner.arm, 'shelf_game', checks=[check])
    with pytest.raises(PlanningError, match='fixed part refused') as from_home:
        ranged.plan('long_column', slot=0)
    for start in (None, planner.plan('shelf', slot=0).positions[-1]):
        check.calls.clear()
        with pytest.raises(PlanningError, match='fixed part refused') as again:
            ranged.plan('long_column', start, slot=0)
        if start is None:  # every fixed part remembered: judged again only to name the time
            assert len(check.calls) == 1 and str(again.value) == str(from_home.value)
        trajectory, first, fixed = check.calls[-1]
        assert fixed and first > 0
        assert np.allclose(trajectory.positions[0], planner._start_state(start))
        assert str(again.value) == f'fixed part refused from t = {trajectory.times[first]:.2f} s'
    assert str(again.value) != str(from_home.value)


def test_validation_catches_tilt_and_speed_near_the_person(planner, fresh):
    trajectory = planner.plan('long_column', slot=0)
    grasp, release = (trajectory.waypoint(n).index for n in ('grasp', 'release'))
    tilted = trajectory.positions.copy()
    tilted[grasp + 5 : release - 5, 4] += 0.5  # joint 5 bends the wrist: the tool tilts
    broken = dataclasses.replace(trajectory, positions=tilted)
    with pytest.raises(PlanningError):
        planner.validate(broken)
    fast = dataclasses.replace(trajectory, sample_period=trajectory.sample_period)
    planner.validate(fast)
    slow_limit = dataclasses.replace(planner.workcell.safety, person_max_speed=0.05)
    strict = FetchPlanner.__new__(FetchPlanner)
    strict.__dict__.update(planner.__dict__)
    strict.workcell = dataclasses.replace(planner.workcell, safety=slow_limit)
    with pytest.raises(PlanningError, match=r'moves at .* m/s near the person'):
        strict.validate(trajectory)
    tilt_limit = dataclasses.replace(planner.workcell.safety, max_tilt=math.radians(0.001))
    strict.workcell = dataclasses.replace(planner.workcell, safety=tilt_limit)
    with pytest.raises(PlanningError, match='carried part tilts'):
        strict.validate(trajectory)


def test_grasp_is_top_down_above_the_slot(planner, fresh):
    trajectory = planner.plan('shelf')
    spec = planner.parts['shelf']
    slot = spec.slots[0]
    tool = kinematics.forward(
        planner.arm, trajectory.positions[trajectory.waypoint('grasp').index]
    )
    assert np.allclose(tool[:3, 3], slot.position + [0, 0, spec.grasp_height], atol=1e-3)
    assert tool[2, 2] == pytest.approx(-1.0, abs=1e-3)
    lift = kinematics.forward(planner.arm, trajectory.positions[trajectory.waypoint('lift').index])
    assert lift[2, 3] - tool[2, 3] == pytest.approx(spec.lift_height, abs=1e-3)
    assert np.allclose(
        lift[:3, :3], tool[:3, :3], atol=2e-2
    )  # the grasp rotation is kept while lifting


def test_waypoints_keep_clear_of_singularities(planner, fresh):
    margin = planner.workcell.ik.singularity_margin
    for part in planner.parts:
        waypoints = np.array([w.positions for w in planner.plan(part).waypoints])
        assert not kinematics.near_singular(waypoints, margin).any()


def test_slots_are_taken_in_turn_and_wrap_around(planner, fresh):
    names = [slot.name for slot in planner.parts['long_column'].slots]
    taken = [planner.plan('long_column').slot for _ in range(len(names) + 1)]
    assert taken == names + names[:1]


def test_warm_plans_use_the_cached_slot_solutions(planner, fresh, monkeypatch):
    built = [key for key in planner.cache if key[3:] == ('handover', 0.0, 0)]
    assert len(built) == sum(
        len(p.slots) for t in planner.workcell.tasks.values() for p in t.values()
    )

    def no_ik(*args, **kwargs):
        raise AssertionError('IK called for a cached slot')

    monkeypatch.setattr(kinematics, 'ik_candidates', no_ik)
    monkeypatch.setattr(kinematics, 'follow_path', no_ik)
    times = []
    for _ in range(5):
        started = time.perf_counter()
        planner.plan('shelf', slot=1)
        times.append(time.perf_counter() - started)
    assert np.median(times) < 0.1


@pytest.mark.parametrize(
    'part, start, message',
    [
        ('unicorn', None, "unknown part 'unicorn'"),
        ('long_board', None, "unknown part 'long_board'"),
        ('shelf', [1.0, 2.0, 3.0], 'has 3 values, expected 6'),
        ('shelf', [4.8, 2.9, float('nan'), 4.2, 1.4, 1.3], 'NaN'),
        (
            'shelf',
            [4.8, 0.1, 1.0, 4.2, 1.4, 1.3],
            'j2n6s300_joint_2 = 0.1000 rad is outside its limits',
        ),
        ('shelf', 'abc', 'not numeric'),
    ],
)
def test_bad_requests_raise_planning_error(planner, fresh, part, start, message):
    before = dict(planner.next_slot)
    with pytest.raises(PlanningError, match=message):
        planner.plan(part, start)
    assert planner.next_slot == before


def test_slot_index_out_of_range_is_refused(planner, fresh):
    with pytest.raises(PlanningError, match='out of range'):
        planner.plan('shelf', slot=5)


def test_validation_rejects_a_trajectory_missing_the_handover(planner, fresh):
    trajectory = planner.plan('shelf', slot=0)
    planner.validate(trajectory)
    index = [w.name for w in trajectory.waypoints].index('release')
    moved = dataclasses.replace(
        trajectory.waypoints[index],
        pose=kinematics.pose([0.5, -0.15, 0.352], [0.0, math.pi / 2, 0.0]),
    )
    shifted = dataclasses.replace(
        trajectory,
        waypoints=trajectory.waypoints[:index] + (moved,) + trajectory.waypoints[index + 1 :],
    )
    with pytest.raises(PlanningError, match='misses release by 2.00 mm'):
        planner.validate(shifted)
    fast = dataclasses.replace(trajectory, velocities=trajectory.velocities * 2)
    with pytest.raises(PlanningError, match='velocity limit'):
        planner.validate(fast)


def test_unreachable_slot_fails_at_load_naming_it(tmp_path):
    data = bundled_yaml()
    data['tasks']['bookcase']['connector']['slots'][1]['position'] = [1.5, -0.4, 0.0]
    cell = load_workcell(write_yaml(tmp_path, data))
    arm = kinematics.load_arm(str(bundled_path('models/j2n6s300.urdf')))
    with pytest.raises(WorkcellError, match="slot 'connector_2' of part 'connector'.*unreachable"):
        FetchPlanner(cell, arm)


@pytest.mark.parametrize(
    'edit, message',
    [
        (lambda d: d.pop('home'), 'lacks home'),
        (lambda d: d['limits'].update(velocity=[0.7] * 6), 'exceeds the hardware maximum'),
        (lambda d: d['limits'].update(jerk=[1.0] * 5), 'limits.jerk must be a list of 6 numbers'),
        (
            lambda d: d['limits'].update(acceleration=[1.0, 1.0, -1.0, 1.0, 1.0, 1.0]),
            'must be positive',
        ),
        (lambda d: d['handover'].update(postion=[0, 0, 0]), 'unknown keys: postion'),
        (
            lambda d: d['tasks']['shelf_game']['shelf']['slots'][1].update(name='shelf_1'),
            'used twice: shelf_1',
        ),
        (lambda d: d.update(default_task='kitchen'), "default_task 'kitchen'"),
        (
            lambda d: d['tasks']['shelf_game']['shelf'].update(slots=[]),
            'slots must be a non-empty list',
        ),
        (lambda d: d['tray']['slots'][0].update(name='shelf_2'), 'used twice: shelf_2'),
        (lambda d: d['tray'].update(slots=[]), 'tray.slots must be a non-empty list'),
        (lambda d: d.pop('safety'), 'lacks safety'),
        (
            lambda d: d['safety']['obstacles'][0].update(size=[1.0, 0.0, 1.0]),
            r'obstacles\[0\].size\[1\] must be positive',
        ),
        (lambda d: d['safety']['obstacles'][1].update(name='table'), 'share a name'),
        (
            lambda d: d['safety']['obstacles'][1].update(tasks=['kitchen']),
            "'storage_rack' names unknown tasks kitchen",
        ),
        (
            lambda d: d['safety']['person_zone'].update(max_speed=float('nan')),
            'max_speed must be a finite number',
        ),
        (lambda d: d['tasks']['bookcase']['connector'].pop('size'), 'connector lacks size'),
        (lambda d: d['gripper'].update(closed=2.0), 'gripper.closed must lie within'),
        (lambda d: d['gripper'].pop('withdraw'), 'gripper lacks withdraw'),
        (lambda d: d['gripper'].update(withdraw=-0.01), 'gripper.withdraw must be positive'),
        (lambda d: d['handover'].update(dwell=0.5), 'shorter than gripper.closing_time'),
        (lambda d: d['tray'].update(approach=[0, 0, 0]), 'tray.approach must not be zero'),
        (lambda d: d.update(grasp_dwell=0.1), 'unknown keys: grasp_dwell'),
    ],
)
def test_malformed_workcell_is_a_clear_error(tmp_path, edit, message):
    data = bundled_yaml()
    edit(data)
    with pytest.raises(WorkcellError, match=message):
        load_workcell(write_yaml(tmp_path, data))


def test_a_handover_not_pointing_down_is_refused(tmp_path):
    data = bundled_yaml()
    data['handover']['rpy_deg'] = [0.0, 90.0, 0.0]
    cell = load_workcell(write_yaml(tmp_path, data))
    arm = kinematics.load_arm(str(bundled_path('models/j2n6s300.urdf')))
    with pytest.raises(WorkcellError, match='must point the tool straight down'):
        FetchPlanner(cell, arm)


def test_missing_workcell_file(tmp_path):
    with pytest.raises(WorkcellError, match='cannot read workcell'):
        load_workcell(tmp_path / 'nope.yaml')


def test_bundled_path_finds_the_source_tree_files():
    for relative in (
        'config/workcell.yaml',
        'models/j2n6s300.urdf',
        'config/fetch_planner.yaml',
        'config/sim_arm.yaml',
    ):
        assert bundled_path(relative).is_file()


def test_parameter_files_have_the_ros_layout():
    for relative, node in (
        ('config/fetch_planner.yaml', 'fetch_planner_node'),
        ('config/sim_arm.yaml', 'sim_arm_node'),
    ):
        data = yaml.safe_load(bundled_path(relative).read_text())
        assert list(data) == [node] and 'workcell' in data[node]['ros__parameters']


def cli_args(tmp_path, **changes):
    values = dict(
        part='shelf',
        from_joints=None,
        out=str(tmp_path / 'plan.json'),
        plot=None,
        workcell=None,
        urdf=None,
        task=None,
    )
    values.update(changes)
    return argparse.Namespace(**values)


def test_cli_writes_the_plan_and_plot(tmp_path, monkeypatch):
    monkeypatch.setattr(FetchPlanner, 'from_files', classmethod(lambda cls, *a: FIXED_PLANNER[0]))
    start = '4.8047,2.9248,1.0020,4.2032,1.4458,1.3233'
    assert (
        plan_cli.run(cli_args(tmp_path, from_joints=start, plot=str(tmp_path / 'plan.png'))) == 0
    )
    document = json.loads((tmp_path / 'plan.json').read_text())
    assert document['joint_names'] == list(kinematics.JOINT_NAMES)
    assert [w['name'] for w in document['waypoints']] == list(CARTESIAN_WAYPOINTS)
    assert document['destination'] == 'handover'
    assert document['release_time'] < document['duration']
    assert len(document['fingers']['positions']) == len(document['points'])
    times = [p['time'] for p in document['points']]
    assert all(b > a for a, b in zip(times, times[1:])) and times[-1] == pytest.approx(
        document['duration']
    )
    assert all(
        len(p['positions']) == len(p['velocities']) == len(p['accelerations']) == 6
        for p in document['points']
    )
    handover = next(w for w in document['waypoints'] if w['name'] == 'release')
    assert handover['pose']['position'] == pytest.approx(planner_handover_position(), abs=1e-6)
    assert (tmp_path / 'plan.png').read_bytes()[:4] == b'\x89PNG'


@pytest.mark.parametrize(
    'changes, message',
    [
        ({'part': 'unicorn'}, "unknown part 'unicorn'"),
        ({'from_joints': '1,2,3'}, '6 finite comma-separated numbers'),
        ({'from_joints': 'a,b,c,d,e,f'}, '6 comma-separated numbers'),
    ],
)
def test_cli_errors_are_one_line_and_nonzero(tmp_path, capsys, monkeypatch, changes, message):
    monkeypatch.setattr(FetchPlanner, 'from_files', classmethod(lambda cls, *a: FIXED_PLANNER[0]))
    assert plan_cli.run(cli_args(tmp_path, **changes)) != 0
    error = capsys.readouterr().err.strip()
    assert (
        message in error and '\n' not in error and error.startswith('assembly_assist plan: error:')
    )
    assert not (tmp_path / 'plan.json').exists()


def test_cli_reports_a_bad_workcell(tmp_path, capsys):
    assert plan_cli.run(cli_args(tmp_path, workcell=str(tmp_path / 'missing.yaml'))) == 1
    assert 'cannot read workcell' in capsys.readouterr().err


FIXED_PLANNER = []


def planner_handover_position():
    return list(load_workcell().handover.pose[:3, 3])


@pytest.fixture(autouse=True)
def _share_planner(request):
    """Give the CLI tests the module planner instead of building a new one."""
    if 'cli' in request.node.name and not FIXED_PLANNER:
        FIXED_PLANNER.append(request.getfixturevalue('planner'))
    yield


def test_an_obstacle_in_the_way_is_avoided_by_a_raised_carry_or_named(tmp_path):
    """A box over the shelf stack: the fetch, also raised, fails naming the body and the box."""
    data = bundled_yaml()
    data['safety']['obstacles'].append(
        {'name': 'shelf_lid', 'centre': [0.32, -0.32, 0.22], 'size': [0.2, 0.2, 0.02]}
    )
    planner = FetchPlanner.from_files(write_yaml(tmp_path, data))
    with pytest.raises(CollisionError, match=r"(j2n6s300_\w+|carried shelf).*shelf_lid"):
        planner.plan('shelf', slot=0)


def test_the_long_board_reaches_the_handover_from_its_nearest_carry_waypoint():
    """Presented end-on, the long board needs neither the next carry waypoint nor a raised
    carry (along the table edge, its end came within the clearance of the upper arm)."""
    planner = FetchPlanner.from_files(task='bookcase')
    trajectory = planner.plan('long_board', slot=0)
    planner.checks[0](trajectory)  # the collision check accepts it
    fetch = ('bookcase', 'long_board', 'long_board_1', 'handover')
    assert sorted(k[4:] for k in planner.cache if k[:4] == fetch and len(k) == 6) == [(0.0, 0)]
    release = kinematics.forward(planner.arm, trajectory.waypoint('release').positions[None])
    assert release[0, :2, 0] == pytest.approx([0.0, 1.0], abs=1e-3)  # tool x along +y


def test_the_obstacles_of_a_task_are_those_of_its_cell():
    cell = load_workcell()
    names = {task: [o.name for o in cell.safety.obstacles_of(task)] for task in cell.tasks}
    assert 'storage_rack' in names['shelf_game'] and 'storage_rack' not in names['bookcase']
    assert {'table', 'tray', 'person'} <= set(names['bookcase'])


def test_the_carry_waypoints_candidates_are_solved_once_for_every_skip(planner, monkeypatch):
    """A tray slot keeps PLACE_LINES serving waypoints: skip 1 takes the second one again."""
    spec = planner.parts['shelf']
    slot, tray = spec.slots[1], planner.workcell.tray[0].name
    first = planner.candidates(planner.task, spec, slot, tray)
    solved = []
    original = planner._pair
    monkeypatch.setattr(planner, '_pair', lambda *a: solved.append(a) or original(*a))
    second = planner.candidates(planner.task, spec, slot, tray, skip=1)
    shared = [c for c in second if any(c is d for d in first)]
    assert shared and len(shared) < len(first)  # the second waypoint's, solved once
    tail = first[len(first) - len(shared) :]
    assert all(c is d for c, d in zip(second, tail))  # skip 1 starts with them
    assert len(solved) < len(second)  # only the third waypoint's pairs were timed


def fetch_or_error(planner, part, start, destination):
    """The fetch's duration (s, to the microsecond), or the name of the error refusing it."""
    try:
        return round(planner.plan(part, start, slot=0, destination=destination).duration, 6)
    except PlanningError as exc:
        return type(exc).__name__


def test_pairs_timed_on_demand_give_the_fetches_of_timing_every_pair():
    """From home, chained, and random starts, to the handover and a tray slot."""
    planner, every = FetchPlanner.from_files(), FetchPlanner.from_files()
    part, tray = 'long_column', planner.workcell.tray[0].name
    spec = planner.parts[part]
    slot = spec.slots[0]
    rng = np.random.default_rng(11)
    starts = [None] + [
        q
        for q in kinematics.random_configurations(planner.arm, 12, rng)
        if not kinematics.near_singular(q, 0.2)
    ][:5]
    for destination in ('handover', tray):
        for skip in (0, 1):
            for line in every.served_lines(every.task, spec, slot, destination, 0.0, skip):
                while line.members:
                    line.settle(line.members[0])
        lazy = planner.served_lines(planner.task, spec, slot, destination)
        assert any(line.members for line in lazy)  # some pairs are not timed from home
        for start in starts:
            expected = fetch_or_error(every, part, start, destination)
            assert fetch_or_error(planner, part, start, destination) == expected
        chained = every.plan(part, slot=0, destination=destination).positions[-1]
        expected = fetch_or_error(every, part, chained, 'handover')
        assert fetch_or_error(planner, part, chained, 'handover') == expected


@pytest.mark.parametrize('task', sorted(BUNDLED_TASKS))
def test_every_fetch_of_the_bundled_cell_plans_from_home_and_chained(task):
    """Each slot to the handover and every tray slot, from home and one after the other: the
    scheduler may ask for any of them, and a refusal would drop the part from staging."""
    planner = FetchPlanner.from_files(task=task)
    destinations = [HANDOVER] + [slot.name for slot in planner.workcell.tray]
    for part, spec in planner.parts.items():
        for slot in range(len(spec.slots)):
            start = None
            for destination in destinations:
                planner.plan(part, None, slot=slot, destination=destination)
                start = planner.plan(part, start, slot=slot, destination=destination).positions[-1]


def test_slots_of_a_stack_share_their_release_branches_and_plan_as_if_alone(planner, fresh):
    """The release poses of a part are the same for its slots at one yaw: their IK and the
    lines followed from them are solved once, and every slot's fetch is the one it gets alone."""
    tray = planner.workcell.tray[1].name
    planner.releases.clear()
    planner.cache.clear()
    solved = []
    original = planner._branches
    planner._branches = lambda problems: solved.append(len(problems)) or original(problems)
    try:
        shared = [planner.plan('shelf', slot=i, destination=tray) for i in range(3)]
    finally:
        del planner._branches
    assert len(solved) == 1  # the first slot's release poses; the grasps were solved at build
    for i, trajectory in enumerate(shared):
        planner.releases.clear()
        planner.cache.clear()
        alone = planner.plan('shelf', slot=i, destination=tray)
        assert alone.duration == trajectory.duration
        assert np.array_equal(alone.positions, trajectory.positions)
    assert len({round(t.waypoint('grasp').pose[2, 3], 4) for t in shared}) == 3  # three slots


def test_the_grasp_rotation_follows_joint_6_of_the_start(planner):
    """A column may be grasped at any of its twelve rotations: the chains solved at the first
    are turned by joint 6 to those nearest the start, and the fixed part is the same chain.
    (Without the collision check: in it, the open fingers of some rotations come within the
    clearance of the column standing next in the rack, and the next rotation is taken.)"""
    planner = FetchPlanner(planner.workcell, planner.arm, planner.task)
    spec = planner.parts['long_column']
    poses = fetch_planner.grasp_poses(spec, spec.slots[0])
    base = planner.plan('long_column', slot=0)
    rest = base.duration - base.waypoint('pre_grasp').time
    rotations = set()
    for degrees in (0, 60, 120, 180):
        start = planner.workcell.home + np.radians([0, 0, 0, 0, 0, degrees])
        trajectory = planner.plan('long_column', start, slot=0)
        planner.validate(trajectory)
        _, off = kinematics.pose_errors(poses, trajectory.waypoint('grasp').pose[None])
        assert off.min() < 1e-6  # at one of the part's rotations
        rotations.add(int(np.argmin(off)))
        fixed = trajectory.duration - trajectory.waypoint('pre_grasp').time
        assert fixed == pytest.approx(rest, abs=0.011)  # the same chain, turned
        pre = trajectory.waypoint('pre_grasp').index
        turn = trajectory.positions[pre:] - base.positions[base.waypoint('pre_grasp').index :]
        whole = np.round(turn[:, :5] / kinematics.TWO_PI) * kinematics.TWO_PI
        assert np.allclose(turn[:, :5], whole)  # joints 1-5: the same, whole turns aside
        assert np.ptp(turn[:, 5]) < 1e-9  # joint 6 turned by one constant
    assert len(rotations) == 4


def test_another_tool_rotation_of_a_checked_chain_checks_only_the_hand_again(planner, fresh):
    """The fixed part passed the collision check at one rotation: at another only the pairs of
    the bodies joint 6 turns are checked (`check_range_turned`), and the fetch is the same."""
    checker = next(c for c in planner.checks if hasattr(c, 'check_range_turned'))
    calls = []
    spec = planner.parts['long_column']
    planner.cache.clear()
    planner.grasps.pop((planner.task, 'long_column', spec.slots[0].name))
    planner.plan('long_column', slot=0)  # from home: the full check of its chain
    start = planner.workcell.home + np.radians([0, 0, 0, 0, 0, 90])
    original = checker.check_range_turned
    checker.check_range_turned = lambda *args: calls.append(args) or original(*args)
    try:
        turned = planner.plan('long_column', start, slot=0)
    finally:
        del checker.check_range_turned
    assert calls  # the chain at the rotation nearest the new start, hand and fingers only
    planner.validate(turned)
    checker(turned)  # the whole check agrees


def test_validation_judges_a_chain_once_for_every_tool_rotation(planner, fresh):
    """Validation's verdict on a fixed part holds at every rotation (joint 6 turned): a chain
    collision-checked at several rotations is validated once per entry speed, before it is
    checked."""
    spec = planner.parts['long_column']
    planner.cache.clear()
    planner.grasps.pop((planner.task, 'long_column', spec.slots[0].name))
    original, fixed_parts = planner._check_samples, []

    def counting(trajectory, first, last):
        if trajectory.waypoint('pre_grasp').index == 0:  # a fixed part alone
            fixed_parts.append(trajectory)
        return original(trajectory, first, last)

    planner._check_samples = counting
    try:
        for degrees in (0, 60, 120, 180):
            start = planner.workcell.home + np.radians([0, 0, 0, 0, 0, degrees])
            planner.validate(planner.plan('long_column', start, slot=0))
        validation = planner._check_samples
        lines = [  # the nearest carry waypoint's (its fastest chains refused), the next, raised
            line
            for raise_by, skip in ((0.0, 0), (0.0, 1), (planner.workcell.safety.via_raise, 0))
            for line in planner.served_lines(
                planner.task, spec, spec.slots[0], HANDOVER, raise_by, skip
            )
        ]
    finally:
        del planner._check_samples
    several = validations = 0
    for candidate in (c for line in lines for c in line.timed):
        for entry in candidate.durations:
            keys = [k for k in candidate.verdicts if k[0] == entry]
            checked = {k[2] for k in keys if k[1] != validation}
            validated = [k[2:] for k in keys if k[1] == validation]
            assert validated in ([], [(None, ())])
            if checked:
                assert validated == [(None, ())]
            several += len(checked) > 1
            validations += len(validated)
    assert several  # some chain was checked at more than one rotation
    assert len(fixed_parts) == validations  # each validated once


def test_a_refusal_standing_at_every_tool_rotation_is_not_judged_again(planner, fresh):
    """The long column's fastest chains are refused for the carried column, which no tool
    rotation moves: a plan from a start that takes them at other rotations checks none again."""
    spec = planner.parts['long_column']
    checker = next(c for c in planner.checks if hasattr(c, 'holds_when_turned'))
    planner.cache.clear()
    planner.grasps.pop((planner.task, 'long_column', spec.slots[0].name))
    refused, checked = [], []

    def recording(trajectory, first, last, hints=()):
        grasp = np.remainder(trajectory.waypoint('grasp').positions[:5], kinematics.TWO_PI)
        chain = np.append(grasp, np.linalg.norm(trajectory.velocities[0]))  # and entry speed
        checked.append(chain)
        try:
            original(trajectory, first, last, hints)
        except CollisionError as error:
            if checker.holds_when_turned(error):
                refused.append(chain)
            raise

    original = checker.judge_range  # how the planner judges fixed parts
    checker.judge_range = recording
    try:
        planner.plan('long_column', slot=0)
        assert refused
        checked.clear()
        start = planner.workcell.home + np.radians([0, 0, 0, 0, 0, 120])
        fetch = planner.plan('long_column', start, slot=0)
    finally:
        del checker.judge_range
    assert not [q for q in checked if any(np.allclose(q, r, atol=1e-9) for r in refused)]
    planner.validate(fetch)
    checker(fetch)


def test_a_chain_refused_at_one_tool_rotation_is_still_tried_at_the_others(planner):
    """A check that refuses some hand orientations (as a finger collision would) leaves the
    chain's other rotations: each start gets a fetch, as fast as without the check."""
    spec = planner.parts['long_column']
    poses = fetch_planner.grasp_poses(spec, spec.slots[0])

    class EvenRotations:
        """Refuses the long column's fixed part when grasped at an even rotation index."""

        def __call__(self, trajectory):
            pass

        def check_range(self, trajectory, first, last):
            grasp = trajectory.waypoint('grasp')
            if trajectory.part == 'long_column' and first <= grasp.index <= last:
                _, off = kinematics.pose_errors(poses, grasp.pose[None])
                if int(np.argmin(off)) % 2 == 0:
                    raise PlanningError('a finger hits the rack (test)')

    picky = FetchPlanner(planner.workcell, planner.arm, 'shelf_game', checks=[EvenRotations()])
    free = FetchPlanner(planner.workcell, planner.arm, 'shelf_game')
    for degrees in range(0, 360, 45):
        start = planner.workcell.home + np.radians([0, 0, 0, 0, 0, degrees])
        fetch = picky.plan('long_column', start, slot=0)
        _, off = kinematics.pose_errors(poses, fetch.waypoint('grasp').pose[None])
        assert int(np.argmin(off)) % 2 == 1
        # every other rotation is left: joint 6's free move at most 30 degrees longer
        assert fetch.duration <= free.plan('long_column', start, slot=0).duration + 0.6


def test_a_remembered_refusal_of_a_line_beyond_a_limit_stays_a_planning_error():
    """Found again on the fetch, a fixed part whose line breaks a limit raises TrajectoryError
    while assembling: the refusal still reports a PlanningError (the node catches those)."""

    def again():
        raise TrajectoryError('a Cartesian line cannot be timed within the limits')

    error = fetch_planner.Refusal(PlanningError('remembered'), again).error()
    assert isinstance(error, PlanningError)
    assert 'cannot be timed' in str(error)


def test_a_fetch_keeps_clear_of_the_parts_on_the_tray_and_remembers_them_apart(planner):
    """A staged part in the way refuses the fetch; the same fetch with the tray empty passes."""
    cell = planner.workcell
    beside = next(s for s in cell.tray if s.name == 'tray_2')
    extra = dataclasses.replace(
        beside, name='tray_next', position=beside.position + [0.0, 0.155, 0.0]
    )  # 5 mm beside the 0.15 m wide shelf put down on tray_2
    cell = dataclasses.replace(cell, tray=(*cell.tray, extra))
    tight = FetchPlanner(
        cell, planner.arm, 'shelf_game', (CollisionChecker(planner.arm, cell, 'shelf_game'),)
    )
    with pytest.raises(CollisionError, match='shelf staged on tray_next'):
        tight.plan('shelf', slot=0, destination='tray_2', staged={'tray_next': 'shelf'})
    empty = tight.plan('shelf', slot=0, destination='tray_2')
    assert empty.staged == ()
    kept = tight.plan('shelf', slot=0, destination='tray_2', staged={'tray_next': None})
    assert np.array_equal(kept.positions, empty.positions)
    with pytest.raises(CollisionError, match='shelf staged on tray_next'):
        tight.plan('shelf', slot=0, destination='tray_2', staged=[('tray_next', 'shelf')])
    far = tight.plan('shelf', slot=0, destination='tray_1', staged={'tray_3': 'short_column'})
    assert far.staged == (('tray_3', 'short_column'),)


@pytest.mark.parametrize(
    'staged, message',
    [
        ({'tray_9': 'shelf'}, "unknown tray slot 'tray_9'"),
        ({'tray_1': 'anvil'}, "unknown part 'anvil'"),
        ({'tray_2': 'shelf'}, "tray slot 'tray_2' is taken: shelf"),
        ('tray_1', 'not {tray slot: part type}'),
        (3, 'not {tray slot: part type}'),
    ],
)
def test_bad_staged_parts_are_refused(fresh, staged, message):
    with pytest.raises(PlanningError, match=message):
        fresh.plan('shelf', destination='tray_2', staged=staged)
    assert fresh.next_slot['shelf'] == 0
    if 'taken' not in message:  # the way home has no destination
        with pytest.raises(PlanningError, match=message):
            fresh.plan_home(None, staged)
