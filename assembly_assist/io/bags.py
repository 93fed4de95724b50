"""rosbag2 session bags: recording infer_node sessions, reading bags back, recovering crashed ones.

Plain Python on the ``mcap`` library (the reference MCAP implementation) and rosbags (no rclpy).

Writing (``SessionRecorder``): one bag per session, a directory with ``metadata.yaml`` (rosbag2
version 9) and one MCAP file, as Jazzy's rosbag2 MCAP plugin writes them by default: profile
``ros2``, ``ros2msg`` schemas, channels with ``offered_qos_profiles`` and ``topic_type_hash``
metadata, no compression, chunk and message indexes, a summary with CRCs, and a ``rosbag2``
metadata record whose ``serialized_metadata`` is the content of metadata.yaml. Each message is
its own chunk, handed to the operating system as soon as it is written (the file is flushed,
not fsync'ed, which is what survives a SIGKILL: the bytes are in the kernel), so a recorder
killed with SIGKILL loses at most the message it was writing. ``metadata.yaml`` is written,
atomically, when the bag opens (topics and custom_data, no messages yet) and when it closes
(the final counts, written before the MCAP summary, so that a bag whose MCAP is complete also
has its final metadata.yaml). It is not rewritten after each message: yaml.safe_dump and an
atomic replace take about 3 ms, some 80 times the 40 us of writing and flushing the message;
``recover_bag`` rebuilds the counts of a bag a crash left. A clean close writes the summary and
footer and fsyncs both files. The metadata's ``custom_data`` records the step semantics used
(``assembly_assist.assume_prediction_accepted``) and the topic names.

Reading (``bag_messages``): rosbags' Reader for complete bags (MCAP or sqlite3, ours or those of
``ros2 bag record``); an MCAP file it cannot read because it has no summary or footer (its
writer was killed, or it was cut short) is streamed with the mcap library up to its last whole
record.

Reading as demonstrations: ``assembly_assist.io.session_bags``.

Recovering (``recover_bag``, ``assembly_assist bag recover``): an unfinished MCAP file is
rewritten into a complete, indexed one holding every whole message, and metadata.yaml gets the
counts; a complete bag is left untouched.
"""
from __future__ import annotations

import contextlib
import fcntl
import io
import itertools
import os
import struct
import time
from dataclasses import dataclass, field
from pathlib import Path

import yaml
from mcap.exceptions import EndOfFile, McapError
from mcap.opcode import Opcode
from mcap.reader import FOOTER_SIZE
from mcap.records import Attachment, Channel, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import LIBRARY_IDENTIFIER, MCAP0_MAGIC, CompressionType, Writer
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.errors import ReaderError
from rosbags.typesys import Stores, get_typestore

from assembly_assist.interfaces import QOS
from assembly_assist.method.demonstration import DemoError

STRING = 'std_msgs/msg/String'
CUSTOM = 'assembly_assist.'
ROLES = ('primary_action_topic', 'secondary_action_topic', 'prediction_topic')
_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
_STRING_HASH = _TYPESTORE.hash_rihs01(STRING)
_STRING_MSGDEF = _TYPESTORE.generate_msgdef(STRING, ros_version=2)[0].encode()
_LIBRARY = f'assembly_assist ({LIBRARY_IDENTIFIER})'
_TAIL = struct.pack('<BQ', Opcode.FOOTER, FOOTER_SIZE - 9)   # how a footer record starts


class BagError(DemoError):
    """A bag cannot be found, read or recovered."""


def encode_string(text):
    """The CDR bytes of a std_msgs/msg/String."""
    return _TYPESTORE.serialize_cdr(_TYPESTORE.types[STRING](data=text), STRING).tobytes()


def decode_string(data):
    """The text of a std_msgs/msg/String from its CDR bytes."""
    return _TYPESTORE.deserialize_cdr(data, STRING).data


# ------------------------------------------------------------------------------ metadata.yaml

