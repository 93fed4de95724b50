"""fetch_planner_node: predicted steps and fetch requests into arm and finger trajectories.

A thin ROS shell around the fetch scheduler (``assembly_assist.anticipation.scheduler``: which
part next, to the staging tray or the handover), the planner (``planner.fetch_planner``) and
the timing of a fetch in motion (``planner.fetch_execution``). This node turns messages into
their calls: the predicted steps (``/assembly/predicted_steps``, the next H steps) feed the
scheduler; requests (``/assembly/fetch_request``) go to the handover first, bounded by
``max_requests``, and ``/assembly/fetch_cancel`` drops waiting ones; the person's secondary
actions say which part they took (from the handover, the tray, or storage) and their primary
actions close a step. One fetch runs at a time, planned from where the last one ended; it
chains to the next without going home, and the arm goes home after ``home_after`` s with
nothing to do. Every change is a DiagnosticStatus on ``/assembly/fetch_status`` with what is on
the tray. The URDF is published on ``/robot_description`` and the workcell with the latest
planned tool path on ``/assembly/workcell_markers`` (both latched).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from builtin_interfaces.msg import Duration
from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
from visualization_msgs.msg import MarkerArray

from assembly_assist.anticipation import scheduler
from assembly_assist.anticipation.scheduler import (
    HANDOVER,
    Predicted,
    SchedulerError,
    StagingState,
)
from assembly_assist.interfaces import (
    FETCH_TOPICS,
    QOS,
    TOPICS,
    StepTextError,
    TextError,
    bare_token,
    parse_steps,
)
from assembly_assist.io.resources import ARM_URDF, bundled_path, task_path
from assembly_assist.io.task_file import load_task
from assembly_assist.method.task import TaskError
from assembly_assist.planner.fetch_execution import (
    DONE,
    RELEASED,
    ActiveFetch,
    echo,
    near,
    shorten,
    start_joints,
)
from assembly_assist.planner.fetch_planner import FetchPlanner, PlanningError
from assembly_assist.planner.kinematics import FINGER_NAMES, JOINT_NAMES, KinematicsError
from assembly_assist.planner.markers import tool_path_marker, workcell_markers
from assembly_assist.planner.workcell import WorkcellError
from assembly_assist.ros.marker_messages import to_marker_array
from assembly_assist.ros.node_util import (
    Parameter,
    declare_parameters,
    deep_qos,
    qos_profile,
    run_node,
)

NODE_NAME = 'fetch_planner_node'
PARAMETERS = {
    'workcell': Parameter(
        '', 'path of the workcell YAML; empty: the bundled config/workcell.yaml'
    ),
    'urdf': Parameter('', 'path of the arm URDF; empty: the bundled models/j2n6s300.urdf'),
    'task': Parameter(
        '', "task whose storage slots serve the fetches; empty: the workcell's default_task"
    ),
    'task_file': Parameter(
        '', "task YAML naming the secondary actions; empty: the bundled config/tasks/<task>.yaml"
    ),
    'predicted_steps_topic': Parameter(
        TOPICS['predicted_steps_topic'], "the next H predicted steps, separated by ';'"
    ),
    'primary_action_topic': Parameter(
        TOPICS['primary_action_topic'], "the person's primary actions (a step ends)"
    ),
    'secondary_action_topic': Parameter(
        TOPICS['secondary_action_topic'], 'the parts the person took (token or part type)'
    ),
    'fetch_request_topic': Parameter(
        FETCH_TOPICS['fetch_request_topic'], 'one part type to bring to the handover'
    ),
    'fetch_cancel_topic': Parameter(
        FETCH_TOPICS['fetch_cancel_topic'],
        "a part type: drop its waiting requests; '' or '*': drop every waiting request",
    ),
    'fetch_status_topic': Parameter(
        FETCH_TOPICS['fetch_status_topic'],
        'DiagnosticStatus: queued / cancelled / planned / executing / released / done / failed',
    ),
    'joint_states_topic': Parameter(
        FETCH_TOPICS['joint_states_topic'], 'the arm joint states (sensor data QoS)'
    ),
    'trajectory_topic': Parameter(FETCH_TOPICS['trajectory_topic'], 'JointTrajectory out'),
    'gripper_topic': Parameter(
        FETCH_TOPICS['gripper_topic'], 'JointTrajectory of the fingers, timed with the arm'
    ),
    'robot_description_topic': Parameter(
        FETCH_TOPICS['robot_description_topic'], 'the URDF (latched), as robot_state_publisher'
    ),
    'markers_topic': Parameter(
        FETCH_TOPICS['markers_topic'], 'MarkerArray of the workcell and the planned tool path'
    ),
    'arrival_tolerance': Parameter(
        0.01,
        'rad: joint states this close to the final point count as arrived',
        low=0.0,
        high=3.14,
    ),
    'arrival_timeout': Parameter(
        5.0,
        's after the trajectory duration before an unfinished fetch fails',
        low=0.0,
        high=3600.0,
    ),
    'max_requests': Parameter(
        10, 'requests waiting at most; one more is refused with a failed status', low=1, high=1000
    ),
    'stage_predictions': Parameter(
        True, 'stage predicted parts on the tray (false: fetch only what is requested)'
    ),
    'home_after': Parameter(
        5.0, 's with nothing to fetch before the arm goes home', low=0.0, high=3600.0
    ),
}


def duration_message(seconds: float) -> Duration:
    """A builtin_interfaces Duration of seconds (rounded to the nanosecond)."""
    nanoseconds = int(round(seconds * 1e9))
    return Duration(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def to_joint_trajectory(trajectory) -> JointTrajectory:
    """The JointTrajectory of a planned trajectory (header stamp zero: start on receipt)."""
    message = JointTrajectory()
    message.joint_names = list(trajectory.joint_names)
    message.points = [
        JointTrajectoryPoint(
            positions=p.tolist(),
            velocities=v.tolist(),
            accelerations=a.tolist(),
            time_from_start=duration_message(t),
        )
        for p, v, a, t in zip(
            trajectory.positions, trajectory.velocities, trajectory.accelerations, trajectory.times
        )
    ]
    return message


def to_finger_trajectory(trajectory, every: int = 10) -> JointTrajectory:
    """The JointTrajectory of a fetch's fingers (FetchTrajectory.fingers), timed with the arm.

    Every ``every``-th sample and the last (10 Hz at the 100 Hz sampling: the fingers move
    about once a second), with velocities from the finite differences of all samples.
    """
    times, fingers = trajectory.times, trajectory.fingers
    velocities = np.gradient(fingers, times, axis=0)
    keep = sorted(set(range(0, len(times), every)) | {len(times) - 1})
    message = JointTrajectory()
    message.joint_names = list(FINGER_NAMES)
    message.points = [
        JointTrajectoryPoint(
            positions=fingers[i].tolist(),
            velocities=velocities[i].tolist(),
            time_from_start=duration_message(times[i]),
        )
        for i in keep
    ]
    return message


def joint_vector(message: JointState) -> np.ndarray | None:
    """The arm's joints 1..6 of a JointState (any order, extras ignored); None if absent or NaN."""
    index = {name: i for i, name in enumerate(message.name)}
    if not all(name in index and index[name] < len(message.position) for name in JOINT_NAMES):
        return None
    values = np.array([message.position[index[name]] for name in JOINT_NAMES], dtype=np.float64)
    return values if np.all(np.isfinite(values)) else None


