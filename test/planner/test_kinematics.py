"""Kinematics of the bundled j2n6s300 URDF: agreement with the driver's DH model, turns, limits,
IK.
"""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from assembly_assist.io.resources import bundled_path
from assembly_assist.planner import kinematics
from assembly_assist.planner.kinematics import IKError, IKSettings, KinematicsError

URDF = bundled_path('models/j2n6s300.urdf')
HOME = np.array([4.8047, 2.9248, 1.0020, 4.2032, 1.4458, 1.3233])
SETTINGS = IKSettings(
    position_tolerance=1e-4,
    rotation_tolerance=math.radians(0.05),
    iterations=40,
    singularity_margin=math.radians(10.0),
)


@pytest.fixture(scope='module')
def arm():
    return kinematics.load_arm(str(URDF))


def driver_dh_tool(q):
    """Tool pose of the kinova-ros driver's classic DH model of the j2n6s300 (60-degree wrist)."""
    d1, d2, d3, d4, d5, d6, e2 = 0.2755, 0.41, 0.2073, 0.0741, 0.0741, 0.160, -0.0098
    half = math.radians(30.0)
    ratio = math.sin(half) / math.sin(2 * half)
    a = [0.0, d2, 0.0, 0.0, 0.0, 0.0]
    d = [d1, 0.0, e2, -(d3 + ratio * d4), -(ratio * d4 + ratio * d5), -(ratio * d5 + d6)]
    alpha = [math.pi / 2, math.pi, math.pi / 2, 2 * half, 2 * half, math.pi]
    theta = [
        -q[0],
        q[1] - math.pi / 2,
        q[2] + math.pi / 2,
        q[3],
        q[4] - math.pi,
        q[5] + math.pi / 2,
    ]
    tool = np.eye(4)
    for ai, di, al, th in zip(a, d, alpha, theta):
        ct, st_, ca, sa = math.cos(th), math.sin(th), math.cos(al), math.sin(al)
        tool = tool @ np.array(
            [
                [ct, -st_ * ca, st_ * sa, ai * ct],
                [st_, ct * ca, -ct * sa, ai * st_],
                [0.0, sa, ca, di],
                [0.0, 0.0, 0.0, 1.0],
            ]
        )
    return tool


def test_urdf_matches_driver_dh_on_random_configurations(arm):
    rng = np.random.default_rng(7)
    q = rng.uniform(arm.lower, arm.upper, size=(300, 6))
    urdf = kinematics.forward(arm, q)
    dh = np.array([driver_dh_tool(row) for row in q])
    position, rotation = kinematics.pose_errors(urdf, dh)
    assert position.max() < 1e-4, (
        f'URDF and DH tool positions differ by {position.max() * 1e3:.3f} mm'
    )
    assert rotation.max() < math.radians(0.05)


def test_home_puts_the_tool_where_kinova_says(arm):
    tool = kinematics.forward(arm, HOME)
    assert np.linalg.norm(tool[:3, 3] - [0.213, -0.257, 0.507]) < 2e-3
    assert abs(tool[2, 2]) < 0.1  # pointing horizontally


def test_joint_limits_keep_continuous_joints_multi_turn(arm):
    assert arm.joint_names == kinematics.JOINT_NAMES
    for j in (0, 3, 4, 5):
        assert arm.upper[j] - arm.lower[j] >= 4 * math.pi
    assert np.allclose(np.degrees([arm.lower[1], arm.upper[1]]), [47, 313])
    assert np.allclose(np.degrees([arm.lower[2], arm.upper[2]]), [19, 341])


def test_continuous_joints_in_the_urdf_are_refused(tmp_path):
    text = URDF.read_text().replace(
        '<joint name="j2n6s300_joint_1" type="revolute">',
        '<joint name="j2n6s300_joint_1" type="continuous">',
    )
    # as in kinova-ros: a limit tag with effort and velocity only, read as the range (0, 0)
    text = text.replace(
        '<limit lower="-12.566370614359172" upper="12.566370614359172" effort="40" '
        'velocity="0.628"/>',
        '<limit effort="40" velocity="0.628"/>',
    )
    path = tmp_path / 'continuous.urdf'
    path.write_text(text)
    with pytest.raises(KinematicsError, match='continuous'):
        kinematics.load_arm(str(path))


def test_missing_urdf_is_a_clear_error(tmp_path):
    with pytest.raises(KinematicsError, match='cannot read URDF'):
        kinematics.load_arm(str(tmp_path / 'nope.urdf'))