def _dump(value):
    """Block YAML, keys in their order, as rosbag2 writes its metadata."""
    return yaml.safe_dump(value, sort_keys=False, allow_unicode=True)


def _offered_qos(spec):
    """A QoS table entry as rosbag2 (metadata version 9) lists offered QoS profiles."""
    def zero():                                   # a dict each: no YAML aliases
        return {'sec': 0, 'nsec': 0}
    return [dict(spec, deadline=zero(), lifespan=zero(), liveliness='automatic',
                 liveliness_lease_duration=zero(), avoid_ros_namespace_conventions=False)]


@dataclass
class _FileStats:
    """What metadata.yaml says of one MCAP file: its topics, their message counts, its span."""

    name: str
    topics: dict = field(default_factory=dict)    # topic -> [topic_metadata, message count]
    start: int = 0
    end: int = 0

    @property
    def count(self):
        return sum(count for _, count in self.topics.values())

    def add(self, topic, stamp):
        """Count one message of ``topic`` at ``stamp`` ns."""
        self.start = min(self.start, stamp) if self.count else stamp
        self.end = max(self.end, stamp)
        self.topics[topic][1] += 1


def _bag_info(files, custom):
    """The ``rosbag2_bagfile_information`` (version 9) of a bag made of ``files`` (_FileStats)."""
    topics = {}
    for stats in files:
        for name, (topic_metadata, count) in stats.topics.items():
            topics.setdefault(name, [topic_metadata, 0])[1] += count
    counted = [stats for stats in files if stats.count]
    start = min((stats.start for stats in counted), default=0)
    end = max((stats.end for stats in counted), default=0)
    return {
        'version': 9, 'storage_identifier': 'mcap',
        'relative_file_paths': [stats.name for stats in files],
        'duration': {'nanoseconds': end - start},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': sum(stats.count for stats in files),
        'topics_with_message_count': [{'topic_metadata': topic_metadata, 'message_count': count}
                                      for topic_metadata, count in topics.values()],
        'compression_format': '', 'compression_mode': '',
        'files': [{'path': stats.name,
                   'starting_time': {'nanoseconds_since_epoch': stats.start},
                   'duration': {'nanoseconds': stats.end - stats.start},
                   'message_count': stats.count} for stats in files],
        'custom_data': custom, 'ros_distro': 'jazzy'}


def _write_metadata(bag, info, durable):
    """Replace ``bag``'s metadata.yaml atomically (fsync'ed first if ``durable``)."""
    temporary = bag / 'metadata.yaml.tmp'
    with temporary.open('w', encoding='utf-8') as stream:
        stream.write(_dump({'rosbag2_bagfile_information': info}))
        if durable:
            stream.flush()
            os.fsync(stream.fileno())
    os.replace(temporary, bag / 'metadata.yaml')


def _close_mcap(writer, stream, info):
    """Add the rosbag2 metadata record, the summary and the footer; fsync and close ``stream``."""
    try:
        writer.add_metadata('rosbag2', {'serialized_metadata': _dump(info).strip()})
        writer.finish()
        stream.flush()
        os.fsync(stream.fileno())
    finally:
        stream.close()


# ----------------------------------------------------------------------------------- writing

