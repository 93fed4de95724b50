"""Collision checks: the URDF's geometry and fingers, the bounds, and real fetches against FCL."""

from __future__ import annotations

import dataclasses
import math
import xml.etree.ElementTree as ElementTree

import numpy as np
import pytest

from assembly_assist.io.resources import ARM_URDF, bundled_path
from assembly_assist.planner import collision, fetch_planner, kinematics
from assembly_assist.planner.collision import CollisionChecker, CollisionError
from assembly_assist.planner.fetch_planner import FetchPlanner, PlanningError
from assembly_assist.planner.workcell import Obstacle, WorkcellError

URDF = str(bundled_path(ARM_URDF))


@pytest.fixture(scope='module')
def shelf_planner():
    return FetchPlanner.from_files(task='shelf_game')


@pytest.fixture(scope='module')
def bookcase_planner():
    return FetchPlanner.from_files(task='bookcase')


@pytest.fixture(scope='module')
def checker(shelf_planner):
    return CollisionChecker(shelf_planner.arm, shelf_planner.workcell, 'shelf_game')


@pytest.fixture(scope='module')
def fetch(shelf_planner):
    return shelf_planner.plan('short_column', slot=0)


def with_obstacles(workcell, obstacles):
    safety = dataclasses.replace(workcell.safety, obstacles=tuple(obstacles))
    return dataclasses.replace(workcell, safety=safety)


def reference(checker, trajectory, labels=None, first=0, last=None):
    """Brute force over every sample: (smallest distance - clearance, earliest colliding time).

    FCL at every sample first..last of every pair whose proven lower bound is within 5 cm of
    its clearance.
    """
    last = len(trajectory.times) - 1 if last is None else last
    bodies, objects, pairs = checker.scene(trajectory)
    poses = checker._poses(bodies, trajectory.positions)
    geometry = collision.body_geometry(bodies)
    smallest, earliest = math.inf, math.inf
    for a, b, box, segments in pairs:
        if labels and bodies[b].label not in labels:
            continue
        for lo, hi, keep in segments:
            samples = np.arange(max(lo, first), min(hi, last) + 1)
            if not len(samples):
                continue
            n = len(samples)
            lower, _ = checker.bounds(
                poses[samples, a],
                poses[samples, b],
                geometry,
                np.full(n, a),
                np.full(n, b),
                np.full(n, box),
            )
            for s in samples[lower - keep < 0.05]:
                gap = checker._distance(objects, a, b, poses[s]) - keep
                smallest = min(smallest, gap)
                if gap <= 0.0:
                    earliest = min(earliest, float(trajectory.times[s]))
    return smallest, earliest


def assert_verdict_of_brute_force(checker, trajectory):
    """The check refuses a fetch at the earliest colliding sample brute force finds, or passes."""
    gap, earliest = reference(checker, trajectory)
    if gap <= 0.0:
        with pytest.raises(CollisionError) as caught:
            checker(trajectory)
        assert caught.value.time == pytest.approx(earliest)
    else:
        assert checker(trajectory) is None


# --- the URDF -----------------------------------------------------------------------------


def test_urdf_keeps_the_six_joint_ik_chain():
    arm = kinematics.load_arm(URDF)
    assert arm.joint_names == kinematics.JOINT_NAMES


def test_urdf_has_the_three_kinova_fingers_on_link_6():
    root = ElementTree.parse(URDF).getroot()
    joints = {j.get('name'): j for j in root.iter('joint')}
    for i in (1, 2, 3):
        finger = joints[f'j2n6s300_joint_finger_{i}']
        assert finger.get('type') == 'revolute'
        assert finger.find('parent').get('link') == 'j2n6s300_link_6'
        limit = finger.find('limit')
        assert (float(limit.get('lower')), float(limit.get('upper'))) == (0.0, 1.51)
        tip = joints[f'j2n6s300_joint_finger_tip_{i}']
        assert tip.find('parent').get('link') == f'j2n6s300_link_finger_{i}'


def test_every_link_but_the_tool_has_collision_geometry():
    model = collision.load_arm_model(URDF)
    links = {link for link, _ in model.shapes}
    expected = {f'j2n6s300_link_{i}' for i in range(1, 7)} | {'j2n6s300_link_base'}
    expected |= {f'j2n6s300_link_finger{t}_{i}' for t in ('', '_tip') for i in (1, 2, 3)}
    assert links == expected
    for _, shape in model.shapes:
        assert 0.01 < shape.dimensions[0] < 0.07  # radii from the kinova-ros meshes


def test_our_forward_kinematics_places_the_tool_as_the_planner_does(shelf_planner):
    model = collision.load_arm_model(URDF)
    q = kinematics.random_configurations(shelf_planner.arm, 50, np.random.default_rng(1))
    np.testing.assert_allclose(
        model.link_poses(q)[kinematics.TOOL_LINK],
        kinematics.forward(shelf_planner.arm, q),
        atol=1e-6,  # pytorch-kinematics builds its joint origins in float32, then casts
    )


def tree_walk(model, q):
    """Every link's pose by walking the joint tree from the root, joint by joint."""
    poses = {model.root: np.broadcast_to(np.eye(4), (len(q), 4, 4))}
    for joint in model.joints:
        if joint.name in kinematics.JOINT_NAMES:
            angle = q[:, kinematics.JOINT_NAMES.index(joint.name)]
        else:
            angle = np.array([collision.FINGER_ANGLE if joint.kind != 'fixed' else 0.0])
        turned = joint.origin @ collision._turn(joint.axis, angle)
        poses[joint.child] = poses[joint.parent] @ turned
    return poses


