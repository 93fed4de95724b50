"""infer_node: predicts the person's next step from their actions (INTERFACES.md, ROS 2 topics).

Subscribes to the primary and secondary action topics, publishes the predicted next step
(latched) after every primary action and a DiagnosticStatus after every input (accepted or
rejected, with the rejection counters), offers the reset service, and
records each session as a rosbag2 bag when ``record_dir`` is set. ``Assistant`` is the node
without ROS: it checks each input, feeds one OnlineSession per person and counts rejections.
"""
from __future__ import annotations

import json
import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rclpy.exceptions import NameValidationException
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger

from assembly_assist.interfaces import QOS, RESET_SERVICE, TOPICS
from assembly_assist.io.bags import SessionRecorder
from assembly_assist.io.model_file import load_model
from assembly_assist.io.resources import SHELF_GAME_MODEL, bundled_path
from assembly_assist.method.session import OnlineSession, SessionError
from assembly_assist.ros.node_util import Parameter, declare_parameters, qos_profile, run_node

MAX_CHARS = 256          # longer inputs are rejected unread
MAX_LOGGED = 100         # distinct rejections logged per session; the rest are only counted
REASONS = ('malformed', 'undeclared', 'wrong_topic', 'repeated', 'not_accepted')
SESSION_REASONS = {'undeclared': 'undeclared', 'wrong_kind': 'wrong_topic',
                   'repeated': 'repeated', 'complete': 'not_accepted'}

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


class Rejected(ValueError):
    """An input the session does not accept; ``reason`` is one of REASONS."""

    def __init__(self, reason, message):
        super().__init__(message)
        self.reason = reason


class Assistant:
    """One OnlineSession per person, fed only with inputs it accepts.

    After the task is complete a new person starts at once; a repeat of the last primary action
    is still rejected then (``ros2 topic pub`` repeating it at 1 Hz), until a reset.
    """

    def __init__(self, model, seed=0, assume_prediction_accepted=True, confidence_threshold=0.0):
        self.task = model.task
        self.threshold = confidence_threshold
        self.session = OnlineSession(model, 'two-stage', seed, assume_prediction_accepted,
                                     confidence_threshold)
        self.rejected = dict.fromkeys(REASONS, 0)
        self.number = 1
        self.last_primary = None

    @property
    def text(self):
        """The current prediction in the topic's format."""
        return self.session.prediction.text(self.threshold)

    def secondary(self, text):
        """Accept a secondary action; its token, else Rejected."""
        token = self._token(text)
        self._call(self.session.add_secondary, token)
        return token

    def primary(self, text):
        """Accept a primary action; (its token, whether it completed the task), else Rejected.

        Completing the task starts the next person.
        """
        token = self._token(text)
        if token == self.last_primary and self.task.is_primary(token):
            self._reject('repeated', f'primary action {token!r} was already performed')
        self._call(self.session.add_primary, token)
        self.last_primary = token
        if self.session.complete:
            self.new_person()
            return token, True
        return token, False

    def reset(self):
        """Start a new person."""
        self.new_person()
        self.last_primary = None

    def new_person(self):
        """End the session and start the next one."""
        self.session.reset()
        self.number += 1

    def _token(self, text):
        if len(text) > MAX_CHARS:
            self._reject('malformed', f'input of {len(text)} characters (at most {MAX_CHARS})')
        token = text.strip()
        if not token:
            self._reject('malformed', 'empty input')
        return token

    def _call(self, method, token):
        try:
            method(token)
        except SessionError as error:
            self._reject(SESSION_REASONS[error.reason], str(error))

    def _reject(self, reason, message):
        self.rejected[reason] += 1
        raise Rejected(reason, message)


