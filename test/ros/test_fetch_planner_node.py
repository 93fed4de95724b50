"""fetch_planner_node and sim_arm_node over real DDS on loopback (in-process nodes).

The domain id (the test base plus 0..9) depends on the process id, so that two runs of this
module at the same time (e.g. a full test run and a single-module run) do not hear each other.
"""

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
        self.prediction = self.node.create_publisher(
            String, '/assembly/predicted_secondary_action', LATCHED
        )
        self.request = self.node.create_publisher(String, '/assembly/fetch_request', RELIABLE)
        self.raw_trajectory = self.node.create_publisher(
            JointTrajectory, '/joint_trajectory_controller/joint_trajectory', RELIABLE
        )
        self.gripper = self.node.create_publisher(
            JointTrajectory, '/gripper_controller/joint_trajectory', RELIABLE
        )
        self.trajectories, self.statuses, self.joint_states = [], [], []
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

    def _keep(self, store):
        def callback(message):
            with self.lock:
                store.append(message)

        return callback

    def status(self, message, part):
        """The first status with this message for this part, or None."""
        with self.lock:
            for status in self.statuses:
                values = {kv.key: kv.value for kv in status.values}
                if status.message == message and values.get('part') == part:
                    return status, values
        return None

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
    data['grasp_dwell'] = 0.1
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
        nodes.append(FetchPlannerNode(context=context, parameter_overrides=[workcell]))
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


def test_predicted_shelf_is_fetched_and_executed(ros):
    probe, workcell = ros
    arm = kinematics.load_arm(str(bundled_path('models/j2n6s300.urdf')))
    probe.prediction.publish(String(data='shelf'))
    wait_for(
        lambda: probe.status('executing', 'shelf') is not None,
        60,
        "an 'executing' status for shelf",
    )
    _, values = probe.status('executing', 'shelf')
    duration = float(values['duration'])
    wait_for(
        lambda: probe.status('done', 'shelf') is not None,
        duration + 15,
        "a 'done' status for shelf",
    )
    with probe.lock:
        trajectory = probe.trajectories[-1]
    assert list(trajectory.joint_names) == list(JOINT_NAMES)
    times = np.array(
        [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in trajectory.points]
    )
    assert np.all(np.diff(times) > 0) and times[-1] == pytest.approx(duration, abs=1e-3)
    assert all(
        len(p.positions) == len(p.velocities) == len(p.accelerations) == 6
        for p in trajectory.points
    )
    positions = np.array([p.positions for p in trajectory.points])
    tools = kinematics.forward(arm, positions)
    position, rotation = kinematics.pose_errors(tools, workcell.handover.pose)
    nearest = int(np.argmin(position))
    assert position[nearest] <= 1e-3 and rotation[nearest] <= math.radians(1.0), (
        'never at the handover pose'
    )
    final = positions[-1]
    assert np.allclose(probe.latest_joints(), final, atol=1e-3), (
        'the simulated arm did not end at the final point'
    )
    end_error, _ = kinematics.pose_errors(
        kinematics.forward(arm, probe.latest_joints()), kinematics.forward(arm, final)
    )
    assert end_error <= 1e-3
    statuses = [
        s.message
        for s in probe.statuses
        if {kv.key: kv.value for kv in s.values}.get('part') == 'shelf'
    ]
    assert statuses == ['planned', 'executing', 'done']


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
    """A planner that raises what it is given, for the error handling of the node."""

    task, parts = 'shelf_game', {'shelf': None}

    def __init__(self, error):
        self.error = error

    def plan(self, part, start=None):
        raise self.error


@pytest.fixture
def stub_node(monkeypatch):
    """A FetchPlannerNode (not spinning) on a private context, whose planner is a StubPlanner."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=DOMAIN_ID + 1)
    nodes = []

    def make(error):
        monkeypatch.setattr(
            fetch_planner_node.FetchPlanner, 'from_files', lambda *args: StubPlanner(error)
        )
        nodes.append(FetchPlannerNode(context=context))
        return nodes[-1]

    try:
        yield make
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def test_a_planning_error_is_a_failed_status_and_the_node_goes_on(stub_node):
    node = stub_node(PlanningError('no way'))
    published = []
    node.publish_status = lambda state, part, **values: published.append((state, part, values))
    node.queue = [('shelf', 'request'), ('shelf', 'request')]
    node.tick()
    node.tick()
    assert published == [('failed', 'shelf', {'reason': 'no way'})] * 2
    assert node.active is None and node.queue == []


def test_a_bug_in_planning_is_not_caught(stub_node):
    node = stub_node(ZeroDivisionError('a bug'))
    node.queue = [('shelf', 'request')]
    with pytest.raises(ZeroDivisionError, match='a bug'):
        node.tick()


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
