"""fetch_planner_node: predicted steps and fetch requests into arm trajectories (thin ROS shell).

Each part type of a predicted step (or a fetch request) queues one fetch. Fetches run one at a
time: the next one is planned from where the last one ended, once its trajectory's duration has
elapsed and the joint states (if any arrive) have reached its final point. Those decisions are
``assembly_assist.planner.fetch_queue``'s; this node turns its clock into seconds, JointState
into joint vectors, and their outcomes into status messages.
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

from assembly_assist.interfaces import FETCH_TOPICS, QOS, StepTextError, parse_step
from assembly_assist.io.resources import ARM_URDF, bundled_path
from assembly_assist.planner.fetch_planner import FetchPlanner, PlanningError
from assembly_assist.planner.fetch_queue import (
    DONE,
    PREDICTED,
    REQUESTED,
    ActiveFetch,
    queue_fetches,
    start_joints,
)
from assembly_assist.planner.kinematics import JOINT_NAMES, KinematicsError
from assembly_assist.planner.workcell import WorkcellError
from assembly_assist.ros.node_util import Parameter, declare_parameters, qos_profile, run_node

NODE_NAME = 'fetch_planner_node'
PARAMETERS = {
    'workcell': Parameter(
        '', 'path of the workcell YAML; empty: the bundled config/workcell.yaml'
    ),
    'urdf': Parameter('', 'path of the arm URDF; empty: the bundled models/j2n6s300.urdf'),
    'task': Parameter(
        '', "task whose storage slots serve the fetches; empty: the workcell's default_task"
    ),
    'prediction_topic': Parameter(
        FETCH_TOPICS['prediction_topic'], 'predicted step: part types joined by ","'
    ),
    'fetch_request_topic': Parameter(
        FETCH_TOPICS['fetch_request_topic'], 'one part type to fetch'
    ),
    'fetch_status_topic': Parameter(
        FETCH_TOPICS['fetch_status_topic'], 'DiagnosticStatus: planned / executing / done / failed'
    ),
    'joint_states_topic': Parameter(
        FETCH_TOPICS['joint_states_topic'], 'the arm joint states (sensor data QoS)'
    ),
    'trajectory_topic': Parameter(FETCH_TOPICS['trajectory_topic'], 'JointTrajectory out'),
    'robot_description_topic': Parameter(
        FETCH_TOPICS['robot_description_topic'], 'the URDF (latched), as robot_state_publisher'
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
    'supersede_predictions': Parameter(
        True,
        'a new predicted step replaces the predicted '
        'fetches not started yet (requested fetches always '
        'stay queued)',
    ),
}


def to_joint_trajectory(trajectory) -> JointTrajectory:
    """The JointTrajectory of a planned trajectory (header stamp zero: start on receipt)."""
    message = JointTrajectory()
    message.joint_names = list(trajectory.joint_names)
    nanoseconds = np.round(trajectory.times * 1e9).astype(np.int64)
    message.points = [
        JointTrajectoryPoint(
            positions=p.tolist(),
            velocities=v.tolist(),
            accelerations=a.tolist(),
            time_from_start=Duration(
                sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000)
            ),
        )
        for p, v, a, ns in zip(
            trajectory.positions, trajectory.velocities, trajectory.accelerations, nanoseconds
        )
    ]
    return message


def joint_vector(message: JointState) -> np.ndarray | None:
    """The arm's joints 1..6 of a JointState (any order, extras ignored); None if absent or NaN."""
    index = {name: i for i, name in enumerate(message.name)}
    if not all(name in index and index[name] < len(message.position) for name in JOINT_NAMES):
        return None
    values = np.array([message.position[index[name]] for name in JOINT_NAMES], dtype=np.float64)
    return values if np.all(np.isfinite(values)) else None


