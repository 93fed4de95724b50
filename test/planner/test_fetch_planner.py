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
from assembly_assist.io.resources import bundled_path
from assembly_assist.planner import kinematics
from assembly_assist.planner.fetch_planner import CARTESIAN_WAYPOINTS, FetchPlanner, PlanningError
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


def test_every_fetch_is_valid_and_passes_through_the_handover(planner, fresh):
    handover = planner.workcell.handover.pose
    for part in planner.parts:
        trajectory = planner.plan(part)
        assert [w.name for w in trajectory.waypoints] == list(CARTESIAN_WAYPOINTS) + ['home']
        assert np.all(np.diff(trajectory.times) > 0)
        assert (
            trajectory.positions.shape
            == trajectory.velocities.shape
            == trajectory.accelerations.shape
        )
        at = trajectory.positions[trajectory.waypoint('release').index]
        position, rotation = kinematics.pose_errors(kinematics.forward(planner.arm, at), handover)
        assert position <= 1e-3 and rotation <= math.radians(1.0)
        assert np.allclose(trajectory.positions[0], planner.workcell.home)
        assert np.allclose(trajectory.positions[-1], planner.workcell.home, atol=1e-9)
        assert np.allclose(trajectory.velocities[[0, -1]], 0.0, atol=1e-9)
        assert np.all(np.abs(trajectory.velocities) <= planner.workcell.velocity * (1 + 1e-6))
        assert np.all(kinematics.within_limits(planner.arm, trajectory.positions))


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
        waypoints = np.array([w.positions for w in planner.plan(part).waypoints[:-1]])
        assert not kinematics.near_singular(waypoints, margin).any()


def test_slots_are_taken_in_turn_and_wrap_around(planner, fresh):
    names = [slot.name for slot in planner.parts['long_column'].slots]
    taken = [planner.plan('long_column').slot for _ in range(len(names) + 1)]
    assert taken == names + names[:1]


def test_warm_plans_use_the_cached_slot_solutions(planner, fresh, monkeypatch):
    assert len(planner.cache) == sum(
        len(p.slots) for t in planner.workcell.tasks.values() for p in t.values()
    )

    def no_ik(*args, **kwargs):
        raise AssertionError('IK called for a cached slot')

    monkeypatch.setattr(kinematics, 'ik_candidates', no_ik)
    times = []
    for _ in range(5):
        started = time.perf_counter()
        planner.plan('shelf', slot=1)
        times.append(time.perf_counter() - started)
    assert np.median(times) < 0.1


def test_cold_plan_solves_and_caches_the_slot(planner, fresh):
    key = ('shelf_game', 'shelf', 'shelf_3')
    cached = planner.cache.pop(key)
    trajectory = planner.plan('shelf', slot=2)
    assert key in planner.cache
    assert np.allclose(planner.cache[key].joints, cached.joints, atol=1e-3)
    assert trajectory.slot == 'shelf_3'


def test_start_a_turn_away_is_not_unwound(planner, fresh):
    start = planner.workcell.home + kinematics.TWO_PI * np.array([-1, 0, 0, 0, 0, 0])
    trajectory = planner.plan('shelf', start, slot=0)
    from_home = planner.plan('shelf', slot=0)
    pre_grasp = trajectory.waypoint('pre_grasp')
    assert np.allclose(
        pre_grasp.positions - from_home.waypoint('pre_grasp').positions,
        start - planner.workcell.home,
        atol=1e-6,
    )
    assert trajectory.waypoint('pre_grasp').time == pytest.approx(
        from_home.waypoint('pre_grasp').time
    )
    assert np.allclose(
        trajectory.positions[-1], start, atol=1e-6
    )  # back to the home nearest the retreat


def test_start_where_the_cached_chain_would_leave_the_limits_is_solved_afresh(planner, fresh):
    start = planner.workcell.home + kinematics.TWO_PI * np.array(
        [0, 0, 0, 1, 0, 0]
    )  # joint 4 at 10.5 rad
    cached = planner.cache[('shelf_game', 'shelf', 'shelf_1')].joints
    assert not kinematics.within_limits(planner.arm, cached + start - planner.workcell.home).all()
    trajectory = planner.plan('shelf', start, slot=0)
    assert np.allclose(trajectory.positions[0], start)
    assert np.all(kinematics.within_limits(planner.arm, trajectory.positions))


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
            lambda d: d['safety']['person_zone'].update(max_speed=float('nan')),
            'max_speed must be a finite number',
        ),
        (lambda d: d['tasks']['bookcase']['connector'].pop('size'), 'connector lacks size'),
    ],
)
def test_malformed_workcell_is_a_clear_error(tmp_path, edit, message):
    data = bundled_yaml()
    edit(data)
    with pytest.raises(WorkcellError, match=message):
        load_workcell(write_yaml(tmp_path, data))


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
    assert [w['name'] for w in document['waypoints']] == list(CARTESIAN_WAYPOINTS) + ['home']
    times = [p['time'] for p in document['points']]
    assert all(b > a for a, b in zip(times, times[1:])) and times[-1] == pytest.approx(
        document['duration']
    )
    assert all(
        len(p['positions']) == len(p['velocities']) == len(p['accelerations']) == 6
        for p in document['points']
    )
    handover = next(w for w in document['waypoints'] if w['name'] == 'release')
    assert handover['pose']['position'] == pytest.approx([0.50, -0.15, 0.35], abs=1e-6)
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


@pytest.fixture(autouse=True)
def _share_planner(request):
    """Give the CLI tests the module planner instead of building a new one."""
    if 'cli' in request.node.name and not FIXED_PLANNER:
        FIXED_PLANNER.append(request.getfixturevalue('planner'))
    yield
