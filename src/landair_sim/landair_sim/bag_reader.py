"""Reading landair MCAP recordings for replay and analysis (pure: no rclpy).

``BagReader`` checks a file before anything is played: magic at both ends, a footer, a summary
with channel and chunk indexes. A file that fails (a recorder killed before it finished, a
truncated copy, a damaged chunk) raises ``BagError`` whose message says what is wrong and to run
``recover`` on it. Messages come in log-time order (ties in file order), as raw CDR bytes.
"""
import dataclasses
import json
import os
import struct

import yaml
import zstandard
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.stream_reader import CRCValidationError

from landair_sim.recorder import PART_SUFFIX, STATS_METADATA

MAGIC = b'\x89MCAP0\r\n'
FOOTER_SIZE = 1 + 8 + 8 + 8 + 4
_V8_POLICIES = {
    'history': {0: 'system_default', 1: 'keep_last', 2: 'keep_all', 3: 'unknown'},
    'reliability': {0: 'system_default', 1: 'reliable', 2: 'best_effort', 3: 'unknown',
                    4: 'best_available'},
    'durability': {0: 'system_default', 1: 'transient_local', 2: 'volatile', 3: 'unknown',
                   4: 'best_available'},
    'liveliness': {0: 'system_default', 1: 'automatic', 3: 'manual_by_topic', 4: 'unknown',
                   5: 'best_available'},
}
# Errors the mcap and compression libraries raise on damaged input.
_READ_ERRORS = (McapError, CRCValidationError, struct.error, EOFError, ValueError, KeyError,
                IndexError, OSError, MemoryError, RuntimeError, zstandard.ZstdError)


class BagError(Exception):
    """A recording cannot be read; the message names the file, the problem and the remedy."""


class TopicSelectionError(BagError, ValueError):
    """Topics asked for are not in the recording; the message lists the available ones."""


def recover_hint(path):
    return f'if its recorder was killed or the copy is truncated, rebuild it with: recover {path}'


def parse_offered_qos(text):
    """QoS profiles stored as ``offered_qos_profiles`` (rosbag2 metadata v8 ints or v9 names).

    Returns a list of dicts with lower-case policy names (history, reliability, durability,
    liveliness), depth, and durations in ns (deadline, lifespan, liveliness_lease_duration).
    """
    if not text:
        return []
    try:
        items = yaml.safe_load(text) if isinstance(text, str) else text
    except yaml.YAMLError as exc:
        raise BagError(f'offered_qos_profiles is not YAML: {exc}') from None
    if not isinstance(items, list):
        raise BagError(f'offered_qos_profiles must be a YAML list, got {type(items).__name__}')
    try:
        return [_offered_qos(item) for item in items]
    except (TypeError, ValueError, AttributeError) as exc:   # damaged metadata: named, not raw
        raise BagError(f'offered_qos_profiles entry is damaged ({exc})') from None


def _offered_qos(item):
    if not isinstance(item, dict):
        raise BagError('offered_qos_profiles entries must be mappings')
    prof = {}
    for key, names in _V8_POLICIES.items():
        value = item.get(key, 'system_default')
        prof[key] = names.get(value, 'unknown') if isinstance(value, int) else str(
            value).lower()
    prof['depth'] = int(item.get('depth', 0))
    for key in ('deadline', 'lifespan', 'liveliness_lease_duration'):
        d = item.get(key) or {'sec': 0, 'nsec': 0}
        prof[key] = int(d.get('sec', 0)) * 1_000_000_000 + int(d.get('nsec', 0))
    prof['avoid_ros_namespace_conventions'] = bool(
        item.get('avoid_ros_namespace_conventions', False))
    return prof


@dataclasses.dataclass(frozen=True)
class ChannelInfo:
    """One recorded topic. offered_qos: list of dicts (parse_offered_qos)."""

    id: int
    topic: str
    type: str
    schema_encoding: str
    definition: str
    message_encoding: str
    offered_qos: tuple
    type_hash: str
    message_count: int

    @property
    def latched(self):
        """True when every recorded publisher offered transient-local durability."""
        return bool(self.offered_qos) and all(
            q['durability'] == 'transient_local' for q in self.offered_qos)


def find_mcap(path):
    """The MCAP file of ``path``: the file itself, or the one a rosbag2 folder lists."""
    if not os.path.isdir(path):
        return path
    meta = os.path.join(path, 'metadata.yaml')
    if os.path.exists(meta):
        try:
            with open(meta, encoding='utf-8') as f:
                info = yaml.safe_load(f)['rosbag2_bagfile_information']
            files = info['relative_file_paths']
        except (OSError, yaml.YAMLError, KeyError, TypeError) as exc:
            raise BagError(f'{meta}: not a rosbag2 metadata file ({exc})') from None
        if len(files) != 1:
            raise BagError(f'{path}: {len(files)} files in metadata.yaml; only single-file '
                           'recordings are supported')
        return os.path.join(path, os.path.basename(files[0]))
    mcaps = sorted(f for f in os.listdir(path) if f.endswith('.mcap'))
    parts = sorted(f for f in os.listdir(path) if f.endswith('.mcap' + PART_SUFFIX))
    if len(mcaps) == 1:
        return os.path.join(path, mcaps[0])
    if not mcaps and parts:
        raise BagError(f'{path} holds only the unfinished {parts[0]}; '
                       + recover_hint(os.path.join(path, parts[0])))
    raise BagError(f'{path}: expected one .mcap file in the folder, found {len(mcaps)}')


