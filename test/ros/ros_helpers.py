"""Helpers of the ROS tests: node processes as ``ros2 run`` starts them, a DDS probe.

Every ROS process of the tests keeps DDS on loopback; each test module picks its own domain id
(``DOMAIN_ID = module_domain(offset)`` at its top) for its probe and the processes it starts.
"""
import os
import signal
import sys
import time
from pathlib import Path

from assembly_assist.interfaces import ACTION_QOS, LATCHED_QOS, RESET_SERVICE, TOPICS
from assembly_assist.ros.node_util import deep_qos, subscriber_qos
from assembly_assist.ros.processes import local_ros_env, start_process, stop_process


def module_domain(offset):
    """A test module's domain id: ``ASSEMBLY_ASSIST_TEST_DOMAIN_BASE`` (default 60) plus offset.

    Two runs of the suite at once (two working copies) keep apart by giving each its own base.
    """
    return int(os.environ.get('ASSEMBLY_ASSIST_TEST_DOMAIN_BASE', '60')) + offset


def node_env(domain_id):
    """The environment of a node process: loopback DDS, ``domain_id``, this venv first."""
    env = local_ros_env(domain_id=domain_id)
    env['PATH'] = os.path.dirname(sys.executable) + os.pathsep + env.get('PATH', '')
    env['PYTHONUNBUFFERED'] = '1'
    env['PYTHONFAULTHANDLER'] = '1'  # a node that does not stop prints where it hangs
    return env


def launcher(name):
    """Where ``ros2 run assembly_assist <name>`` finds the executable."""
    from ament_index_python.packages import get_package_prefix
    return Path(get_package_prefix('assembly_assist')) / 'lib' / 'assembly_assist' / name


class NodeProcess:
    """A node started as ``ros2 run`` starts it, with its output in a log file."""

    def __init__(self, name, args, domain_id, log_path):
        self.log_path = Path(log_path)
        self.log = self.log_path.open('w')
        self.proc = start_process([str(launcher(name)), *args], env=node_env(domain_id),
                                  stdout=self.log, stderr=self.log)

    def output(self):
        if not self.log.closed:
            self.log.flush()
        return self.log_path.read_text()

    def rss_kb(self):
        """Resident memory of the node process (kB, from /proc)."""
        for line in Path(f'/proc/{self.proc.pid}/status').read_text().splitlines():
            if line.startswith('VmRSS:'):
                return int(line.split()[1])
        raise AssertionError('no VmRSS')

    def stop(self, timeout=10.0):
        """SIGINT, and after ``timeout`` s SIGABRT: its threads' tracebacks go to the log."""
        try:
            return stop_process(self.proc, timeout, last=signal.SIGABRT)
        finally:
            self.log.close()


class Probe:
    """A DDS participant of the test: publishes actions, collects predictions and statuses.

    It publishes with a deep history (``node_util.deep_qos``), as a burst must; each status is
    the dict of its values, its ``message`` and its ``name`` (the node's).
    """

    def __init__(self, domain_id):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticStatus
        from rclpy.context import Context
        from rclpy.duration import Duration
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String
        self.rclpy, self.String, self.Duration = rclpy, String, Duration
        self.context = Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = rclpy.create_node('test_probe', context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.predictions, self.statuses, self.steps = [], [], []
        self.node.create_subscription(String, TOPICS['prediction_topic'],
                                      lambda m: self.predictions.append(m.data),
                                      subscriber_qos(LATCHED_QOS))
        self.node.create_subscription(String, TOPICS['predicted_steps_topic'],
                                      lambda m: self.steps.append(m.data),
                                      subscriber_qos(LATCHED_QOS))
        self.node.create_subscription(DiagnosticStatus, TOPICS['status_topic'],
                                      lambda m: self.statuses.append(
                                          {'message': m.message, 'name': m.name,
                                           **{v.key: v.value for v in m.values}}),
                                      subscriber_qos(ACTION_QOS))
        self.publishers = {}

    def spin_until(self, condition, timeout=10.0):
        """Spin until ``condition()``; False on timeout."""
        deadline = time.monotonic() + timeout
        while not condition():
            if time.monotonic() > deadline:
                return False
            self.executor.spin_once(timeout_sec=0.05)
        return True

    def publisher(self, key):
        if key not in self.publishers:
            self.publishers[key] = self.node.create_publisher(
                self.String, TOPICS[key], deep_qos(ACTION_QOS))
        return self.publishers[key]

    def wait_matched(self, key, timeout=15.0):
        publisher = self.publisher(key)
        assert self.spin_until(lambda: publisher.get_subscription_count() > 0, timeout), \
            f'no subscriber on {TOPICS[key]}'

    def publish(self, key, text):
        """Publish on a persistent publisher of the topic ``key``."""
        self.publisher(key).publish(self.String(data=text))

    def send(self, key, text, once=False, timeout=10.0):
        """Publish one action and wait for the node's status about it (and the prediction
        after a primary action); ``once``: a fresh publisher, like ``ros2 topic pub --once``."""
        predictions, statuses = len(self.predictions), len(self.statuses)
        publisher = self.node.create_publisher(self.String, TOPICS[key],
                                               deep_qos(ACTION_QOS)) if once else None
        try:
            if once:
                assert self.spin_until(lambda: publisher.get_subscription_count() > 0, timeout)
                publisher.publish(self.String(data=text))
                # before the fresh publisher goes: the node's reader may learn of it only after
                # the publisher saw the reader, and a publisher destroyed first loses the message
                acked = publisher.wait_for_all_acked(self.Duration(seconds=timeout))
                assert acked, f'{text!r} not acknowledged'
            else:
                self.publish(key, text)
            assert self.spin_until(lambda: len(self.statuses) > statuses and (
                key != 'primary_action_topic' or len(self.predictions) > predictions),
                timeout), f'no answer to {text!r}'
        finally:
            if publisher is not None:
                self.node.destroy_publisher(publisher)

    def reset(self, timeout=10.0):
        from std_srvs.srv import Trigger
        client = self.node.create_client(Trigger, RESET_SERVICE)
        try:
            assert client.wait_for_service(timeout_sec=timeout)
            future = client.call_async(Trigger.Request())
            assert self.spin_until(future.done, timeout)
            return future.result()
        finally:
            self.node.destroy_client(client)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)