class FetchPlannerNode(Node):
    """Queues fetches, plans them with a FetchPlanner, publishes trajectories and status."""

    def __init__(self, **kwargs):
        """Declare parameters, build the planner (errors on bad files), connect topics."""
        super().__init__(NODE_NAME, **kwargs)
        value = declare_parameters(self, PARAMETERS)
        self.planner = FetchPlanner.from_files(
            value['workcell'] or None, value['urdf'] or None, value['task'] or None
        )
        self.tolerance = float(value['arrival_tolerance'])
        self.timeout = float(value['arrival_timeout'])
        self.supersede = bool(value['supersede_predictions'])
        self.queue = []  # (part, PREDICTED or REQUESTED), oldest first
        self.active = None  # the ActiveFetch being executed
        self.last_end = None  # joints where the last completed fetch ended (None: unknown)
        self.joint_state = None
        latched = qos_profile(QOS['prediction_topic'])
        reliable = qos_profile(QOS['fetch_request_topic'])
        self.status_publisher = self.create_publisher(
            DiagnosticStatus, value['fetch_status_topic'], reliable
        )
        self.trajectory_publisher = self.create_publisher(
            JointTrajectory, value['trajectory_topic'], reliable
        )
        self.create_subscription(String, value['prediction_topic'], self.on_prediction, latched)
        self.create_subscription(String, value['fetch_request_topic'], self.on_request, reliable)
        self.create_subscription(
            JointState,
            value['joint_states_topic'],
            self.on_joint_state,
            qos_profile(QOS['joint_states_topic']),
        )
        self.create_timer(0.05, self.tick)
        self.create_publisher(
            String, value['robot_description_topic'], qos_profile(QOS['robot_description_topic'])
        ).publish(String(data=Path(value['urdf'] or bundled_path(ARM_URDF)).read_text()))
        self.get_logger().info(
            f'planning fetches for task {self.planner.task} '
            f'(parts: {", ".join(self.planner.parts)})'
        )

    def on_prediction(self, message: String) -> None:
        """Queue one fetch per part type of a predicted step; abstain on NOOP or empty."""
        try:
            parts = list(parse_step(message.data) or ())
        except StepTextError as error:
            self.get_logger().warning(f'ignoring predicted step: {error}')
            return
        if not parts:
            self.get_logger().info(f'predicted step {message.data!r}: nothing to fetch')
        self.queue, dropped = queue_fetches(self.queue, parts, PREDICTED, self.supersede)
        if dropped:
            self.get_logger().info(
                f'predicted step {message.data!r} replaces the waiting '
                f'predicted fetches of {", ".join(dropped)}'
            )

    def on_request(self, message: String) -> None:
        """Queue a fetch of one part type."""
        part = message.data.strip()
        if part:
            self.queue, _ = queue_fetches(self.queue, [part], REQUESTED, self.supersede)
        else:
            self.get_logger().warning('ignoring an empty fetch request')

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
        """The node's clock in seconds (the time of the fetch queue core)."""
        return self.get_clock().now().nanoseconds * 1e-9

    def tick(self) -> None:
        """Finish the active fetch once arrived (or timed out); otherwise start the next one."""
        if self.active is not None:
            outcome = self.active.check(self.now(), self.joint_state)
            if outcome is not None:
                fetch, self.active, self.last_end = self.active, None, outcome.end
                if outcome.state != DONE:
                    self.get_logger().warning(f'fetch of {fetch.part!r} failed: {outcome.reason}')
                self.publish_status(
                    outcome.state,
                    fetch.part,
                    duration=fetch.duration,
                    slot=fetch.slot,
                    reason=outcome.reason,
                )
        if self.active is None and self.queue:
            part, _ = self.queue.pop(0)
            self.start(part)

    def start(self, part: str) -> None:
        """Plan a fetch of part and publish it; a PlanningError is reported on the status topic.

        Only the planner's own error is caught: anything else is a bug and prints its traceback.
        """
        start = start_joints(self.last_end, self.joint_state, self.tolerance)
        try:
            trajectory = self.planner.plan(part, start)
        except PlanningError as exc:
            self.get_logger().error(f'fetch of {part!r} failed: {exc}')
            self.publish_status('failed', part, reason=str(exc))
            return
        self.publish_status('planned', part, duration=trajectory.duration, slot=trajectory.slot)
        self.trajectory_publisher.publish(to_joint_trajectory(trajectory))
        self.active = ActiveFetch.of(trajectory, self.now(), self.tolerance, self.timeout)
        self.publish_status('executing', part, duration=trajectory.duration, slot=trajectory.slot)
        self.get_logger().info(
            f'fetching {part} from {trajectory.slot}: {trajectory.duration:.2f} s'
        )

    def publish_status(
        self,
        state: str,
        part: str,
        duration: float | None = None,
        slot: str = '',
        reason: str = '',
    ) -> None:
        """Publish a DiagnosticStatus: the state, part, duration (s), slot, reason, queued."""
        values = {
            'part': part,
            'duration': '' if duration is None else f'{duration:.3f}',
            'slot': slot,
            'reason': reason,
            'queued': str(len(self.queue)),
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
    """Run the node until Ctrl-C; a bad workcell or URDF: one line on stderr, exit code 1."""
    return run_node(FetchPlannerNode, (WorkcellError, KinematicsError), NODE_NAME, args)


if __name__ == '__main__':
    sys.exit(main())