def tray_text(state: StagingState) -> str:
    """What is on the tray, e.g. ``tray_1=shelf,tray_2=,tray_3=`` (empty: nothing there)."""
    return ','.join(f'{slot}={part or ""}' for slot, part in state.tray)


class FetchPlannerNode(Node):
    """Schedules fetches, plans them, publishes trajectories and status."""

    def __init__(self, **kwargs):
        """Declare parameters, build the planner (errors on bad files), connect topics."""
        super().__init__(NODE_NAME, **kwargs)
        value = declare_parameters(self, PARAMETERS)
        self.planner = FetchPlanner.from_files(
            value['workcell'] or None, value['urdf'] or None, value['task'] or None
        )
        task_file = value['task_file'] or task_path(self.planner.task)
        self.task = load_task(task_file) if Path(task_file).exists() else None
        self.tolerance = float(value['arrival_tolerance'])
        self.timeout = float(value['arrival_timeout'])
        self.max_requests = int(value['max_requests'])
        self.stage = bool(value['stage_predictions'])
        self.home_after = float(value['home_after'])
        self.state = StagingState.empty(slot.name for slot in self.planner.workcell.tray)
        self.predictions = []  # the latest predicted steps, the coming one first
        self.active = None  # the ActiveFetch in motion (or the way home)
        self.last_end = None  # joints where the last motion ended (None: unknown, e.g. home)
        self.idle_since = self.now()
        self.joint_state = None
        reliable = qos_profile(QOS['fetch_request_topic'])
        self.status_publisher = self.create_publisher(
            DiagnosticStatus, value['fetch_status_topic'], reliable
        )
        self.trajectory_publisher = self.create_publisher(
            JointTrajectory, value['trajectory_topic'], reliable
        )
        self.gripper_publisher = self.create_publisher(
            JointTrajectory, value['gripper_topic'], reliable
        )
        self.create_publisher(
            String, value['robot_description_topic'], qos_profile(QOS['robot_description_topic'])
        ).publish(String(data=Path(value['urdf'] or bundled_path(ARM_URDF)).read_text()))
        self.cell_markers = workcell_markers(self.planner.workcell, self.planner.task)
        self.markers_publisher = self.create_publisher(
            MarkerArray, value['markers_topic'], qos_profile(QOS['markers_topic'])
        )
        self.publish_markers()
        self.create_subscription(
            String,
            value['predicted_steps_topic'],
            self.on_predicted_steps,
            qos_profile(QOS['predicted_steps_topic']),
        )
        actions = deep_qos(QOS['primary_action_topic'])  # a burst of a session loses nothing
        self.create_subscription(String, value['primary_action_topic'], self.on_primary, actions)
        self.create_subscription(
            String, value['secondary_action_topic'], self.on_secondary, actions
        )
        self.create_subscription(String, value['fetch_request_topic'], self.on_request, reliable)
        self.create_subscription(String, value['fetch_cancel_topic'], self.on_cancel, reliable)
        self.create_subscription(
            JointState,
            value['joint_states_topic'],
            self.on_joint_state,
            qos_profile(QOS['joint_states_topic']),
        )
        self.create_timer(0.05, self.tick)
        self.get_logger().info(
            f'planning fetches for task {self.planner.task} '
            f'(parts: {", ".join(self.planner.parts)}; tray: {tray_text(self.state)})'
        )

    def on_predicted_steps(self, message: String) -> None:
        """Keep the latest predicted steps; an abstained step ('') is not staged.

        The topic carries no probabilities: a published step counts as certain, and unlikely
        steps are those infer_node abstains on (its confidence_threshold). With horizon 1 an
        abstention is the empty text, which stages nothing either.
        """
        try:
            steps = parse_steps(message.data)
        except StepTextError as error:
            self.get_logger().warning(
                f'ignoring predicted steps: {error}', throttle_duration_sec=5.0
            )
            return
        self.predictions = [
            Predicted((), 0.0) if step is None else Predicted(step, 1.0) for step in steps
        ]

    def on_request(self, message: String) -> None:
        """Queue a fetch of one part type to the handover, or refuse it with a failed status."""
        try:
            part = bare_token(message.data)
        except TextError as error:
            self.refuse(message.data, f'not a part type: {error}')
            return
        if part not in self.planner.parts:
            known = ', '.join(self.planner.parts)
            self.refuse(part, f'unknown part {echo(part)} (parts: {known})')
            return
        try:
            self.state = scheduler.request_within(self.state, part, self.max_requests)
        except SchedulerError as error:
            self.refuse(part, str(error))
            return
        self.publish_status('queued', part, destination=HANDOVER)

    def on_cancel(self, message: String) -> None:
        """Drop the waiting requests of a part type ('' or '*': all of them)."""
        try:
            part = bare_token(message.data)
        except TextError as error:
            self.get_logger().warning(f'ignoring a cancel: {error}', throttle_duration_sec=5.0)
            return
        self.state, dropped = scheduler.cancel(self.state, None if part in ('', '*') else part)
        for each in dropped:
            self.publish_status('cancelled', each, destination=HANDOVER)
        if not dropped:
            self.get_logger().info(f'cancel {echo(part)}: no such request is waiting')

    def on_secondary(self, message: String) -> None:
        """The person took a part: from the handover, the tray, or storage (scheduler rule 6)."""
        try:
            text = bare_token(message.data)
        except TextError:
            text = message.data  # named in the warning below, as any other unknown text
        part = self.part_of(text)
        if part is None:
            self.get_logger().warning(
                f'ignoring secondary action {echo(text)}: not a part type of task '
                f'{self.planner.task} nor a declared secondary action',
                throttle_duration_sec=5.0,
            )
            return
        if part:
            self.state, place = scheduler.person_got(self.state, part)
            self.publish_status('taken', part, destination=place)

    def on_primary(self, message: String) -> None:
        """The person completed a primary action: the parts they got belong to a past step."""
        self.state = scheduler.primary_action_done(self.state)

    def part_of(self, text: str) -> str | None:
        """The part type a secondary action brings; '' for NOOP; None if it names none."""
        if text == 'NOOP':
            return ''
        if text in self.planner.parts:
            return text
        if self.task is not None and self.task.is_secondary(text):
            return self.task.part_of(text)
        return None

    def on_joint_state(self, message: JointState) -> None:
        """Keep the latest complete, finite joint state of the arm."""
        values = joint_vector(message)
        if values is None:
            self.get_logger().warning(
                'ignoring a joint state without finite values for all arm joints',
                throttle_duration_sec=5.0,
            )
        else:
            self.joint_state = values

    def now(self) -> float:
        """The node's clock in seconds (the time of the execution core)."""
        return self.get_clock().now().nanoseconds * 1e-9

    def tick(self) -> None:
        """Follow the motion in progress; when the arm is free, start the next fetch or go home."""
        if self.active is not None:
            self.follow()
        if self.active is None:
            fetch = scheduler.next_fetch(self.state, self.predictions if self.stage else [])
            if fetch is not None:
                self.start(fetch)
            elif self.now() - self.idle_since >= self.home_after and not self.at_home():
                self.go_home()

    def follow(self) -> None:
        """Report the release and the end of the motion in progress."""
        outcome = self.active.check(self.now(), self.joint_state)
        if outcome is None:
            return
        motion = self.active
        if outcome.state == RELEASED:
            self.state = scheduler.release(self.state)
            self.publish_status('released', motion.part, destination=motion.destination)
            return
        self.active, self.last_end, self.idle_since = None, outcome.end, self.now()
        if not motion.part:  # the way home
            return
        if outcome.state == DONE:
            self.state = scheduler.done(self.state)
        else:
            self.get_logger().warning(f'fetch of {motion.part!r} failed: {outcome.reason}')
            self.state = (
                scheduler.done(self.state) if motion.released else scheduler.failed(self.state)
            )
        self.publish_status(
            outcome.state,
            motion.part,
            duration=motion.duration,
            slot=motion.slot,
            destination=motion.destination,
            reason=outcome.reason,
        )

    def start(self, fetch) -> None:
        """Plan a fetch and publish it; a PlanningError is reported on the status topic.

        The parts on the tray are obstacles to it. Only the planner's own error is caught:
        anything else is a bug and prints its traceback.
        """
        begin = start_joints(self.last_end, self.joint_state, self.tolerance)
        try:
            trajectory = self.planner.plan(
                fetch.part, begin, destination=fetch.destination, staged=dict(self.state.tray)
            )
        except PlanningError as exc:
            self.get_logger().error(f'fetch of {fetch.part!r} failed: {exc}')
            self.state = scheduler.failed(scheduler.start(self.state, fetch))
            self.publish_status('failed', fetch.part, destination=fetch.destination,
                                reason=str(exc))
            return
        self.state = scheduler.start(self.state, fetch)
        values = dict(duration=trajectory.duration, slot=trajectory.slot,
                      destination=fetch.destination)
        self.publish_status('planned', fetch.part, **values)
        self.trajectory_publisher.publish(to_joint_trajectory(trajectory))
        self.gripper_publisher.publish(to_finger_trajectory(trajectory))
        self.publish_markers(trajectory)
        self.active = ActiveFetch.of(trajectory, self.now(), self.tolerance, self.timeout)
        self.publish_status('executing', fetch.part, **values)
        self.get_logger().info(
            f'fetching {fetch.part} from {trajectory.slot} to {fetch.destination}: '
            f'{trajectory.duration:.2f} s (released after {trajectory.release_time:.2f} s)'
        )

    def at_home(self) -> bool:
        """Whether the arm is (or, without joint states, was last sent) at home."""
        joints = self.joint_state if self.joint_state is not None else self.last_end
        return joints is None or near(joints, self.planner.workcell.home, self.tolerance)

    def go_home(self) -> None:
        """Send the arm home from where it is (after home_after s with nothing to fetch)."""
        begin = start_joints(self.last_end, self.joint_state, self.tolerance)
        try:
            trajectory = self.planner.plan_home(begin, dict(self.state.tray))
        except PlanningError as exc:
            self.get_logger().error(f'cannot go home: {exc}', throttle_duration_sec=30.0)
            self.idle_since = self.now()
            return
        self.trajectory_publisher.publish(to_joint_trajectory(trajectory))
        self.active = ActiveFetch.homing(trajectory, self.now(), self.tolerance, self.timeout)
        self.get_logger().info(f'nothing to fetch: going home ({trajectory.duration:.2f} s)')

    def publish_markers(self, trajectory=None) -> None:
        """The workcell's markers, with the tool path of ``trajectory`` if one is given."""
        markers = list(self.cell_markers)
        if trajectory is not None:
            markers.append(tool_path_marker(self.planner.arm, trajectory))
        self.markers_publisher.publish(
            to_marker_array(markers, self.get_clock().now().to_msg())
        )

    def refuse(self, part: str, reason: str) -> None:
        """A request that is not queued: a failed status and a warning (throttled)."""
        self.get_logger().warning(f'refused fetch request: {reason}', throttle_duration_sec=5.0)
        self.publish_status('failed', part, destination=HANDOVER, reason=reason)

    def publish_status(
        self,
        state: str,
        part: str,
        duration: float | None = None,
        slot: str = '',
        destination: str = '',
        reason: str = '',
    ) -> None:
        """Publish a DiagnosticStatus of a fetch: its state, part, duration (s), slot and so on.

        Every status also says how many requests wait and what is on the tray and at the handover.
        """
        values = {
            'part': shorten(part),
            'duration': '' if duration is None else f'{duration:.3f}',
            'slot': slot,
            'destination': destination,
            'reason': reason,
            'queued': str(len(self.state.requests)),
            'tray': tray_text(self.state),
            'handover': ','.join(self.state.handover),
        }
        level = DiagnosticStatus.ERROR if state == 'failed' else DiagnosticStatus.OK
        self.status_publisher.publish(
            DiagnosticStatus(
                level=level,
                name=self.get_name(),
                message=state,
                hardware_id='j2n6s300',
                values=[KeyValue(key=k, value=v) for k, v in values.items()],
            )
        )


def main(args=None) -> int:
    """Run the node until Ctrl-C; a bad workcell, URDF or task: one line, exit code 1."""
    return run_node(FetchPlannerNode, (WorkcellError, KinematicsError, TaskError), NODE_NAME, args)


if __name__ == '__main__':
    sys.exit(main())
