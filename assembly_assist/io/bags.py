"""rosbag2 session bags: recording infer_node sessions and reading bags back as demonstrations.

Plain Python on rosbags (no rclpy).

Writing (``SessionRecorder``): one bag per session, a directory with ``metadata.yaml`` and one
MCAP file, as Jazzy's ``ros2 bag`` reads them. Messages are written unchunked, the file is
flushed after each one and ``metadata.yaml`` is rewritten (atomically) after each one, so a
recorder killed with SIGKILL leaves a bag readable up to its last message; a clean close adds
the MCAP summary and footer. The metadata's ``custom_data`` records the step semantics used
(``assembly_assist.assume_prediction_accepted``) and the topic names.

Reading (``read_session_bags``): the step set before a primary action is the secondary actions
on the secondary-action topic since the previous primary action; when there were none and the
bag says ``assume_prediction_accepted`` (assumed true for bags without that key, the node's
default), the last prediction on the prediction topic counts (``NOOP`` and an abstention ``''``
count as an empty step). Inputs the node rejects are skipped the same way: undeclared tokens,
tokens on the wrong topic, and a repeat of the last primary action (``ros2 topic pub`` at 1 Hz).
A session ends when every primary action of the task is done, or when a primary action of the
current session comes again (a new person, e.g. after ``/assembly/reset`` in a bag written by
``ros2 bag record``); each session with a primary action is one demonstration.
"""
from __future__ import annotations

import json
import os
import struct
import time
from io import BytesIO
from pathlib import Path

import yaml
from rosbags.rosbag2 import Reader
from rosbags.rosbag2.errors import ReaderError
from rosbags.rosbag2.storage_mcap import (
    Channel,
    Schema,
    decompress,
    write_channel,
    write_record,
    write_schema,
    write_string,
    write_uint16,
    write_uint32,
    write_uint64,
)
from rosbags.typesys import Stores, get_typestore

from assembly_assist.interfaces import QOS
from assembly_assist.method.demonstration import DemoError

STRING = 'std_msgs/msg/String'
MAGIC = b'\x89MCAP0\r\n'
CUSTOM = 'assembly_assist.'
ROLES = ('primary_action_topic', 'secondary_action_topic', 'prediction_topic')
_TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
_STRING_HASH = _TYPESTORE.hash_rihs01(STRING)


class BagError(DemoError):
    """A bag cannot be found or read."""


def encode_string(text):
    """The CDR bytes of a std_msgs/msg/String."""
    return _TYPESTORE.serialize_cdr(_TYPESTORE.types[STRING](data=text), STRING).tobytes()


def decode_string(data):
    """The text of a std_msgs/msg/String from its CDR bytes."""
    return _TYPESTORE.deserialize_cdr(data, STRING).data


# ----------------------------------------------------------------------------------- writing

def to_yaml(value, indent=''):
    """Block YAML of nested dicts, lists, str, int and bool; strings double-quoted.

    Written by hand because the metadata is rewritten after every message and yaml.dump is
    several times slower.
    """
    if isinstance(value, dict) and value:
        return ''.join(f'{indent}{key}:' + (f'\n{to_yaml(item, indent + "  ")}'
                                            if isinstance(item, (dict, list)) and item
                                            else f' {to_yaml(item).strip()}\n')
                       for key, item in value.items())
    if isinstance(value, list) and value:
        return ''.join(f'{indent}- ' + to_yaml(item, indent + '  ')[len(indent) + 2:]
                       for item in value)
    if isinstance(value, bool):
        return f'{indent}{str(value).lower()}\n'
    if isinstance(value, int):
        return f'{indent}{value}\n'
    if isinstance(value, str):
        return f'{indent}{json.dumps(value)}\n'
    return f'{indent}{"{}" if isinstance(value, dict) else "[]"}\n'



def _offered_qos(spec):
    """A QoS table entry as rosbag2 (metadata version 9) lists offered QoS profiles."""
    zero = {'sec': 0, 'nsec': 0}
    return [dict(spec, deadline=zero, lifespan=zero, liveliness='automatic',
                 liveliness_lease_duration=zero, avoid_ros_namespace_conventions=False)]


def _metadata_map(items):
    stream = BytesIO()
    for key, value in items.items():
        write_string(stream, key)
        write_string(stream, value)
    return stream.getvalue()


