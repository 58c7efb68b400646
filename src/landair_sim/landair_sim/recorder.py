"""MCAP recording core of the landair recorder: file layout, timestamps, counting (pure, no rclpy).

What a recording is:

- One MCAP file, profile ``ros2``; one schema per message type with encoding ``ros2msg`` and the
  complete definition text (landair_sim.msgdefs); one channel per topic with message encoding
  ``cdr`` and, as rosbag2 does, the metadata ``offered_qos_profiles`` (YAML list of the
  publishers' QoS, rosbag2 metadata version 9 spelling) and ``topic_type_hash`` (RIHS01).
- Messages stay as the CDR bytes the middleware delivered (raw subscriptions): nothing is
  deserialized. ``log_time`` is simulation time, ``publish_time`` the message's own stamp
  (see LogClock), ``sequence`` the per-channel receive count starting at 1.
- Chunks are compressed (zstd default, lz4 or none) and closed when they hold ``chunk_size``
  bytes or are ``max_chunk_interval`` seconds old, whichever comes first. Every closed chunk is
  written to the file at once (no user-space buffer), so a killed recorder loses at most the
  open chunk plus what was still queued; ``recover`` rebuilds the rest.
- While recording the file is ``<output>.part``; a clean finish writes the summary, the index
  and a metadata record ``landair_record_stats`` (key ``json``: the RecordStats document), then
  renames it to ``<output>`` atomically. A ``.part`` file therefore always means "writer did not
  finish": run ``recover`` on it.
- Folder output (rosbag2 layout): ``<dir>/<basename>_0.mcap`` plus ``<dir>/metadata.yaml``
  (``rosbag2_bagfile_information`` version 9, storage ``mcap``).
"""
import dataclasses
import json
import os
import queue
import struct
import threading
import time

import yaml
from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType, Writer

from landair_common import topics as stack_topics
from landair_sim.msgdefs import split_type_name

PROFILE = 'ros2'
SCHEMA_ENCODING = 'ros2msg'
MESSAGE_ENCODING = 'cdr'
PART_SUFFIX = '.part'
STATS_METADATA = 'landair_record_stats'
STATS_FORMAT = 'landair_record_stats/1'
ROSBAG2_METADATA_VERSION = 9
COMPRESSIONS = {'zstd': CompressionType.ZSTD, 'lz4': CompressionType.LZ4,
                'none': CompressionType.NONE}
LOG_TIME_SOURCES = ('clock', 'stamp')
# Sized from the measured stack byte rate (package README, "Chunks and what a crash loses"): one
# control step of the stack's mix (plant state, odom, imu, joint states, servo feedback, commands,
# mode, planner status, clock) is about 3.3 kB of MCAP records, so 256 KiB hold ~80 steps: 0.3 s
# at 250 Hz, 0.08 s at 1 kHz.
DEFAULT_CHUNK_SIZE = 256 * 1024
DEFAULT_MAX_CHUNK_INTERVAL = 1.0
CHUNK_SIZE_RANGE = (1024, 1 << 30)
CHUNK_INTERVAL_RANGE = (0.01, 3600.0)
INFINITE_NS = (1 << 63) - 1
# Bytes of an MCAP message record besides its data: opcode, length, channel id, sequence, times.
MESSAGE_RECORD_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8
# A Message record's head: opcode, record length, channel id, sequence, log time, publish time
_MESSAGE_HEAD = struct.Struct('<BQHIQQ')
_MESSAGE_FIELDS = MESSAGE_RECORD_OVERHEAD - 9     # the record length without the data


class RecorderError(Exception):
    """The recorder cannot do what it was asked (bad config, unusable output, writer failure)."""


class RecorderConfigError(RecorderError, ValueError):
    """A recorder setting is out of its allowed range; the message names it and the range."""


class OutputExistsError(RecorderError, FileExistsError):
    """The output (or its .part file) exists and overwriting was not asked for."""


