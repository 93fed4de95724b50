"""infer_node: predicts the person's next step from their actions (INTERFACES.md, ROS 2 topics).

A thin shell around ``OnlineSession`` (assembly_assist.method.session), which owns every rule of
what is accepted and what a step is: this node turns messages into ``session.add`` calls,
publishes the predicted next step (latched) after every primary action and a DiagnosticStatus
after every input, offers the reset service, records each session as a rosbag2 bag when
``record_dir`` is set (completing at start the bags a killed node left there), and lets
``confidence_threshold`` and ``assume_prediction_accepted`` change live (``ros2 param set``);
the other parameters are read-only.

Inputs of both action topics are taken in the order they were sent: held ``reorder_window`` s
and released by source timestamp (``method.arrival.ArrivalOrder``); the subscriptions keep a
deep history (``node_util.BURST_DEPTH``) so that a burst is not dropped, and what the middleware
dropped anyway is counted from the publication sequence numbers (``SequenceGaps``) and reported
in the diagnostics, as are the recording state and the warnings not logged (``LogThrottle``).
"""
from __future__ import annotations

import json
import sys
import time

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.exceptions import NameValidationException
from rclpy.node import Node
from std_msgs.msg import String
from std_srvs.srv import Trigger

from assembly_assist.interfaces import ACTION_QOS, QOS, RESET_SERVICE, TOPICS
from assembly_assist.io.bags import SessionRecorder, recover_unfinished
from assembly_assist.io.model_file import ModelError, load_model
from assembly_assist.io.resources import SHELF_GAME_MODEL, bundled_path
from assembly_assist.method.arrival import ArrivalOrder, SequenceGaps
from assembly_assist.method.session import (
    PRIMARY,
    SECONDARY,
    OnlineSession,
    SessionError,
)
from assembly_assist.ros.node_util import (
    BURST_DEPTH,
    LogThrottle,
    Parameter,
    declare_parameters,
    deep_qos,
    qos_profile,
    run_node,
)

