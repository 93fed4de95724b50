"""Session bags: recording, reading back as demonstrations, crash recovery, rosbag2 bags."""
import os

os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'

import random  # noqa: E402
import signal  # noqa: E402
import struct  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402
import textwrap  # noqa: E402
import time  # noqa: E402

import pytest  # noqa: E402
import yaml  # noqa: E402
from mcap.exceptions import EndOfFile  # noqa: E402
from mcap.reader import SeekingReader, make_reader  # noqa: E402
from mcap.records import Chunk  # noqa: E402
from mcap.stream_reader import StreamReader  # noqa: E402
from mcap.writer import Writer as McapWriter  # noqa: E402
from rosbags.rosbag2 import Reader, StoragePlugin, Writer  # noqa: E402
from rosbags.rosbag2.errors import ReaderError  # noqa: E402
from rosbags.typesys import Stores, get_typestore  # noqa: E402

from assembly_assist.interfaces import TOPICS  # noqa: E402
from assembly_assist.io.bags import (
    BagError,
    SessionRecorder,
    bag_messages,
    decode_string,
    recover_bag,
    recover_unfinished,
)
from assembly_assist.io.demonstrations import load_demonstrations  # noqa: E402
from assembly_assist.io.session_bags import read_session_bags
from assembly_assist.method.model import train

from helpers import ROOT
from helpers import record_session as record

PRIMARY, SECONDARY, PREDICTION = (TOPICS[k] for k in (
    'primary_action_topic', 'secondary_action_topic', 'prediction_topic'))
BUNDLED = ROOT / 'data/sessions/shelf_game_13433'


def check_complete(bag, count):
    """Check ``bag`` is complete and indexed, as both readers see it; its [(topic, text)]."""
    [mcap] = bag.glob('*.mcap')
    with mcap.open('rb') as stream:
        reader = make_reader(stream, validate_crcs=True)
        assert isinstance(reader, SeekingReader)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert summary.statistics.message_count == count
        # a bag killed within its first message recovers empty: no chunk, schema or channel
        assert summary.chunk_indexes or not count, 'no chunk index in the summary'
        assert all(index.message_index_offsets for index in summary.chunk_indexes), \
            'a chunk without message indexes'
        assert {s.encoding for s in summary.schemas.values()} == ({'ros2msg'} if count else set())
        assert all({'offered_qos_profiles', 'topic_type_hash'} <= set(c.metadata)
                   for c in summary.channels.values())
        texts = [(channel.topic, decode_string(message.data))
                 for _, channel, message in reader.iter_messages(log_time_order=False)]
        [record] = [m for m in reader.iter_metadata() if m.name == 'rosbag2']
    info = yaml.safe_load((bag / 'metadata.yaml').read_text())['rosbag2_bagfile_information']
    assert yaml.safe_load(record.metadata['serialized_metadata']) == info
    assert info['version'] == 9 and info['message_count'] == count
    assert sum(t['message_count'] for t in info['topics_with_message_count']) == count
    with Reader(bag) as reader:                # rosbags: through metadata.yaml
        assert reader.message_count == count and reader.ros_distro == 'jazzy'
        assert [(c.topic, decode_string(d)) for c, _, d in reader.messages()] == texts
    return texts