def test_bodies_are_placed_as_the_joint_tree_places_their_links(checker, fetch):
    bodies, _, _ = checker.scene(fetch)
    q = kinematics.random_configurations(kinematics.load_arm(URDF), 30, np.random.default_rng(6))
    links = tree_walk(checker.model, q)
    placed = checker.model.link_poses(q)
    assert set(placed) == set(links)
    assert all(np.allclose(placed[link], links[link], atol=1e-12) for link in links)
    fixed = np.eye(4)[None].repeat(30, axis=0)
    expected = np.stack(
        [(links[b.link] if b.link else fixed) @ b.shape.origin for b in bodies], axis=1
    )
    assert np.allclose(checker._poses(bodies, q), expected, atol=1e-12)
    frames = checker.model.arm_frames(q)
    for k, name in enumerate(kinematics.JOINT_NAMES):
        child = next(j.child for j in checker.model.joints if j.name == name)
        assert np.allclose(frames[:, k + 1], links[child], atol=1e-12)


def test_unreadable_or_wrong_urdf_is_refused(tmp_path, shelf_planner):
    with pytest.raises(kinematics.KinematicsError, match='cannot read'):
        collision.load_arm_model(tmp_path / 'missing.urdf')
    other = tmp_path / 'other.urdf'
    other.write_text(open(URDF).read().replace('xyz="0 -0.410 0"', 'xyz="0 -0.500 0"'))
    with pytest.raises(kinematics.KinematicsError, match='does not place'):
        CollisionChecker(shelf_planner.arm, shelf_planner.workcell, urdf=str(other))


def test_the_withdraw_must_lift_the_open_fingers_clear_of_the_part(shelf_planner):
    cell = shelf_planner.workcell
    checker = CollisionChecker(shelf_planner.arm, cell, 'shelf_game')
    depth = checker.hand_depth(np.asarray(cell.home)[None])
    assert 0.010 < depth < 0.020  # the open fingertips, about 14 mm beyond the tool
    assert cell.gripper.withdraw >= depth + checker.clearance
    short = dataclasses.replace(cell.gripper, withdraw=depth + checker.clearance - 1e-3)
    with pytest.raises(WorkcellError, match='gripper.withdraw .* open hand'):
        CollisionChecker(shelf_planner.arm, dataclasses.replace(cell, gripper=short))


# --- the bounds ---------------------------------------------------------------------------


def test_segment_distance_matches_dense_sampling():
    rng = np.random.default_rng(2)
    p1, d1, p2, d2 = (rng.normal(size=(200, 3)) * 0.2 for _ in range(4))
    d2[:20] = 0.0  # points
    d2[20:40] = d1[20:40] * 0.5  # parallel
    got = collision._segment_distance(p1, d1, p2, d2)
    s = np.linspace(0.0, 1.0, 301)
    for i in range(len(p1)):
        a = p1[i] + s[:, None] * d1[i]
        b = p2[i] + s[:, None] * d2[i]
        dense = np.min(np.linalg.norm(a[:, None] - b[None], axis=-1))
        step = (np.linalg.norm(d1[i]) + np.linalg.norm(d2[i])) / 300
        assert dense - step - 1e-12 <= got[i] <= dense + 1e-12


def test_bounds_hold_fcl_distances_between(checker, fetch):
    bodies, objects, pairs = checker.scene(fetch)
    geometry = collision.body_geometry(bodies)
    q = kinematics.random_configurations(kinematics.load_arm(URDF), 40, np.random.default_rng(3))
    poses = checker._poses(bodies, q)
    checked = 0
    for a, b, box, _ in pairs:
        lower, upper = checker.bounds(
            poses[:, a],
            poses[:, b],
            geometry,
            np.full(len(q), a),
            np.full(len(q), b),
            np.full(len(q), box),
        )
        for s in range(len(q)):
            exact = checker._distance(objects, a, b, poses[s])
            if exact > 0.0:  # FCL's value inside a contact is not a distance
                assert lower[s] <= exact + 1e-9 <= upper[s] + 2e-9
                checked += 1
    assert checked > 1000


def surface_points(shape):
    """Points (P, 3) in the shape frame on which its displacement is largest."""
    if shape.kind == 'box':
        corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
        return corners * np.array(shape.dimensions) / 2.0
    if shape.kind == 'sphere':
        u = np.random.default_rng(4).normal(size=(64, 3))
        return shape.dimensions[0] * u / np.linalg.norm(u, axis=1, keepdims=True)
    radius, length = shape.dimensions
    angle = np.linspace(0.0, 2.0 * math.pi, 32, endpoint=False)
    rim = np.stack([radius * np.cos(angle), radius * np.sin(angle)], axis=1)
    return np.concatenate(
        [np.hstack([rim, np.full((32, 1), z)]) for z in (-length / 2.0, length / 2.0)]
    )


def test_sweep_bound_is_never_below_the_true_displacement(checker, fetch):
    """On random jerky trajectories, dense FK of every shape's points stays within the bound."""
    bodies, _, _ = checker.scene(fetch)
    bodies = [b for b in bodies if b.link]  # the arm's shapes and the carried part
    arm = kinematics.load_arm(URDF)
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(8):
        start = kinematics.random_configurations(arm, 1, rng)[0]
        speeds = rng.uniform(-0.8, 0.8, size=(400, 6)) * (rng.random((400, 6)) < 0.7)
        q = start + np.cumsum(speeds * 0.01 * rng.uniform(0.2, 3.0), axis=0)
        begin = rng.integers(0, 300, size=12)
        end = begin + rng.integers(1, 100, size=12)
        bound = checker.sweep_bounds(bodies, q, begin, end)
        poses = checker._poses(bodies, q)
        for i, body in enumerate(bodies):
            points = surface_points(body.shape)
            placed = poses[:, i, :3, :3] @ points.T + poses[:, i, :3, 3:4]  # (N, 3, P)
            for e, (a, b) in enumerate(zip(begin, end)):
                moved = np.linalg.norm(placed[a : b + 1] - placed[a], axis=1).max()
                assert moved <= bound[e, i] + 1e-12, (body.label, a, b)
                worst = max(worst, moved / max(bound[e, i], 1e-12))
    assert worst > 0.2  # the bound is not vacuous