class InferNode(Node):
    """The ROS shell around Assistant."""

    def __init__(self):
        super().__init__('infer_node')
        p = declare_parameters(self, PARAMETERS)
        if not 0.0 <= p['confidence_threshold'] <= 1.0:
            raise ValueError(f"confidence_threshold {p['confidence_threshold']} is not in 0..1")
        model = load_model(p['model'], task_name=p['task'] or None)
        self.assistant = Assistant(model, p['seed'], p['assume_prediction_accepted'],
                                   p['confidence_threshold'])
        self.topics = {key: p[key] for key in TOPICS}
        self.recorder = None
        if p['record_dir']:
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
        self.create_subscription(String, p['secondary_action_topic'], self.on_secondary,
                                 qos_profile(QOS['secondary_action_topic']))
        self.create_subscription(String, p['primary_action_topic'], self.on_primary,
                                 qos_profile(QOS['primary_action_topic']))
        self.create_service(Trigger, p['reset_service'], self.on_reset)
        self._publish(time.perf_counter())
        self._new_session()
        self.get_logger().info(
            f"model {p['model']} (task {model.task.name}); first prediction "
            f"{self.assistant.text!r}; recording "
            f"{p['record_dir'] or 'off'}")

    def on_secondary(self, msg):
        """A secondary action was performed: add it to the coming step."""
        start, stamp = time.perf_counter(), time.time_ns()
        try:
            token = self.assistant.secondary(msg.data)
        except Rejected as error:
            self._rejected('secondary_action_topic', msg.data, error, start)
            return
        self._record('record', 'secondary_action_topic', token, stamp)
        self.status_pub.publish(self._status(start, DiagnosticStatus.OK,
                                             f'secondary action {token!r} added to the step'))

    def on_primary(self, msg):
        """A primary action was performed: close the step and publish the next prediction."""
        start, stamp = time.perf_counter(), time.time_ns()
        try:
            token, completed = self.assistant.primary(msg.data)
        except Rejected as error:
            self._rejected('primary_action_topic', msg.data, error, start)
            return
        # Recorded before the prediction goes out: whoever sees the prediction may stop the node
        # (Ctrl-C) and still finds the action in the bag.
        self._record('record', 'primary_action_topic', token, stamp)
        self._publish(start)
        if completed:
            self.get_logger().info(f'task complete; session {self.assistant.number} starts')
            self._new_session()
        else:
            self._record('record', 'prediction_topic', self.assistant.text, time.time_ns())

    def on_reset(self, request, response):
        """End the session and start a new person."""
        self.assistant.reset()
        self._publish(time.perf_counter())
        self._new_session()
        response.success = True
        response.message = f'session {self.assistant.number} started'
        self.get_logger().info(response.message)
        return response

    def destroy_node(self):
        """Finish the current bag, then destroy the node."""
        self._record('close')
        super().destroy_node()

    def _new_session(self):
        self._logged.clear()
        self._record('new_session', self.assistant.text, time.time_ns())

    def _publish(self, start):
        text = self.assistant.text
        self.prediction_pub.publish(String(data=text))
        self.status_pub.publish(self._status(start, DiagnosticStatus.OK, text or '(abstain)'))

    def _status(self, start, level, message):
        prediction = self.assistant.session.prediction
        values = {
            'session': self.assistant.number,
            'time_step': prediction.time_step,
            'prediction': self.assistant.text,
            'confidence': f'{prediction.confidence:.6g}',
            'high_cluster': prediction.high_cluster,
            'low_cluster': prediction.low_cluster,
            'posterior': json.dumps(prediction.posterior, sort_keys=True),
            'explained': str(prediction.explained).lower(),
            'rejected': sum(self.assistant.rejected.values()),
            **{f'rejected_{r}': n for r, n in self.assistant.rejected.items()},
            'latency_ms': f'{1e3 * (time.perf_counter() - start):.4f}',
        }
        return DiagnosticStatus(level=level, name=self.get_name(), message=message,
                                values=[KeyValue(key=k, value='' if v is None else str(v))
                                        for k, v in values.items()])

    def _rejected(self, role, text, error, start):
        key = (role, error.reason, text[:MAX_CHARS])
        if key not in self._logged and len(self._logged) < MAX_LOGGED:
            self._logged.add(key)
            shown = text if len(text) <= 40 else f'{text[:40]}... ({len(text)} chars)'
            note = ('; further rejections in this session are only counted'
                    if len(self._logged) == MAX_LOGGED else '')
            self.get_logger().warn(f'ignored {shown!r} on {self.topics[role]}: {error}{note}')
        self.status_pub.publish(
            self._status(start, DiagnosticStatus.WARN, f'rejected ({error.reason}): {error}'))

    def _record(self, method, *args):
        """Call SessionRecorder.<method>(*args) if recording; a write error stops recording."""
        if self.recorder is None:
            return
        try:
            getattr(self.recorder, method)(*args)
        except OSError as error:
            self.get_logger().error(f'recording stopped: {error}')
            self.recorder = None


def main(args=None):
    """Run infer_node until Ctrl-C; 0, or 1 with one line on stderr if it cannot start."""
    return run_node(InferNode, (ValueError, OSError, NameValidationException),
                    'infer_node', args)


if __name__ == '__main__':
    sys.exit(main())