class _SessionBag:
    """One bag of String topics, written so that it stays readable if the writer is killed."""

    def __init__(self, path, topics, custom):
        self.path = Path(path)
        self.path.mkdir(parents=True)
        self.file = self.path / f'{self.path.name}_0.mcap'
        self.topics = topics                      # role -> topic name, in channel order
        self.custom = custom
        self.channel = {role: index + 1 for index, role in enumerate(topics)}
        self.counts = dict.fromkeys(topics, 0)
        self.start = self.end = 0
        msgdef, _ = _TYPESTORE.generate_msgdef(STRING, ros_version=2)
        self.schemas = [Schema(1, STRING, 'ros2msg', msgdef)]
        self.channels = [Channel(self.channel[role], STRING, name, 'cdr', _metadata_map({
            'offered_qos_profiles': to_yaml(_offered_qos(QOS[role])),
            'topic_type_hash': _STRING_HASH}))
            for role, name in topics.items()]
        self.stream = self.file.open('xb')
        self.stream.write(MAGIC)
        header = BytesIO()
        write_string(header, 'ros2')
        write_string(header, 'assembly_assist')
        write_record(self.stream, 0x01, header)
        for schema in self.schemas:
            write_schema(self.stream, schema)
        for channel in self.channels:
            write_channel(self.stream, channel, self.schemas)
        self._commit()

    def write(self, role, text, stamp):
        """Append one message (``stamp`` in ns, raised to keep the log in time order)."""
        stamp = max(stamp, self.end)
        self.start = self.start or stamp
        self.end = stamp
        record = BytesIO()
        write_uint16(record, self.channel[role])
        write_uint32(record, sum(self.counts.values()))
        write_uint64(record, stamp)
        write_uint64(record, stamp)
        record.write(encode_string(text))
        write_record(self.stream, 0x05, record)
        self.counts[role] += 1
        self._commit()

    def close(self):
        """Write the MCAP summary and footer and the final metadata."""
        end = BytesIO()
        write_uint32(end, 0)
        write_record(self.stream, 0x0F, end)
        summary_start = self.stream.tell()
        for schema in self.schemas:
            write_schema(self.stream, schema)
        channel_start = self.stream.tell()
        for channel in self.channels:
            write_channel(self.stream, channel, self.schemas)
        statistics_start = self.stream.tell()
        write_record(self.stream, 0x0B, self._statistics())
        offsets_start = self.stream.tell()
        for opcode, start, stop in ((0x03, summary_start, channel_start),
                                    (0x04, channel_start, statistics_start),
                                    (0x0B, statistics_start, offsets_start)):
            offset = BytesIO()
            offset.write(bytes([opcode]))
            write_uint64(offset, start)
            write_uint64(offset, stop - start)
            write_record(self.stream, 0x0E, offset)
        footer = BytesIO()
        write_uint64(footer, summary_start)
        write_uint64(footer, offsets_start)
        write_uint32(footer, 0)
        write_record(self.stream, 0x02, footer)
        self.stream.write(MAGIC)
        self.stream.close()
        self._write_metadata()

    def _statistics(self):
        record = BytesIO()
        write_uint64(record, sum(self.counts.values()))
        write_uint16(record, len(self.schemas))
        write_uint32(record, len(self.channels))
        for _ in range(3):                        # attachments, metadata, chunks
            write_uint32(record, 0)
        write_uint64(record, self.start)
        write_uint64(record, self.end)
        write_uint32(record, 10 * len(self.counts))
        for role, count in self.counts.items():
            write_uint16(record, self.channel[role])
            write_uint64(record, count)
        return record

    def _commit(self):
        self.stream.flush()
        self._write_metadata()

    def _write_metadata(self):
        count = sum(self.counts.values())
        duration = {'nanoseconds': self.end - self.start}
        start = {'nanoseconds_since_epoch': self.start}
        info = {
            'version': 9, 'storage_identifier': 'mcap',
            'relative_file_paths': [self.file.name],
            'duration': duration, 'starting_time': start, 'message_count': count,
            'topics_with_message_count': [
                {'topic_metadata': {'name': name, 'type': STRING, 'serialization_format': 'cdr',
                                    'offered_qos_profiles': _offered_qos(QOS[role]),
                                    'type_description_hash': _STRING_HASH},
                 'message_count': self.counts[role]}
                for role, name in self.topics.items()],
            'compression_format': '', 'compression_mode': '',
            'files': [{'path': self.file.name, 'starting_time': start, 'duration': duration,
                       'message_count': count}],
            'custom_data': self.custom, 'ros_distro': 'jazzy'}
        text = to_yaml({'rosbag2_bagfile_information': info})
        temporary = self.path / 'metadata.yaml.tmp'
        temporary.write_text(text)
        os.replace(temporary, self.path / 'metadata.yaml')