def test_forward_keeps_batch_shape(arm):
    q = np.tile(HOME, (2, 3, 1))
    assert kinematics.forward(arm, q).shape == (2, 3, 4, 4)
    assert np.allclose(kinematics.forward(arm, q)[1, 2], kinematics.forward(arm, HOME))


@settings(max_examples=200, deadline=None)
@given(
    q=st.lists(st.floats(-40, 40), min_size=6, max_size=6),
    reference=st.lists(st.floats(0.9, 5.4), min_size=6, max_size=6),
)
def test_shift_turns_moves_by_whole_turns_next_to_the_reference(q, reference):
    lower = np.array([-4 * math.pi, 0.82, 0.33, -4 * math.pi, -4 * math.pi, -4 * math.pi])
    upper = -lower
    upper[1:3] = [5.46, 5.95]
    q, reference = np.array(q), np.array(reference)
    shifted = kinematics.shift_turns(q, reference, lower, upper)
    turns = (shifted - q) / kinematics.TWO_PI
    assert np.allclose(turns, np.round(turns), atol=1e-9)
    multi = [0, 3, 4, 5]
    assert np.all(np.abs(shifted[multi] - reference[multi]) <= math.pi + 1e-9)


def test_shift_turns_prefers_a_shift_inside_the_limits():
    lower, upper = np.array([-4 * math.pi]), np.array([4 * math.pi])
    reference = np.array([12.5])
    q = np.array([13.0 - kinematics.TWO_PI])  # nearest turn (13.0) is beyond the upper limit
    assert kinematics.shift_turns(q, reference, lower, upper)[0] == pytest.approx(
        13.0 - kinematics.TWO_PI
    )
    limited_low, limited_high = np.array([0.82]), np.array([5.46])
    assert kinematics.shift_turns(
        np.array([1.0 + kinematics.TWO_PI]), np.array([5.4]), limited_low, limited_high
    )[0] == pytest.approx(1.0)


def test_near_singular_flags_straight_elbow_and_folded_wrist():
    margin = math.radians(10)
    assert not kinematics.near_singular(HOME, margin)
    for joint, angle in (
        (2, math.pi),
        (2, 3 * math.pi + 0.1),
        (4, math.pi),
        (4, 2 * math.pi),
        (4, -0.05),
    ):
        q = HOME.copy()
        q[joint] = angle
        assert kinematics.near_singular(q, margin), (joint, angle)
    q = HOME.copy()
    q[2] = math.pi + math.radians(11)
    assert not kinematics.near_singular(q, margin)


def test_ik_reaches_random_poses_with_little_motion(arm):
    rng = np.random.default_rng(3)
    restarts = kinematics.random_configurations(arm, 8, rng)
    truth = kinematics.random_configurations(arm, 60, rng)
    truth = truth[~kinematics.near_singular(truth, math.radians(15))][:15]
    for q in truth:
        target = kinematics.forward(arm, q)
        reference = q + rng.normal(0.0, 0.2, 6) + kinematics.TWO_PI * np.array([1, 0, 0, -1, 0, 0])
        reference = np.clip(reference, arm.lower, arm.upper)
        solution, index = kinematics.solve_ik(arm, target[None], reference, restarts, SETTINGS)
        position, rotation = kinematics.pose_errors(kinematics.forward(arm, solution), target)
        assert index == 0
        assert position <= 1e-4 and rotation <= math.radians(0.05)
        assert kinematics.within_limits(arm, solution)
        assert (
            np.linalg.norm(solution - reference) < 1.5
        )  # next to the (turned) seed, not a turn away


def test_ik_picks_the_tool_rotation_needing_least_motion(arm):
    rng = np.random.default_rng(4)
    restarts = kinematics.random_configurations(arm, 8, rng)
    target = kinematics.forward(arm, HOME)
    alternatives = kinematics.rotate_about_tool_axis(target, [math.pi / 2, 0.0, math.pi])
    solution, index = kinematics.solve_ik(arm, alternatives, HOME, restarts, SETTINGS)
    assert index == 1
    assert np.allclose(solution, HOME, atol=1e-3)


def test_ik_of_an_unreachable_pose_fails(arm):
    restarts = kinematics.random_configurations(arm, 8, np.random.default_rng(5))
    far = kinematics.pose([2.0, 0.0, 0.3], [0.0, 0.0, 0.0])
    with pytest.raises(IKError, match='no IK solution'):
        kinematics.solve_ik(arm, far[None], HOME, restarts, SETTINGS)


