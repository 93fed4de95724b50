"""fetch_planner_node and sim_arm_node over real DDS on loopback (in-process nodes).

The domain id (the test base plus 0..9) depends on the process id, so that two runs of this
module at the same time (e.g. a full test run and a single-module run) do not hear each other.
"""

import dataclasses
import os

from ros_helpers import module_domain  # noqa: I001

DOMAIN_ID = module_domain(2 * (os.getpid() % 5))
os.environ['ROS_DOMAIN_ID'] = str(DOMAIN_ID)
os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import math  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import pytest  # noqa: E402
import rclpy  # noqa: E402
import yaml  # noqa: E402
from diagnostic_msgs.msg import DiagnosticStatus  # noqa: E402
from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import (  # noqa: E402
    DurabilityPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from sensor_msgs.msg import JointState  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from assembly_assist.io.resources import bundled_path  # noqa: E402
from assembly_assist.planner import kinematics  # noqa: E402
from assembly_assist.planner.fetch_planner import PlanningError  # noqa: E402
from assembly_assist.planner.kinematics import FINGER_NAMES, JOINT_NAMES  # noqa: E402
from assembly_assist.planner.workcell import load_workcell  # noqa: E402
from assembly_assist.ros import fetch_planner_node  # noqa: E402
from assembly_assist.ros.fetch_planner_node import FetchPlannerNode  # noqa: E402
from assembly_assist.ros.sim_arm_node import (  # noqa: E402
    SimArmNode,
    TrajectoryMessageError,
    parse_trajectory,
)

from ros_helpers import launcher, node_env  # noqa: E402

RELIABLE = QoSProfile(
    depth=10, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE
)
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


HOME_AFTER = 1.0  # s idle before the planner sends the arm home (short, for the test)


def wait_for(predicate, timeout, what):
    """Poll predicate until true; fail naming what was awaited."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.02)
    pytest.fail(f'timed out after {timeout:.0f} s waiting for {what}')


class Probe:
    """A test node that publishes requests and records what the nodes under test publish."""

    def __init__(self, context):
        self.node = rclpy.create_node('fetch_ros_probe', context=context)
        self.predicted_steps = self.node.create_publisher(
            String, '/assembly/predicted_steps', LATCHED
        )
        self.request = self.node.create_publisher(String, '/assembly/fetch_request', RELIABLE)
        self.cancel = self.node.create_publisher(String, '/assembly/fetch_cancel', RELIABLE)
        self.secondary = self.node.create_publisher(
            String, '/assembly/secondary_action', RELIABLE
        )
        self.raw_trajectory = self.node.create_publisher(
            JointTrajectory, '/joint_trajectory_controller/joint_trajectory', RELIABLE
        )
        self.gripper = self.node.create_publisher(
            JointTrajectory, '/gripper_controller/joint_trajectory', RELIABLE
        )
        self.trajectories, self.statuses, self.joint_states = [], [], []
        self.finger_trajectories, self.markers = [], []
        self.lock = threading.Lock()
        self.node.create_subscription(
            JointTrajectory,
            '/joint_trajectory_controller/joint_trajectory',
            self._keep(self.trajectories),
            RELIABLE,
        )
        self.node.create_subscription(
            DiagnosticStatus, '/assembly/fetch_status', self._keep(self.statuses), RELIABLE
        )
        self.node.create_subscription(
            JointState, '/joint_states', self._keep(self.joint_states), qos_profile_sensor_data
        )
        self.node.create_subscription(
            JointTrajectory,
            '/gripper_controller/joint_trajectory',
            self._keep(self.finger_trajectories),
            RELIABLE,
        )
        self.node.create_subscription(
            MarkerArray, '/assembly/workcell_markers', self._keep(self.markers), LATCHED
        )

    def _keep(self, store):
        def callback(message):
            with self.lock:
                store.append(message)

        return callback

    def status(self, message, part, after=0):
        """The first status with this message for this part (from index after), or None."""
        with self.lock:
            for status in self.statuses[after:]:
                values = {kv.key: kv.value for kv in status.values}
                if status.message == message and values.get('part') == part:
                    return status, values
        return None

    def history(self, part, after=0):
        """The status messages of a part from index after."""
        with self.lock:
            return [
                s.message
                for s in self.statuses[after:]
                if {kv.key: kv.value for kv in s.values}.get('part') == part
            ]

    def latest_joints(self, names=JOINT_NAMES):
        """The latest positions of the named joints (the arm's by default), or None."""
        with self.lock:
            if not self.joint_states:
                return None
            state = self.joint_states[-1]
        return np.array([state.position[list(state.name).index(n)] for n in names])


@pytest.fixture(scope='module')
def fast_workcell(tmp_path_factory):
    """The bundled workcell with limits near the hardware maxima and short waits, to keep the test
    short.
    """
    data = yaml.safe_load(bundled_path('config/workcell.yaml').read_text())
    data['limits'] = {
        'velocity': [0.6] * 3 + [0.8] * 3,
        'acceleration': [2.5] * 3 + [3.5] * 3,
        'jerk': [15.0] * 3 + [20.0] * 3,
    }
    data['gripper']['closing_time'] = 0.2
    data['handover']['dwell'] = 0.2
    path = tmp_path_factory.mktemp('fetch_ros') / 'workcell.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope='module')
def ros(fast_workcell):
    """Planner, simulated arm and probe nodes spinning in a MultiThreadedExecutor on a private
    context.
    """
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID)
    executor = MultiThreadedExecutor(num_threads=4, context=context)
    nodes = []
    thread = None
    try:
        workcell = Parameter('workcell', value=str(fast_workcell))
        nodes.append(SimArmNode(context=context, parameter_overrides=[workcell]))
        nodes.append(
            FetchPlannerNode(
                context=context,
                parameter_overrides=[workcell, Parameter('home_after', value=HOME_AFTER)],
            )
        )
        probe = Probe(context)
        nodes.append(probe.node)
        for node in nodes:
            executor.add_node(node)
        thread = threading.Thread(target=executor.spin, daemon=True)
        thread.start()
        wait_for(lambda: probe.latest_joints() is not None, 20, 'joint states from sim_arm_node')
        wait_for(
            lambda: probe.node.count_subscribers('/assembly/fetch_request') >= 1
            and probe.node.count_subscribers('/joint_trajectory_controller/joint_trajectory') >= 2,
            20,
            'discovery of the planner and arm subscriptions',
        )
        yield probe, load_workcell(fast_workcell)
    finally:
        # rclpy's Executor.shutdown does not wait for callbacks already handed to the thread pool:
        # stop scheduling new ones, let those in flight finish, then destroy the nodes.
        for node in nodes:
            executor.remove_node(node)
        time.sleep(0.5)
        executor.shutdown()
        if thread is not None:
            thread.join(timeout=10)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def point(positions, seconds):
    return JointTrajectoryPoint(
        positions=positions,
        velocities=[0.0] * len(positions),
        time_from_start=rclpy.duration.Duration(seconds=seconds).to_msg(),
    )


def test_parse_trajectory_rejects_malformed_messages():
    start = np.zeros(6)
    wrong = JointTrajectory(
        joint_names=[f'joint_{i}' for i in range(6)], points=[point([0.0] * 6, 1.0)]
    )
    with pytest.raises(TrajectoryMessageError, match='joint names'):
        parse_trajectory(wrong, start)
    nan = JointTrajectory(
        joint_names=list(JOINT_NAMES), points=[point([float('nan')] + [0.0] * 5, 1.0)]
    )
    with pytest.raises(TrajectoryMessageError, match='NaN'):
        parse_trajectory(nan, start)
    backwards = JointTrajectory(
        joint_names=list(JOINT_NAMES), points=[point([0.0] * 6, 1.0), point([0.0] * 6, 0.5)]
    )
    with pytest.raises(TrajectoryMessageError, match='strictly increasing'):
        parse_trajectory(backwards, start)
    reordered = JointTrajectory(
        joint_names=list(reversed(JOINT_NAMES)), points=[point([6, 5, 4, 3, 2, 1.0], 1.0)]
    )
    times, positions, _ = parse_trajectory(reordered, start)
    assert times.tolist() == [0.0, 1.0] and positions[1].tolist() == [1, 2, 3, 4, 5, 6]


def test_sim_arm_ignores_malformed_trajectories(ros):
    probe, workcell = ros
    probe.raw_trajectory.publish(
        JointTrajectory(joint_names=['a', 'b'], points=[point([1.0, 2.0], 0.5)])
    )
    probe.raw_trajectory.publish(
        JointTrajectory(joint_names=list(JOINT_NAMES), points=[point([float('nan')] * 6, 0.5)])
    )
    time.sleep(1.0)
    assert np.allclose(probe.latest_joints(), workcell.home)
    with probe.lock:
        assert len(probe.statuses) == 0  # the planner did not react to raw trajectories


def test_planner_publishes_the_urdf_latched(ros):
    probe, _ = ros
    late = []  # a subscriber that joins after the node started still gets it (transient local)
    latched = QoSProfile(
        depth=1,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL,
    )
    probe.node.create_subscription(String, '/robot_description', late.append, latched)
    wait_for(lambda: late, 10, 'the robot description')
    assert late[0].data == bundled_path('models/j2n6s300.urdf').read_text()


def test_sim_arm_follows_finger_trajectories_and_publishes_the_fingers(ros):
    probe, workcell = ros
    assert np.allclose(probe.latest_joints(FINGER_NAMES), 0.0)  # the fingers start open
    probe.gripper.publish(
        JointTrajectory(joint_names=list(FINGER_NAMES), points=[point([0.9, 1.0, 1.1], 0.3)])
    )
    wait_for(
        lambda: np.allclose(probe.latest_joints(FINGER_NAMES), [0.9, 1.0, 1.1]),
        10,
        'the closed fingers in the joint states',
    )
    assert np.allclose(probe.latest_joints(), workcell.home)  # the arm is not moved by them
    probe.gripper.publish(  # an arm trajectory on the gripper topic is refused
        JointTrajectory(joint_names=list(JOINT_NAMES), points=[point([1.0] * 6, 0.3)])
    )
    probe.gripper.publish(
        JointTrajectory(joint_names=list(FINGER_NAMES), points=[point([0.0] * 3, 0.3)])
    )
    wait_for(
        lambda: np.allclose(probe.latest_joints(FINGER_NAMES), 0.0), 10, 'the fingers opened'
    )
    assert np.allclose(probe.latest_joints(), workcell.home)


def test_unknown_part_reports_failure_with_reason(ros):
    probe, _ = ros
    probe.request.publish(String(data='unicorn'))
    wait_for(
        lambda: probe.status('failed', 'unicorn') is not None, 15, "a 'failed' status for unicorn"
    )
    status, values = probe.status('failed', 'unicorn')
    assert status.name == 'fetch_planner_node' and status.level == DiagnosticStatus.ERROR
    assert "unknown part 'unicorn'" in values['reason']


def executed(probe, part, after, destination):
    """Wait for the fetch of part to be done; its trajectory, finger trajectory and release."""
    wait_for(lambda: probe.status('executing', part, after) is not None, 60, f'{part} executing')
    _, values = probe.status('executing', part, after)
    assert values['destination'] == destination
    duration = float(values['duration'])
    wait_for(lambda: probe.status('done', part, after) is not None, duration + 15, f'{part} done')
    with probe.lock:
        arm, fingers = probe.trajectories[-1], probe.finger_trajectories[-1]
    _, released = probe.status('released', part, after)
    return arm, fingers, duration, released


def seconds(point):
    return point.time_from_start.sec + 1e-9 * point.time_from_start.nanosec


def test_a_predicted_step_is_staged_on_the_tray_and_taken_from_it(ros):
    probe, workcell = ros
    arm_model = kinematics.load_arm(str(bundled_path('models/j2n6s300.urdf')))
    after = len(probe.statuses)
    probe.predicted_steps.publish(String(data='shelf'))
    arm, fingers, duration, released = executed(probe, 'shelf', after, 'tray_1')
    assert probe.history('shelf', after) == ['planned', 'executing', 'released', 'done']
    assert released['tray'].startswith('tray_1=shelf,')
    assert list(arm.joint_names) == list(JOINT_NAMES)
    times = np.array([seconds(p) for p in arm.points])
    assert np.all(np.diff(times) > 0) and times[-1] == pytest.approx(duration, abs=1e-3)
    assert all(
        len(p.positions) == len(p.velocities) == len(p.accelerations) == 6 for p in arm.points
    )
    # the fingers: open at the start, closed while carrying, open again at the end
    assert list(fingers.joint_names) == list(FINGER_NAMES)
    closing = np.array([p.positions for p in fingers.points])
    assert np.allclose(closing[0], 0.0) and np.allclose(closing[-1], 0.0)
    assert closing.max() > 0.5 and seconds(fingers.points[-1]) == pytest.approx(duration, 1e-3)
    # the hand is at the tray slot (the part's grasp point above it) at some sample
    positions = np.array([p.positions for p in arm.points])
    tool = kinematics.forward(arm_model, positions)[:, :3, 3]
    grasp_height = workcell.tasks['shelf_game']['shelf'].grasp_height
    place = workcell.tray[0].position + [0.0, 0.0, grasp_height]
    assert np.min(np.linalg.norm(tool - place, axis=1)) <= 1e-3
    # nothing more is staged for the step (the shelf waits on the tray); the person takes it
    after = len(probe.statuses)
    probe.secondary.publish(String(data='sf1'))
    wait_for(lambda: probe.status('taken', 'shelf', after) is not None, 10, 'shelf taken')
    _, taken = probe.status('taken', 'shelf', after)
    assert taken['destination'] == 'tray' and taken['tray'].startswith('tray_1=,')
    assert probe.status('planned', 'shelf', after) is None
    # idle for HOME_AFTER s: the arm goes home
    home = kinematics.forward(arm_model, workcell.home)[:3, 3]
    wait_for(
        lambda: np.linalg.norm(kinematics.forward(arm_model, probe.latest_joints())[:3, 3] - home)
        <= 1e-3,
        HOME_AFTER + 30,
        'the arm back home',
    )
    probe.predicted_steps.publish(String(data=''))


def test_a_request_is_brought_to_the_handover(ros):
    probe, workcell = ros
    arm_model = kinematics.load_arm(str(bundled_path('models/j2n6s300.urdf')))
    after = len(probe.statuses)
    probe.request.publish(String(data='short_column'))
    arm, _, _, released = executed(probe, 'short_column', after, 'handover')
    assert probe.history('short_column', after) == [
        'queued', 'planned', 'executing', 'released', 'done'
    ]
    assert released['handover'] == 'short_column'
    positions = np.array([p.positions for p in arm.points])
    tools = kinematics.forward(arm_model, positions)
    position, _ = kinematics.pose_errors(tools, workcell.handover.pose)
    nearest = int(np.argmin(position))
    # at the handover, the tool points as the handover's (the planner may turn it about that axis)
    down = tools[nearest, :3, 2] @ workcell.handover.pose[:3, 2]
    assert position[nearest] <= 1e-3 and down >= math.cos(math.radians(1.0))
    with probe.lock:
        latest = probe.markers[-1]
    namespaces = {m.ns for m in latest.markers}
    assert {'table', 'storage_rack', 'tray', 'person', 'tray_slots', 'handover',
            'person_zone', 'tool_path'} <= namespaces
    path = next(m for m in latest.markers if m.ns == 'tool_path')
    assert path.header.frame_id == 'j2n6s300_link_base' and len(path.points) == len(positions)


def test_bad_workcell_exits_with_one_line_and_no_traceback(tmp_path):
    env = dict(
        os.environ, ROS_DOMAIN_ID=str(DOMAIN_ID + 1), ROS_AUTOMATIC_DISCOVERY_RANGE='LOCALHOST'
    )
    process = subprocess.Popen(
        [
            sys.executable,
            '-m',
            'assembly_assist.ros.fetch_planner_node',
            '--ros-args',
            '-p',
            f'workcell:={tmp_path / "missing.yaml"}',
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
        start_new_session=True,
    )
    try:
        _, stderr = process.communicate(timeout=60)
    finally:
        if process.poll() is None:
            os.killpg(process.pid, signal.SIGINT)
            process.wait(timeout=10)
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert process.returncode == 1
    assert len(lines) == 1 and 'cannot read workcell' in lines[0] and 'Traceback' not in stderr


class StubPlanner:
    """A planner of the bundled workcell whose plans raise what it is given (error handling)."""

    task = 'shelf_game'

    def __init__(self, error):
        self.error = error
        self.workcell = load_workcell()
        self.parts = self.workcell.tasks[self.task]

    def plan(self, part, start=None, slot=None, destination='handover', staged=None):
        self.staged = staged
        raise self.error

    def plan_home(self, start, staged=None):
        self.home_staged = staged
        raise self.error


@pytest.fixture
def stub_node(monkeypatch):
    """A FetchPlannerNode (not spinning) on a private context, whose planner is a StubPlanner.

    ``stub_node(error, **parameters)``; its statuses are collected in ``node.published``.
    """
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID + 1)
    nodes = []

    def make(error, **parameters):
        monkeypatch.setattr(
            fetch_planner_node.FetchPlanner, 'from_files', lambda *args: StubPlanner(error)
        )
        overrides = [Parameter(k, value=v) for k, v in parameters.items()]
        node = FetchPlannerNode(context=context, parameter_overrides=overrides)
        node.published = []
        node.publish_status = lambda state, part, **values: node.published.append(
            (state, part, values)
        )
        nodes.append(node)
        return node

    try:
        yield make
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_a_planning_error_is_a_failed_status_and_the_node_goes_on(stub_node):
    node = stub_node(PlanningError('no way'))
    node.on_request(String(data='shelf'))
    node.on_request(String(data='shelf'))
    node.tick()
    node.tick()
    assert [(state, part) for state, part, _ in node.published] == [
        ('queued', 'shelf'), ('queued', 'shelf'), ('failed', 'shelf'), ('failed', 'shelf')
    ]
    assert node.published[-1][2]['reason'] == 'no way'
    assert node.active is None and node.state.requests == () and node.state.moving is None


def test_a_fetch_is_planned_with_the_parts_on_the_tray(stub_node):
    node = stub_node(PlanningError('no way'))
    tray = (('tray_1', 'long_column'), ('tray_2', None), ('tray_3', 'shelf'))
    node.state = dataclasses.replace(node.state, tray=tray)
    node.on_request(String(data='shelf'))
    node.tick()
    assert node.planner.staged == dict(tray)
    node.go_home()  # the way home too
    assert node.planner.home_staged == dict(tray) and node.active is None


def test_a_bug_in_planning_is_not_caught(stub_node):
    node = stub_node(ZeroDivisionError('a bug'))
    node.on_request(String(data='shelf'))
    with pytest.raises(ZeroDivisionError, match='a bug'):
        node.tick()


def test_requests_beyond_max_requests_are_refused_with_a_failed_status(stub_node):
    node = stub_node(PlanningError('unused'), max_requests=2)
    for _ in range(3):
        node.on_request(String(data='shelf'))
    assert [state for state, _, _ in node.published] == ['queued', 'queued', 'failed']
    assert 'full (2 waiting)' in node.published[-1][2]['reason']
    assert node.state.requests == ('shelf', 'shelf')


def test_cancel_drops_waiting_requests_of_a_part_or_all(stub_node):
    node = stub_node(PlanningError('unused'))
    for part in ('shelf', 'long_column', 'shelf'):
        node.on_request(String(data=part))
    node.published.clear()
    node.on_cancel(String(data='shelf'))
    assert node.published == [('cancelled', 'shelf', {'destination': 'handover'})] * 2
    node.on_cancel(String(data=''))
    assert node.published[-1][:2] == ('cancelled', 'long_column')
    assert node.state.requests == ()


def test_long_or_unknown_requests_are_refused_and_echoed_short(stub_node):
    node = stub_node(PlanningError('unused'))
    node.on_request(String(data='x' * 1_000_000))
    state, part, values = node.published[-1]
    assert state == 'failed' and len(part) == 1_000_000  # the status publisher shortens it
    assert len(values['reason']) < 200 and '(1000000 characters)' in values['reason']
    for text in ('shelf\u00a0', '\x1fshelf', 'shelf\x00', ' ' * 20 + 'shelf'):
        node.on_request(String(data=text))
        assert node.published[-1][0] == 'failed', repr(text)
    node.on_request(String(data=' shelf '))  # ASCII whitespace around a token is fine
    assert node.published[-1][0] == 'queued' and node.state.requests == ('shelf',)


def test_the_persons_secondary_actions_update_the_tray_and_bad_ones_are_ignored(stub_node):
    node = stub_node(PlanningError('unused'))
    for text in ('unicorn', 'NOOP', '', 'x' * 10_000):
        node.on_secondary(String(data=text))
    assert node.published == [] and node.state.got == ()
    node.on_secondary(String(data='sf3'))  # a token of the task: a shelf, from storage
    assert node.published == [('taken', 'shelf', {'destination': 'storage'})]
    node.on_secondary(String(data='long_column'))  # a part type
    assert node.state.got == ('shelf', 'long_column')


def test_the_status_shortens_what_it_echoes(stub_node):
    node = stub_node(PlanningError('unused'))
    sent = []
    node.status_publisher.publish = sent.append
    FetchPlannerNode.publish_status(node, 'failed', 'y' * 100_000, reason='r')
    values = {kv.key: kv.value for kv in sent[0].values}
    assert len(values['part']) < 120 and values['tray'] == 'tray_1=,tray_2=,tray_3='


@pytest.mark.parametrize(
    'name, parameter',
    [
        ('sim_arm_node', 'publish_rate:=0.0'),
        ('sim_arm_node', 'publish_rate:=1000.5'),
        ('fetch_planner_node', 'arrival_timeout:=-1.0'),
    ],
)
def test_a_parameter_out_of_its_range_is_one_line_and_exit_code_1(name, parameter):
    result = subprocess.run(
        [str(launcher(name)), '--ros-args', '-p', parameter],
        env=node_env(DOMAIN_ID + 1),
        capture_output=True,
        text=True,
        timeout=60,
        start_new_session=True,
    )
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 1, result.stderr
    assert len(lines) == 1 and lines[0].startswith(f'{name}: error: '), result.stderr
    assert 'out of range' in lines[0] and parameter.split(':=')[0] in lines[0]
