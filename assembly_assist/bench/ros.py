"""``assembly_assist bench ros``: latency, bursts and send order of infer_node (loopback DDS).

Starts infer_node (as a child process, no recording) with a model trained on the bundled
shelf-game data, then:

- latency: publishes ``--count`` primary actions one at a time, cycling through the users'
  sessions, and times each from publishing to receiving the prediction (the reset service is
  called after each session, untimed: the node starts the next person by itself after the
  12th primary action, but rejects a first action equal to the previous person's last), with
  ``reorder_window`` 0 (taken on arrival) and, on 100 actions, with the default window;
  prints median and p99 next to the node's own processing time from its diagnostics;
- burst: every user's whole session (secondary and primary actions) published at full speed,
  no pause, one after the other with a reset between; checks that every action was processed
  and in order (the predictions equal those of an offline ``OnlineSession``) and prints what
  was lost and the time from the last publish to the last answer;
- order: secondary, primary, secondary published 0.5, 1 and 2 ms apart, 30 times each, with
  ``reorder_window`` 0 and the default; prints in how many tries they were taken out of order.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from assembly_assist.interfaces import ACTION_QOS, INPUT_KEYS, LATCHED_QOS, RESET_SERVICE, TOPICS
from assembly_assist.io.resources import SHELF_GAME_DEMOS, SHELF_GAME_TASK, bundled_path
from assembly_assist.ros.node_util import deep_qos, subscriber_qos
from assembly_assist.ros.processes import (
    keep_ros_local,
    local_ros_env,
    module_command,
    start_process,
    stop_process,
)

WARMUP = 20


def bundled_model(directory):
    """Train on the bundled shelf-game data into ``directory``; (model, its path, the demos)."""
    from assembly_assist.io.demonstrations import load_demonstrations
    from assembly_assist.io.model_file import save_model
    from assembly_assist.io.task_file import load_task
    from assembly_assist.method.model import train

    task = load_task(bundled_path(SHELF_GAME_TASK))
    demos = load_demonstrations([bundled_path(SHELF_GAME_DEMOS)], task)
    model = train(task, demos)
    path = Path(directory) / 'shelf_game.json'
    save_model(model, path)
    return model, path, demos


def sessions(demos, task, count):
    """Primary-action sessions of the users, cycled, ``count`` actions in all."""
    cycle = [tuple(t for t in demo.tokens if task.is_primary(t)) for demo in demos]
    out, total = [], 0
    while total < count:
        out.append(cycle[len(out) % len(cycle)][: count - total])
        total += len(out[-1])
    return out


def percentiles(values):
    """Median and p99 of ``values`` in ms."""
    return float(np.median(values)), float(np.percentile(values, 99))


class _Bench:
    """A DDS participant of the benchmark: an action publisher each, statuses, resets."""

    def __init__(self, rclpy):
        from diagnostic_msgs.msg import DiagnosticStatus
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String
        from std_srvs.srv import Trigger
        self.String, self.Trigger = String, Trigger
        self.node = rclpy.create_node('bench_ros')
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.received, self.statuses = [], []
        self.node.create_subscription(String, TOPICS['prediction_topic'],
                                      lambda msg: self.received.append(time.perf_counter()),
                                      subscriber_qos(LATCHED_QOS))
        self.node.create_subscription(DiagnosticStatus, TOPICS['status_topic'],
                                      lambda msg: self.statuses.append(
                                          (time.perf_counter(), msg.message,
                                           {v.key: v.value for v in msg.values})),
                                      subscriber_qos(ACTION_QOS))
        self.publishers = {key: self.node.create_publisher(String, TOPICS[key],
                                                           deep_qos(ACTION_QOS))
                           for key in INPUT_KEYS}
        self.reset_client = self.node.create_client(Trigger, RESET_SERVICE,
                                                    qos_profile=deep_qos(ACTION_QOS))

    def wait_ready(self):
        self.received.clear()
        self.statuses.clear()
        _spin_until(self.executor, lambda: self.received and all(
            p.get_subscription_count() for p in self.publishers.values())
            and self.reset_client.service_is_ready(), 30)

    def publish(self, key, text):
        self.publishers[key].publish(self.String(data=text))

    def reset(self):
        before = len(self.statuses)
        future = self.reset_client.call_async(self.Trigger.Request())
        _spin_until(self.executor, lambda: future.done() and len(self.statuses) > before, 5)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


def _start_node(path, *params):
    args = ['--ros-args', '-p', f'model:={path}', '--log-level', 'warn']
    for param in params:
        args += ['-p', param]
    return start_process(module_command('assembly_assist.ros.infer_node', args),
                         env=local_ros_env())


def _latency(bench, model, demos, count):
    """(publish -> prediction ms, the node's processing ms) of ``count`` timed actions."""
    latencies, own = [], []
    for session in sessions(demos, model.task, count + WARMUP):
        for token in session:
            before, statuses = len(bench.received), len(bench.statuses)
            sent = time.perf_counter()
            bench.publish('primary_action_topic', token)
            _spin_until(bench.executor, lambda before=before, statuses=statuses:
                        len(bench.received) > before and len(bench.statuses) > statuses, 5)
            latencies.append(1e3 * (bench.received[before] - sent))
            own.append(float(bench.statuses[statuses][2]['latency_ms']))
        bench.reset()
    return latencies[WARMUP:], own[WARMUP:]


def _burst(bench, model, demos):
    """Every user's session at full speed; (actions, wrong, lost, late, ms to the last answer)."""
    from assembly_assist.method.session import OnlineSession, SessionError
    task = model.task
    actions = wrong = 0
    spans = []
    offline = OnlineSession(model, seed=0)   # as the node started: the same random stream
    for demo in demos:
        offline.reset()
        bench.reset()
        offline_texts = []
        for token in demo.tokens:
            try:
                offline.add(token)
            except SessionError:
                pass
            offline_texts.append(offline.text)
        before = len(bench.statuses)
        for token in demo.tokens:
            key = 'primary_action_topic' if task.is_primary(token) else 'secondary_action_topic'
            bench.publish(key, token)
        last_sent = time.perf_counter()
        wanted = before + len(demo.tokens)
        _spin_until(bench.executor, lambda wanted=wanted: len(bench.statuses) >= wanted, 10)
        live = bench.statuses[before:before + len(demo.tokens)]
        wrong += sum(values['prediction'] != text
                     for (_, _, values), text in zip(live, offline_texts))
        actions += len(demo.tokens)
        spans.append(1e3 * (live[-1][0] - last_sent))
    last = bench.statuses[-1][2]
    return actions, wrong, int(last['lost']), int(last['late']), spans


def _order(bench, tries=30):
    """{spacing ms: tries taken out of order} for secondary, primary, secondary."""
    out = {}
    for spacing in (0.5, 1.0, 2.0):
        wrong = 0
        for _ in range(tries):
            bench.reset()
            before = len(bench.statuses)
            for index, (key, text) in enumerate([('secondary_action_topic', 'lr_left'),
                                                 ('primary_action_topic', 'cl'),
                                                 ('secondary_action_topic', 'sm_left')]):
                due = time.perf_counter() + (spacing / 1e3 if index else 0)
                while time.perf_counter() < due:
                    pass
                bench.publish(key, text)
            _spin_until(bench.executor, lambda before=before: len(bench.statuses) >= before + 3,
                        5)
            taken = [message for _, message, _ in bench.statuses[before:before + 3]]
            wrong += not (taken[0].endswith("'lr_left' added to the step")
                          and taken[2].endswith("'sm_left' added to the step"))
        out[spacing] = wrong
    return out


def run(args):
    """Entry point of ``assembly_assist bench ros``; prints the numbers, returns 0."""
    keep_ros_local()
    import rclpy

    from assembly_assist.ros.infer_node import PARAMETERS
    default_window = PARAMETERS['reorder_window'].default
    rclpy.init()
    bench = _Bench(rclpy)
    results = {}
    with tempfile.TemporaryDirectory() as directory:
        model, path, demos = bundled_model(directory)
        for window, count in ((0.0, args.count), (default_window, 100)):
            node_proc = _start_node(path, f'reorder_window:={window}')
            try:
                bench.wait_ready()
                results[window] = {}
                if window == default_window:          # first: the node's random stream
                    results[window]['burst'] = _burst(bench, model, demos)
                results[window]['latency'] = _latency(bench, model, demos, count)
                results[window]['order'] = _order(bench)
            except TimeoutError as error:
                print(f'bench ros: {error} (infer_node exit code: {node_proc.poll()})')
                return 1
            finally:
                stop_process(node_proc)
    bench.close()
    rclpy.try_shutdown()
    print(f'bench ros: infer_node on loopback DDS, the {len(demos)} shelf-game users cycled '
          f'({WARMUP} warm-up actions not counted)')
    for window, result in results.items():
        latencies, own = result['latency']
        median, p99 = percentiles(latencies)
        own_median, own_p99 = percentiles(own)
        print(f'  reorder_window {window:g} s, {len(latencies)} primary actions one at a time: '
              f'publish -> prediction median {median:.3f} ms, p99 {p99:.3f} ms, max '
              f'{max(latencies):.3f} ms; processing median {own_median:.3f} ms, p99 '
              f'{own_p99:.3f} ms')
        if window == 0.0:
            met = 'met' if median < 2 and p99 < 10 else 'NOT met'
            print(f'    target (taken on arrival): median < 2 ms, p99 < 10 ms: {met}')
        order = ', '.join(f'{spacing:g} ms apart {wrong}/30' for spacing, wrong
                          in result['order'].items())
        print(f'    secondary, primary, secondary taken out of send order: {order}')
    actions, wrong, lost, late, spans = results[default_window]['burst']
    span_median, span_max = float(np.median(spans)), max(spans)
    print(f'  burst: {len(spans)} whole sessions ({actions} actions) each published at full '
          f'speed: {actions - wrong} of {actions} answered as offline (in order), {lost} lost, '
          f'{late} late; last answer {span_median:.1f} ms (median; max {span_max:.1f} ms) after '
          f'the last publish')
    return 0


def _spin_until(executor, condition, timeout):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(f'no answer from infer_node within {timeout} s')
        executor.spin_once(timeout_sec=0.5)