def joint_line(arm, first, last, knots):
    """Tool poses (knots, 4, 4) along the straight joint-space line from first to last."""
    share = np.linspace(0.0, 1.0, knots)[:, None]
    return kinematics.forward(arm, first + share * (last - first))


def test_follow_path_tracks_each_path_on_its_own(arm):
    ends = [HOME + np.array([0.3, -0.2, 0.2, 0.4, 0.3, -0.5]), HOME + 0.1]
    paths = np.array([joint_line(arm, HOME, end, 12) for end in ends])
    starts = np.array([HOME, HOME])
    joints, ok = kinematics.follow_path(arm, paths, starts, SETTINGS, 0.5)
    assert ok.all()
    position, rotation = kinematics.pose_errors(kinematics.forward(arm, joints), paths)
    assert position.max() <= SETTINGS.position_tolerance
    assert rotation.max() <= SETTINGS.rotation_tolerance
    alone, alone_ok = kinematics.follow_path(arm, paths[1:], starts[1:], SETTINGS, 0.5)
    assert alone_ok.all() and np.array_equal(alone[0], joints[1])
    # a shorter path in the batch: its knots, then its last knot's joints again
    short, short_ok = kinematics.follow_path(arm, paths, starts, SETTINGS, 0.5, [12, 7])
    assert short_ok.all() and np.array_equal(short[0], joints[0])
    cut, _ = kinematics.follow_path(arm, paths[1:, :7], starts[1:], SETTINGS, 0.5)
    assert np.array_equal(short[1, :7], cut[0])
    assert np.array_equal(short[1, 7:], np.repeat(cut[0, -1:], 5, axis=0))


def test_follow_path_fails_a_path_into_a_wrist_singularity(arm):
    folded = HOME.copy()
    folded[4] = math.pi + math.radians(3.0)  # joint 5 near 180 deg: within the margin
    paths = np.array([joint_line(arm, HOME, folded, 15), joint_line(arm, HOME, HOME + 0.1, 15)])
    _, ok = kinematics.follow_path(arm, paths, np.array([HOME, HOME]), SETTINGS, 0.5)
    assert ok.tolist() == [False, True]


def test_follow_path_gives_up_a_path_out_of_reach_and_keeps_the_others(arm):
    reachable = joint_line(arm, HOME, HOME + 0.1, 15)
    away = reachable.copy()
    away[8:, :3, 3] *= 3.0  # the second half leaves the arm's reach
    joints, ok = kinematics.follow_path(
        arm, np.array([away, reachable]), np.array([HOME, HOME]), SETTINGS, 0.5
    )
    assert ok.tolist() == [False, True]
    alone, _ = kinematics.follow_path(arm, reachable[None], HOME[None], SETTINGS, 0.5)
    assert np.array_equal(alone[0], joints[1])


def test_follow_path_fails_a_path_whose_knots_are_too_far_apart(arm):
    """A joint moving more than max_step between knots means another IK branch."""
    path = joint_line(arm, HOME, HOME + np.array([0.0, 0.0, 0.0, 0.6, 0.0, 0.0]), 5)
    _, strict = kinematics.follow_path(arm, path[None], HOME[None], SETTINGS, 0.1)
    joints, loose = kinematics.follow_path(arm, path[None], HOME[None], SETTINGS, 0.2)
    assert strict.tolist() == [False] and loose.tolist() == [True]
    assert np.abs(np.diff(joints[0], axis=0)).max() == pytest.approx(0.15, abs=1e-3)


def test_turning_the_tool_about_its_axis_is_turning_joint_6(arm):
    sign = kinematics.tool_turn_sign(arm)
    assert sign == -1.0  # the end effector points along joint 6, the other way
    q = kinematics.random_configurations(arm, 20, np.random.default_rng(4))
    for angle in (0.3, math.pi / 2, math.pi):
        turned = q + np.array([0, 0, 0, 0, 0, sign * angle])
        expected = kinematics.rotate_about_tool_axis(np.eye(4), [angle])[0]
        moved = kinematics.forward(arm, q) @ expected
        assert np.allclose(kinematics.forward(arm, turned), moved, atol=1e-6)


def test_a_tool_off_the_last_joint_axis_is_refused(arm):
    offset = arm.tool.copy()
    offset[0, 3] += 0.01
    with pytest.raises(KinematicsError, match='last joint axis'):
        kinematics.tool_turn_sign(dataclasses.replace(arm, tool=offset))