class _SessionBag:
    """One bag of String topics, written so that a killed writer loses at most one message."""

    def __init__(self, path, topics, custom):
        self.path = Path(path)                    # an empty directory, made by the caller
        self.custom = custom
        file = self.path / f'{self.path.name}_0.mcap'
        self.stats = _FileStats(file.name)
        self.topics = topics                      # role -> topic name
        self.stream = file.open('xb')
        # Held while the file is written (the kernel lets go of it when the process dies), so
        # that recovery leaves alone the bag of a recorder that is still running.
        fcntl.flock(self.stream, fcntl.LOCK_EX | fcntl.LOCK_NB)
        self.writer = Writer(self.stream, compression=CompressionType.NONE)
        self.writer.start('ros2', _LIBRARY)
        schema = self.writer.register_schema(STRING, 'ros2msg', _STRING_MSGDEF)
        self.channel = {}
        for role, name in topics.items():
            qos = _offered_qos(QOS[role])
            self.stats.topics[name] = [{'name': name, 'type': STRING,
                                        'serialization_format': 'cdr',
                                        'offered_qos_profiles': qos,
                                        'type_description_hash': _STRING_HASH}, 0]
            self.channel[role] = self.writer.register_channel(name, 'cdr', schema, {
                'offered_qos_profiles': _dump(qos).strip(), 'topic_type_hash': _STRING_HASH})
        self.stream.flush()
        _write_metadata(self.path, _bag_info([self.stats], custom), durable=False)

    def write(self, role, text, stamp):
        """Append one message (``stamp`` in ns, raised to keep the log in time order)."""
        stamp = max(stamp, self.stats.end)
        self.writer.add_message(self.channel[role], stamp, encode_string(text), stamp,
                                sequence=self.stats.count)
        self.writer.flush()                       # the message's chunk, handed to the kernel
        self.stats.add(self.topics[role], stamp)

    def close(self):
        """Write the final metadata.yaml, then the MCAP summary and footer."""
        info = _bag_info([self.stats], self.custom)
        _write_metadata(self.path, info, durable=True)
        _close_mcap(self.writer, self.stream, info)

    def abandon(self):
        """Let go of the file after a write error, leaving the bag as a killed recorder does.

        ``recover_bag`` completes it; a partial ``metadata.yaml.tmp`` is removed.
        """
        with contextlib.suppress(OSError):        # the error that brought us here, again
            self.stream.close()
        with contextlib.suppress(OSError):
            (self.path / 'metadata.yaml.tmp').unlink(missing_ok=True)


class SessionRecorder:
    """Records each session of infer_node as its own bag in ``directory``.

    ``topics`` maps the roles of ``ROLES`` to topic names; ``settings`` (str -> str) go to the
    bag's custom_data with the ``assembly_assist.`` prefix. A bag is created at a session's
    first primary action, starting with the session's opening prediction and the inputs before
    it (held in memory, at most ``MAX_HELD``), so sessions without a primary action leave no
    bag. Bags are named ``name`` (default ``session_<date>-<time>_<process id>``), then
    ``name_2``, ..., each directory made exclusively (``mkdir`` fails if it exists), so that
    any number of recorders share a directory without a clash. ``directory`` is made when the
    first bag is.

    A write error (OSError: disk full, read-only directory) is raised to the caller after the
    bag is let go (``_SessionBag.abandon``); the recorder records again from the next session.
    """

    MAX_HELD = 10_000

    def __init__(self, directory, topics, settings, name=None):
        self.directory = Path(directory)
        self.name = name
        self.topics = {role: topics[role] for role in ROLES}
        self.custom = {CUSTOM + key: str(value) for key, value in settings.items()}
        self.custom.update({CUSTOM + role: name for role, name in self.topics.items()})
        self.bags = []
        self._bag = None
        self._opening = None
        self._held = []
        encode_string('')           # rosbags builds its CDR code now (0.1 s), not in a callback

    def new_session(self, prediction, stamp):
        """Close the current bag; the next session opens with ``prediction``."""
        self._opening, self._held = (prediction, stamp), []
        self.close()

    def record(self, role, text, stamp):
        """Record one message of ``role`` (see ROLES) received or published at ``stamp`` ns."""
        if self._bag is None:
            if role != 'primary_action_topic' and len(self._held) < self.MAX_HELD:
                self._held.append((role, text, stamp))
                return
            held, self._held = self._held, []
            self._open()
            for message in ([('prediction_topic', *self._opening)] if self._opening else []):
                self._write(*message)
            for message in held:
                self._write(*message)
        self._write(role, text, stamp)

    def _open(self):
        self.directory.mkdir(parents=True, exist_ok=True)
        path = self._new_path()
        self.bags.append(path)
        try:
            self._bag = _SessionBag(path, self.topics, self.custom)
        except OSError:
            self._abandon()
            raise

    def _write(self, role, text, stamp):
        try:
            self._bag.write(role, text, stamp)
        except OSError:
            self._abandon()
            raise

    def _abandon(self):
        bag, self._bag = self._bag, None
        if bag is not None:
            bag.abandon()

    def close(self):
        """Close the current bag, if any.

        The bag is let go before its summary is written: if a Ctrl-C interrupts the writing, a
        second close does nothing and the bag is left as a killed recorder leaves it (readable
        up to its last message, and ``recover_bag`` completes it).
        """
        bag, self._bag = self._bag, None
        if bag is not None:
            bag.close()

    def _new_path(self):
        """A new, empty bag directory of its own (made here, exclusively)."""
        stem = self.name or f'session_{time.strftime("%Y_%m_%d-%H_%M_%S")}_{os.getpid()}'
        for number in itertools.count(1):
            path = self.directory / (stem if number == 1 else f'{stem}_{number}')
            try:
                path.mkdir()
                return path
            except FileExistsError:
                continue