class SessionRecorder:
    """Records each session of infer_node as its own bag in ``directory``.

    ``topics`` maps the roles of ``ROLES`` to topic names; ``settings`` (str -> str) go to the
    bag's custom_data with the ``assembly_assist.`` prefix. A bag is created at a session's
    first input, starting with the session's opening prediction, so sessions without input
    leave no bag. Bags are named ``name`` (default ``session_<date>-<time>``), then
    ``name_2``, ...
    """

    def __init__(self, directory, topics, settings, name=None):
        self.directory = Path(directory)
        self.name = name
        self.directory.mkdir(parents=True, exist_ok=True)
        self.topics = {role: topics[role] for role in ROLES}
        self.custom = {CUSTOM + key: str(value) for key, value in settings.items()}
        self.custom.update({CUSTOM + role: name for role, name in self.topics.items()})
        self.bags = []
        self._bag = None
        self._opening = None

    def new_session(self, prediction, stamp):
        """Close the current bag; the next session opens with ``prediction``."""
        self.close()
        self._opening = (prediction, stamp)

    def record(self, role, text, stamp):
        """Record one message of ``role`` (see ROLES) received or published at ``stamp`` ns."""
        if self._bag is None:
            self._bag = _SessionBag(self._new_path(), self.topics, self.custom)
            self.bags.append(self._bag.path)
            if self._opening is not None:
                self._bag.write('prediction_topic', *self._opening)
        self._bag.write(role, text, stamp)

    def close(self):
        """Close the current bag, if any.

        The bag is let go before its summary is written: if a Ctrl-C interrupts the writing, a
        second close does nothing and the bag is left as a killed recorder leaves it (readable
        up to its last message).
        """
        bag, self._bag = self._bag, None
        if bag is not None:
            bag.close()

    def _new_path(self):
        stem = self.name or 'session_' + time.strftime('%Y_%m_%d-%H_%M_%S')
        path, number = self.directory / stem, 1
        while path.exists():
            number += 1
            path = self.directory / f'{stem}_{number}'
        return path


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

    Read with rosbags; an MCAP file cut short (no summary or footer, e.g. its writer was
    killed) is scanned instead, up to its last whole record.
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
    return [message for file in files for message in _scan_mcap(file)
            if topics is None or message[0] in topics]


def _scan_mcap(path):
    """Messages of an MCAP file in file order, up to its last whole record."""
    try:
        data = path.read_bytes()
    except OSError as error:
        raise BagError(f'{path}: cannot read ({error.strerror})') from None
    if not data.startswith(MAGIC):
        raise BagError(f'{path}: not an MCAP file')
    schemas, channels, messages = {}, {}, []
    try:
        _scan_records(data, len(MAGIC), schemas, channels, messages)
    except (struct.error, UnicodeDecodeError, ReaderError) as error:
        raise BagError(f'{path}: corrupt MCAP record ({error})') from None
    return messages


def _scan_records(data, position, schemas, channels, messages):
    while position + 9 <= len(data):
        opcode = data[position]
        (length,) = struct.unpack_from('<Q', data, position + 1)
        body = data[position + 9:position + 9 + length]
        if len(body) < length or opcode in (0x02, 0x0F):   # cut short, or end of data
            return
        position += 9 + length
        if opcode == 0x03:
            (schema_id,) = struct.unpack_from('<H', body)
            schemas[schema_id] = _string(body, 2)[0]
        elif opcode == 0x04:
            channel_id, schema_id = struct.unpack_from('<HH', body)
            topic, _ = _string(body, 4)
            channels[channel_id] = (topic, schemas.get(schema_id, ''))
        elif opcode == 0x05:
            channel_id, _, stamp = struct.unpack_from('<HIQ', body)
            if channel_id in channels:
                messages.append((*channels[channel_id], stamp, bytes(body[22:])))
        elif opcode == 0x06:
            size, crc = struct.unpack_from('<QI', body, 16)
            compression, offset = _string(body, 28)
            (compressed,) = struct.unpack_from('<Q', body, offset)
            chunk = decompress(body[offset + 8:offset + 8 + compressed], compression, size, crc)
            _scan_records(chunk, 0, schemas, channels, messages)


def _string(body, offset):
    (length,) = struct.unpack_from('<I', body, offset)
    end = offset + 4 + length
    return bytes(body[offset + 4:end]).decode(), end
