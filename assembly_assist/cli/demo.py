"""``assembly_assist demo``: the main job on bundled data, end to end over ROS 2.

1. Train on the bundled shelf-game demonstrations, leaving out the user of the bundled session.
2. Start ``assist_bringup --sim-arm`` with that model (recording into the work folder).
3. Replay the bundled session bag (that user's real actions) into the live topics.
4. Print each prediction next to what the person actually did, and what the arm does meanwhile
   (the fetch scheduler staging predicted parts on the tray, the person taking them), then the
   accuracy.
5. Print the time the assistance saves in the leave-one-user-out simulation of both bundled
   tasks with the real planner's fetch times (``assembly_assist simulate``).

The bundled session, data/sessions/shelf_game_13433/, is user 13433's demonstration as infer_node
records it (data/sessions/README.md).
"""

from __future__ import annotations

import sys
import threading
import time
from pathlib import Path

from assembly_assist.interfaces import FETCH_TOPICS, QOS, TOPICS, format_step
from assembly_assist.io.bags import CUSTOM, bag_custom_data
from assembly_assist.io.demonstrations import load_demonstrations
from assembly_assist.io.resources import (
    BOOKCASE_DEMOS,
    BOOKCASE_TASK,
    SHELF_GAME_DEMOS,
    SHELF_GAME_SESSION,
    SHELF_GAME_TASK,
    bundled_path,
)
from assembly_assist.io.session_bags import read_session_bags
from assembly_assist.io.task_file import load_task
from assembly_assist.method.steps import split_steps
from assembly_assist.ros.node_util import subscriber_qos
from assembly_assist.ros.processes import (
    keep_ros_local,
    local_ros_env,
    module_command,
    start_process,
    stop_process,
)


def held_out_model(task, user, path):
    """Train on the bundled demonstrations of everyone but ``user``; save to ``path``."""
    from assembly_assist.io.model_file import save_model
    from assembly_assist.method.model import train

    demos = [
        d for d in load_demonstrations([bundled_path(SHELF_GAME_DEMOS)], task) if d.user != user
    ]
    model = train(task, demos)
    save_model(model, path)
    return model, len(demos)


def run(args):
    """Entry point of ``assembly_assist demo``; 0 when everything ran and stopped cleanly."""
    keep_ros_local()
    work = Path(args.work_dir)
    work.mkdir(parents=True, exist_ok=True)
    missing = [
        p
        for p in (SHELF_GAME_TASK, SHELF_GAME_DEMOS, SHELF_GAME_SESSION)
        if not bundled_path(p).exists()
    ]
    if missing:
        print(f'demo: bundled data not found: {", ".join(missing)}', file=sys.stderr)
        return 1
    task = load_task(bundled_path(SHELF_GAME_TASK))
    bag = bundled_path(SHELF_GAME_SESSION)
    user = bag_custom_data(bag)[CUSTOM + 'user']
    person = read_session_bags(bag, task)[0]
    actual = [format_step(s) for s in split_steps(person.tokens, task).part_steps]
    primaries = [t for t in person.tokens if task.is_primary(t)]
    _, trained = held_out_model(task, user, work / 'model.json')
    print(
        f'demo: trained on {trained} shelf-game users (user {user} left out) -> '
        f'{work / "model.json"}'
    )
    bringup = start_process(
        module_command(
            'assembly_assist.ros.bringup',
            [
                '--sim-arm',
                '--model',
                str(work / 'model.json'),
                '-p',
                f'record_dir:={work / "recordings"}',
            ],
        ),
        env=local_ros_env(),
    )
    try:
        predictions = _replay(bag, args.rate, actual, primaries, bringup)
    finally:
        code = stop_process(bringup)
    hits = sum(p == a for p, a in zip(predictions, actual))
    print(
        f'demo: {hits}/{len(actual)} steps predicted correctly '
        f'(accuracy {hits / len(actual):.2f}); bringup exited with code {code}; '
        f'session recorded in {work / "recordings"}'
    )
    simulated = _simulation_tables(work)
    return 0 if code == 0 and len(predictions) >= len(actual) and simulated else 1


