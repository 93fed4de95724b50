"""Session bags: recording, reading back as demonstrations, crash recovery, rosbag2 bags."""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import textwrap  # noqa: E402

import pytest  # noqa: E402
from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: E402
from rosbags.rosbag2.errors import ReaderError  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from assembly_assist.interfaces import TOPICS  # noqa: E402
from assembly_assist.io.bags import BagError, bag_messages, decode_string
from assembly_assist.io.demonstrations import load_demonstrations  # noqa: E402
from assembly_assist.io.session_bags import read_session_bags

from helpers import record_session as record

DOMAIN_ID = 72
PRIMARY, SECONDARY, PREDICTION = (TOPICS[k] for k in (
    'primary_action_topic', 'secondary_action_topic', 'prediction_topic'))


def test_recorded_session_is_a_valid_bag_and_a_demonstration(tmp_path, task, held_out):
    messages = [('x', 'long_column,short_column')]
    messages += [('p' if task.is_primary(t) else 's', t) for t in held_out.tokens]
    bag = record(tmp_path, messages, assume_prediction_accepted='false')
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', f'{bag.name}_0.mcap']
    with Reader(bag) as reader:        # the complete MCAP has its summary: rosbags reads it
        assert reader.message_count == len(messages)
        got = [(c.topic, decode_string(d)) for c, _, d in reader.messages()]
    assert got[0] == (PREDICTION, 'long_column,short_column')
    assert [t for _, t in got[1:]] == list(held_out.tokens)
    [demo] = read_session_bags(bag, task)
    assert demo.tokens == held_out.tokens and demo.meta['complete']


def test_bag_cut_short_is_read_up_to_its_last_message(tmp_path, task):
    messages = [('x', 'NOOP'), ('s', 'lr_left'), ('p', 'cl'), ('x', 'shelf'), ('p', 'cr')]
    bag = record(tmp_path, messages, close=False)
    mcap = next(bag.glob('*.mcap'))
    with pytest.raises(ReaderError):
        with Reader(bag) as reader:
            list(reader.messages())
    assert read_session_bags(bag, task)[0].tokens == ('lr_left', 'cl', 'shelf', 'cr')
    data = mcap.read_bytes()
    mcap.write_bytes(data[:-5])                     # the last record cut in the middle
    assert read_session_bags(bag, task)[0].tokens == ('lr_left', 'cl')


def test_sigkilled_recorder_leaves_a_trainable_bag(tmp_path, task, demos):
    script = textwrap.dedent(f'''
        import sys, time
        from assembly_assist.io.bags import SessionRecorder
        from assembly_assist.interfaces import TOPICS
        recorder = SessionRecorder({str(tmp_path)!r}, TOPICS, {{'task': 'shelf_game'}})
        recorder.new_session('NOOP', time.time_ns())
        for token in ['cl', 'cr', 's1l']:
            recorder.record('primary_action_topic', token, time.time_ns())
            print(token, flush=True)
        time.sleep(60)
    ''')
    proc = subprocess.Popen([sys.executable, '-c', script], stdout=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        assert [proc.stdout.readline().strip() for _ in range(3)] == ['cl', 'cr', 's1l']
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
        proc.stdout.close()
    [demo] = load_demonstrations([tmp_path], task)
    assert demo.tokens == ('cl', 'cr', 's1l') and not demo.meta['complete']
    from assembly_assist.method.model import train
    assert train(task, demos + [demo]).task.name == 'shelf_game'


@pytest.mark.parametrize('storage', [StoragePlugin.SQLITE3, StoragePlugin.MCAP])
def test_rosbag2_bag_with_several_people(tmp_path, task, storage):
    bag = tmp_path / 'recorded'
    typestore = get_typestore(Stores.ROS2_JAZZY)
    string = typestore.types['std_msgs/msg/String']
    first = ['lr_left', 'cl', 'sm_left', 'cr']
    second = ['cl', 'NOOP', 'cr']             # cl again: the next person
    with Writer(bag, version=9, storage_plugin=storage) as writer:
        connections = {t: writer.add_connection(t, 'std_msgs/msg/String', typestore=typestore)
                       for t in (PRIMARY, SECONDARY, PREDICTION)}
        other = writer.add_connection('/chatter', 'std_msgs/msg/String', typestore=typestore)
        stamp = 10**9
        for token in first + second + ['undeclared']:
            topic = PRIMARY if task.is_primary(token) or token == 'undeclared' else SECONDARY
            for connection in (connections[topic], other):
                stamp += 10**6
                writer.write(connection, stamp, typestore.serialize_cdr(
                    string(data=token), 'std_msgs/msg/String').tobytes())
    demos = read_session_bags(bag, task)
    assert [d.tokens for d in demos] == [tuple(first), tuple(second)]
    assert [d.user for d in demos] == ['recorded-1', 'recorded-2']
    assert len(bag_messages(bag, {'/chatter'})) == len(first + second) + 1


def test_unreadable_or_foreign_bags_fail_clearly(tmp_path, task):
    with pytest.raises(BagError, match='no such bag'):
        read_session_bags(tmp_path / 'missing', task)
    (tmp_path / 'empty').mkdir()
    with pytest.raises(BagError, match='no rosbag2 bag'):
        read_session_bags(tmp_path / 'empty', task)
    bag = record(tmp_path / 'other', [('x', 'NOOP'), ('p', 'cl')], task='bookcase')
    with pytest.raises(BagError, match="recorded for task 'bookcase'"):
        read_session_bags(bag, task)
    (tmp_path / 'junk').mkdir()
    (tmp_path / 'junk' / 'junk.mcap').write_bytes(b'not an mcap file')
    with pytest.raises(BagError, match='not an MCAP file'):
        read_session_bags(tmp_path / 'junk', task)
