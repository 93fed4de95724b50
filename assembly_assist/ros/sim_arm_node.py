"""sim_arm_node: a simulated j2n6s300 following JointTrajectory messages, publishing /joint_states.

Two joint groups, each with its own trajectory topic: the arm (joints 1..6, starting at the
workcell's home) and the three fingers (starting open), as a ros2_control setup gives each its
own controller. A trajectory starts on receipt and is followed by linear interpolation in time
between its points; after its last point the group holds still. A new trajectory replaces the
one in progress of its group. Malformed trajectories are logged and ignored. ``/joint_states``
carries all nine joints.
"""

from __future__ import annotations

import sys

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from assembly_assist.interfaces import FETCH_TOPICS, QOS
from assembly_assist.planner.kinematics import FINGER_NAMES, JOINT_NAMES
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
    'trajectory_topic': Parameter(FETCH_TOPICS['trajectory_topic'], 'JointTrajectory in (arm)'),
    'gripper_topic': Parameter(FETCH_TOPICS['gripper_topic'], 'JointTrajectory in (fingers)'),
    'publish_rate': Parameter(100.0, 'Hz of the joint state publisher', low=1.0, high=1000.0),
}


class TrajectoryMessageError(ValueError):
    """A JointTrajectory message the simulated arm cannot follow."""


def parse_trajectory(message: JointTrajectory, start: np.ndarray, joints=JOINT_NAMES) -> tuple:
    """Times (n,), positions (n, j), velocities (n, j) of a trajectory of a group, in its order.

    ``joints`` names the group (JOINT_NAMES: the arm, FINGER_NAMES: the fingers). Points without
    velocities get zeros. If the first point is after t = 0, the current state start is
    prepended at t = 0. Raises TrajectoryMessageError naming what is wrong.
    """
    names = list(message.joint_names)
    if sorted(names) != sorted(joints):
        raise TrajectoryMessageError(f'joint names {names} are not {list(joints)}')
    if not message.points:
        raise TrajectoryMessageError('the trajectory has no points')
    order = [names.index(name) for name in joints]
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


class JointGroup:
    """One simulated controller: a group's joint state and the trajectory it follows."""

    def __init__(self, names: tuple, positions: np.ndarray):
        """A group at rest at positions."""
        self.names = names
        self.positions = np.array(positions, dtype=np.float64)
        self.velocities = np.zeros(len(names))
        self.active = None  # (times, positions, velocities, start time in s)

    def follow(self, message: JointTrajectory, now: float) -> float:
        """Start following message at time now (s); its duration. TrajectoryMessageError."""
        times, positions, velocities = parse_trajectory(message, self.positions, self.names)
        self.active = (times, positions, velocities, now)
        return float(times[-1])

    def advance(self, now: float) -> None:
        """The state at time now (s) along the active trajectory."""
        if self.active is not None:
            times, positions, velocities, started = self.active
            self.positions, self.velocities = state_at(times, positions, velocities, now - started)
            if now - started >= times[-1]:
                self.active = None


class SimArmNode(Node):
    """Follows arm and finger trajectories and publishes the simulated joint states."""

    def __init__(self, **kwargs):
        """Declare parameters, start at home (WorkcellError on a bad workcell), connect topics.

        A publish_rate outside 1..1000 Hz (NaN included) is refused by rclpy at declaration
        (a ParameterException, which run_node reports in one line).
        """
        super().__init__(NODE_NAME, **kwargs)
        value = declare_parameters(self, PARAMETERS)
        self.arm = JointGroup(JOINT_NAMES, load_workcell(value['workcell'] or None).home)
        self.fingers = JointGroup(FINGER_NAMES, np.zeros(len(FINGER_NAMES)))
        reliable = qos_profile(QOS['trajectory_topic'])
        self.publisher = self.create_publisher(
            JointState, value['joint_states_topic'], qos_profile(QOS['joint_states_topic'])
        )
        for group, topic in ((self.arm, 'trajectory_topic'), (self.fingers, 'gripper_topic')):
            self.create_subscription(
                JointTrajectory,
                value[topic],
                lambda message, group=group: self.on_trajectory(group, message),
                reliable,
            )
        self.create_timer(1.0 / value['publish_rate'], self.step)

    def now(self) -> float:
        """The node's clock in seconds."""
        return self.get_clock().now().nanoseconds * 1e-9

    def on_trajectory(self, group: JointGroup, message: JointTrajectory) -> None:
        """Start following a trajectory of group now, or log why it is rejected."""
        kind = 'arm' if group is self.arm else 'finger'
        try:
            duration = group.follow(message, self.now())
        except TrajectoryMessageError as exc:
            self.get_logger().error(f'rejected {kind} trajectory: {exc}')
            return
        self.get_logger().info(
            f'following a {kind} trajectory of {len(message.points)} points, {duration:.2f} s'
        )

    def step(self) -> None:
        """Advance both groups and publish the joint state of all their joints."""
        now = self.now()
        for group in (self.arm, self.fingers):
            group.advance(now)
        message = JointState(
            name=[*self.arm.names, *self.fingers.names],
            position=[*self.arm.positions.tolist(), *self.fingers.positions.tolist()],
            velocity=[*self.arm.velocities.tolist(), *self.fingers.velocities.tolist()],
        )
        message.header.stamp = self.get_clock().now().to_msg()
        self.publisher.publish(message)


def main(args=None) -> int:
    """Run the node until Ctrl-C or shutdown; a bad workcell: one line on stderr, exit code 1."""
    return run_node(SimArmNode, (WorkcellError,), NODE_NAME, args)


if __name__ == '__main__':
    sys.exit(main())
