"""sim_arm_node: a simulated j2n6s300 following JointTrajectory messages, publishing /joint_states.

The arm starts at the workcell's home. A trajectory starts on receipt and is followed by linear
interpolation in time between its points; after its last point the arm holds still. A new
trajectory replaces the one in progress. Malformed trajectories are logged and ignored.
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from assembly_assist.interfaces import FETCH_TOPICS, QOS
from assembly_assist.planner.kinematics import JOINT_NAMES
from assembly_assist.planner.workcell import WorkcellError, load_workcell
from assembly_assist.ros.node_util import Parameter, declare_parameters, qos_profile, run_node

NODE_NAME = 'sim_arm_node'
PARAMETERS = {
    'workcell': Parameter(
        '', 'path of the workcell YAML (for home); empty: the bundled config/workcell.yaml'
    ),
    'joint_states_topic': Parameter(
        FETCH_TOPICS['joint_states_topic'], 'JointState out (sensor data QoS)'
    ),
    'trajectory_topic': Parameter(FETCH_TOPICS['trajectory_topic'], 'JointTrajectory in'),
    'publish_rate': Parameter(100.0, 'Hz of the joint state publisher', low=1.0, high=1000.0),
}


class TrajectoryMessageError(ValueError):
    """A JointTrajectory message the simulated arm cannot follow."""


def parse_trajectory(message: JointTrajectory, start: np.ndarray) -> tuple:
    """Times (n,), positions (n, 6), velocities (n, 6) of a trajectory, in JOINT_NAMES order.

    Points without velocities get zeros. If the first point is after t = 0, the current state
    start is prepended at t = 0. Raises TrajectoryMessageError naming what is wrong.
    """
    names = list(message.joint_names)
    if sorted(names) != sorted(JOINT_NAMES):
        raise TrajectoryMessageError(f'joint names {names} are not {list(JOINT_NAMES)}')
    if not message.points:
        raise TrajectoryMessageError('the trajectory has no points')
    order = [names.index(name) for name in JOINT_NAMES]
    times, positions, velocities = [], [], []
    for i, point in enumerate(message.points):
        if len(point.positions) != len(names) or len(point.velocities) not in (0, len(names)):
            raise TrajectoryMessageError(
                f'point {i} has {len(point.positions)} positions and {len(point.velocities)} '
                f'velocities for {len(names)} joints'
            )
        times.append(point.time_from_start.sec + 1e-9 * point.time_from_start.nanosec)
        positions.append([point.positions[j] for j in order])
        velocities.append(
            [point.velocities[j] for j in order] if len(point.velocities) else [0.0] * len(names)
        )
    times, positions, velocities = np.array(times), np.array(positions), np.array(velocities)
    if not (np.all(np.isfinite(positions)) and np.all(np.isfinite(velocities))):
        raise TrajectoryMessageError('the trajectory contains NaN or infinite values')
    if np.any(np.diff(times) <= 0.0):
        raise TrajectoryMessageError('time_from_start is not strictly increasing')
    if times[0] > 0.0:
        times = np.concatenate([[0.0], times])
        positions = np.vstack([start[None], positions])
        velocities = np.vstack([np.zeros((1, len(names))), velocities])
    return times, positions, velocities


def state_at(times: np.ndarray, positions: np.ndarray, velocities: np.ndarray, t: float) -> tuple:
    """Positions and velocities at time t, linearly interpolated (held after the last point)."""
    if t >= times[-1]:
        return positions[-1].copy(), np.zeros(positions.shape[1])
    k = int(np.clip(np.searchsorted(times, t, side='right') - 1, 0, len(times) - 2))
    w = (t - times[k]) / (times[k + 1] - times[k])
    w = min(max(w, 0.0), 1.0)
    return (1 - w) * positions[k] + w * positions[k + 1], (1 - w) * velocities[k] + w * velocities[
        k + 1
    ]


class SimArmNode(Node):
    """Follows trajectories and publishes the simulated joint states."""

    def __init__(self, **kwargs):
        """Declare parameters, start at home (WorkcellError on a bad workcell), connect topics.

        A publish_rate outside 1..1000 Hz (NaN included) is refused by rclpy at declaration
        (a ParameterException, which run_node reports in one line).
        """
        super().__init__(NODE_NAME, **kwargs)
        value = declare_parameters(self, PARAMETERS)
        self.positions = np.array(load_workcell(value['workcell'] or None).home)
        self.velocities = np.zeros(len(JOINT_NAMES))
        self.active = None  # (times, positions, velocities, start time)
        reliable = qos_profile(QOS['trajectory_topic'])
        self.publisher = self.create_publisher(
            JointState, value['joint_states_topic'], qos_profile(QOS['joint_states_topic'])
        )
        self.create_subscription(
            JointTrajectory, value['trajectory_topic'], self.on_trajectory, reliable
        )
        self.create_timer(1.0 / value['publish_rate'], self.step)

    def on_trajectory(self, message: JointTrajectory) -> None:
        """Start following a trajectory now, or log why it is rejected."""
        try:
            times, positions, velocities = parse_trajectory(message, self.positions)
        except TrajectoryMessageError as exc:
            self.get_logger().error(f'rejected trajectory: {exc}')
            return
        self.active = (times, positions, velocities, self.get_clock().now())
        self.get_logger().info(f'following a trajectory of {len(times)} points, {times[-1]:.2f} s')

    def step(self) -> None:
        """Advance along the active trajectory and publish the joint state."""
        if self.active is not None:
            times, positions, velocities, started = self.active
            t = (self.get_clock().now() - started).nanoseconds * 1e-9
            self.positions, self.velocities = state_at(times, positions, velocities, t)
            if t >= times[-1]:
                self.active = None
        message = JointState(
            name=list(JOINT_NAMES),
            position=self.positions.tolist(),
            velocity=self.velocities.tolist(),
        )
        message.header.stamp = self.get_clock().now().to_msg()
        self.publisher.publish(message)


def main(args=None) -> int:
    """Run the node until Ctrl-C or shutdown; a bad workcell: one line on stderr, exit code 1."""
    return run_node(SimArmNode, (WorkcellError,), NODE_NAME, args)


if __name__ == '__main__':
    sys.exit(main())
