"""infer_node: predicts the person's next step from their actions (INTERFACES.md, ROS 2 topics).

A thin shell around ``OnlineSession`` (assembly_assist.method.session), which owns every rule of
what is accepted and what a step is: this node turns messages into ``session.add`` calls,
publishes the predicted next step (latched) after every primary action and a DiagnosticStatus
after every input, offers the reset service, records each session as a rosbag2 bag when
``record_dir`` is set (completing at start the bags a killed node left there), and lets
``confidence_threshold`` and ``assume_prediction_accepted`` change live (``ros2 param set``);
the other parameters are read-only.
"""
from __future__ import annotations

import json
import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.exceptions import NameValidationException
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger

from assembly_assist.interfaces import QOS, RESET_SERVICE, TOPICS
from assembly_assist.io.bags import SessionRecorder, recover_unfinished
from assembly_assist.io.model_file import ModelError, load_model
from assembly_assist.io.resources import SHELF_GAME_MODEL, bundled_path
from assembly_assist.method.session import (
    MAX_CHARS,
    PRIMARY,
    SECONDARY,
    OnlineSession,
    SessionError,
)
from assembly_assist.ros.node_util import Parameter, declare_parameters, qos_profile, run_node

MAX_LOGGED = 100         # distinct rejections logged per session; the rest are only counted
ROLES = {PRIMARY: 'primary_action_topic', SECONDARY: 'secondary_action_topic'}

PARAMETERS = {
    'model': Parameter(str(bundled_path(SHELF_GAME_MODEL)),
                       'path of the model JSON written by "assembly_assist train"'),
    'task': Parameter('', "expected task name of the model ('' accepts the model's own task)"),
    'confidence_threshold': Parameter(0.0, "abstain (publish '') when the prediction's "
                                           'confidence is below this', low=0.0, high=1.0,
                                      live=True),
    'assume_prediction_accepted': Parameter(True, 'with no secondary action reported before a '
                                                  'primary action, the prediction counts as '
                                                  'performed', live=True),
    'record_dir': Parameter('', "folder for one rosbag2 (MCAP) bag per session ('' = no "
                                'recording)'),
    'seed': Parameter(0, 'seed of the random tie-breaks (same seed and inputs, same predictions)',
                      low=0, high=2**31 - 1),
    **{key: Parameter(name, f'topic name ({key.replace("_topic", "").replace("_", " ")})')
       for key, name in TOPICS.items()},
    'reset_service': Parameter(RESET_SERVICE, 'std_srvs/Trigger service that starts a new person'),
}