SIMULATED_TASKS = ((SHELF_GAME_TASK, SHELF_GAME_DEMOS), (BOOKCASE_TASK, BOOKCASE_DEMOS))


def _simulation_tables(work) -> bool:
    """Print the simulated time saved on both bundled tasks (real planner); True if both ran."""
    from assembly_assist.cli.main import main as cli

    ok = True
    for task, demos in SIMULATED_TASKS:
        name = Path(task).stem
        print(f'demo: simulated assisted sessions, {name} (leave-one-user-out, real planner '
              'fetch times):', flush=True)
        code = cli(['simulate', '--task', str(bundled_path(task)), '--demos',
                    str(bundled_path(demos)), '--methods', DEMO_METHODS, '--no-progress',
                    '--out', str(work / f'simulate_{name}.json')])
        ok = ok and code == 0
    return ok


def _replay(bag, rate, actual, primaries, bringup):
    """Replay ``bag`` into the live nodes, printing each prediction; the predictions."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticStatus
    from rclpy.executors import SingleThreadedExecutor
    from std_msgs.msg import String

    from assembly_assist.ros.replay import load_bags, play

    predictions, fetches = [], []

    def on_prediction(msg):
        t = len(predictions)
        predictions.append(msg.data)
        if t < len(actual):
            after = primaries[t - 1] if t else 'start'
            mark = 'yes' if msg.data == actual[t] else 'no'
            print(
                f'  t={t:<2} after {after:<5} predicted {msg.data or "(abstain)":<26} '
                f'person did {actual[t]:<26} {mark}',
                flush=True,
            )
        elif t == len(actual):
            print(f'  task complete; first prediction for the next person: {msg.data}')

    rclpy.init()
    node = rclpy.create_node('assembly_assist_demo')
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    node.create_subscription(
        String, TOPICS['prediction_topic'], on_prediction, subscriber_qos(QOS['prediction_topic'])
    )

    def on_fetch(msg):
        fetches.append(msg)
        values = {kv.key: kv.value for kv in msg.values}
        if msg.message in SHOWN:
            print(f'       {fetch_line(msg.message, values)}', flush=True)

    node.create_subscription(DiagnosticStatus, FETCH_TOPICS['fetch_status_topic'], on_fetch,
                             subscriber_qos(QOS['fetch_status_topic']))
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        def ready():
            return (predictions and node.count_subscribers(FETCH_TOPICS['fetch_request_topic']) > 0
                    and node.count_subscribers(FETCH_TOPICS['trajectory_topic']) > 0)

        _wait(lambda: ready() or bringup.poll() is not None, 90)
        if not ready():
            print('demo: the nodes did not come up', file=sys.stderr)
            return predictions
        print(f'demo: replaying {bag} at rate {rate:g}')
        play(node, load_bags(bag), rate)
        _wait(lambda: len(predictions) > len(actual), 10)
        staged = sum(m.message == 'released' for m in fetches)
        taken = sum(m.message == 'taken' and {kv.key: kv.value for kv in m.values}.get(
            'destination') in ('tray', 'handover') for m in fetches)
        print(f'demo: the arm put {staged} parts ready; the person took {taken} of them '
              '(the replay keeps the recorded pace, so the person does not wait for the arm)')
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown()
        spinner.join(5)
    return predictions


SHOWN = ('executing', 'released', 'taken', 'failed')
DEMO_METHODS = 'none,reactive,two-stage,oracle'


def fetch_line(state, values) -> str:
    """One line of what the arm (or the person, for ``taken``) did, from a fetch status."""
    part, place = values.get('part', ''), values.get('destination', '')
    if state == 'executing':
        return f'arm: fetching {part} to {place} ({float(values["duration"]):.1f} s)'
    if state == 'released':
        return f'arm: {part} is ready at {place} (tray: {values.get("tray", "")})'
    if state == 'taken':
        return f'person took {part} from {place}'
    return f'arm: {state} {part}: {values.get("reason", "")}'


def _wait(condition, timeout):
    deadline = time.monotonic() + timeout
    while not condition() and time.monotonic() < deadline:
        time.sleep(0.05)
