"""``assembly_assist bench ros``: latency from a primary action to its prediction (loopback DDS).

Starts infer_node (as a child process, no recording) with a model trained on the bundled
shelf-game data, then publishes ``--count`` primary actions one at a time, cycling through the
users' sessions, and times each from publishing to receiving the prediction. After each
session the reset service is called (untimed): the node starts the next person by itself after
the 12th primary action, but rejects a first action equal to the previous person's last.
Prints median and p99 next to the node's own processing time from its diagnostics.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from assembly_assist.interfaces import ACTION_QOS, LATCHED_QOS, RESET_SERVICE, TOPICS
from assembly_assist.io.resources import SHELF_GAME_DEMOS, SHELF_GAME_TASK, bundled_path
from assembly_assist.ros.node_util import qos_profile, subscriber_qos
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


def run(args):
    """Entry point of ``assembly_assist bench ros``; prints the numbers, returns 0."""
    keep_ros_local()
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String
    from std_srvs.srv import Trigger

    with tempfile.TemporaryDirectory() as directory:
        model, path, demos = bundled_model(directory)
        node_proc = start_process(
            module_command(
                'assembly_assist.ros.infer_node',
                ['--ros-args', '-p', f'model:={path}', '--log-level', 'warn'],
            ),
            env=local_ros_env(),
        )
        rclpy.init()
        node = rclpy.create_node('bench_ros')
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        received, processing = [], []
        try:
            node.create_subscription(
                String,
                TOPICS['prediction_topic'],
                lambda msg: received.append(time.perf_counter()),
                subscriber_qos(LATCHED_QOS),
            )
            node.create_subscription(
                DiagnosticStatus,
                TOPICS['status_topic'],
                lambda msg: processing.append(_latency(msg)),
                subscriber_qos(ACTION_QOS),
            )
            publisher = node.create_publisher(
                String, TOPICS['primary_action_topic'], qos_profile(ACTION_QOS)
            )
            reset = node.create_client(Trigger, RESET_SERVICE)
            _spin_until(
                executor,
                lambda: received
                and publisher.get_subscription_count()
                and reset.service_is_ready(),
                30,
            )
            latencies, own = [], []
            for session in sessions(demos, model.task, args.count + WARMUP):
                for token in session:
                    before, statuses = len(received), len(processing)
                    sent = time.perf_counter()
                    publisher.publish(String(data=token))
                    _spin_until(
                        executor,
                        lambda before=before, statuses=statuses: len(received) > before
                        and len(processing) > statuses,
                        5,
                    )
                    latencies.append(1e3 * (received[before] - sent))
                    own.append(processing[statuses])
                before = len(received)
                future = reset.call_async(Trigger.Request())
                _spin_until(
                    executor,
                    lambda future=future, before=before: future.done() and len(received) > before,
                    5,
                )
        except TimeoutError as error:
            print(f'bench ros: {error} (infer_node exit code: {node_proc.poll()})')
            return 1
        finally:
            executor.shutdown()
            node.destroy_node()
            rclpy.try_shutdown()
            stop_process(node_proc)
    latencies, own = latencies[WARMUP:], own[WARMUP:]
    median, p99 = percentiles(latencies)
    own_median, own_p99 = percentiles(own)
    print(
        f'bench ros: {len(latencies)} primary actions on loopback DDS '
        f'({len(demos)} users cycled, {WARMUP} warm-up actions not counted)'
    )
    print(
        f'  publish -> prediction received: median {median:.3f} ms, p99 {p99:.3f} ms, '
        f'max {max(latencies):.3f} ms'
    )
    print(
        f'  infer_node processing (its diagnostics): median {own_median:.3f} ms, '
        f'p99 {own_p99:.3f} ms'
    )
    print(
        f'  target: median < 2 ms, p99 < 10 ms: {"met" if median < 2 and p99 < 10 else "NOT met"}'
    )
    return 0


def _latency(status):
    return next(float(v.value) for v in status.values if v.key == 'latency_ms')


def _spin_until(executor, condition, timeout):
    deadline = time.monotonic() + timeout
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(f'no answer from infer_node within {timeout} s')
        executor.spin_once(timeout_sec=0.5)