def test_axis_distances_are_never_below_the_exact_ones(checker):
    """The expanded form, padded by AXIS_ROUNDING, against |(c - o) x d| per joint axis."""
    arm = kinematics.load_arm(URDF)
    q = kinematics.random_configurations(arm, 200, np.random.default_rng(8))
    frames = checker.model.arm_frames(q)
    rng = np.random.default_rng(9)
    centres = np.concatenate(  # points anywhere in reach, and points on every axis
        [rng.uniform(-1.0, 1.0, size=(200, 5, 3)), frames[:, 1:, :3, 3]], axis=1
    )
    got = checker.axis_distances(frames, centres)
    for j in range(6):
        origin = frames[:, j + 1, :3, 3]
        direction = frames[:, j + 1, :3, :3] @ checker.axis_directions[j]
        exact = np.linalg.norm(np.cross(centres - origin[:, None], direction[:, None]), axis=-1)
        assert np.all(got[..., j] >= exact)
        assert np.all(got[..., j] <= exact + 2.0 * collision.AXIS_ROUNDING)


# --- real fetches -------------------------------------------------------------------------


@pytest.mark.parametrize(
    'task, part',
    [('shelf_game', 'long_column'), ('shelf_game', 'shelf'), ('bookcase', 'connector')],
)
def test_verdict_on_real_fetches_equals_brute_force(request, task, part):
    planner = request.getfixturevalue(
        'shelf_planner' if task == 'shelf_game' else 'bookcase_planner'
    )
    checker = CollisionChecker(planner.arm, planner.workcell, task)
    assert_verdict_of_brute_force(checker, planner.plan(part, slot=0))


def test_an_obstacle_in_the_way_of_a_fetch_is_caught(shelf_planner, fetch):
    lift, release = fetch.waypoint('lift').index, fetch.waypoint('release').index
    middle = (lift + release) // 2
    tool = kinematics.forward(shelf_planner.arm, fetch.positions[middle])[:3, 3]
    block = Obstacle('block', tool, np.array([0.05, 0.05, 0.05]))
    cell = with_obstacles(shelf_planner.workcell, [block])
    checker = CollisionChecker(shelf_planner.arm, cell, 'shelf_game')
    with pytest.raises(CollisionError, match='block') as caught:
        checker(fetch)
    error = caught.value
    assert error.obstacle == 'block'
    assert error.body.startswith('j2n6s300_link') or error.body == 'carried short_column'
    assert error.time == pytest.approx(reference(checker, fetch, labels={'block'})[1])
    assert error.time <= fetch.times[middle]
    assert isinstance(error, PlanningError)


def test_a_state_is_checked_as_a_free_segment_starts(checker, shelf_planner, fetch):
    """check_state judges one configuration by the free segment's pairs, staged parts too."""
    home = shelf_planner.workcell.home
    assert checker.check_state(home).samples == 1
    with pytest.raises(CollisionError, match='table') as caught:
        checker.check_state([2.0, 5.11, 2.98, 4.36, 0.67, 0.66])  # link 3 on the table
    assert caught.value.time == 0.0
    middle = fetch.waypoint('pre_grasp').index // 2
    tool = kinematics.forward(shelf_planner.arm, fetch.positions[middle])[:3, 3]
    block = Obstacle('block', tool, np.array([0.02, 0.02, 0.02]))  # some samples clear of it
    blocked = CollisionChecker(
        shelf_planner.arm, with_obstacles(shelf_planner.workcell, [block]), 'shelf_game'
    )


    def obstacle_named(check, *args):
        try:
            check(*args)
        except CollisionError as exc:
            return exc.obstacle
        return None

    verdicts = set()
    for sample in range(0, fetch.waypoint('pre_grasp').index + 1, 10):  # the free segment's
        expected = obstacle_named(blocked.check_range, fetch, sample, sample)
        at = fetch.positions[sample]
        assert obstacle_named(blocked.check_state, at, fetch.staged, fetch.slot) == expected
        verdicts.add(expected)
    assert verdicts == {None, 'block'}


def test_a_range_check_gives_the_whole_checks_verdict_on_its_samples(shelf_planner, fetch):
    """A block in the carry's way: each sample range is judged as brute force judges it."""
    lift, release = fetch.waypoint('lift').index, fetch.waypoint('release').index
    middle = (lift + release) // 2
    tool = kinematics.forward(shelf_planner.arm, fetch.positions[middle])[:3, 3]
    block = Obstacle('block', tool, np.array([0.05, 0.05, 0.05]))
    checker = CollisionChecker(
        shelf_planner.arm, with_obstacles(shelf_planner.workcell, [block]), 'shelf_game'
    )
    last = len(fetch.times) - 1
    marks = [w.index for w in fetch.waypoints]
    ranges = [(0, marks[0]), (marks[0], last), (0, lift), (lift, last), (middle, last)]
    ranges += [(middle - 7, middle + 3), (middle, middle), (release, last), (3, 3 + 137)]
    caught = 0
    for first, end in ranges:
        gap, earliest = reference(checker, fetch, first=first, last=end)
        if gap <= 0.0:
            with pytest.raises(CollisionError, match='block') as error:
                checker.check_range(fetch, first, end)
            assert error.value.time == pytest.approx(earliest), (first, end)
            caught += 1
        else:
            assert checker.check_range(fetch, first, end) is None, (first, end)
    assert 3 <= caught < len(ranges)
    with pytest.raises(PlanningError, match='not in the fetch'):
        checker.check_range(fetch, 10, last + 1)


