"""What the three nodes share: rclpy QoS profiles, parameter declaration, start and spin.

The QoS table and the names are in ``assembly_assist.interfaces``; this module turns them into
rclpy objects.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def qos_profile(spec: dict) -> QoSProfile:
    """The rclpy QoSProfile of a QoS table entry (``interfaces.ACTION_QOS``, ...)."""
    return QoSProfile(history=HistoryPolicy[spec['history'].upper()], depth=spec['depth'],
                      reliability=ReliabilityPolicy[spec['reliability'].upper()],
                      durability=DurabilityPolicy[spec['durability'].upper()])


def subscriber_qos(spec: dict) -> QoSProfile:
    """QoS for a subscriber of a topic published with ``spec``: deep enough to miss nothing."""
    return qos_profile(dict(spec, depth=max(spec['depth'], 100)))


@dataclass(frozen=True)
class Parameter:
    """A node parameter declared up front: default, description, range, and whether it is live.

    ``low`` and ``high`` bound a number (an inclusive range that ``ros2 param describe`` shows
    and rclpy enforces); a ``live`` parameter may be changed with ``ros2 param set``, every
    other one is read-only.
    """

    default: object
    description: str
    low: float | int | None = None
    high: float | int | None = None
    live: bool = False

    def descriptor(self) -> ParameterDescriptor:
        """The ParameterDescriptor of this parameter."""
        descriptor = ParameterDescriptor(description=self.description, read_only=not self.live)
        if self.low is not None:
            if isinstance(self.default, float):
                descriptor.floating_point_range = [FloatingPointRange(
                    from_value=float(self.low), to_value=float(self.high), step=0.0)]
            else:
                descriptor.integer_range = [IntegerRange(
                    from_value=int(self.low), to_value=int(self.high), step=1)]
        return descriptor


def declare_parameters(node, table: dict) -> dict:
    """Declare every parameter of ``table`` (name -> Parameter) on ``node``; their values."""
    for name, parameter in table.items():
        node.declare_parameter(name, parameter.default, parameter.descriptor())
    return {name: node.get_parameter(name).value for name in table}


def run_node(make_node, startup_errors: tuple, name: str, args=None) -> int:
    """Build a node and spin it until Ctrl-C or shutdown; the exit code.

    An error of ``startup_errors`` (the project's own error types: a bad model or workcell) or
    a parameter rclpy refuses, raised while the node is built, is one line on stderr,
    ``<name>: error: ...``, and exit code 1. Nothing is caught around ``spin``: a bug in a
    callback prints its traceback.
    """
    rclpy.init(args=args)
    node = None
    try:
        try:
            node = make_node()
        except (*startup_errors, ParameterException) as error:
            print(f'{name}: error: {error}', file=sys.stderr)
            return 1
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
