"""What the three nodes share: rclpy QoS profiles, parameter declaration, start and spin.

The QoS table and the names are in ``assembly_assist.interfaces``; this module turns them into
rclpy objects. At start, every ``--params-file`` is checked before rclpy reads it
(``check_params_files``): rcl would fail on a YAML error with a traceback and silently ignore a
file that names no node of ours.
"""
from __future__ import annotations

import sys
from dataclasses import dataclass
from pathlib import Path

import rclpy
import yaml
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

# The nodes of this package: assist_bringup hands every params file to each of them, so a file
# may hold another of these nodes' section only (it is then ignored by the others).
PACKAGE_NODES = ('infer_node', 'fetch_planner_node', 'sim_arm_node')


class ParamsFileError(ValueError):
    """A ``--params-file`` that cannot be read, is not YAML, or has no section for this node."""


def qos_profile(spec: dict) -> QoSProfile:
    """The rclpy QoSProfile of a QoS table entry (``interfaces.ACTION_QOS``, ...)."""
    return QoSProfile(history=HistoryPolicy[spec['history'].upper()], depth=spec['depth'],
                      reliability=ReliabilityPolicy[spec['reliability'].upper()],
                      durability=DurabilityPolicy[spec['durability'].upper()])


# History kept for a burst: a whole session (21 to 40 messages) sent at full speed many times
# over. Depth is not part of QoS compatibility, so a deeper end still matches a depth-10 one.
BURST_DEPTH = 1000


def deep_qos(spec: dict) -> QoSProfile:
    """``spec`` with a history of at least BURST_DEPTH: what a burst needs at both ends.

    A reliable writer drops its oldest unacknowledged sample when its history is full, and a
    reader its oldest untaken one, so both the publisher of a burst (replay, tests, bench) and
    infer_node's subscriptions of the action topics keep BURST_DEPTH.
    """
    return qos_profile(dict(spec, depth=max(spec['depth'], BURST_DEPTH)))


def subscriber_qos(spec: dict) -> QoSProfile:
    """QoS for a subscriber of a topic published with ``spec``: deep enough to miss nothing."""
    return deep_qos(spec)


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


class LogThrottle:
    """Which repeated warnings to log: each key at most once per ``interval`` s.

    At most ``max_keys`` distinct keys are logged per interval, so that a flood of distinct
    warnings is bounded too; what is not logged is counted in ``suppressed``.
    """

    def __init__(self, interval: float, max_keys: int = 100):
        self.interval = interval
        self.max_keys = max_keys
        self.suppressed = 0
        self._logged: dict = {}

    def allow(self, key, now: float) -> bool:
        """Whether to log the warning ``key`` at ``now`` (s, a monotonic clock)."""
        last = self._logged.get(key)
        if last is not None and now - last < self.interval:
            self.suppressed += 1
            return False
        if last is None and len(self._logged) >= self.max_keys:
            self._logged = {k: t for k, t in self._logged.items() if now - t < self.interval}
            if len(self._logged) >= self.max_keys:
                self.suppressed += 1
                return False
        self._logged[key] = now
        return True


def declare_parameters(node, table: dict) -> dict:
    """Declare every parameter of ``table`` (name -> Parameter) on ``node``; their values."""
    for name, parameter in table.items():
        node.declare_parameter(name, parameter.default, parameter.descriptor())
    return {name: node.get_parameter(name).value for name in table}


def params_files(args) -> list[str]:
    """The paths given with ``--params-file`` in the ``--ros-args`` sections of ``args``."""
    paths, in_ros_args = [], False
    for index, arg in enumerate(args):
        if arg == '--ros-args':
            in_ros_args = True
        elif arg == '--':
            in_ros_args = False
        elif in_ros_args and arg == '--params-file' and index + 1 < len(args):
            paths.append(args[index + 1])
    return paths


def _names_node(key, name) -> bool:
    """Whether a params file's top-level ``key`` may apply to a node called ``name``.

    rcl matches ``/**`` and ``*`` wildcards against the node's full name; the namespace is not
    known before the node exists, so only the key's last name is compared: ``infer_node``,
    ``/ns/infer_node``, ``/**`` and ``/ns/*`` all apply to infer_node.
    """
    last = str(key).rstrip('/').rsplit('/', 1)[-1]
    return last in ('*', '**', name)


def check_params_files(args, name: str) -> None:
    """ParamsFileError for the first ``--params-file`` of ``args`` unfit for node ``name``.

    Each file must read as YAML, be a mapping of node names to ``{ros__parameters: {...}}``, and
    have a section for ``name`` or ``/**``, or else for another node of ``PACKAGE_NODES``.
    """
    for path in params_files(args):
        try:
            data = yaml.safe_load(Path(path).read_text())
        except OSError as error:
            raise ParamsFileError(f'params file {path}: cannot read ({error.strerror})') from None
        except yaml.YAMLError as error:
            mark = getattr(error, 'problem_mark', None)
            where = f' at line {mark.line + 1}' if mark is not None else ''
            problem = getattr(error, 'problem', None) or type(error).__name__
            raise ParamsFileError(f'params file {path}: YAML error{where}: {problem}') from None
        if not isinstance(data, dict) or not data:
            raise ParamsFileError(f'params file {path}: not a mapping of node names to '
                                  '{ros__parameters: {...}}')
        for key, section in data.items():
            if not (isinstance(section, dict) and isinstance(section.get('ros__parameters'),
                                                               dict)):
                raise ParamsFileError(f'params file {path}: {key!r} is not a mapping with a '
                                      'ros__parameters mapping')
        if not any(_names_node(key, node) for key in data for node in (name, *PACKAGE_NODES)):
            raise ParamsFileError(f'params file {path}: no section for {name} (nor /**); '
                                  f'it names {", ".join(map(str, data))}')


def run_node(make_node, startup_errors: tuple, name: str, args=None) -> int:
    """Build a node and spin it until Ctrl-C or shutdown; the exit code.

    A params file ``check_params_files`` refuses, ROS arguments rcl refuses, an error of
    ``startup_errors`` (the project's own error types: a bad model or workcell) or a parameter
    rclpy refuses (of a wrong type or out of its range), raised while the node is built, is one
    line on stderr, ``<name>: error: ...``, and exit code 1. Nothing is caught around
    ``spin``: a bug in a callback prints its traceback. One exception: a RuntimeError once
    Ctrl-C has shut the context down is one line and exit code 0, as the interrupt it is
    (under load rclpy can fail to take a message then, 'Unable to convert call argument',
    as ros/joint_state_publisher#117 reports too).
    """
    try:
        check_params_files(sys.argv if args is None else args, name)
    except ParamsFileError as error:
        print(f'{name}: error: {error}', file=sys.stderr)
        return 1
    try:
        rclpy.init(args=args)
    except rclpy_implementation.RCLError as error:     # what rcl refuses in --ros-args
        print(f'{name}: error: {str(error).split(", at ")[0]}', file=sys.stderr)
        return 1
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
    except RuntimeError as error:
        if rclpy.ok():
            raise  # not shutting down: a bug
        print(f'{name}: stopped while taking a message: {error}', file=sys.stderr)
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