def test_an_obstacle_a_hair_beyond_the_clearance_is_no_false_alarm(shelf_planner, fetch):
    """A box lowered onto the carry path: passes 0.5 mm outside the clearance, fails inside."""
    release = fetch.waypoint('release').index
    tool = kinematics.forward(shelf_planner.arm, fetch.positions[release - 100])[:3, 3]
    clearance = shelf_planner.workcell.safety.clearance

    def placed(height):
        box = Obstacle('lid', tool + np.array([0.0, 0.0, height]), np.array([0.3, 0.3, 0.02]))
        cell = with_obstacles(shelf_planner.workcell, [box])
        checker = CollisionChecker(shelf_planner.arm, cell, 'shelf_game')
        return checker, reference(checker, fetch, labels={'lid'})[0]

    low, high = 0.0, 0.5  # gap < 0 at low, > 0 at high
    assert placed(low)[1] < 0.0 < placed(high)[1]
    for _ in range(30):
        middle = (low + high) / 2.0
        checker, gap = placed(middle)
        if 0.0005 <= gap <= 0.001:
            break
        low, high = (middle, high) if gap < 0.0005 else (low, middle)
    assert 0.0005 <= gap <= 0.001
    assert checker(fetch) is None
    checker, gap = placed(middle - 0.002)
    assert gap <= 0.0
    with pytest.raises(CollisionError, match='lid'):
        checker(fetch)
    assert clearance > 0.0


def test_the_part_to_be_grasped_is_an_obstacle_until_the_grasp(checker, fetch):
    """Before the grasp the part stands in its slot: every link keeps the clearance from it
    until the grasp, the hand and fingers until the waypoint before it (then they close around
    it). At the grasp joints, as a start, the hand is in it."""
    grasp, pre = fetch.waypoint('grasp').index, fetch.waypoint('pre_grasp').index
    with pytest.raises(CollisionError, match=r'in short_column_1 \(to be grasped\)'):
        checker.check_state(fetch.positions[grasp], fetch.staged, fetch.slot)
    checker.check_state(fetch.positions[0], fetch.staged, fetch.slot)  # home is clear of it
    bodies, _, pairs = checker.scene(fetch)
    standing = [i for i, body in enumerate(bodies) if body.label.endswith('(to be grasped)')]
    label = 'short_column in short_column_1 (to be grasped)'
    assert [bodies[i].label for i in standing] == [label]
    segments = {bodies[a].link: s for a, b, _, s in pairs if b == standing[0]}
    assert set(segments) == {checker.bodies[i].link for i in checker.moving}
    for link, kept in segments.items():
        until = pre if link in collision.HOLDING_LINKS else grasp
        assert kept == [(0, until, checker.clearance)], link
    free_bodies, _, free = checker.scene(fetch, 0, pre)  # the free segment: to the pre-grasp
    k = [body.label for body in free_bodies].index(bodies[standing[0]].label)
    kept = {free_bodies[a].link: s for a, b, _, s in free if b == k}
    assert kept == {checker.bodies[i].link: [(0, pre, checker.clearance)] for i in checker.moving}
    assert checker(fetch) is None  # the fetch itself: the hand closes around it


def test_the_part_is_exempt_from_its_support_only_while_it_leaves_it(checker, fetch):
    bodies, _, pairs = checker.scene(fetch)
    grasp, release = fetch.waypoint('grasp').index, fetch.waypoint('release').index
    lift = fetch.waypoint('lift').index
    by_label = {(bodies[a].label, bodies[b].label): segments for a, b, _, segments in pairs}
    rack = by_label[('carried short_column', 'storage_rack')]
    assert rack == [(lift, release, checker.clearance)]  # the column stands in the rack
    assert by_label[('carried short_column', 'person')] == [(grasp, release, checker.clearance)]
    tip = by_label[('j2n6s300_link_finger_tip_1', 'storage_rack')]
    assert (fetch.waypoint('pre_grasp').index, lift, 0.0) in tip  # may come close, not touch
    assert ('j2n6s300_link_base', 'table') not in by_label  # mounted on it
    assert ('carried short_column', 'j2n6s300_link_6') not in by_label  # holding it


def test_the_part_put_down_is_an_obstacle_to_the_hand_from_the_withdraws_end(
    shelf_planner, checker
):
    fetch = shelf_planner.plan('long_column', slot=0, destination='tray_2')
    bodies, _, pairs = checker.scene(fetch)
    by_label = {(bodies[a].label, bodies[b].label): seg for a, b, _, seg in pairs}
    release, withdrawn = fetch.waypoint('release').index, fetch.waypoint('withdrawn').index
    end, c = len(fetch.times) - 1, checker.clearance
    placed = bodies[[b.label for b in bodies].index('long_column put down')]
    spec = shelf_planner.parts['long_column']
    below = spec.grasp_height - spec.size[2] / 2  # the column's centre below the grasp point
    centre = fetch.waypoint('release').pose[:3, 3] - [0.0, 0.0, below]
    assert np.allclose(placed.offset[:3, 3], centre, atol=1e-3)  # standing where released
    assert np.allclose(placed.shape.dimensions, spec.size)
    assert by_label[('j2n6s300_link_finger_tip_1', 'long_column put down')] == [
        (withdrawn, end, c)
    ]
    assert by_label[('j2n6s300_link_4', 'long_column put down')] == [(release, end, c)]
    shelf = shelf_planner.plan('shelf', slot=0, destination='tray_1')
    bodies = checker.scene(shelf)[0]
    board = bodies[[b.label for b in bodies].index('shelf put down')]
    size = shelf_planner.parts['shelf'].size  # x along the yaw of 90 degrees: base y
    assert np.allclose(board.shape.dimensions, [size[1], size[0], size[2]])
    assert checker(fetch) is None  # the open hand rises off the column's top
    assert_verdict_of_brute_force(checker, fetch)
    # the hand going back down onto the column after the withdraw is caught
    back = fetch.positions.copy()
    back[-20:] = fetch.positions[release]
    with pytest.raises(CollisionError, match='long_column put down') as caught:
        checker(dataclasses.replace(fetch, positions=back))
    assert caught.value.time >= fetch.times[withdrawn]