# ----------------------------------------------------------------------------------- reading

def find_bags(path):
    """The bags at ``path``: a bag directory, a .mcap/.db3 file, or a folder of bags."""
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag or directory')
    if _is_bag(path):
        return [path]
    bags = sorted(p for p in path.rglob('*') if p.is_dir() and _is_bag(p))
    if not bags:
        raise BagError(f'{path}: no rosbag2 bag (metadata.yaml, .mcap or .db3) found')
    return bags


def _is_bag(path):
    if path.is_file():
        return path.suffix in ('.mcap', '.db3')
    return (path / 'metadata.yaml').exists() or any(path.glob('*.mcap')) or any(
        path.glob('*.db3'))


def bag_custom_data(bag):
    """The custom_data of a bag directory's metadata.yaml ({} when there is none)."""
    try:
        data = yaml.safe_load((Path(bag) / 'metadata.yaml').read_text())
        return dict(data['rosbag2_bagfile_information'].get('custom_data') or {})
    except (OSError, yaml.YAMLError, KeyError, TypeError, AttributeError):
        return {}


def bag_messages(bag, topics=None):
    """[(topic, msgtype, timestamp ns, CDR bytes)] of one bag (all topics, or ``topics``).

    Read with rosbags; an MCAP file it cannot read (no summary or footer, e.g. its writer was
    killed) is streamed instead, up to its last whole record.
    """
    bag = Path(bag)
    try:
        with Reader(bag) as reader:
            wanted = [c for c in reader.connections if topics is None or c.topic in topics]
            return [(c.topic, c.msgtype, stamp, bytes(data))
                    for c, stamp, data in reader.messages(wanted)] if wanted else []
    except (ReaderError, OSError, ValueError) as error:
        files = [bag] if bag.suffix == '.mcap' else sorted(bag.glob('*.mcap'))
        if not files:
            raise BagError(f'{bag}: cannot read bag ({error})') from None
    messages = []
    for file in files:
        types, channels = {}, {}
        for record in _read_mcap(file)[0]:
            if isinstance(record, Schema):
                types[record.id] = record.name
            elif isinstance(record, Channel):
                channels[record.id] = (record.topic, types.get(record.schema_id, ''))
            elif isinstance(record, Message) and record.channel_id in channels:
                topic, msgtype = channels[record.channel_id]
                if topics is None or topic in topics:
                    messages.append((topic, msgtype, record.log_time, record.data))
    return messages