def test_recorded_session_is_a_valid_bag_and_a_demonstration(tmp_path, task, held_out, demos):
    messages = [('x', 'long_column,short_column')]
    messages += [('p' if task.is_primary(t) else 's', t) for t in held_out.tokens]
    bag = record(tmp_path, messages, assume_prediction_accepted='false')
    assert sorted(p.name for p in bag.iterdir()) == ['metadata.yaml', f'{bag.name}_0.mcap']
    got = check_complete(bag, len(messages))
    assert got[0] == (PREDICTION, 'long_column,short_column')
    assert [t for _, t in got[1:]] == list(held_out.tokens)
    custom = yaml.safe_load((bag / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['custom_data']
    assert custom['assembly_assist.assume_prediction_accepted'] == 'false'
    [demo] = read_session_bags(bag, task)
    assert demo.tokens == held_out.tokens and demo.meta['complete']
    assert train(task, demos + [demo]).task.name == 'shelf_game'


def record_ends(path):
    """[(record type, offset where it ends)] of the top-level records of an MCAP file."""
    ends = []
    with path.open('rb') as stream:
        try:
            for record in StreamReader(stream, emit_chunks=True).records:
                ends.append((type(record), stream.tell()))
        except (EndOfFile, struct.error):      # cut short
            pass
    return ends


def test_bag_cut_short_is_read_up_to_its_last_message(tmp_path, task):
    messages = [('x', 'NOOP'), ('s', 'lr_left'), ('p', 'cl'), ('x', 'shelf'), ('p', 'cr')]
    bag = record(tmp_path, messages, close=False)
    mcap = next(bag.glob('*.mcap'))
    with pytest.raises(ReaderError):
        with Reader(bag) as reader:
            list(reader.messages())
    assert read_session_bags(bag, task)[0].tokens == ('lr_left', 'cl', 'shelf', 'cr')
    data = mcap.read_bytes()
    mcap.write_bytes(data[:-5])         # the last record (the last chunk's index) cut short
    assert read_session_bags(bag, task)[0].tokens == ('lr_left', 'cl', 'shelf', 'cr')
    chunks = [end for kind, end in record_ends(mcap) if kind is Chunk]
    assert len(chunks) == len(messages)             # one chunk per message
    mcap.write_bytes(data[:chunks[-1] - 5])         # the last message cut in the middle
    assert read_session_bags(bag, task)[0].tokens == ('lr_left', 'cl')
    whole = record_ends(mcap)[-1][1]                # the message index before the cut chunk
    report = recover_bag(bag)
    assert report.recovered and report.messages == 4
    assert report.dropped == chunks[-1] - 5 - whole > 0
    check_complete(bag, 4)
    assert read_session_bags(bag, task)[0].tokens == ('lr_left', 'cl')


RECORDER = '''
import sys, time
from assembly_assist.io.bags import SessionRecorder
from assembly_assist.interfaces import TOPICS
recorder = SessionRecorder(sys.argv[1], TOPICS, {'task': 'shelf_game'})
recorder.new_session('NOOP', time.time_ns())
if sys.argv[2] == 'idle':                  # killed while waiting for the next input
    for token in ['cl', 'cr', 's1l']:
        recorder.record('primary_action_topic', token, time.time_ns())
        print(token, flush=True)
    time.sleep(60)
else:                                      # killed while writing, anywhere in a message
    recorder.record('primary_action_topic', 'cl', time.time_ns())
    print(recorder.bags[0].name, flush=True)
    for number in range(10**9):
        recorder.record('secondary_action_topic', f'sf{number % 2 + 1}', time.time_ns())
        print(number, flush=True)
'''


def kill_recorder(directory, mode, lines):
    """Run a recorder in a subprocess and SIGKILL it once it printed ``lines`` lines."""
    proc = subprocess.Popen([sys.executable, '-c', textwrap.dedent(RECORDER), str(directory),
                             mode], stdout=subprocess.PIPE, text=True, start_new_session=True)
    try:
        printed = [proc.stdout.readline().strip() for _ in range(lines)]
    finally:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
        proc.stdout.close()
    return printed


def test_sigkilled_recorder_leaves_a_bag_that_trains_and_recovers(tmp_path, task, demos):
    assert kill_recorder(tmp_path, 'idle', 3) == ['cl', 'cr', 's1l']
    [bag] = tmp_path.iterdir()
    with pytest.raises(ReaderError):            # no summary: rosbags cannot read it as it is
        with Reader(bag) as reader:
            list(reader.messages())
    [demo] = load_demonstrations([tmp_path], task)
    assert demo.tokens == ('cl', 'cr', 's1l') and not demo.meta['complete']
    assert train(task, demos + [demo]).task.name == 'shelf_game'

    [report] = recover_unfinished(tmp_path)
    assert report.bag == bag and report.recovered and report.messages == 4
    assert report.dropped == 0 and 'recovered, 4 messages kept' in str(report)
    assert check_complete(bag, 4) == [(PREDICTION, 'NOOP')] + [
        (PRIMARY, t) for t in ('cl', 'cr', 's1l')]
    custom = yaml.safe_load((bag / 'metadata.yaml').read_text())[
        'rosbag2_bagfile_information']['custom_data']
    assert custom['assembly_assist.task'] == 'shelf_game'
    assert custom['assembly_assist.primary_action_topic'] == PRIMARY
    [again] = load_demonstrations([tmp_path], task)
    assert again.tokens == demo.tokens
    assert train(task, demos + [again]).task.name == 'shelf_game'

    files = {p: p.read_bytes() for p in bag.iterdir()}
    assert not recover_bag(bag).recovered and recover_unfinished(tmp_path) == []
    assert {p: p.read_bytes() for p in bag.iterdir()} == files


def test_recorder_killed_while_writing_loses_at_most_that_message(tmp_path):
    printed = kill_recorder(tmp_path, 'busy', 300)
    [bag] = tmp_path.iterdir()
    before = bag_messages(bag)                 # streamed up to the last whole message
    report = recover_bag(bag)
    assert report.recovered and report.messages == len(before) >= 1 + len(printed)
    texts = check_complete(bag, report.messages)
    assert texts[:2] == [(PREDICTION, 'NOOP'), (PRIMARY, 'cl')]
    assert texts[2:] == [(SECONDARY, f'sf{n % 2 + 1}') for n in range(len(texts) - 2)]


def test_every_bag_left_by_many_kills_at_random_points_recovers_whole(tmp_path):
    """SIGKILL a recorder at a random point of a session, 20 times into one directory: every
    fourth kill at any time after the process starts (start-up, bag creation, the opening
    metadata.yaml), the others at a random point of the writing. Every bag recovers to every
    message written before the kill (at most one more, the one being written), readable by
    rosbags, with the right message_count and no metadata.yaml.tmp left behind."""
    rng = random.Random(8)
    written = {}                                          # bag name -> secondaries written
    for kill in range(20):
        proc = subprocess.Popen([sys.executable, '-c', textwrap.dedent(RECORDER), str(tmp_path),
                                 'busy'], stdout=subprocess.PIPE, text=True,
                                start_new_session=True)
        first = []
        try:
            if kill % 4 == 3:
                time.sleep(rng.uniform(0.2, 1.2))
            else:
                first.append(proc.stdout.readline())      # the bag exists, 'cl' recorded
                time.sleep(rng.uniform(0, 0.05))
        finally:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(10)
            lines = [line.strip() for line in first + list(proc.stdout)]   # all it printed
            proc.stdout.close()
        if kill % 4 != 3:
            assert lines
        if lines:
            written[lines[0]] = len(lines) - 1
    bags = sorted(tmp_path.iterdir())
    assert set(written) <= {bag.name for bag in bags} and len(written) >= 15
    for report in recover_unfinished(tmp_path):
        assert report.recovered and not report.error, report
    assert not list(tmp_path.rglob('*.tmp')) and not list(tmp_path.rglob('*.recovering'))
    for bag in bags:
        if not list(bag.glob('*.mcap')):                  # killed right after its mkdir
            assert bag.name not in written and not list(bag.iterdir())
            continue
        count = yaml.safe_load((bag / 'metadata.yaml').read_text())[
            'rosbag2_bagfile_information']['message_count']
        texts = check_complete(bag, count)
        assert texts[:2] == [(PREDICTION, 'NOOP'), (PRIMARY, 'cl')][:len(texts)]
        assert texts[2:] == [(SECONDARY, f'sf{n % 2 + 1}') for n in range(len(texts) - 2)]
        if bag.name in written:
            assert len(texts) - 2 in (written[bag.name], written[bag.name] + 1), bag.name


def test_recorders_sharing_a_directory_never_pick_the_same_bag(tmp_path):
    recorders = [SessionRecorder(tmp_path, TOPICS, {'task': 'shelf_game'}, name='same')
                 for _ in range(3)]
    for session in range(4):
        for recorder in recorders:
            recorder.new_session('NOOP', 1000)
            recorder.record('primary_action_topic', 'cl', 2000 + session)
    for recorder in recorders:
        recorder.close()
    bags = [bag for recorder in recorders for bag in recorder.bags]
    assert len(set(bags)) == 12 and len(list(tmp_path.iterdir())) == 12
    for bag in bags:
        check_complete(bag, 2)


def test_a_session_without_a_primary_action_makes_no_bag(tmp_path):
    recorder = SessionRecorder(tmp_path / 'bags', TOPICS, {'task': 'shelf_game'})
    recorder.new_session('NOOP', 1000)
    recorder.record('secondary_action_topic', 'lr_left', 2000)
    recorder.new_session('long_column', 3000)
    assert recorder.bags == [] and not (tmp_path / 'bags').exists()
    recorder.record('secondary_action_topic', 'lr_left', 4000)
    recorder.record('primary_action_topic', 'cl', 5000)
    recorder.close()
    [bag] = recorder.bags
    assert check_complete(bag, 3) == [(PREDICTION, 'long_column'), (SECONDARY, 'lr_left'),
                                      (PRIMARY, 'cl')]


def test_a_write_error_lets_the_bag_go_and_the_next_session_records(tmp_path, monkeypatch):
    recorder = SessionRecorder(tmp_path, TOPICS, {'task': 'shelf_game'})
    recorder.new_session('NOOP', 1000)
    recorder.record('primary_action_topic', 'cl', 2000)

    def full(*args, **kwargs):
        raise OSError(28, 'No space left on device')
    with monkeypatch.context() as patch:
        patch.setattr(McapWriter, 'add_message', full)
        with pytest.raises(OSError, match='No space'):
            recorder.record('primary_action_topic', 'cr', 3000)
        recorder.new_session('NOOP', 4000)              # nothing left to close
        with pytest.raises(OSError, match='No space'):
            recorder.record('primary_action_topic', 'cl', 5000)
    recorder.record('primary_action_topic', 'cr', 6000)   # the disk has room again
    recorder.close()
    first, second, third = recorder.bags
    assert recover_bag(first).messages == 2 and recover_bag(second).messages == 0
    assert check_complete(third, 2) == [(PREDICTION, 'NOOP'), (PRIMARY, 'cr')]


def test_a_read_only_directory_is_an_os_error_then_recording_resumes(tmp_path):
    directory = tmp_path / 'ro'
    directory.mkdir()
    directory.chmod(0o500)
    recorder = SessionRecorder(directory, TOPICS, {'task': 'shelf_game'})
    recorder.new_session('NOOP', 1000)
    try:
        if os.geteuid() != 0:                     # root writes anyway
            with pytest.raises(PermissionError):
                recorder.record('primary_action_topic', 'cl', 2000)
    finally:
        directory.chmod(0o700)
    recorder.new_session('NOOP', 3000)
    recorder.record('primary_action_topic', 'cl', 4000)
    recorder.close()
    check_complete(recorder.bags[-1], 2)


def test_ctrl_c_while_closing_leaves_a_bag_to_recover(tmp_path, monkeypatch):
    recorder = SessionRecorder(tmp_path, TOPICS, {'task': 'shelf_game'})
    recorder.new_session('NOOP', 1000)
    recorder.record('primary_action_topic', 'cl', 2000)

    def interrupted(writer):
        raise KeyboardInterrupt
    with monkeypatch.context() as patch:
        patch.setattr(McapWriter, 'finish', interrupted)
        with pytest.raises(KeyboardInterrupt):
            recorder.close()
        recorder.close()                        # the bag was let go: nothing left to do
    [bag] = recorder.bags
    assert [decode_string(m[3]) for m in bag_messages(bag)] == ['NOOP', 'cl']
    report = recover_bag(bag)
    assert report.recovered and report.messages == 2
    check_complete(bag, 2)


def test_recover_leaves_complete_bags_alone_and_rejects_junk(tmp_path):
    complete = record(tmp_path / 'a', [('x', 'NOOP'), ('p', 'cl')])
    unfinished = record(tmp_path / 'a', [('x', 'NOOP'), ('p', 'cl'), ('p', 'cr')], close=False)
    (tmp_path / 'a' / 'junk').mkdir()
    (tmp_path / 'a' / 'junk' / 'junk.mcap').write_bytes(b'not an mcap file')
    files = {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in complete.iterdir()}
    report = recover_bag(complete)
    assert not report.recovered and str(report) == f'{complete}: complete, left untouched'
    assert {p: (p.read_bytes(), p.stat().st_mtime_ns) for p in complete.iterdir()} == files
    reports = recover_unfinished(tmp_path / 'a')
    assert [(r.bag.name, r.recovered, r.messages) for r in reports] == [
        ('junk', False, 0), (unfinished.name, True, 3)]
    assert 'not an MCAP file' in reports[0].error
    check_complete(unfinished, 3)
    with pytest.raises(BagError, match='not an MCAP file'):
        recover_bag(tmp_path / 'a' / 'junk')
    with pytest.raises(BagError, match='no such bag'):
        recover_bag(tmp_path / 'missing')
    assert recover_unfinished(tmp_path / 'missing') == []


def test_cli_recovers_bags_one_line_each(tmp_path):
    unfinished = record(tmp_path, [('x', 'NOOP'), ('p', 'cl')], close=False)
    complete = record(tmp_path, [('x', 'NOOP'), ('p', 'cr')])
    command = [sys.executable, '-m', 'assembly_assist.cli.main', 'bag', 'recover']
    result = subprocess.run(command + [str(unfinished), str(complete), str(tmp_path / 'nope')],
                            capture_output=True, text=True, timeout=60, cwd=ROOT)
    assert result.returncode == 1
    assert result.stdout.splitlines() == [
        f'{unfinished}: recovered, 2 messages kept, nothing dropped',
        f'{complete}: complete, left untouched']
    assert result.stderr.splitlines() == [
        f'assembly_assist bag: error: {tmp_path / "nope"}: no such bag or directory']
    check_complete(unfinished, 2)
    result = subprocess.run(command + [str(unfinished)], capture_output=True, text=True,
                            timeout=60, cwd=ROOT)
    assert result.returncode == 0 and result.stderr == ''
    assert result.stdout == f'{unfinished}: complete, left untouched\n'


def test_bundled_session_is_a_complete_indexed_bag(task, held_out):
    texts = check_complete(BUNDLED, 34)
    assert texts[0] == (PREDICTION, 'long_column,short_column')
    assert [t for topic, t in texts if topic != PREDICTION] == list(held_out.tokens)
    assert read_session_bags(BUNDLED, task)[0].tokens == held_out.tokens
    assert not recover_bag(BUNDLED).recovered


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
    if storage == StoragePlugin.MCAP:          # its writer killed while writing the summary
        [mcap] = bag.glob('*.mcap')
        data = mcap.read_bytes()
        mcap.write_bytes(data[:-60])
        (bag / 'metadata.yaml').unlink()       # ros2 bag record writes it at the end
        assert [d.tokens for d in read_session_bags(bag, task)] == [tuple(first), tuple(second)]
        report = recover_bag(bag)
        assert report.recovered and report.messages == 2 * (len(first + second) + 1)
        with Reader(bag) as reader:
            assert reader.message_count == report.messages
            assert {c.topic: c.msgcount for c in reader.connections}['/chatter'] == 8
        assert [d.tokens for d in read_session_bags(bag, task)] == [tuple(first), tuple(second)]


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


def test_the_bag_of_a_running_recorder_is_not_recovered(tmp_path):
    recorder = SessionRecorder(tmp_path, TOPICS, {'task': 'shelf_game'})
    recorder.new_session('NOOP', 1000)
    recorder.record('primary_action_topic', 'cl', 2000)
    [bag] = recorder.bags
    with pytest.raises(BagError, match='being written by a running recorder'):
        recover_bag(bag)
    [report] = recover_unfinished(tmp_path)
    assert not report.recovered and 'running recorder' in report.error
    recorder.close()
    assert recover_unfinished(tmp_path) == []


def test_a_bag_cut_within_its_first_message_recovers_empty_and_valid(tmp_path):
    """Killed while creating its file or writing its first message (the random kills above can
    land there), a bag recovers with no message, and both readers accept it; cut later, with the
    whole messages."""
    kill_recorder(tmp_path / 'whole', 'idle', 3)  # idle after its last message
    [bag] = (tmp_path / 'whole').iterdir()
    [mcap] = bag.glob('*.mcap')
    data = mcap.read_bytes()
    counts = set()
    for cut in [*range(8), *range(8, len(data), 40)]:  # within the 8-byte magic too
        directory = tmp_path / f'cut_{cut}'
        copy = directory / bag.name
        copy.mkdir(parents=True)
        (copy / 'metadata.yaml').write_bytes((bag / 'metadata.yaml').read_bytes())
        (copy / mcap.name).write_bytes(data[:cut])
        [report] = recover_unfinished(directory)
        assert report.recovered and not report.error, report
        count = yaml.safe_load((copy / 'metadata.yaml').read_text())[
            'rosbag2_bagfile_information']['message_count']
        texts = check_complete(copy, count)
        written = [(PREDICTION, 'NOOP')] + [(PRIMARY, t) for t in ('cl', 'cr', 's1l')]
        assert texts == written[:count]
        counts.add(count)
    assert min(counts) == 0 and max(counts) == 4