def test_stats_say_not_every_sample_was_checked(checker, fetch):
    stats = checker.check(fetch)
    assert stats.samples < len(fetch.times) / 5


def test_bad_fetches_are_refused(checker, fetch):
    no_grasp = dataclasses.replace(
        fetch, waypoints=tuple(w for w in fetch.waypoints if w.name != 'grasp')
    )
    with pytest.raises(PlanningError, match='no grasp'):
        checker(no_grasp)
    with pytest.raises(PlanningError, match='unknown part'):
        checker(dataclasses.replace(fetch, part='anvil'))
    with pytest.raises(PlanningError, match='no slot'):
        checker(dataclasses.replace(fetch, slot='nowhere'))


def moved(parts, slot_name, **changes):
    """The task's part types with one slot's position or yaw changed."""
    return {
        name: dataclasses.replace(
            part,
            slots=tuple(
                dataclasses.replace(slot, **changes) if slot.name == slot_name else slot
                for slot in part.slots
            ),
        )
        for name, part in parts.items()
    }


def test_parts_in_storage_may_stack_but_not_overlap(shelf_planner):
    parts = shelf_planner.workcell.tasks['shelf_game']
    collision.check_storage(parts, 'shelf_game')  # five shelves stacked, touching
    shelf_2 = next(s for s in parts['shelf'].slots if s.name == 'shelf_2')
    within = moved(parts, 'shelf_2', position=shelf_2.position - [0.0, 0.0, 0.0008])
    collision.check_storage(within, 'shelf_game')  # 0.8 mm into the one below: tolerated
    sunk = moved(parts, 'shelf_2', position=shelf_2.position - [0.0, 0.0, 0.0015])
    with pytest.raises(WorkcellError, match="'shelf_2' and 'shelf_3' overlap"):
        collision.check_storage(sunk, 'shelf_game')


def test_a_stored_part_takes_the_space_of_its_box_at_the_slots_yaw(shelf_planner):
    """A shelf (0.15 x 0.30 m) 0.12 m in front of a column: clear with its short side towards
    the column, in the column's space when turned to face it with its long side."""
    parts = shelf_planner.workcell.tasks['shelf_game']
    column = next(s for s in parts['long_column'].slots if s.name == 'long_column_2')
    front = column.position - [0.0, 0.12, 0.0]
    collision.check_storage(
        moved(parts, 'shelf_5', position=front, yaw=math.radians(90.0)), 'shelf_game'
    )
    with pytest.raises(WorkcellError, match="'long_column_2' and 'shelf_5' overlap"):
        collision.check_storage(moved(parts, 'shelf_5', position=front, yaw=0.0), 'shelf_game')


def test_a_workcell_with_overlapping_storage_gets_no_checker(shelf_planner):
    cell = shelf_planner.workcell
    parts = cell.tasks['bookcase']
    long_board = next(s for s in parts['long_board'].slots if s.name == 'long_board_2')
    onto = moved(parts, 'short_board_2', position=long_board.position)
    crowded = dataclasses.replace(cell, tasks={**cell.tasks, 'bookcase': onto})
    with pytest.raises(WorkcellError, match='task bookcase: the parts in storage slots'):
        CollisionChecker(shelf_planner.arm, crowded, 'bookcase')


def test_parts_left_in_storage_are_obstacles_but_those_taken_before_in_turn(shelf_planner):
    """Every storage slot holds its part but the grasped one and those of its type taken
    before it in turn (a stack from the top): the shelves below the one taken are one box, an
    obstacle that supports it, the shelves above it are gone (the grasped one stands in its
    slot until the grasp, a box of its own); without a part every slot is full."""
    checker = CollisionChecker(shelf_planner.arm, shelf_planner.workcell, 'shelf_game')
    fetch = shelf_planner.plan('shelf', slot=2)  # shelf_3, the middle of the stack
    bodies, _, pairs = checker.scene(fetch)
    stored = {b.label for b in bodies if ' in ' in b.label}
    assert stored == {
        'long_column in long_column_1', 'long_column in long_column_2',
        'short_column in short_column_1', 'short_column in short_column_2',
        'shelf in shelf_4 to shelf_5', 'shelf in shelf_3 (to be grasped)',
    }
    below = next(b for b in bodies if b.label == 'shelf in shelf_4 to shelf_5')
    slot = next(s for s in shelf_planner.parts['shelf'].slots if s.name == 'shelf_5')
    size = shelf_planner.parts['shelf'].size  # at the slot's yaw of 90 degrees
    assert np.allclose(below.offset[:3, 3], slot.position + [0.0, 0.0, size[2]])  # two high
    assert np.allclose(below.shape.dimensions, [size[1], size[0], 2 * size[2]])
    by_label = {(bodies[a].label, bodies[b].label): seg for a, b, _, seg in pairs}
    grasp, release = fetch.waypoint('grasp').index, fetch.waypoint('release').index
    assert by_label[('carried shelf', 'shelf in shelf_4 to shelf_5')] != [
        (grasp, release, checker.clearance)
    ]  # it stood on it: exempt while it leaves it
    assert by_label[('carried shelf', 'long_column in long_column_1')] == [
        (grasp, release, checker.clearance)
    ]
    second = shelf_planner.plan('long_column', slot=1)
    labels = {b.label for b in checker.scene(second)[0]}
    assert 'long_column in long_column_1' not in labels  # taken before it, in turn
    assert 'long_column in long_column_2' not in labels  # the grasped one
    assert {'shelf in shelf_1 to shelf_5', 'short_column in short_column_1'} <= labels
    home = shelf_planner.plan_home(fetch.positions[-1])
    free_bodies, _ = checker.obstacles_with(())[:2]
    assert sum(' in ' in b.label for b in free_bodies) == 5  # every slot full, one stack
    assert checker.check_free(home).samples < len(home.times)


