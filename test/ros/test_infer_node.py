"""infer_node over real DDS (loopback): predictions, bad inputs, flood, crash, replay."""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import json  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import pytest  # noqa: E402
from mcap.reader import SeekingReader, make_reader
from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from assembly_assist.interfaces import ACTION_QOS, TOPICS  # noqa: E402
from assembly_assist.io.demonstrations import load_demonstrations  # noqa: E402
from assembly_assist.io.session_bags import read_session_bags  # noqa: E402
from assembly_assist.method.session import OnlineSession  # noqa: E402
from assembly_assist.ros.infer_node import LOG_INTERVAL  # noqa: E402

from helpers import ROOT, offline_texts
from ros_helpers import module_domain, node_env  # noqa: E402

DOMAIN_ID = module_domain(11)


def role(task, token):
    return 'primary_action_topic' if task.is_primary(token) else 'secondary_action_topic'


def send(probe, task, tokens, once=False):
    """Publish ``tokens`` in order, each after the node answered the previous one."""
    for token in tokens:
        probe.send(role(task, token), token, once)


def settle(probe, quiet=1.0, timeout=60.0):
    """Spin until no status came for ``quiet`` s; False after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        count = len(probe.statuses)
        probe.spin_until(lambda: False, quiet)
        if len(probe.statuses) == count:
            return True
    return False


def started(probe, *publishers):
    """Wait for the node's first prediction, and for it to subscribe to ``publishers``.

    Then until no status comes for half a second: the first status, if the probe gets it, still
    on its way would pass for the answer to the next input.
    """
    assert probe.spin_until(lambda: probe.predictions, 20), 'no first prediction'
    assert settle(probe, quiet=0.5)
    for key in publishers:
        probe.wait_matched(key)


def test_predictions_match_the_offline_session(start_node, probe, model, model_path, held_out,
                                               task, tmp_path):
    node = start_node('--ros-args', '-p', f'model:={model_path}',
                      '-p', f'record_dir:={tmp_path / "bags"}')
    started(probe)
    send(probe, task, held_out.tokens, once=True)       # like 'ros2 topic pub --once'
    assert probe.predictions == offline_texts(model, held_out.tokens)
    assert probe.spin_until(lambda: len(probe.steps) == len(probe.predictions))
    assert probe.steps == offline_texts(model, held_out.tokens, horizon=3)   # the default H
    for steps, prediction in zip(probe.steps, probe.predictions):
        assert len(steps.split(';')) <= 3 and steps.split(';')[0] == prediction
    last = probe.statuses[-1]
    assert last['session'] == '2' and last['time_step'] == '0'
    assert float(last['latency_ms']) > 0 and json.loads(last['posterior'])
    assert node.stop() == 0, node.log_path.read_text()
    [demo] = read_session_bags(tmp_path / 'bags', task)    # the second session had no input
    assert demo.tokens == held_out.tokens and demo.meta['complete']


def test_bad_inputs_are_counted_logged_once_and_change_nothing(start_node, probe, model,
                                                               model_path, held_out, task):
    node = start_node('--ros-args', '-p', f'model:={model_path}')
    started(probe, 'primary_action_topic', 'secondary_action_topic')
    tokens = list(held_out.tokens)
    cut = tokens.index('cl') + 1
    send(probe, task, tokens[:cut])
    bad = [('primary_action_topic', 'cl')] * 3 + [
        ('primary_action_topic', 'bogus'), ('primary_action_topic', ''),
        ('primary_action_topic', 'x' * 10000), ('primary_action_topic', 'sf1'),
        ('secondary_action_topic', 'cl'), ('secondary_action_topic', 'zzz'),
        ('secondary_action_topic', '   ')]
    predictions, statuses = len(probe.predictions), len(probe.statuses)
    for key, text in bad:
        probe.publish(key, text)
    assert probe.spin_until(lambda: len(probe.statuses) >= statuses + len(bad))
    assert len(probe.predictions) == predictions          # nothing published for them
    counts = {k: int(v) for k, v in probe.statuses[-1].items() if k.startswith('rejected')}
    assert counts == {'rejected': 10, 'rejected_repeated': 3, 'rejected_undeclared': 2,
                      'rejected_malformed': 3, 'rejected_wrong_topic': 2}
    send(probe, task, tokens[cut:])                      # to the end: the session was intact
    assert probe.predictions == offline_texts(model, tokens)
    probe.publish('primary_action_topic', tokens[-1])    # 1 Hz repeat after completion
    assert probe.spin_until(lambda: probe.statuses[-1]['rejected_repeated'] == '4')
    assert probe.reset().success
    assert probe.spin_until(lambda: len(probe.predictions) == len(offline_texts(model, tokens))
                            + 1)
    offline = OnlineSession(model, seed=0)
    for token in tokens:
        offline.add(token)                               # completes: the next person starts
    offline.reset()
    assert probe.predictions[-1] == offline.text
    assert node.stop() == 0
    log = node.output()
    assert log.count("ignored 'cl' on /assembly/primary_action") == 1
    assert log.count('ignored') == 9 and 'Traceback' not in log   # 8, then 1 after the reset


def test_flood_keeps_the_node_up_bounded_and_its_bag_right(start_node, probe, model,
                                                           model_path, task, tmp_path):
    node = start_node('--ros-args', '-p', f'model:={model_path}',
                      '-p', f'record_dir:={tmp_path / "bags"}', '--log-level', 'error')
    started(probe, 'primary_action_topic', 'secondary_action_topic')
    send(probe, task, ['lr_left', 'cl'])
    rss_before = node.rss_kb()
    junk = [('primary_action_topic', 'cl'), ('primary_action_topic', 'bogus'),
            ('secondary_action_topic', 'y' * 1000), ('secondary_action_topic', 'cr'),
            ('primary_action_topic', '')]
    for index in range(10000):
        probe.publish(*junk[index % len(junk)])
    assert settle(probe), 'the node was still busy a minute after the flood'
    # A loss shows as a gap in the publisher's sequence numbers, so one lost at the very end of
    # a topic's burst is counted when that publisher's next message arrives: send one on each.
    probe.publish('primary_action_topic', 'bogus')
    probe.publish('secondary_action_topic', 'y' * 1000)

    def accounted():
        status = probe.statuses[-1]
        return int(status['rejected']) + int(status['lost'])

    # Every message of the flood is rejected or counted lost: nothing is dropped silently (a
    # loaded machine may still be working through the queue when the statuses pause).
    probe.spin_until(lambda: accounted() >= 10000 + 2, 60)
    assert node.proc.poll() is None
    assert node.rss_kb() - rss_before < 30_000, 'memory grew under the flood'
    last = {k: int(v) for k, v in probe.statuses[-1].items() if k.startswith('rejected_')}
    lost = int(probe.statuses[-1]['lost'])
    assert sum(last.values()) == int(probe.statuses[-1]['rejected'])
    assert sum(last.values()) + lost == 10000 + 2, (last, lost)
    assert all(last[f'rejected_{r}'] > 0 for r in ('repeated', 'undeclared', 'malformed',
                                                    'wrong_topic')), last
    send(probe, task, ['cr'])
    offline = OnlineSession(model, seed=0)
    for token in ('lr_left', 'cl', 'cr'):
        offline.add(token)
    assert probe.predictions[-1] == offline.text
    assert node.stop() == 0
    [demo] = read_session_bags(tmp_path / 'bags', task)
    assert demo.tokens == offline.history.tokens


def test_ctrl_c_with_actions_held_exits_0_and_records_them(start_node, probe, model_path, task,
                                                          tmp_path):
    """Ctrl-C while actions wait out the reorder window: destroy_node takes them into the bag,
    publishes nothing on the shut-down context (a publish there raised: exit 1, bag left open)."""
    node = start_node('--ros-args', '-p', f'model:={model_path}', '-p', 'reorder_window:=1.0',
                      '-p', f'record_dir:={tmp_path / "bags"}')
    started(probe, 'primary_action_topic', 'secondary_action_topic')
    probe.publish('secondary_action_topic', 'lr_left')
    probe.publish('primary_action_topic', 'cl')
    probe.spin_until(lambda: False, 0.3)  # arrived, still held (1 s)
    assert not probe.statuses or 'cl' not in probe.statuses[-1]['message']
    assert node.stop() == 0, node.log_path.read_text()
    assert 'Traceback' not in node.log_path.read_text()
    [bag] = read_session_bags(tmp_path / 'bags', task)
    assert bag.tokens == ('lr_left', 'cl')


def test_sigkill_mid_session_leaves_a_bag_to_train_on(start_node, probe, model, model_path,
                                                      held_out, task, tmp_path, demos):
    node = start_node('--ros-args', '-p', f'model:={model_path}',
                      '-p', f'record_dir:={tmp_path / "bags"}')
    started(probe, 'primary_action_topic', 'secondary_action_topic')
    tokens = list(held_out.tokens[:10])                 # ends with a secondary action
    send(probe, task, tokens)
    offline = OnlineSession(model, seed=0)
    for token in tokens:
        offline.add(token)
    expected = offline.history.tokens      # up to the last primary action: a step in progress

    def recorded():               # the node records right after publishing
        try:
            return read_session_bags(tmp_path / 'bags', task)[0].tokens == expected
        except ValueError:
            return False
    assert probe.spin_until(recorded, 5)
    os.killpg(node.proc.pid, signal.SIGKILL)
    node.proc.wait(10)
    [demo] = load_demonstrations([tmp_path / 'bags'], task)
    assert demo.tokens == expected and not demo.meta['complete']
    out = tmp_path / 'retrained.json'
    subprocess.run([sys.executable, '-m', 'assembly_assist.cli.main', 'train', '--task',
                    str(ROOT / 'config/tasks/shelf_game.yaml'), '--demos',
                    str(ROOT / 'data/shelf_game/shelf_game_demonstrations.csv'),
                    str(tmp_path / 'bags'), '--out', str(out)], check=True, timeout=120)
    users = [d['user'] for d in json.loads(out.read_text())['demonstrations']]
    assert len(users) == len(demos) + 1 and demo.user in users
    # A node started on the same record_dir completes the killed node's bag first.
    again = start_node('--ros-args', '-p', f'model:={model_path}',
                       '-p', f'record_dir:={tmp_path / "bags"}')
    assert probe.spin_until(lambda: 'recovered' in again.output()
                            and 'first prediction' in again.output(), 20), again.output()
    assert again.stop() == 0, again.log_path.read_text()
    [bag] = (tmp_path / 'bags').iterdir()
    with (bag / f'{bag.name}_0.mcap').open('rb') as stream:
        reader = make_reader(stream, validate_crcs=True)
        assert isinstance(reader, SeekingReader)
        assert len(list(reader.iter_messages())) == reader.get_summary().statistics.message_count
    with Reader(bag) as reader:
        assert len(list(reader.messages())) == reader.message_count > len(expected)
    assert read_session_bags(bag, task)[0].tokens == expected


@pytest.mark.parametrize('kind', ['missing', 'malformed', 'version', 'task', 'null part'])
def test_a_bad_model_stops_the_node_with_one_line(kind, model_path, tmp_path):
    path = tmp_path / 'model.json'
    extra = []
    if kind == 'malformed':
        path.write_text('{"format": ')
    elif kind == 'version':
        data = json.loads(model_path.read_text())
        path.write_text(json.dumps(dict(data, format_version=999)))
    elif kind == 'task':
        path, extra = model_path, ['-p', 'task:=bookcase']
    elif kind == 'null part':             # once loaded, then killed the node at an action
        data = json.loads(model_path.read_text())
        data['low_level'][0]['sequences'][0][0] = [None]
        path.write_text(json.dumps(data))
    from ros_helpers import launcher
    result = subprocess.run([str(launcher('infer_node')), '--ros-args', '-p', f'model:={path}',
                             *extra], env=node_env(DOMAIN_ID), capture_output=True, text=True,
                            timeout=60, start_new_session=True)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('infer_node: error: '), result.stderr
    assert 'Traceback' not in result.stdout + result.stderr


def write_rosbag2(path, task, tokens, storage):
    """A bag of the action topics as ``ros2 bag record`` writes it, 50 ms between messages."""
    typestore = get_typestore(Stores.ROS2_JAZZY)
    string = typestore.types['std_msgs/msg/String']
    with Writer(path, version=9, storage_plugin=storage) as writer:
        connections = {key: writer.add_connection(TOPICS[key], 'std_msgs/msg/String',
                                                  typestore=typestore)
                       for key in ('primary_action_topic', 'secondary_action_topic')}
        for index, token in enumerate(tokens):
            writer.write(connections[role(task, token)], 10**18 + index * 5 * 10**7,
                         typestore.serialize_cdr(string(data=token),
                                                 'std_msgs/msg/String').tobytes())
    return path


@pytest.mark.parametrize('source', ['sqlite3', 'bundled-mcap', 'burst'])
def test_replayed_bag_gets_the_offline_predictions(source, start_node, probe, model, model_path,
                                                   held_out, task, tmp_path):
    if source == 'sqlite3':
        bag, rate = write_rosbag2(tmp_path / 'bag', task, held_out.tokens,
                                  StoragePlugin.SQLITE3), 1.0
    else:                             # 'burst': 21 messages in about 1 ms (cl, cr once lost)
        bag, rate = ROOT / 'data/sessions/shelf_game_13433', 4000.0 if source == 'burst' else 20.0
    assert read_session_bags(bag, task)[0].tokens == held_out.tokens
    node = start_node('--ros-args', '-p', f'model:={model_path}',
                      '-p', f'record_dir:={tmp_path / "recorded"}')
    started(probe)
    before = len(probe.statuses)
    result = subprocess.run([sys.executable, '-m', 'assembly_assist.cli.main', 'replay', str(bag),
                             '--rate', str(rate)], env=node_env(DOMAIN_ID), timeout=60,
                            capture_output=True, text=True, start_new_session=True)
    assert result.returncode == 0, result.stderr
    assert 'published 21 messages' in result.stdout
    expected = offline_texts(model, held_out.tokens)
    live = statuses_of(probe, before + len(held_out.tokens))[before:]     # one per input
    assert [s['prediction'] for s in live if not s['message'].startswith('secondary')] == \
        expected[1:]
    assert probe.statuses[-1]['lost'] == '0' and probe.statuses[-1]['rejected'] == '0'
    assert node.stop() == 0
    [demo] = read_session_bags(tmp_path / 'recorded', task)     # every message recorded
    assert demo.tokens == held_out.tokens



def call(probe, service_type, name, request, timeout=10.0):
    """Call a service of infer_node from the probe; the response."""
    client = probe.node.create_client(service_type, name)
    try:
        assert client.wait_for_service(timeout_sec=timeout), f'no service {name}'
        future = client.call_async(request)
        assert probe.spin_until(future.done, timeout)
        return future.result()
    finally:
        probe.node.destroy_client(client)


def set_parameter(probe, name, value):
    """``ros2 param set /infer_node name value``; the SetParametersResult."""
    from rcl_interfaces.srv import SetParameters
    from rclpy.parameter import Parameter
    request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
    return call(probe, SetParameters, '/infer_node/set_parameters', request).results[0]


def test_live_parameters_take_effect_and_the_others_are_read_only(start_node, probe, model,
                                                                  model_path, task):
    from rcl_interfaces.srv import DescribeParameters
    node = start_node('--ros-args', '-p', f'model:={model_path}')
    started(probe, 'primary_action_topic')
    first = probe.predictions[-1]
    assert first != ''
    assert set_parameter(probe, 'confidence_threshold', 0.99).successful
    assert probe.spin_until(lambda: probe.predictions[-1] == '')        # abstains at once
    refused = set_parameter(probe, 'confidence_threshold', 2.5)
    assert not refused.successful and refused.reason
    assert set_parameter(probe, 'confidence_threshold', 0.0).successful
    assert probe.spin_until(lambda: probe.predictions[-1] == first)
    for name, value in [('seed', 3), ('model', '/elsewhere.json'), ('record_dir', '/tmp/x')]:
        result = set_parameter(probe, name, value)
        assert not result.successful, name
    assert not set_parameter(probe, 'confidence_threshold', 'high').successful   # wrong type
    assert set_parameter(probe, 'assume_prediction_accepted', False).successful
    probe.send('primary_action_topic', 'cl')
    offline = OnlineSession(model, seed=0, assume_prediction_accepted=False)
    offline.add('cl')
    assert probe.predictions[-1] == offline.text
    described = call(probe, DescribeParameters, '/infer_node/describe_parameters',
                     DescribeParameters.Request(names=['confidence_threshold', 'seed', 'model']))
    threshold, seed, model_descriptor = described.descriptors
    assert (threshold.floating_point_range[0].from_value,
            threshold.floating_point_range[0].to_value) == (0.0, 1.0)
    assert not threshold.read_only and seed.read_only and model_descriptor.read_only
    assert seed.integer_range[0].from_value == 0
    assert node.stop() == 0
    assert 'Traceback' not in node.output()


@pytest.mark.parametrize('parameter', ['confidence_threshold:=2.5', 'seed:=-1'])
def test_a_parameter_out_of_its_range_stops_the_node_with_one_line(parameter, model_path):
    from ros_helpers import launcher
    result = subprocess.run([str(launcher('infer_node')), '--ros-args',
                             '-p', f'model:={model_path}', '-p', parameter],
                            env=node_env(DOMAIN_ID), capture_output=True, text=True, timeout=60,
                            start_new_session=True)
    assert result.returncode == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith('infer_node: error: '), result.stderr
    assert parameter.split(':=')[0] in lines[0]


def statuses_of(probe, count, timeout=30.0):
    """Spin until the probe has ``count`` statuses; them."""
    assert probe.spin_until(lambda: len(probe.statuses) >= count, timeout), \
        f'{len(probe.statuses)} of {count} statuses'
    return probe.statuses[:count]


def spaced(probe, messages, spacing):
    """Publish [(key, text)] ``spacing`` s apart (busy-waiting, for sub-millisecond gaps)."""
    for index, (key, text) in enumerate(messages):
        if index:
            due = time.perf_counter() + spacing
            while time.perf_counter() < due:
                pass
        probe.publish(key, text)


def reordered_in(probe, spacing, tries):
    """Send secondary, primary, secondary ``spacing`` s apart ``tries`` times (a reset between
    tries); in how many tries the node did not take them in that order."""
    wrong = 0
    for _ in range(tries):
        assert probe.reset().success
        assert settle(probe, quiet=0.1)
        before = len(probe.statuses)
        spaced(probe, [('secondary_action_topic', 'lr_left'), ('primary_action_topic', 'cl'),
                       ('secondary_action_topic', 'sm_left')], spacing)
        taken = [s['message'] for s in statuses_of(probe, before + 3)[before:]]
        wrong += taken[0] != "secondary action 'lr_left' added to the step" or \
            taken[2] != "secondary action 'sm_left' added to the step"
    return wrong


@pytest.mark.parametrize('spacing', [0.0005, 0.001, 0.002])
def test_inputs_sent_a_millisecond_apart_are_taken_in_send_order(spacing, start_node, probe,
                                                                  model_path):
    node = start_node('--ros-args', '-p', f'model:={model_path}', '--log-level', 'warn')
    started(probe, 'primary_action_topic', 'secondary_action_topic')
    assert reordered_in(probe, spacing, 30) == 0
    assert probe.statuses[-1]['late'] == '0' and probe.statuses[-1]['lost'] == '0'
    assert node.stop() == 0


def test_whole_demonstrations_sent_a_millisecond_apart_give_the_offline_predictions(
        start_node, probe, model, model_path, demos, task):
    node = start_node('--ros-args', '-p', f'model:={model_path}', '--log-level', 'warn')
    started(probe, 'primary_action_topic', 'secondary_action_topic')
    tokens = [token for demo in demos for token in demo.tokens]
    offline = OnlineSession(model, seed=0)
    expected = []
    for token in tokens:                     # one status per input, accepted or rejected
        try:
            offline.add(token, 'primary' if task.is_primary(token) else 'secondary')
        except ValueError:
            pass
        expected.append(offline.text)
    before = len(probe.statuses)
    spaced(probe, [(role(task, token), token) for token in tokens], 0.001)
    live = statuses_of(probe, before + len(tokens), 60)[before:]
    wrong = [i for i, (s, e) in enumerate(zip(live, expected)) if s['prediction'] != e]
    assert not wrong, (len(wrong), wrong[0], {k: live[-1][k] for k in ('late', 'lost', 'held',
                                                                     'reordered')})
    assert len(tokens) > 400
    assert live[-1]['lost'] == '0' and live[-1]['late'] == '0'
    assert node.stop() == 0


def connected(probe, key, tries=20):
    """Wait until the node takes messages of ``key``'s topic: an undeclared token, repeated
    until the node answers it (rejected, nothing changes). Matching is found on each side on
    its own: the probe's publisher may see the node's subscription before the node's reader
    knows the publisher, and a reader drops what a writer it does not know yet sends."""
    for _ in range(tries):
        statuses = len(probe.statuses)
        probe.publish(key, 'no_such_action')
        if probe.spin_until(lambda seen=statuses: len(probe.statuses) > seen, 1.0):
            assert probe.statuses[-1]['message'].startswith('rejected')
            return
    raise AssertionError(f'the node takes nothing on {TOPICS[key]}')


def test_a_burst_of_a_whole_session_at_full_speed_arrives_complete_and_in_order(
        start_node, probe, model, model_path, held_out, task, tmp_path):
    node = start_node('--ros-args', '-p', f'model:={model_path}', '--log-level', 'warn',
                      '-p', f'record_dir:={tmp_path / "bags"}')
    started(probe, 'primary_action_topic', 'secondary_action_topic')
    for key in ('primary_action_topic', 'secondary_action_topic'):
        connected(probe, key)   # else a burst on a topic the node has not matched yet is lost
    probe.spin_until(lambda: False, 0.2)                # an answer to a repeated try, if late
    rejected = probe.statuses[-1]['rejected']
    before = len(probe.statuses)
    for token in held_out.tokens:                       # no pause at all
        probe.publish(role(task, token), token)
    live = statuses_of(probe, before + len(held_out.tokens))[before:]
    expected = offline_texts(model, held_out.tokens)
    assert [s['prediction'] for s in live if not s['message'].startswith('secondary')] == \
        expected[1:]
    assert live[-1]['lost'] == '0' and live[-1]['rejected'] == rejected
    assert node.stop() == 0
    [demo] = read_session_bags(tmp_path / 'bags', task)
    assert demo.tokens == held_out.tokens


@pytest.mark.parametrize('callers', [1, 100])
def test_a_hundred_resets_at_once_are_all_answered(callers, start_node, probe, model_path):
    """100 calls at once from one client, or one each from 100 clients. A client's response
    reader keeps the responses it has not taken yet, and sees those of every other client too
    (rmw_fastrtps), so a caller keeps a history as deep as the calls in flight (BURST_DEPTH)."""
    from std_srvs.srv import Trigger

    from assembly_assist.interfaces import RESET_SERVICE
    from assembly_assist.ros.node_util import deep_qos
    node = start_node('--ros-args', '-p', f'model:={model_path}', '--log-level', 'warn')
    started(probe)
    clients = [probe.node.create_client(Trigger, RESET_SERVICE, qos_profile=deep_qos(ACTION_QOS))
               for _ in range(callers)]
    assert all(client.wait_for_service(timeout_sec=15) for client in clients)
    futures = [clients[index % callers].call_async(Trigger.Request()) for index in range(100)]
    assert probe.spin_until(lambda: all(f.done() for f in futures), 30), \
        f'{sum(f.done() for f in futures)} of 100 answered'
    numbers = sorted(int(f.result().message.split()[1]) for f in futures)
    assert numbers == list(range(2, 102))                # each reset started its own session
    for client in clients:
        probe.node.destroy_client(client)
    assert node.stop() == 0


def test_two_nodes_sharing_a_record_dir_and_a_failing_one_keep_predicting(
        start_node, probe, model, model_path, held_out, task, tmp_path):
    shared, blocked = tmp_path / 'shared', tmp_path / 'file'
    blocked.write_text('not a directory')                 # so record_dir cannot be made
    args = ['--ros-args', '-p', f'model:={model_path}', '--log-level', 'warn']
    begun = time.monotonic()
    nodes = [start_node(*args, '-p', f'record_dir:={shared}') for _ in range(2)]
    failing = start_node(*args, '-p', f'record_dir:={blocked / "bags"}',
                         '-r', '__node:=failing_node')
    for key in ('primary_action_topic', 'secondary_action_topic'):
        publisher = probe.publisher(key)
        assert probe.spin_until(lambda p=publisher: p.get_subscription_count() >= 3, 20)
    # our publishers know the three nodes; a node's reader may learn of our writer a moment
    # later, and then gets the first messages late (in a later session): give it that moment
    probe.spin_until(lambda: False, 1.0)
    sessions = 3
    for _ in range(sessions):            # each completes the task: one bag per node each
        for token in held_out.tokens:
            probe.publish(role(task, token), token)
        assert settle(probe, quiet=0.3)
    for node in nodes:
        assert node.stop() == 0
    bags = sorted(shared.iterdir())
    assert len(bags) == 2 * sessions, [b.name for b in bags]
    assert [d.tokens for d in read_session_bags(shared, task)] == [held_out.tokens] * 6
    mine = [s for s in probe.statuses if s['name'] == 'failing_node']
    assert len(mine) >= sessions * len(held_out.tokens)
    assert mine[-1]['recording'] == 'paused until the next session'
    assert 'Not a directory' in mine[-1]['recording_error']
    assert mine[-1]['recording_errors'] == str(sessions)
    offline = OnlineSession(model, seed=0)
    for token in held_out.tokens * sessions:
        offline.add(token)
    assert mine[-1]['prediction'] == offline.text         # it kept predicting
    blocked.unlink()                     # room again: the next session is recorded
    for token in held_out.tokens[:3]:
        probe.send(role(task, token), token)
    assert probe.statuses[-1]['recording'] == 'on'
    assert failing.stop() == 0
    log = failing.output()
    assert 1 <= log.count('recording:') <= 1 + (time.monotonic() - begun) // LOG_INTERVAL
    assert 'Traceback' not in log                 # once per LOG_INTERVAL, then counted
    [demo] = read_session_bags(blocked / 'bags', task)
    assert demo.tokens == held_out.tokens[:3]