class InferNode(Node):
    """Actions in, predictions and diagnostics out, one OnlineSession for person after person."""

    def __init__(self):
        super().__init__('infer_node')
        p = declare_parameters(self, PARAMETERS)
        model = load_model(p['model'], task_name=p['task'] or None)
        self.session = OnlineSession(model, 'two-stage', p['seed'],
                                     p['assume_prediction_accepted'], p['confidence_threshold'])
        self.topics = {key: p[key] for key in TOPICS}
        self.recorder = None
        if p['record_dir']:
            self._recover(p['record_dir'])
            self.recorder = SessionRecorder(p['record_dir'], self.topics, {
                'task': model.task.name, 'model': p['model'], 'seed': p['seed'],
                'assume_prediction_accepted': str(p['assume_prediction_accepted']).lower(),
                'confidence_threshold': p['confidence_threshold']})
        self._logged = set()
        self.prediction_pub = self.create_publisher(
            String, p['prediction_topic'], qos_profile(QOS['prediction_topic']))
        self.status_pub = self.create_publisher(
            DiagnosticStatus, p['status_topic'], qos_profile(QOS['status_topic']))
        # Created first, so that when both are waiting, a secondary action is taken first.
        self.create_subscription(String, p['secondary_action_topic'],
                                 lambda msg: self.on_action(msg, SECONDARY),
                                 qos_profile(QOS['secondary_action_topic']))
        self.create_subscription(String, p['primary_action_topic'],
                                 lambda msg: self.on_action(msg, PRIMARY),
                                 qos_profile(QOS['primary_action_topic']))
        self.create_service(Trigger, p['reset_service'], self.on_reset)
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self._publish(time.perf_counter())
        self._new_session()
        self.get_logger().info(
            f"model {p['model']} (task {model.task.name}); first prediction "
            f'{self.session.text!r}; recording {p["record_dir"] or "off"}')

    def on_action(self, msg: String, kind: str) -> None:
        """An action was performed: add it; after a primary action, publish the next step."""
        start, stamp = time.perf_counter(), time.time_ns()
        try:
            accepted = self.session.add(msg.data, kind)
        except SessionError as error:
            self._rejected(ROLES[kind], msg.data, error, start)
            return
        # Recorded before the prediction goes out: whoever sees the prediction may stop the node
        # (Ctrl-C) and still finds the action in the bag.
        self._record('record', ROLES[kind], accepted.token, stamp)
        if kind == SECONDARY:
            self.status_pub.publish(self._status(start, DiagnosticStatus.OK,
                                                 f'secondary action {accepted.token!r} added '
                                                 'to the step'))
            return
        self._publish(start)
        if accepted.completed:
            self.get_logger().info(f'task complete; session {self.session.number} starts')
            self._new_session()
        else:
            self._record('record', 'prediction_topic', self.session.text, time.time_ns())

    def on_reset(self, request, response):
        """End the session and start a new person."""
        self.session.reset()
        self._publish(time.perf_counter())
        self._new_session()
        response.success = True
        response.message = f'session {self.session.number} started'
        self.get_logger().info(response.message)
        return response

    def on_set_parameters(self, parameters) -> SetParametersResult:
        """Apply a live change (rclpy has checked types, ranges and read-only already)."""
        for parameter in parameters:
            if parameter.name == 'confidence_threshold':
                before = self.session.text
                self.session.set_confidence_threshold(parameter.value)
                if self.session.text != before:
                    self._publish(time.perf_counter())
                    self._record('record', 'prediction_topic', self.session.text,
                                 time.time_ns())
            elif parameter.name == 'assume_prediction_accepted':
                self.session.set_assume_prediction_accepted(parameter.value)
                if self.recorder is not None:
                    self.get_logger().warning(
                        'assume_prediction_accepted changed: the live session uses it at once; '
                        "the current session's bag records the value it started with")
            self.get_logger().info(f'{parameter.name} set to {parameter.value}')
        return SetParametersResult(successful=True)

    def _recover(self, record_dir: str) -> None:
        """Complete the bags that a node killed while recording left in ``record_dir``."""
        for report in recover_unfinished(record_dir):
            if report.error:
                self.get_logger().warning(str(report))
            else:
                self.get_logger().info(str(report))

    def destroy_node(self):
        """Finish the current bag, then destroy the node."""
        self._record('close')
        super().destroy_node()

    def _new_session(self) -> None:
        self._logged.clear()
        self._record('new_session', self.session.text, time.time_ns())

    def _publish(self, start: float) -> None:
        text = self.session.text
        self.prediction_pub.publish(String(data=text))
        self.status_pub.publish(self._status(start, DiagnosticStatus.OK, text or '(abstain)'))

    def _status(self, start: float, level: bytes, message: str) -> DiagnosticStatus:
        prediction = self.session.prediction
        values = {
            'session': self.session.number,
            'time_step': prediction.time_step,
            'prediction': self.session.text,
            'confidence': f'{prediction.confidence:.6g}',
            'high_cluster': prediction.high_cluster,
            'low_cluster': prediction.low_cluster,
            'posterior': json.dumps(prediction.posterior, sort_keys=True),
            'explained': str(prediction.explained).lower(),
            'rejected': sum(self.session.rejected.values()),
            **{f'rejected_{r}': n for r, n in self.session.rejected.items()},
            'latency_ms': f'{1e3 * (time.perf_counter() - start):.4f}',
        }
        return DiagnosticStatus(level=level, name=self.get_name(), message=message,
                                values=[KeyValue(key=k, value='' if v is None else str(v))
                                        for k, v in values.items()])

    def _rejected(self, role: str, text: str, error: SessionError, start: float) -> None:
        key = (role, error.reason, text[:MAX_CHARS])
        if key not in self._logged and len(self._logged) < MAX_LOGGED:
            self._logged.add(key)
            shown = text if len(text) <= 40 else f'{text[:40]}... ({len(text)} chars)'
            note = ('; further rejections in this session are only counted'
                    if len(self._logged) == MAX_LOGGED else '')
            self.get_logger().warning(f'ignored {shown!r} on {self.topics[role]}: {error}{note}')
        self.status_pub.publish(
            self._status(start, DiagnosticStatus.WARN, f'rejected ({error.reason}): {error}'))

    def _record(self, method: str, *args) -> None:
        """Call SessionRecorder.<method>(*args) if recording; a write error stops recording."""
        if self.recorder is None:
            return
        try:
            getattr(self.recorder, method)(*args)
        except OSError as error:
            self.get_logger().error(f'recording stopped: {error}')
            self.recorder = None


def main(args=None) -> int:
    """Run infer_node until Ctrl-C; 0, or 1 with one line on stderr if it cannot start."""
    return run_node(InferNode, (ModelError, OSError, NameValidationException), 'infer_node', args)


if __name__ == '__main__':
    sys.exit(main())