def test_a_part_left_in_storage_in_the_fingers_way_is_caught(bookcase_planner):
    """A connector put 10 mm beside the long boards' stack: the open fingers reaching past a
    long board's edge come within the clearance of it as the hand goes down to the grasp,
    as brute force finds; the bundled storage leaves them room."""
    cell = bookcase_planner.workcell
    parts = cell.tasks['bookcase']
    board = next(s for s in parts['long_board'].slots if s.name == 'long_board_1')
    half = parts['long_board'].size[0] / 2 + parts['connector'].size[0] / 2 + 0.01
    beside = moved(parts, 'connector_2', position=board.position + [0.0, half, -board.position[2]])
    crowded = dataclasses.replace(cell, tasks={**cell.tasks, 'bookcase': beside})
    checker = CollisionChecker(bookcase_planner.arm, crowded, 'bookcase')
    fetch = bookcase_planner.plan('long_board', slot=0)
    assert bookcase_planner.checks[0](fetch) is None
    with pytest.raises(CollisionError, match='connector in connector_2') as caught:
        checker(fetch)
    assert caught.value.time <= fetch.waypoint('lift').time
    assert_verdict_of_brute_force(checker, fetch)


def test_turning_joint_6_moves_only_the_hand_and_fingers(checker, fetch):
    """What check_range_turned rests on: with joint 6 turned by a constant, every other body and
    the carried part are where they were at every sample; the turned check has the pairs of
    the bodies that moved."""
    turned = dataclasses.replace(fetch, positions=fetch.positions + [0, 0, 0, 0, 0, 0.7])
    bodies, _, pairs = checker.scene(fetch)
    again, _, turned_pairs = checker.scene(turned)
    assert [p[:3] for p in pairs] == [p[:3] for p in turned_pairs]
    before = checker._poses(bodies, fetch.positions)
    after = checker._poses(again, turned.positions)
    moved = np.abs(after - before).max(axis=(0, 2, 3)) > 1e-6
    assert set(np.flatnonzero(moved)) == checker.turning  # the hand and the fingers only
    assert {bodies[i].link for i in checker.turning} >= {'j2n6s300_link_6'}
    assert not moved[len(checker.bodies)]  # the carried part


def test_the_turned_check_catches_the_hand_and_leaves_the_rest_to_the_first(shelf_planner, fetch):
    lift, release = fetch.waypoint('lift').index, fetch.waypoint('release').index
    middle = (lift + release) // 2
    hand = kinematics.forward(shelf_planner.arm, fetch.positions[middle])[:3, 3]
    frames = CollisionChecker(shelf_planner.arm, shelf_planner.workcell, 'shelf_game')
    elbow = frames.model.link_poses(fetch.positions[middle][None])['j2n6s300_link_3'][0][:3, 3]
    last = len(fetch.times) - 1
    for centre, caught_turned in ((hand + [0, 0, 0.03], True), (elbow, False)):
        block = Obstacle('block', centre, np.array([0.04, 0.04, 0.04]))
        checker = CollisionChecker(
            shelf_planner.arm, with_obstacles(shelf_planner.workcell, [block]), 'shelf_game'
        )
        with pytest.raises(CollisionError, match='block'):
            checker.check_range(fetch, 0, last)
        if caught_turned:
            with pytest.raises(CollisionError, match='block') as error:
                checker.check_range_turned(fetch, 0, last)
            assert bodies_turning(checker, error.value.body)
        else:
            assert checker.check_range_turned(fetch, 0, last) is None