def _read_mcap(path):
    """(records, end of the last whole one) of an MCAP file, streamed in file order.

    Chunks are checked against their CRCs and broken up into their records; a file cut short
    (e.g. its writer was killed) ends at its last whole record.
    """
    try:
        stream = path.open('rb')
    except OSError as error:
        raise BagError(f'{path}: cannot read ({error.strerror})') from None
    records, end = [], 0
    with stream:
        head = stream.read(len(MCAP0_MAGIC))
        if head != MCAP0_MAGIC:
            if _cut_in_magic(head):
                return records, end
            raise BagError(f'{path}: not an MCAP file')
        stream.seek(0)
        try:
            for record in StreamReader(stream, validate_crcs=True).records:
                records.append(record)
                end = stream.tell()
            end = stream.tell()                   # and the closing magic
        except (EndOfFile, struct.error, UnicodeDecodeError):
            pass                                  # cut short: the last record is not whole
        except (McapError, ValueError) as error:  # a CRC mismatch is a ValueError
            raise BagError(f'{path}: corrupt MCAP record ({error})') from None
    return records, end


# -------------------------------------------------------------------------------- recovering

@dataclass(frozen=True)
class Recovery:
    """What ``recover_bag`` did to one bag (``error``: why it could not, in recover_unfinished)."""

    bag: Path
    recovered: bool = False         # False: complete (left untouched) or failed
    messages: int = 0               # whole messages in the recovered bag
    dropped: int = 0                # bytes of the record cut short, left out
    error: str = ''

    def __str__(self):
        if self.error:
            return f'{self.bag}: not recovered: {self.error}'
        if not self.recovered:
            return f'{self.bag}: complete, left untouched'
        dropped = (f'{self.dropped} bytes of a cut record dropped' if self.dropped
                   else 'nothing dropped')
        return f'{self.bag}: recovered, {self.messages} messages kept, {dropped}'