def check_complete(path):
    """Raise BagError unless ``path`` starts and ends with MCAP magic around a footer."""
    try:
        size = os.path.getsize(path)
    except OSError as exc:
        raise BagError(f'{path}: cannot read ({exc.strerror})') from None
    if path.endswith(PART_SUFFIX):
        raise BagError(f'{path} is an unfinished recording (.part); ' + recover_hint(path))
    with open(path, 'rb') as f:
        head = f.read(len(MAGIC))
        if head != MAGIC:
            raise BagError(f'{path}: not an MCAP file (bad magic at the start)')
        if size < 2 * len(MAGIC) + FOOTER_SIZE:
            raise BagError(f'{path}: too short for an MCAP file ({size} bytes); '
                           + recover_hint(path))
        f.seek(size - len(MAGIC) - FOOTER_SIZE)
        tail = f.read()
    if tail[-len(MAGIC):] != MAGIC or tail[0] != 0x02:
        raise BagError(f'{path}: incomplete MCAP file (no footer at the end); '
                       + recover_hint(path))
    summary_start = struct.unpack_from('<Q', tail, 9)[0]
    if summary_start == 0 or summary_start >= size:
        raise BagError(f'{path}: MCAP file without summary/index; ' + recover_hint(path))


class BagReader:
    """A validated landair recording (file or rosbag2 folder). Use as a context manager."""

    def __init__(self, path):
        self.path = find_mcap(os.fspath(path))
        check_complete(self.path)
        self._file = open(self.path, 'rb')
        try:
            self._reader = make_reader(self._file)
            header = self._reader.get_header()
            summary = self._reader.get_summary()
            if summary is None:
                raise BagError(f'{self.path}: MCAP file without summary; '
                               + recover_hint(self.path))
            self.profile = header.profile
            self.metadata = {m.name: dict(m.metadata) for m in self._reader.iter_metadata()}
        except BagError:
            self.close()
            raise
        except _READ_ERRORS as exc:
            self.close()
            raise BagError(f'{self.path}: damaged MCAP file ({exc}); '
                           + recover_hint(self.path)) from None
        stats = summary.statistics
        counts = dict(stats.channel_message_counts) if stats else {}
        self.message_count = stats.message_count if stats else sum(counts.values())
        self.start_time = stats.message_start_time if stats else 0
        self.end_time = stats.message_end_time if stats else 0
        self.channels = {}
        for cid, ch in sorted(summary.channels.items()):
            schema = summary.schemas.get(ch.schema_id)
            try:
                qos = tuple(parse_offered_qos(ch.metadata.get('offered_qos_profiles', '')))
            except BagError as exc:
                raise BagError(f'{self.path}: channel {ch.topic}: {exc}; '
                               + recover_hint(self.path)) from None
            self.channels[cid] = ChannelInfo(
                id=cid, topic=ch.topic, type=schema.name if schema else '',
                schema_encoding=schema.encoding if schema else '',
                definition=schema.data.decode(errors='replace') if schema else '',
                message_encoding=ch.message_encoding, offered_qos=qos,
                type_hash=ch.metadata.get('topic_type_hash', ''),
                message_count=counts.get(cid, 0))

    @property
    def topics(self):
        """{topic: ChannelInfo}."""
        return {c.topic: c for c in self.channels.values()}

    def stats(self):
        """The recorder's stats document (dict) stored in the file, or None."""
        record = self.metadata.get(STATS_METADATA)
        if not record or 'json' not in record:
            return None
        return json.loads(record['json'])

    def select(self, topics=None):
        """ChannelInfos of ``topics`` (all when None); raises TopicSelectionError for unknown."""
        known = self.topics
        if topics is None:
            return list(self.channels.values())
        missing = [t for t in topics if t not in known]
        if missing:
            raise TopicSelectionError(
                f'topic(s) not in {self.path}: {", ".join(missing)}; '
                f'available: {", ".join(sorted(known))}')
        return [known[t] for t in topics]

    def messages(self, topics=None, start_time=None):
        """Yield ``(ChannelInfo, log_time, publish_time, data)`` in log-time order.

        topics: iterable of topic names (None: all); start_time: ns, first log time to yield.
        Raises BagError if a chunk turns out damaged while reading.
        """
        selected = self.select(None if topics is None else list(topics))
        names = [c.topic for c in selected]
        by_id = self.channels
        try:
            for _, channel, message in self._reader.iter_messages(
                    topics=names, start_time=start_time, log_time_order=True):
                yield by_id[channel.id], message.log_time, message.publish_time, message.data
        except _READ_ERRORS as exc:
            raise BagError(f'{self.path}: damaged data while reading ({exc}); '
                           + recover_hint(self.path)) from None

    def last_before(self, channels, time_ns):
        """{channel id: (log_time, publish_time, data)} of the last message of each of
        ``channels`` (ChannelInfos) logged before ``time_ns``: the state a latched topic had."""
        if not channels:
            return {}
        out = {}
        for ch, log, pub, data in self.messages([c.topic for c in channels]):
            if log >= time_ns:
                break
            out[ch.id] = (log, pub, data)
        return out

    def close(self):
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


class ReplaySchedule:
    """When to publish a recorded message: relative log-time offsets divided by the rate.

    rate: > 0, 1 = recorded speed; first_log_time: ns of the first message played;
    wall_start: wall (monotonic) seconds at which it is played.
    """

    def __init__(self, rate, first_log_time, wall_start):
        if not isinstance(rate, (int, float)) or not (0.0 < rate <= 1000.0):
            raise ValueError(f'rate {rate!r} must be in (0, 1000]')
        self.rate = float(rate)
        self.first_log_time = int(first_log_time)
        self.wall_start = float(wall_start)

    def wall_time(self, log_time):
        """Wall (monotonic) seconds at which the message logged at ``log_time`` ns is due."""
        return self.wall_start + (log_time - self.first_log_time) * 1e-9 / self.rate


def read_stats(path):
    """Stats document of a finished recording (file or folder), or None."""
    with BagReader(path) as bag:
        return bag.stats()