def test_a_judged_range_is_refused_at_every_turn_whenever_some_collision_is(shelf_planner, fetch):
    """judge_range (the planner's verdict on a fixed part): a collision of bodies the last joint
    does not move is raised whenever there is one, though the hand's comes earlier, hints or
    not; the hinted pairs are searched first; a clear range stays clear."""
    beside = fetch.waypoint('pre_grasp').index - 7  # the hand passes it, then the carried part
    tool = kinematics.forward(shelf_planner.arm, fetch.positions[beside])
    centre = tool[:3, 3] + tool[:3, :3] @ np.array([0.0, 0.06, 0.0])
    lift, release = fetch.waypoint('lift').index, fetch.waypoint('release').index
    clear = CollisionChecker(shelf_planner.arm, shelf_planner.workcell, 'shelf_game')
    late = fetch.positions[lift + 3 * (release - lift) // 4][None]
    elbow = clear.model.link_poses(late)['j2n6s300_link_3'][0][:3, 3]
    blocks = [
        Obstacle('block', centre, np.array([0.02, 0.02, 0.02])),
        Obstacle('elbow block', elbow, np.array([0.04, 0.04, 0.04])),
    ]
    checker = CollisionChecker(
        shelf_planner.arm, with_obstacles(shelf_planner.workcell, blocks), 'shelf_game'
    )
    last = len(fetch.times) - 1

    def refusal(check, *hints):
        with pytest.raises(CollisionError) as caught:
            check(fetch, 0, last, *hints)
        return caught.value

    earliest = refusal(checker.check_range)
    assert earliest.obstacle == 'block' and bodies_turning(checker, earliest.body)
    assert earliest.time == pytest.approx(reference(checker, fetch)[1])
    for hints in ((), ([earliest],)):  # a hand's refusal is no hint
        judged = refusal(checker.judge_range, *hints)
        assert checker.holds_when_turned(judged)
        assert judged.time > earliest.time
        assert judged.distance <= checker.clearance
    for pair in (('carried short_column', 'block'), ('j2n6s300_link_3', 'elbow block')):
        hint = CollisionError(*pair, 0.0, 0.0, checker.clearance)
        hinted = refusal(checker.judge_range, [hint])
        assert (hinted.body, hinted.obstacle) == pair  # searched first
    assert clear.judge_range(fetch, 0, last, [hint]) is None  # without the blocks


def bodies_turning(checker, label):
    return any(checker.bodies[i].label == label for i in checker.turning)


def test_a_refusal_holds_at_every_tool_rotation_unless_the_hand_or_a_finger_is_in_it(checker):
    labels = [checker.bodies[i].label for i in checker.turning]
    finger = next(label for label in labels if 'finger' in label)
    assert checker.holds_when_turned(CollisionError('carried shelf', 'person', 1.0, 0.0, 0.01))
    assert checker.holds_when_turned(CollisionError('j2n6s300_link_3', 'table', 1.0, 0.0, 0.01))
    assert not checker.holds_when_turned(CollisionError(finger, 'table', 1.0, 0.0, 0.01))
    assert not checker.holds_when_turned(CollisionError('j2n6s300_link_base', finger, 1, 0, 0.01))
    assert not checker.holds_when_turned(PlanningError('some other check'))



def test_a_raised_carry_may_pass_over_a_part_in_storage_or_on_the_tray_only(checker):
    bodies, _, _ = checker.obstacles_with((('tray_1', 'shelf'),), 'long_column_1')
    parts = [body.label for body in bodies if body not in checker.obstacles]
    assert {'short_column in short_column_1', 'shelf staged on tray_1'} <= set(parts)
    for label in parts:
        assert checker.passes_over(CollisionError('carried long_column', label, 6.0, 0.009, 0.01))
        assert not checker.passes_over(CollisionError('j2n6s300_link_3', label, 6.0, 0.0, 0.01))
    for label in ('table', 'storage_rack', 'person', 'j2n6s300_link_2'):
        assert not checker.passes_over(CollisionError('carried long_board', label, 1, 0.0, 0.01))
    assert not checker.passes_over(PlanningError('some other check'))


def test_the_long_column_is_carried_over_the_short_columns(shelf_planner, checker):
    """Its first carry waypoint's chains pass short_column_1 low: the raised carry comes first."""
    unchecked = FetchPlanner(shelf_planner.workcell, shelf_planner.arm, 'shelf_game')
    low, planned = (p.plan('long_column', slot=0) for p in (unchecked, shelf_planner))
    with pytest.raises(CollisionError, match='carried long_column .* short_column_1'):
        checker(low)
    carry = [
        kinematics.forward(shelf_planner.arm, t.positions[t.waypoint('carry').index])[:3, 3]
        for t in (low, planned)
    ]
    assert carry[1][:2] == pytest.approx(carry[0][:2], abs=1e-3)
    raised = carry[0][2] + shelf_planner.workcell.safety.via_raise
    assert carry[1][2] == pytest.approx(raised, abs=1e-3)


# --- parts staged on the tray, and the way home ---------------------------------------------


@pytest.fixture(scope='module')
def tight_planner(shelf_planner):
    """The shelf game with a tray slot 'tray_next' 5 mm beside tray_2's shelf (< clearance)."""
    cell = shelf_planner.workcell
    beside = next(s for s in cell.tray if s.name == 'tray_2')
    width = shelf_planner.parts['shelf'].size[0]  # across the board, along y at yaw 90
    extra = dataclasses.replace(
        beside, name='tray_next', position=beside.position + [0.0, width + 0.005, 0.0]
    )
    cell = dataclasses.replace(cell, tray=(*cell.tray, extra))
    checker = CollisionChecker(shelf_planner.arm, cell, 'shelf_game')
    return FetchPlanner(cell, shelf_planner.arm, 'shelf_game', (checker,))


def test_a_staged_part_is_a_box_on_its_tray_slot_and_checked_like_any_obstacle(shelf_planner):
    fetch = shelf_planner.plan('short_column', slot=0, destination='tray_2')
    checker = CollisionChecker(shelf_planner.arm, shelf_planner.workcell, 'shelf_game')
    staged = dataclasses.replace(fetch, staged=(('tray_1', 'shelf'), ('tray_3', 'long_column')))
    bodies, _, pairs = checker.scene(staged)
    labels = [b.label for b in bodies]
    tray = {s.name: s for s in shelf_planner.workcell.tray}
    for slot, part in staged.staged:
        body = bodies[labels.index(f'{part} staged on {slot}')]
        size = shelf_planner.parts[part].size  # x along the slot's yaw (90 degrees: base y)
        assert body.link is None
        assert np.allclose(body.offset[:3, 3], tray[slot].position + [0.0, 0.0, size[2] / 2])
        assert np.allclose(body.shape.dimensions, [size[1], size[0], size[2]])
    by_label = {(bodies[a].label, bodies[b].label): seg for a, b, _, seg in pairs}
    grasp, release = fetch.waypoint('grasp').index, fetch.waypoint('release').index
    assert by_label[('carried short_column', 'shelf staged on tray_1')] == [
        (grasp, release, checker.clearance)
    ]
    assert_verdict_of_brute_force(checker, staged)
    assert checker(fetch) is None  # the same motion with the tray empty


def test_a_staged_part_beside_the_release_is_never_its_support(tight_planner):
    fetch = tight_planner.plan('shelf', slot=0, destination='tray_2')  # the tray empty
    checker = tight_planner.checks[0]
    staged = dataclasses.replace(fetch, staged=(('tray_next', 'shelf'),))
    bodies, _, pairs = checker.scene(staged)
    by_label = {(bodies[a].label, bodies[b].label): seg for a, b, _, seg in pairs}
    grasp, release = fetch.waypoint('grasp').index, fetch.waypoint('release').index
    c, end = checker.clearance, len(fetch.times) - 1
    beside = 'shelf staged on tray_next'
    assert by_label[('carried shelf', beside)] == [(grasp, release, c)]  # no exemption
    assert by_label[('j2n6s300_link_finger_tip_1', beside)] == [(0, end, c)]  # nor the gripper's
    assert by_label[('carried shelf', 'tray')] != [(grasp, release, c)]  # the tray supports it
    gap, earliest = reference(checker, staged, labels={beside})
    assert gap <= 0.0  # 5 mm from the shelf put down: within the clearance
    with pytest.raises(CollisionError, match='staged on tray_next') as caught:
        checker(staged)
    assert caught.value.time == pytest.approx(earliest)
    with pytest.raises(PlanningError, match="'tray_9'"):
        checker(dataclasses.replace(fetch, staged=(('tray_9', 'shelf'),)))


def test_the_way_home_is_checked_against_obstacles_and_staged_parts(shelf_planner):
    start = shelf_planner.plan('shelf', slot=0, destination='tray_2').positions[-1]
    home = shelf_planner.plan_home(start)
    checker = CollisionChecker(shelf_planner.arm, shelf_planner.workcell, 'shelf_game')
    assert checker.check_free(home).samples < len(home.times)
    middle = len(home.times) // 2
    tool = kinematics.forward(shelf_planner.arm, home.positions[middle])[:3, 3]
    block = Obstacle('block', tool, np.array([0.05, 0.05, 0.05]))
    blocked = CollisionChecker(
        shelf_planner.arm, with_obstacles(shelf_planner.workcell, [block]), 'shelf_game'
    )
    with pytest.raises(CollisionError, match='block') as caught:
        blocked.check_free(home)
    assert caught.value.time <= home.times[middle]
    at_home = kinematics.forward(shelf_planner.arm, shelf_planner.workcell.home)[:3, 3]
    lid = Obstacle('lid', at_home, np.array([0.05, 0.05, 0.05]))  # every way home ends there
    cell = with_obstacles(shelf_planner.workcell, [lid])
    planner = FetchPlanner(
        cell, shelf_planner.arm, 'shelf_game', (CollisionChecker(shelf_planner.arm, cell),)
    )
    with pytest.raises(CollisionError, match='lid'):
        planner.plan_home(start)


def test_the_way_home_goes_around_a_staged_column_when_the_direct_one_is_refused(shelf_planner):
    """From tray_1, a column standing on tray_2: the direct move comes within the clearance of
    it; the way home planned is another (folded or lifted first), clear of it."""
    planner = shelf_planner
    start = planner.plan('short_column', slot=1, destination='tray_1',
                         staged={'tray_2': 'long_column'}).positions[-1]
    after = {'tray_1': 'short_column', 'tray_2': 'long_column'}
    staged = (('tray_1', 'short_column'), ('tray_2', 'long_column'))
    checker = planner.checks[0]
    home = kinematics.shift_turns(planner.workcell.home, start, planner.arm.lower,
                                  planner.arm.upper)
    direct = planner._rest_to_rest(start, [home])
    checker.check_free(direct)  # clear of everything else
    with pytest.raises(CollisionError, match='long_column staged on tray_2'):
        checker.check_free(direct, staged)
    way = planner.plan_home(start, after)
    checker.check_free(way, staged)  # raises if it comes within the clearance
    assert len(way.times) > len(direct.times)
    assert np.allclose(way.positions[-1], home) and np.allclose(way.positions[0], start)


def test_the_way_home_backs_out_along_the_retreat_when_the_hand_cannot_rise(shelf_planner):
    """A long column put down on tray_2 at the arm's reach, another on tray_1: the direct and
    the folded ways pass a standing one within the clearance, and the hand cannot rise
    HOME_LIFT straight up; it moves HOME_LIFT back along the tray's retreat direction first."""
    planner = shelf_planner
    staged = {'tray_1': 'long_column'}
    start = planner.plan('long_column', slot=1, destination='tray_2', staged=staged)
    after = dict(staged, tray_2='long_column')
    way = planner.plan_home(start.positions[-1], after)
    planner.checks[0].check_free(way, tuple(after.items()))
    tool = kinematics.forward(planner.arm, start.positions[-1])[:3, 3]
    back = planner.workcell.tray_motion.retreat
    first = tool + fetch_planner.HOME_LIFT * back / np.linalg.norm(back)
    tools = kinematics.forward(planner.arm, way.positions)[:, :3, 3]
    rests = np.flatnonzero(np.abs(way.velocities).max(axis=1) < 1e-9)
    assert np.linalg.norm(tools[rests] - first, axis=1).min() < 1e-3  # stopped there on the way
    with pytest.raises(kinematics.IKError):  # straight up is out of reach
        up = kinematics.forward(planner.arm, start.positions[-1])
        up[2, 3] += fetch_planner.HOME_LIFT
        kinematics.solve_ik(
            planner.arm, up[None], start.positions[-1], planner.restarts, planner.workcell.ik
        )


def test_the_free_segment_is_checked_against_staged_parts(shelf_planner):
    """A column staged where the move to the pre-grasp passes: check_range of that segment
    names it (the free segment's pairs include the staged parts)."""
    fetch = shelf_planner.plan('shelf', slot=0, destination='tray_2')
    pre = fetch.waypoint('pre_grasp').index
    tool = kinematics.forward(shelf_planner.arm, fetch.positions[pre // 2])[:3, 3]
    column = shelf_planner.parts['long_column']
    spot = dataclasses.replace(shelf_planner.workcell.tray[0], name='tray_spot',
                               position=tool - [0.0, 0.0, column.size[2] / 2])
    cell = dataclasses.replace(shelf_planner.workcell,
                               tray=(*shelf_planner.workcell.tray, spot))
    checker = CollisionChecker(shelf_planner.arm, cell, 'shelf_game')
    assert checker.check_range(fetch, 0, pre) is None
    staged = dataclasses.replace(fetch, staged=(('tray_spot', 'long_column'),))
    with pytest.raises(CollisionError, match='long_column staged on tray_spot') as caught:
        checker.check_range(staged, 0, pre)
    assert caught.value.time <= fetch.times[pre // 2]