def recover_bag(path):
    """Rewrite an unfinished bag into a complete, indexed one; its Recovery.

    ``path`` is a bag directory, or an MCAP file on its own (a bag directory's metadata.yaml is
    only rewritten when the directory is given). Every MCAP file without its footer (a killed
    recorder, a file cut short) is rewritten, atomically, with every whole message, schema,
    channel, attachment and metadata record it holds, chunk and message indexes, a summary with
    CRCs and a fresh ``rosbag2`` metadata record; a bag directory gets a metadata.yaml with the
    message counts, keeping the custom_data of the one it had. A bag whose MCAP files are all
    complete is not touched.
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f'{path}: no such bag or directory')
    files = [path] if path.is_file() else sorted(path.glob('*.mcap'))
    if not files:
        raise BagError(f'{path}: no MCAP file to recover')
    finished = {file: _finished(file) for file in files}
    if all(finished.values()):
        return Recovery(path)
    busy = [file.name for file in files if not finished[file] and _being_written(file)]
    if busy:
        raise BagError(f'{path}: {", ".join(busy)} is being written by a running recorder')
    contents = {file: _read_mcap(file) for file in files}
    stats = [_file_stats(file.name, contents[file][0]) for file in files]
    info = _bag_info(stats, bag_custom_data(path) if path.is_dir() else {})
    dropped = sum(file.stat().st_size - contents[file][1] for file in files
                  if not finished[file])
    try:
        for file in files:
            if not finished[file]:
                _rewrite_mcap(file, contents[file][0], info)
        if path.is_dir():
            _write_metadata(path, info, durable=True)
    except OSError as error:
        raise BagError(f'{path}: cannot write the recovered bag ({error})') from None
    return Recovery(path, True, info['message_count'], dropped)


def recover_unfinished(directory):
    """Recover every unfinished bag directly inside ``directory``; their Recovery reports.

    Complete bags are left out; a bag that cannot be recovered is reported with its error
    rather than stopping the others. A missing directory has nothing to recover.
    """
    directory = Path(directory)
    if not directory.is_dir():
        return []
    reports = []
    for bag in sorted(p for p in directory.iterdir() if p.is_dir() and any(p.glob('*.mcap'))):
        try:
            report = recover_bag(bag)
        except BagError as error:
            report = Recovery(bag, error=str(error))
        if report.recovered or report.error:
            reports.append(report)
    return reports


def _being_written(path):
    """Whether a recorder that is still running holds the lock of an MCAP file."""
    with path.open('rb') as stream:
        try:
            fcntl.flock(stream, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            return True
        fcntl.flock(stream, fcntl.LOCK_UN)
    return False


def _finished(path):
    """Whether an MCAP file ends with its footer and closing magic (its writer closed it)."""
    try:
        with path.open('rb') as stream:
            head = stream.read(len(MCAP0_MAGIC))
            size = stream.seek(0, io.SEEK_END)
            stream.seek(max(0, size - FOOTER_SIZE - len(MCAP0_MAGIC)))
            tail = stream.read()
    except OSError as error:
        raise BagError(f'{path}: cannot read ({error.strerror})') from None
    if head != MCAP0_MAGIC:
        if _cut_in_magic(head):
            return False
        raise BagError(f'{path}: not an MCAP file')
    return (size >= 2 * len(MCAP0_MAGIC) + FOOTER_SIZE and tail.startswith(_TAIL)
            and tail.endswith(MCAP0_MAGIC))


def _cut_in_magic(head):
    """Whether a file's whole content ``head`` is the MCAP magic cut short (empty included).

    A recorder killed as it created the file leaves one: it holds no record.
    """
    return len(head) < len(MCAP0_MAGIC) and MCAP0_MAGIC.startswith(head)


def _file_stats(name, records):
    """The _FileStats of an MCAP file's records."""
    stats, types, topics = _FileStats(name), {}, {}
    for record in records:
        if isinstance(record, Schema):
            types[record.id] = record.name
        elif isinstance(record, Channel) and record.id not in topics:
            topics[record.id] = record.topic
            try:
                qos = yaml.safe_load(record.metadata.get('offered_qos_profiles', '')) or []
            except yaml.YAMLError:
                qos = []
            stats.topics.setdefault(record.topic, [{
                'name': record.topic, 'type': types.get(record.schema_id, ''),
                'serialization_format': record.message_encoding, 'offered_qos_profiles': qos,
                'type_description_hash': record.metadata.get('topic_type_hash', '')}, 0])
        elif isinstance(record, Message) and record.channel_id in topics:
            stats.add(topics[record.channel_id], record.log_time)
    return stats


def _rewrite_mcap(file, records, info):
    """Replace ``file`` by a complete MCAP file of ``records`` and the bag's ``info``."""
    header = next((r for r in records if isinstance(r, Header)), Header('ros2', _LIBRARY))
    temporary = file.with_name(file.name + '.recovering')
    stream = temporary.open('wb')
    writer = Writer(stream, compression=CompressionType.NONE)
    writer.start(header.profile, header.library)
    schemas, channels = {0: 0}, {}
    for record in records:
        if isinstance(record, Schema) and record.id not in schemas:
            schemas[record.id] = writer.register_schema(record.name, record.encoding,
                                                        record.data)
        elif isinstance(record, Channel) and record.id not in channels:
            channels[record.id] = writer.register_channel(
                record.topic, record.message_encoding, schemas.get(record.schema_id, 0),
                record.metadata)
        elif isinstance(record, Message) and record.channel_id in channels:
            writer.add_message(channels[record.channel_id], record.log_time, record.data,
                               record.publish_time, record.sequence)
        elif isinstance(record, Attachment):
            writer.add_attachment(record.create_time, record.log_time, record.name,
                                  record.media_type, record.data)
        elif isinstance(record, Metadata) and record.name != 'rosbag2':
            writer.add_metadata(record.name, record.metadata)
    _close_mcap(writer, stream, info)
    os.replace(temporary, file)