@dataclasses.dataclass(frozen=True)
class RecorderConfig:
    """Settings of one recording.

    compression: 'zstd', 'lz4' or 'none'. chunk_size: bytes, uncompressed chunk content that
    closes a chunk, in [1 KiB, 1 GiB]. max_chunk_interval: s (wall), age that closes a non-empty
    chunk, in [0.01, 3600]. fsync: fsync the file after every chunk (power-loss safety; a killed
    process loses nothing written even without it). log_time_source: 'clock' or 'stamp' (LogClock).
    """

    compression: str = 'zstd'
    chunk_size: int = DEFAULT_CHUNK_SIZE
    max_chunk_interval: float = DEFAULT_MAX_CHUNK_INTERVAL
    fsync: bool = False
    log_time_source: str = 'clock'

    def __post_init__(self):
        if self.compression not in COMPRESSIONS:
            raise RecorderConfigError(
                f'compression {self.compression!r} is not one of {sorted(COMPRESSIONS)}')
        lo, hi = CHUNK_SIZE_RANGE
        if isinstance(self.chunk_size, bool) or not isinstance(self.chunk_size, int) or not (
                lo <= self.chunk_size <= hi):
            raise RecorderConfigError(
                f'chunk_size {self.chunk_size!r} must be an integer number of bytes in '
                f'[{lo}, {hi}]')
        lo, hi = CHUNK_INTERVAL_RANGE
        if not isinstance(self.max_chunk_interval, (int, float)) or not (
                lo <= self.max_chunk_interval <= hi):
            raise RecorderConfigError(
                f'max_chunk_interval {self.max_chunk_interval!r} s must be in [{lo}, {hi}]')
        if self.log_time_source not in LOG_TIME_SOURCES:
            raise RecorderConfigError(
                f'log_time_source {self.log_time_source!r} is not one of {LOG_TIME_SOURCES}')


@dataclasses.dataclass(frozen=True)
class OutputPaths:
    """Where a recording goes. ``part`` is written while recording, renamed to ``final``."""

    final: str
    part: str
    folder: str = None
    metadata_yaml: str = None


def resolve_output(path, folder=False, overwrite=False):
    """Plan the files of a recording at ``path`` and check none of them exists.

    File mode: ``path`` itself (``.mcap`` appended when it has no such suffix). Folder mode
    (rosbag2 layout): the directory ``path`` holding ``<basename>_0.mcap`` and metadata.yaml.
    Raises OutputExistsError unless ``overwrite``; with ``overwrite`` the planned files (never
    anything else) are removed.
    """
    if not isinstance(path, str) or not path.strip():
        raise RecorderConfigError(f'output {path!r} must be a non-empty path')
    path = os.path.abspath(path)
    if folder:
        path = path.rstrip(os.sep)
        base = os.path.basename(path)
        name = (base[:-5] if base.endswith('.mcap') else base) + '_0.mcap'
        final = os.path.join(path, name)
        out = OutputPaths(final, final + PART_SUFFIX, path, os.path.join(path, 'metadata.yaml'))
        if os.path.exists(path) and not os.path.isdir(path):
            raise OutputExistsError(f'output folder {path} exists and is not a directory')
    else:
        if not path.endswith('.mcap'):
            path += '.mcap'
        if os.path.isdir(path):
            raise OutputExistsError(f'output {path} is a directory (use the folder option)')
        out = OutputPaths(path, path + PART_SUFFIX)
    planned = [p for p in (out.final, out.part, out.metadata_yaml) if p]
    existing = [p for p in planned if os.path.exists(p)]
    if existing and not overwrite:
        raise OutputExistsError(
            f'output exists: {", ".join(existing)}; choose another output or allow overwrite')
    for p in existing:
        os.remove(p)
    return out


class _Sink:
    """Unbuffered file sink for mcap.Writer: every write goes to the kernel at once, so a
    SIGKILL loses nothing that the writer has emitted (a closed chunk is one write burst)."""

    def __init__(self, path, fsync):
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
        self._pos = 0
        self._fsync = fsync

    def write(self, data):
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
        self._pos += len(data)
        return len(data)

    def tell(self):
        return self._pos

    def flush(self):
        if self._fsync:
            os.fsync(self._fd)

    def close(self):
        if self._fd is not None:
            os.fsync(self._fd)
            os.close(self._fd)
            self._fd = None


_TIME_TYPES = ('std_msgs/Header', 'std_msgs/msg/Header', 'builtin_interfaces/Time',
               'builtin_interfaces/msg/Time')