LOG_INTERVAL = 10.0      # s: a repeated warning is logged once per interval, then only counted
MAX_LOGGED = 100         # distinct warnings logged per interval; the rest are only counted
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
    'horizon': Parameter(3, 'steps predicted ahead on the predicted-steps topic (the first is '
                            'the single-step prediction)', low=1, high=20),
    'reorder_window': Parameter(0.02, 'hold each action this long (s) to take both action '
                                      'topics in the order sent (0 = take on arrival)',
                                low=0.0, high=1.0),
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
                                     p['assume_prediction_accepted'], p['confidence_threshold'],
                                     horizon=p['horizon'])
        self.topics = {key: p[key] for key in TOPICS}
        self.throttle = LogThrottle(LOG_INTERVAL, MAX_LOGGED)
        self.recorder = None
        self.recording = 'off'                # 'on', 'off' or 'paused until the next session'
        self.recording_error = ''             # the last write error, if any
        self.recording_errors = 0
        if p['record_dir']:
            self._recover(p['record_dir'])
            self.recorder = SessionRecorder(p['record_dir'], self.topics, {
                'task': model.task.name, 'model': p['model'], 'seed': p['seed'],
                'assume_prediction_accepted': str(p['assume_prediction_accepted']).lower(),
                'confidence_threshold': p['confidence_threshold']})
        window = round(p['reorder_window'] * 1e9)
        self.arrival = ArrivalOrder(tuple(ROLES), window, BURST_DEPTH)
        self.gaps = {kind: SequenceGaps() for kind in ROLES}
        self.lost_reported = {kind: 0 for kind in ROLES}
        self.prediction_pub = self.create_publisher(
            String, p['prediction_topic'], qos_profile(QOS['prediction_topic']))
        self.steps_pub = self.create_publisher(
            String, p['predicted_steps_topic'], qos_profile(QOS['predicted_steps_topic']))
        self.status_pub = self.create_publisher(
            DiagnosticStatus, p['status_topic'], deep_qos(QOS['status_topic']))
        for kind, key in ROLES.items():
            self.create_subscription(
                String, p[key], lambda msg, info, kind=kind: self.on_message(msg, info, kind),
                deep_qos(QOS[key]), event_callbacks=SubscriptionEventCallbacks(
                    message_lost=lambda event, kind=kind: self.on_lost(event, kind)))
        self.release_timer = self.create_timer(max(p['reorder_window'] / 4, 1e-3),
                                               self.on_release_timer)
        self.release_timer.cancel()
        self.create_service(Trigger, p['reset_service'], self.on_reset,
                            qos_profile=deep_qos(ACTION_QOS))
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self._publish(time.perf_counter())
        self._new_session()
        self.get_logger().info(
            f"model {p['model']} (task {model.task.name}); first prediction "
            f'{self.session.text!r}; recording {p["record_dir"] or "off"}; reorder window '
            f"{p['reorder_window']:g} s")

    def on_message(self, msg: String, info: dict, kind: str) -> None:
        """An action arrived: count what it shows lost, hold it; take the ones now due."""
        self.gaps[kind].add(info.get('publication_sequence_number'))
        due = self.arrival.push((msg.data, kind), kind, info['source_timestamp'],
                                info['received_timestamp'])
        self._take(due)
        if len(self.arrival) and self.release_timer.is_canceled():
            self.release_timer.reset()

    def on_release_timer(self) -> None:
        """Take the held actions whose window has passed."""
        self._take(self.arrival.tick(time.time_ns()))
        if not len(self.arrival):
            self.release_timer.cancel()

    def on_lost(self, event, kind: str) -> None:
        """The middleware reports messages of a topic lost (its own, coarser count)."""
        self.lost_reported[kind] = event.total_count

    def _take(self, inputs) -> None:
        for text, kind in inputs:
            self.on_action(text, kind)

    def on_action(self, text: str, kind: str) -> None:
        """An action was performed: add it; after a primary action, publish the next step."""
        start, stamp = time.perf_counter(), time.time_ns()
        try:
            accepted = self.session.add(text, kind)
        except SessionError as error:
            self._rejected(ROLES[kind], text, error, start)
            return
        # Recorded before the prediction goes out: whoever sees the prediction may stop the node
        # (Ctrl-C) and still finds the action in the bag.
        self._record('record', ROLES[kind], accepted.token, stamp)
        if kind == SECONDARY:
            self._send(self.status_pub, self._status(start, DiagnosticStatus.OK,
                                                     f'secondary action {accepted.token!r} '
                                                     'added to the step'))
            return
        self._publish(start)
        if accepted.completed:
            self._info_throttled('complete', f'task complete; session {self.session.number} '
                                             'starts')
            self._new_session()
        else:
            self._record('record', 'prediction_topic', self.session.text, time.time_ns())

    def on_reset(self, request, response):
        """End the session (after the actions sent before the reset) and start a new person."""
        self._take(self.arrival.flush())
        self.session.reset()
        self._publish(time.perf_counter())
        self._new_session()
        response.success = True
        response.message = f'session {self.session.number} started'
        self._info_throttled('reset', response.message)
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
        try:
            reports = recover_unfinished(record_dir)
        except OSError as error:
            self.get_logger().warning(f'cannot look for unfinished bags in {record_dir}: '
                                      f'{error}')
            return
        for report in reports:
            if report.error:
                self.get_logger().warning(str(report))
            else:
                self.get_logger().info(str(report))

    def destroy_node(self):
        """Take the held actions, finish the current bag, then destroy the node."""
        self._take(self.arrival.flush())
        self._record('close')
        super().destroy_node()

    def _new_session(self) -> None:
        if self.recorder is not None:
            self.recording = 'on'             # retried with every session
        self._record('new_session', self.session.text, time.time_ns())

    def _publish(self, start: float) -> None:
        text = self.session.text
        self._send(self.prediction_pub, String(data=text))
        self._send(self.steps_pub, String(data=self.session.steps_text))
        self._send(self.status_pub, self._status(start, DiagnosticStatus.OK, text or '(abstain)'))

    def _send(self, publisher, message) -> None:
        """Publish, unless Ctrl-C has shut the context down.

        The actions still held then are taken by destroy_node: recorded, not published (a
        publisher of a shut-down context raises).
        """
        if self.context.ok():
            publisher.publish(message)

    def _status(self, start: float, level: bytes, message: str) -> DiagnosticStatus:
        prediction = self.session.prediction
        values = {
            'session': self.session.number,
            'time_step': prediction.time_step,
            'prediction': self.session.text,
            'predicted_steps': self.session.steps_text,
            'step_probabilities': ';'.join(f'{p.confidence:.6g}' for p in self.session.steps),
            'confidence': f'{prediction.confidence:.6g}',
            'high_cluster': prediction.high_cluster,
            'low_cluster': prediction.low_cluster,
            'posterior': json.dumps(prediction.posterior, sort_keys=True),
            'explained': str(prediction.explained).lower(),
            'rejected': sum(self.session.rejected.values()),
            **{f'rejected_{r}': n for r, n in self.session.rejected.items()},
            'reordered': self.arrival.reordered,
            'late': self.arrival.late,
            'held': len(self.arrival),
            'lost': sum(gaps.lost for gaps in self.gaps.values()),
            **{f'lost_{kind}': gaps.lost for kind, gaps in self.gaps.items()},
            'lost_reported': sum(self.lost_reported.values()),
            'recording': self.recording,
            'recording_error': self.recording_error,
            'recording_errors': self.recording_errors,
            'log_suppressed': self.throttle.suppressed,
            'latency_ms': f'{1e3 * (time.perf_counter() - start):.4f}',
        }
        return DiagnosticStatus(level=level, name=self.get_name(), message=message,
                                values=[KeyValue(key=k, value='' if v is None else str(v))
                                        for k, v in values.items()])

    def _rejected(self, role: str, text: str, error: SessionError, start: float) -> None:
        shown = text if len(text) <= 40 else f'{text[:40]}... ({len(text)} chars)'
        if self.throttle.allow((role, error.reason, text[:80]), time.monotonic()):
            self.get_logger().warning(
                f'ignored {shown!r} on {self.topics[role]}: {error} (the same is logged once '
                f'per {LOG_INTERVAL:g} s, and at most {MAX_LOGGED} different ones)')
        self._send(
            self.status_pub,
            self._status(start, DiagnosticStatus.WARN, f'rejected ({error.reason}): {error}'))

    def _info_throttled(self, key: str, text: str) -> None:
        if self.throttle.allow(key, time.monotonic()):
            self.get_logger().info(text)

    def _record(self, method: str, *args) -> None:
        """Call SessionRecorder.<method>(*args) if this session is recorded.

        A write error pauses recording until the next session (the node goes on predicting);
        the diagnostics' ``recording`` says why.
        """
        if self.recorder is None or (method == 'record' and self.recording != 'on'):
            return
        try:
            getattr(self.recorder, method)(*args)
        except OSError as error:
            self.recording_errors += 1
            self.recording_error = str(error)
            if method == 'record':          # a failed close does not keep the next one out
                self.recording = 'paused until the next session'
            if self.throttle.allow('recording', time.monotonic()):
                self.get_logger().error(f'recording: {error}; this session is not recorded '
                                        'from here on, the next one will be')


def main(args=None) -> int:
    """Run infer_node until Ctrl-C; 0, or 1 with one line on stderr if it cannot start."""
    return run_node(InferNode, (ModelError, OSError, NameValidationException), 'infer_node', args)


if __name__ == '__main__':
    sys.exit(main())