def _field_lines(definition):
    """(type, name) of the top-level fields of a complete definition, constants skipped."""
    top = definition.split('\n' + '=' * 80 + '\n', 1)[0]
    fields = []
    for line in top.splitlines():
        line = line.split('#', 1)[0].strip()
        if not line:
            continue
        parts = line.split()
        if len(parts) < 2 or '=' in parts[1] or (len(parts) > 2 and parts[2].startswith('=')):
            continue
        fields.append((parts[0], parts[1]))
    return fields


@dataclasses.dataclass(frozen=True)
class CdrLayout:
    """Where a message's stamp and lockstep step sit in its CDR bytes (XCDR1, either endian).

    stamp: the first field is a std_msgs/Header or builtin_interfaces/Time (its time is at
    byte 4). step: the Header is followed by ``uint64 step`` (the landair lockstep messages).
    """

    stamp: bool = False
    step: bool = False

    @classmethod
    def from_definition(cls, definition):
        fields = _field_lines(definition)
        stamp = bool(fields) and fields[0][0] in _TIME_TYPES
        header = stamp and 'Header' in fields[0][0]
        step = header and len(fields) > 1 and fields[1] == ('uint64', 'step')
        return cls(stamp=stamp, step=step)

    @staticmethod
    def _endian(data, size):
        """'<' or '>' of XCDR1 data of at least ``size`` bytes (size >= 4), else None."""
        if len(data) < size or data[0] != 0 or data[1] not in (0, 1):
            return None
        return '<' if data[1] == 1 else '>'

    def stamp_ns(self, data):
        """Stamp in ns, or None (no stamp field, a zero or negative stamp, unknown encoding)."""
        endian = self._endian(data, 12) if self.stamp else None
        if endian is None:
            return None
        sec, nanosec = struct.unpack_from(endian + 'iI', data, 4)
        ns = sec * 1_000_000_000 + nanosec
        return ns if ns > 0 else None

    def step_of(self, data):
        """The ``step`` field after the Header, or None."""
        endian = self._endian(data, 16) if self.step else None
        if endian is None:
            return None
        (strlen,) = struct.unpack_from(endian + 'I', data, 12)
        pos = 16 + strlen
        pos = 4 + -(-(pos - 4) // 8) * 8   # uint64 aligns to 8 from the end of the encapsulation
        if pos + 8 > len(data):
            return None
        return struct.unpack_from(endian + 'Q', data, pos)[0]


def clock_ns(data):
    """Time in ns carried by a serialized rosgraph_msgs/Clock (None if unreadable)."""
    return CdrLayout(stamp=True).stamp_ns(data)


def clock_cdr(ns):
    """Serialized rosgraph_msgs/Clock (little-endian XCDR1) for a time of ``ns`` >= 0 ns."""
    if ns < 0:
        raise ValueError(f'clock time {ns} ns must be >= 0')
    sec, nanosec = divmod(int(ns), 1_000_000_000)
    return struct.pack('<4siI', b'\x00\x01\x00\x00', sec, nanosec)


class LogClock:
    """Simulation-time log and publish times of received messages.

    source 'clock' (default): log_time is the latest /clock seen (receive time on the
    simulation clock); before the first /clock, the message's stamp; else 0.
    source 'stamp': log_time is the message's stamp; without one, the latest /clock (or 0).
    publish_time is the message's stamp where it has one, else the log time.
    """

    def __init__(self, source='clock'):
        if source not in LOG_TIME_SOURCES:
            raise RecorderConfigError(f'log_time_source {source!r} is not one of '
                                      f'{LOG_TIME_SOURCES}')
        self._by_stamp = source == 'stamp'
        self.latest_clock = None

    def observe_clock(self, ns):
        if ns is not None:
            self.latest_clock = ns

    def times(self, stamp):
        """(log_time, publish_time) in ns for a message with ``stamp`` (ns or None)."""
        clock = self.latest_clock
        if self._by_stamp:
            log = stamp if stamp is not None else (clock or 0)
        else:
            log = clock if clock is not None else (stamp or 0)
        return log, (stamp if stamp is not None else log)


@dataclasses.dataclass
class TopicStats:
    """Counters of one recorded topic. Step bookkeeping only for messages with a ``step``."""

    topic: str
    type: str
    received: int = 0
    written: int = 0
    bytes: int = 0
    lost: int = 0
    first_log_time: int = None
    last_log_time: int = None
    first_step: int = None
    last_step: int = None
    step_gaps: int = 0          # steps missing between consecutive messages (sum of jumps - 1)
    step_repeats: int = 0       # messages whose step equals the previous one
    step_backwards: int = 0     # messages whose step is below the previous one

    def count_step(self, step):
        if step is None:
            return
        if self.last_step is None:
            self.first_step = step
        elif step == self.last_step:
            self.step_repeats += 1
        elif step < self.last_step:
            self.step_backwards += 1
        else:
            self.step_gaps += step - self.last_step - 1
        self.last_step = step

    def to_dict(self):
        d = dataclasses.asdict(self)
        d.pop('topic')
        return d


def qos_dict(profile):
    """rosbag2 (metadata version 9) dictionary of a QoS profile.

    profile: any object with rclpy QoSProfile's attributes (history, depth, reliability,
    durability, deadline, lifespan, liveliness, liveliness_lease_duration,
    avoid_ros_namespace_conventions); enum values by their lower-case names, durations as
    {sec, nsec}.
    """
    def policy(value):
        name = getattr(value, 'name', None)
        return name.lower() if name else str(value).lower()

    def duration(value):
        ns = getattr(value, 'nanoseconds', value)
        ns = INFINITE_NS if ns is None else int(ns)
        return {'sec': ns // 1_000_000_000, 'nsec': ns % 1_000_000_000}

    return {
        'history': policy(profile.history),
        'depth': int(profile.depth),
        'reliability': policy(profile.reliability),
        'durability': policy(profile.durability),
        'deadline': duration(profile.deadline),
        'lifespan': duration(profile.lifespan),
        'liveliness': policy(profile.liveliness),
        'liveliness_lease_duration': duration(profile.liveliness_lease_duration),
        'avoid_ros_namespace_conventions': bool(profile.avoid_ros_namespace_conventions),
    }


def qos_yaml(profiles):
    """YAML text of a list of qos_dict()s, as rosbag2 stores ``offered_qos_profiles``."""
    if not profiles:
        return ''
    return yaml.safe_dump(list(profiles), sort_keys=False, default_flow_style=False).strip()


def rosbag2_metadata(relative_file, topics, start_ns, end_ns, custom_data=None):
    """Text of a rosbag2 ``metadata.yaml`` (version 9, storage ``mcap``).

    topics: iterable of dicts with name, type, offered_qos_profiles (YAML text),
    type_description_hash, message_count. start_ns, end_ns: first and last log time.
    """
    topics = list(topics)
    count = sum(t['message_count'] for t in topics)
    start = start_ns if count else 0
    duration = max(0, end_ns - start_ns) if count else 0
    info = {
        'version': ROSBAG2_METADATA_VERSION,
        'storage_identifier': 'mcap',
        'duration': {'nanoseconds': duration},
        'starting_time': {'nanoseconds_since_epoch': start},
        'message_count': count,
        'topics_with_message_count': [
            {'topic_metadata': {
                'name': t['name'], 'type': t['type'], 'serialization_format': MESSAGE_ENCODING,
                'offered_qos_profiles': t.get('offered_qos_profiles', ''),
                'type_description_hash': t.get('type_description_hash', '')},
             'message_count': t['message_count']} for t in topics],
        'compression_format': '',
        'compression_mode': '',
        'relative_file_paths': [relative_file],
        'files': [{'path': relative_file,
                   'starting_time': {'nanoseconds_since_epoch': start},
                   'duration': {'nanoseconds': duration},
                   'message_count': count}],
        'custom_data': dict(custom_data or {}),
        'ros_distro': 'jazzy',
    }
    return yaml.safe_dump({'rosbag2_bagfile_information': info}, sort_keys=False,
                          default_flow_style=False)


def is_hidden_topic(topic):
    """True for a hidden topic: one of its path elements starts with ``_`` (rosbag2's and
    rclcpp's rule), e.g. the action internals ``/landair/mission/_action/feedback``."""
    return any(part.startswith('_') for part in topic.split('/'))


def is_stack_topic(topic, include_hidden=False):
    """Default selection: the stack's topics, anything under /landair, /clock, /diagnostics,
    /tf, /tf_static and /robot_description; hidden topics (is_hidden_topic) only with
    ``include_hidden`` (rosbag2's ``--include-hidden-topics``)."""
    if is_hidden_topic(topic) and not include_hidden:
        return False
    return (topic in stack_topics.ALL or topic.startswith('/landair/')
            or topic in (stack_topics.CLOCK, stack_topics.DIAGNOSTICS))


def adapt_qos(offered):
    """Subscription policies that match every offering publisher (rosbag2's rule).

    offered: list of qos_dict()s. Reliable only if every publisher is reliable (a reliable
    subscription does not match a best-effort publisher); transient local only if every
    publisher is (then the latched sample is received too). Returns (reliability, durability).
    """
    if not offered:
        return 'reliable', 'volatile'
    reliable = all(q['reliability'] == 'reliable' for q in offered)
    latched = all(q['durability'] == 'transient_local' for q in offered)
    return ('reliable' if reliable else 'best_effort',
            'transient_local' if latched else 'volatile')


def write_text_atomic(path, text):
    """Write ``text`` to ``path`` through a temporary file and an atomic rename."""
    tmp = f'{path}.tmp{os.getpid()}'
    with open(tmp, 'w', encoding='utf-8') as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


@dataclasses.dataclass(frozen=True)
class Channel:
    """One recorded topic: MCAP channel id, type, how to find its stamp and step."""

    id: int
    topic: str
    type: str
    layout: CdrLayout
    offered_qos: str = ''
    type_hash: str = ''


class _MessageAppender:
    """mcap.writer.Writer.add_message for a writer whose chunks are closed by its caller (the
    recorder's chunk_size of 2^62, never reached), in one struct call: the same Message record
    bytes, chunk message index and statistics as mcap 1.6's add_message, which builds a
    Message dataclass and writes it field by field (~30 % of writing a pure run's bag).
    It reaches into the writer's private chunk builder and statistics, so ``of`` checks that
    they are there and have the expected form, and returns None otherwise (another mcap
    version: the caller uses add_message). test_record_core checks the files equal byte for
    byte against add_message."""

    __slots__ = ('_chunk', '_stats')

    @classmethod
    def of(cls, writer):
        chunk = getattr(writer, '_Writer__chunk_builder', None)
        stats = getattr(writer, '_Writer__statistics', None)
        buffer = getattr(getattr(chunk, 'record_writer', None), '_buffer', None)
        needed = ('message_indices', 'num_messages', 'message_start_time', 'message_end_time')
        if (chunk is None or stats is None or buffer is None or
                not all(hasattr(chunk, a) for a in needed) or
                not all(hasattr(stats, a) for a in (
                    'message_count', 'message_start_time', 'message_end_time',
                    'channel_message_counts'))):
            return None
        appender = cls()
        appender._chunk, appender._stats = chunk, stats
        return appender

    def __call__(self, channel_id, log_time, data, publish_time, sequence):
        stats, chunk = self._stats, self._chunk
        if stats.message_count == 0 or log_time < stats.message_start_time:
            stats.message_start_time = log_time
        if log_time > stats.message_end_time:
            stats.message_end_time = log_time
        stats.channel_message_counts[channel_id] += 1
        stats.message_count += 1
        if chunk.num_messages == 0 or log_time < chunk.message_start_time:
            chunk.message_start_time = log_time
        if log_time > chunk.message_end_time:
            chunk.message_end_time = log_time
        buffer = chunk.record_writer._buffer      # ChunkBuilder.reset / end replace it
        index = chunk.message_indices.get(channel_id)
        if not index:
            index = chunk.message_indices[channel_id] = MessageIndex(channel_id=channel_id,
                                                                     records=[])
        index.records.append((log_time, buffer.tell()))
        chunk.num_messages += 1
        buffer.write(_MESSAGE_HEAD.pack(Opcode.MESSAGE, _MESSAGE_FIELDS + len(data), channel_id,
                                        sequence, log_time, publish_time))
        buffer.write(data)


class McapRecorder:
    """Writes one MCAP recording (single-threaded; QueuedRecorder adds the writer thread).

    paths: OutputPaths from resolve_output(); config: RecorderConfig. ``now`` arguments are wall
    seconds of a monotonic clock (chunk age), log and publish times are ns of simulation time.
    """

    def __init__(self, paths, config, library='landair_sim record', now=0.0):
        self.paths = paths
        self.config = config
        if paths.folder:
            os.makedirs(paths.folder, exist_ok=True)
        self._sink = _Sink(paths.part, config.fsync)
        # Chunks are closed here (size or age), never by the mcap writer itself.
        self._writer = Writer(self._sink, chunk_size=1 << 62,
                              compression=COMPRESSIONS[config.compression])
        self._writer.start(profile=PROFILE, library=library)
        self._add_message = _MessageAppender.of(self._writer) or self._writer.add_message
        self._schemas = {}
        self.channels = {}
        self.stats = {}
        self._topics = {}
        self._unflushed = 0
        self._chunk_bytes = 0
        self._chunk_opened = now
        self.flushed_messages = 0
        self.chunks_flushed = 0
        self.closed = False

    def add_channel(self, topic, type_name, definition, offered_qos='', type_hash=''):
        """Register a topic; returns its Channel. definition: complete ros2msg text ('' if
        unknown: the schema is then written without definition and readers cannot decode)."""
        if topic in self._topics:
            raise RecorderError(f'topic {topic} is already recorded')
        type_name = '/'.join(split_type_name(type_name))
        key = (type_name, definition)
        if key not in self._schemas:
            encoding = SCHEMA_ENCODING if definition else ''
            self._schemas[key] = self._writer.register_schema(
                name=type_name, encoding=encoding, data=definition.encode())
        metadata = {'offered_qos_profiles': offered_qos}
        if type_hash:
            metadata['topic_type_hash'] = type_hash
        cid = self._writer.register_channel(topic=topic, message_encoding=MESSAGE_ENCODING,
                                            schema_id=self._schemas[key], metadata=metadata)
        channel = Channel(cid, topic, type_name, CdrLayout.from_definition(definition),
                          offered_qos, type_hash)
        self.channels[cid] = channel
        self._topics[topic] = channel
        self.stats[cid] = TopicStats(topic, type_name)
        return channel

    def write(self, channel_id, data, log_time, publish_time, now=None):
        """Append one message. ``now`` (monotonic s) lets a time-based chunk close happen."""
        stats = self.stats[channel_id]
        stats.written += 1
        stats.bytes += len(data)
        if stats.first_log_time is None:
            stats.first_log_time = log_time
        stats.last_log_time = log_time
        self._add_message(channel_id=channel_id, log_time=log_time, data=data,
                          publish_time=publish_time, sequence=stats.written)
        self._unflushed += 1
        self._chunk_bytes += len(data) + MESSAGE_RECORD_OVERHEAD
        if self._chunk_bytes >= self.config.chunk_size:
            self.flush(now)
        elif now is not None:
            self.maybe_flush(now)

    def maybe_flush(self, now):
        """Close the open chunk if it holds messages and is max_chunk_interval old."""
        if self._unflushed == 0:
            self._chunk_opened = now
        elif now - self._chunk_opened >= self.config.max_chunk_interval:
            self.flush(now)

    def flush(self, now=None):
        """Close the open chunk and push it to the file."""
        if self._unflushed:
            self._writer.flush()
            self.flushed_messages += self._unflushed
            self._unflushed = 0
            self._chunk_bytes = 0
            self.chunks_flushed += 1
        if now is not None:
            self._chunk_opened = now

    def count_received(self, channel_id, step):
        """Bookkeeping at receive time (callback side): count, step sequence."""
        stats = self.stats[channel_id]
        stats.received += 1
        stats.count_step(step)

    def topic_stats(self):
        return {s.topic: s.to_dict() for s in self.stats.values()}

    def close(self, document):
        """Finish: stats metadata, summary and index, fsync, rename .part -> final, folder
        metadata.yaml. document: the stats document (dict) stored as metadata and returned."""
        if self.closed:
            return document
        self._writer.add_metadata(STATS_METADATA, {'json': json.dumps(document, sort_keys=True)})
        self._writer.finish()
        self._sink.close()
        os.replace(self.paths.part, self.paths.final)
        self.closed = True
        if self.paths.metadata_yaml:
            write_text_atomic(self.paths.metadata_yaml, self.rosbag2_metadata())
        return document

    def rosbag2_metadata(self):
        starts = [s.first_log_time for s in self.stats.values() if s.written]
        ends = [s.last_log_time for s in self.stats.values() if s.written]
        topics = [{'name': c.topic, 'type': c.type, 'offered_qos_profiles': c.offered_qos,
                   'type_description_hash': c.type_hash,
                   'message_count': self.stats[c.id].written} for c in self.channels.values()]
        return rosbag2_metadata(os.path.basename(self.paths.final), topics,
                                min(starts, default=0), max(ends, default=0))


class QueuedRecorder:
    """A McapRecorder fed through a queue by a writer thread, so that receiving (the ROS
    callbacks) never waits for compression or disk. Thread-safe ``submit``.

    warn_depth: queue length above which ``lagging`` reports the recorder is falling behind.
    clock: monotonic seconds (chunk age, lag); time.monotonic by default.
    """

    def __init__(self, recorder, warn_depth=2000, clock=time.monotonic):
        if not isinstance(warn_depth, int) or warn_depth < 1:
            raise RecorderConfigError(f'warn_depth {warn_depth!r} must be an integer >= 1')
        self.recorder = recorder
        self.warn_depth = warn_depth
        self._clock = clock
        self._queue = queue.SimpleQueue()
        self._lock = threading.Lock()
        self.max_depth = 0
        self.max_lag = 0.0
        self.last_lag = 0.0
        self.error = None
        self._thread = threading.Thread(target=self._run, name='mcap-writer', daemon=True)
        self._thread.start()

    def add_channel(self, *args, **kwargs):
        with self._lock:
            return self.recorder.add_channel(*args, **kwargs)

    def submit(self, channel_id, data, log_time, publish_time, step=None):
        """Queue one received message (callback side); counts it as received."""
        self.recorder.count_received(channel_id, step)
        self._queue.put((channel_id, data, log_time, publish_time, self._clock()))
        depth = self._queue.qsize()
        if depth > self.max_depth:
            self.max_depth = depth

    @property
    def depth(self):
        return self._queue.qsize()

    def lagging(self):
        return self._queue.qsize() > self.warn_depth

    def _run(self):
        rec = self.recorder
        interval = min(0.05, rec.config.max_chunk_interval / 4)
        try:
            while True:
                try:
                    item = self._queue.get(timeout=interval)
                except queue.Empty:
                    # Only close's sentinel ends the thread: a wait that timed out just before
                    # the last messages and the sentinel were queued must still write them.
                    with self._lock:
                        rec.maybe_flush(self._clock())
                    continue
                if item is None:
                    break
                cid, data, log_time, publish_time, queued = item
                now = self._clock()
                with self._lock:
                    rec.write(cid, data, log_time, publish_time, now)
                self.last_lag = now - queued
                if self.last_lag > self.max_lag:
                    self.max_lag = self.last_lag
        except Exception as exc:  # noqa: BLE001 - reported to the node, which stops recording
            self.error = exc

    def snapshot(self):
        """Live counters (thread-safe copy) for periodic stats."""
        with self._lock:
            return {
                'topics': self.recorder.topic_stats(),
                'flushed_messages': self.recorder.flushed_messages,
                'chunks_flushed': self.recorder.chunks_flushed,
                'queue': {'depth': self.depth, 'max_depth': self.max_depth,
                          'last_lag_s': self.last_lag, 'max_lag_s': self.max_lag},
            }

    def close(self, document_fn, timeout=60.0):
        """Drain the queue, stop the thread, finish the file. document_fn(snapshot) -> dict
        builds the final stats document. Raises RecorderError if the writer failed."""
        self._queue.put(None)       # after every message submitted so far
        self._thread.join(timeout)
        if self._thread.is_alive():
            raise RecorderError(f'writer thread did not drain its queue within {timeout:g} s')
        if self.error is not None:
            raise RecorderError(f'writer failed: {self.error}') from self.error
        try:
            self.recorder.flush()        # so that the document counts every message as flushed
            return self.recorder.close(document_fn(self.snapshot()))
        except OSError as exc:
            raise RecorderError(f'cannot finish {self.recorder.paths.part}: {exc}') from exc
