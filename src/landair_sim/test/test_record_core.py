"""The recorder's pure core (landair_sim.recorder), without ROS traffic.

- CdrLayout finds a message's stamp and lockstep step in its CDR bytes: checked against rclpy's
  own serialization for arbitrary values (hypothesis), including frame ids of every length
  (the step's 8-byte alignment after the string).
- LogClock: log and publish time rules; TopicStats: gaps, repeats and regressions of steps.
- McapRecorder: chunks close by size (count of chunks = the byte budget's ceiling) and by age;
  a finished file has summary, statistics, schema encoding ros2msg, message encoding cdr and
  the stats metadata; every message reads back unchanged with the original times and
  sequence numbers; the .part file is renamed only at the end.
- Outputs are never overwritten unless asked; bad settings raise typed errors naming them.
- QoS metadata round-trips through rosbag2's YAML spelling; metadata.yaml is read by rosbags.
"""
import json
import os
import pathlib
import queue
import threading
import types

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from landair_msgs.msg import ActuatorCommand, Mode, PlantState
from mcap.reader import make_reader
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from visualization_msgs.msg import MarkerArray

from landair_sim.bag_reader import BagReader, parse_offered_qos
from landair_sim.msgdefs import DefinitionSource
from landair_sim.recorder import (MESSAGE_RECORD_OVERHEAD, PART_SUFFIX, STATS_METADATA,
                                  CdrLayout, LogClock, McapRecorder, OutputExistsError,
                                  QueuedRecorder, RecorderConfig, RecorderConfigError,
                                  TopicStats, _MessageAppender, adapt_qos, clock_cdr, clock_ns,
                                  is_hidden_topic, is_stack_topic, qos_dict, qos_yaml,
                                  resolve_output)

DEFS = DefinitionSource()
LATCHED_MODE = serialize_message(Mode(name='STATIC'))   # serialized once: see _record


def layout_of(type_name):
    return CdrLayout.from_definition(DEFS.full_text(type_name))


def test_layouts_of_the_stack_types():
    assert layout_of('landair_msgs/msg/PlantState') == CdrLayout(stamp=True, step=True)
    assert layout_of('landair_msgs/msg/Mode') == CdrLayout(stamp=True, step=True)
    assert layout_of('landair_msgs/msg/ServoFeedback') == CdrLayout(stamp=True, step=False)
    assert layout_of('rosgraph_msgs/msg/Clock') == CdrLayout(stamp=True, step=False)
    assert layout_of('nav_msgs/msg/Odometry') == CdrLayout(stamp=True, step=False)
    assert layout_of('visualization_msgs/msg/MarkerArray') == CdrLayout()


@settings(max_examples=200, deadline=None)
@given(sec=st.integers(0, 2**31 - 1), nanosec=st.integers(0, 999_999_999),
       step=st.integers(0, 2**64 - 1), frame=st.text(max_size=40))
def test_stamp_and_step_from_cdr_bytes(sec, nanosec, step, frame):
    msg = ActuatorCommand(step=step)
    msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
    msg.header.frame_id = frame
    data = serialize_message(msg)
    layout = layout_of('landair_msgs/msg/ActuatorCommand')
    ns = sec * 10**9 + nanosec
    assert layout.stamp_ns(data) == (ns if ns > 0 else None)
    assert layout.step_of(data) == step


@given(sec=st.integers(0, 2**31 - 1), nanosec=st.integers(0, 999_999_999))
def test_clock_cdr_equals_rclpy_serialization(sec, nanosec):
    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = sec, nanosec
    data = serialize_message(msg)
    assert clock_cdr(sec * 10**9 + nanosec) == data
    assert clock_ns(data) == (sec * 10**9 + nanosec or None)


def test_no_stamp_or_short_data_gives_none():
    layout = layout_of('visualization_msgs/msg/MarkerArray')
    assert layout.stamp_ns(serialize_message(MarkerArray())) is None
    full = layout_of('landair_msgs/msg/Mode')
    assert full.stamp_ns(b'\x00\x01') is None and full.step_of(b'\x00\x01\x00\x00') is None
    assert full.stamp_ns(b'\x07\x07' + bytes(20)) is None   # unknown encapsulation


def test_log_clock_rules():
    by_clock = LogClock('clock')
    assert by_clock.times(None) == (0, 0)
    assert by_clock.times(5) == (5, 5)                   # no /clock yet: the stamp
    by_clock.observe_clock(100)
    assert by_clock.times(7) == (100, 7)                 # receive time on the sim clock
    assert by_clock.times(None) == (100, 100)
    by_stamp = LogClock('stamp')
    by_stamp.observe_clock(100)
    assert by_stamp.times(7) == (7, 7)
    assert by_stamp.times(None) == (100, 100)
    with pytest.raises(RecorderConfigError, match='log_time_source'):
        LogClock('wall')


def test_step_bookkeeping():
    s = TopicStats('/t', 'x/msg/Y')
    for step in (3, 4, 4, 7, 6, 8):
        s.count_step(step)
    s.count_step(None)
    assert (s.first_step, s.last_step) == (3, 8)
    assert s.step_repeats == 1 and s.step_backwards == 1
    assert s.step_gaps == 3          # 5, 6 missing between 4 and 7; 7 again between 6 and 8


@pytest.mark.parametrize('field,value', [
    ('compression', 'gzip'), ('chunk_size', 10), ('chunk_size', 2.5), ('chunk_size', True),
    ('max_chunk_interval', 0.0), ('max_chunk_interval', 1e9), ('log_time_source', 'x')])
def test_bad_config_names_the_field(field, value):
    with pytest.raises(RecorderConfigError, match=field):
        RecorderConfig(**{field: value})


def test_outputs_are_not_overwritten(tmp_path):
    paths = resolve_output(str(tmp_path / 'run'))
    assert paths.final == str(tmp_path / 'run.mcap') and paths.part == paths.final + PART_SUFFIX
    open(paths.part, 'w').close()
    with pytest.raises(OutputExistsError, match='run.mcap.part'):
        resolve_output(str(tmp_path / 'run.mcap'))
    again = resolve_output(str(tmp_path / 'run.mcap'), overwrite=True)
    assert not os.path.exists(again.part)
    folder = resolve_output(str(tmp_path / 'bag'), folder=True)
    assert folder.final == str(tmp_path / 'bag' / 'bag_0.mcap')
    assert folder.metadata_yaml == str(tmp_path / 'bag' / 'metadata.yaml')
    with pytest.raises(RecorderConfigError, match='output'):
        resolve_output('')


def _record(path, n, config=None, folder=False, mcap_add_message=False, payloads=None):
    """n PlantStates (step k, stamp k ms) and one latched Mode through McapRecorder
    (mcap_add_message: through the mcap writer's own add_message instead of the recorder's
    one-struct appender; payloads: the n PlantStates' bytes to write, else serialized here:
    rclpy leaves the alignment padding uninitialised, so two serializations can differ)."""
    rec = McapRecorder(resolve_output(str(path), folder=folder), config or RecorderConfig())
    if mcap_add_message:
        rec._add_message = rec._writer.add_message
    qos = qos_yaml([dict(QOS, durability='transient_local')])
    state = rec.add_channel('/landair/plant_state', 'landair_msgs/msg/PlantState',
                            DEFS.full_text('landair_msgs/msg/PlantState'), qos_yaml([QOS]),
                            DEFS.type_hash('landair_msgs/msg/PlantState'))
    mode = rec.add_channel('/landair/mode', 'landair_msgs/msg/Mode',
                           DEFS.full_text('landair_msgs/msg/Mode'), qos,
                           DEFS.type_hash('landair_msgs/msg/Mode'))
    sent = []
    for k in range(n):
        msg = PlantState(step=k)
        msg.header.stamp.nanosec = (k + 1) * 1_000_000
        data = serialize_message(msg) if payloads is None else payloads[k]
        rec.count_received(state.id, state.layout.step_of(data))
        rec.write(state.id, data, (k + 1) * 1_000_000, (k + 1) * 1_000_000 + 7)
        sent.append(data)
    rec.write(mode.id, LATCHED_MODE, 1, 1)
    return rec, sent


QOS = {'history': 'keep_last', 'depth': 50, 'reliability': 'reliable', 'durability': 'volatile',
       'deadline': {'sec': 0, 'nsec': 0}, 'lifespan': {'sec': 9223372036, 'nsec': 854775807},
       'liveliness': 'automatic', 'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
       'avoid_ros_namespace_conventions': False}


def test_finished_file_layout_and_content(tmp_path):
    rec, sent = _record(tmp_path / 'a.mcap', 200, RecorderConfig(chunk_size=20_000))
    assert os.path.exists(rec.paths.part) and not os.path.exists(rec.paths.final)
    rec.close({'format': 'test', 'topics': rec.topic_stats()})
    assert not os.path.exists(rec.paths.part)
    with open(rec.paths.final, 'rb') as f:
        reader = make_reader(f)
        assert reader.get_header().profile == 'ros2'
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {'ros2msg'}
        assert {c.message_encoding for c in summary.channels.values()} == {'cdr'}
        assert summary.statistics.message_count == 201
        got = [(m.data, m.log_time, m.publish_time, m.sequence)
               for _, c, m in reader.iter_messages(topics=['/landair/plant_state'])]
        # Chunks close when their records reach chunk_size bytes.
        per_msg = len(sent[0]) + MESSAGE_RECORD_OVERHEAD
        assert len(summary.chunk_indexes) == -(-200 // -(-20_000 // per_msg))
        meta = {m.name: m.metadata for m in reader.iter_metadata()}
    assert got == [(d, (k + 1) * 10**6, (k + 1) * 10**6 + 7, k + 1) for k, d in enumerate(sent)]
    doc = json.loads(meta[STATS_METADATA]['json'])
    assert doc['topics']['/landair/plant_state']['received'] == 200
    assert doc['topics']['/landair/plant_state']['step_gaps'] == 0
    with BagReader(rec.paths.final) as bag:
        assert bag.topics['/landair/mode'].latched
        assert not bag.topics['/landair/plant_state'].latched
        assert bag.topics['/landair/plant_state'].offered_qos[0]['depth'] == 50
        assert bag.stats()['format'] == 'test'


def test_the_message_appender_writes_the_bytes_of_mcaps_add_message(tmp_path):
    # The pinned mcap has the writer internals the appender needs: the fast path is in use.
    rec = McapRecorder(resolve_output(str(tmp_path / 'probe.mcap')), RecorderConfig())
    assert isinstance(rec._add_message, _MessageAppender)
    rec.close({})
    files, sent = [], None
    for own in (True, False):
        rec, sent = _record(tmp_path / f'{own}.mcap', 300, RecorderConfig(chunk_size=7_000),
                            mcap_add_message=not own, payloads=sent)
        state, mode = rec.channels[1], rec.channels[2]
        # log times out of order, repeated, and 0 after later ones; a flush mid-way
        for k, t in enumerate((5, 5, 3, 0, 10**12, 2, 2**63 - 1, 4)):
            rec.write((state, mode)[k % 2].id, sent[k][: 4 + 7 * k], t, t + k)
            if k == 3:
                rec.flush()
        rec.close({'format': 'test', 'topics': rec.topic_stats()})
        files.append(pathlib.Path(rec.paths.final).read_bytes())
    assert files[0] == files[1]
    with open(tmp_path / 'True.mcap', 'rb') as f:
        stats = make_reader(f).get_summary().statistics
    assert (stats.message_count, stats.message_start_time, stats.message_end_time) == (
        309, 0, 2**63 - 1)


class _LateWait:
    """The writer thread's queue, whose first wait stalls until released and then reports a
    timeout (queue.Empty): the writer's wait ran out just before the last message and close's
    sentinel were queued."""

    def __init__(self, inner):
        self.inner = inner
        self.waiting = threading.Event()
        self.release = threading.Event()
        self.stalled = False

    def put(self, item):
        self.inner.put(item)

    def qsize(self):
        return self.inner.qsize()

    def get(self, timeout=None):
        if not self.stalled:
            self.stalled = True
            self.waiting.set()
            self.release.wait(30.0)
            raise queue.Empty
        return self.inner.get(timeout=timeout)


def test_a_message_queued_as_the_writer_times_out_is_written_at_close(tmp_path):
    rec, _ = _record(tmp_path / 'late.mcap', 0)
    writer = QueuedRecorder(rec)
    late = writer._queue = _LateWait(writer._queue)
    assert late.waiting.wait(30.0)          # the thread's next wait goes through it
    cid = rec.channels[1].id
    writer.submit(cid, serialize_message(PlantState(step=7)), 5, 5, 7)
    # close queues its sentinel and waits for the thread; the stalled wait returns only then
    threading.Timer(0.3, late.release.set).start()
    writer.close(lambda snap: {'topics': snap['topics']})
    stats = rec.stats[cid]
    assert (stats.received, stats.written) == (1, 1)
    with open(rec.paths.final, 'rb') as f:
        steps = [m.log_time for _, c, m in make_reader(f).iter_messages(
            topics=['/landair/plant_state'])]
    assert steps == [5]


def test_chunks_close_by_age(tmp_path):
    rec, _ = _record(tmp_path / 'b.mcap', 0, RecorderConfig(max_chunk_interval=0.5))
    ch = rec.channels[1]
    data = serialize_message(PlantState())
    rec.maybe_flush(10.0)                   # the Mode _record wrote at t = 0 is 10 s old
    assert (rec.flushed_messages, rec.chunks_flushed) == (1, 1)
    rec.write(ch.id, data, 1, 1, now=10.1)
    rec.write(ch.id, data, 2, 2, now=10.4)
    assert rec.flushed_messages == 1        # the new chunk is younger than 0.5 s: still open
    rec.maybe_flush(10.6)
    assert (rec.flushed_messages, rec.chunks_flushed) == (3, 2)
    rec.close({})


def test_qos_yaml_round_trip():
    profile = types.SimpleNamespace(
        history=types.SimpleNamespace(name='KEEP_LAST'), depth=50,
        reliability=types.SimpleNamespace(name='RELIABLE'),
        durability=types.SimpleNamespace(name='TRANSIENT_LOCAL'),
        deadline=types.SimpleNamespace(nanoseconds=1_500_000_000),
        lifespan=types.SimpleNamespace(nanoseconds=(1 << 63) - 1),
        liveliness=types.SimpleNamespace(name='AUTOMATIC'),
        liveliness_lease_duration=types.SimpleNamespace(nanoseconds=0),
        avoid_ros_namespace_conventions=False)
    d = qos_dict(profile)
    assert d['deadline'] == {'sec': 1, 'nsec': 500_000_000}
    back = parse_offered_qos(qos_yaml([d]))
    assert back == [{'history': 'keep_last', 'depth': 50, 'reliability': 'reliable',
                     'durability': 'transient_local', 'deadline': 1_500_000_000,
                     'lifespan': (1 << 63) - 1, 'liveliness': 'automatic',
                     'liveliness_lease_duration': 0, 'avoid_ros_namespace_conventions': False}]
    # rosbag2 metadata version 8 wrote the policies as integers.
    v8 = parse_offered_qos('- {history: 1, depth: 1, reliability: 2, durability: 1, '
                           'liveliness: 1}')
    assert (v8[0]['reliability'], v8[0]['durability']) == ('best_effort', 'transient_local')


def test_adapt_qos_matches_every_publisher():
    rel, be = dict(QOS), dict(QOS, reliability='best_effort')
    latched = dict(QOS, durability='transient_local')
    assert adapt_qos([rel, rel]) == ('reliable', 'volatile')
    assert adapt_qos([rel, be]) == ('best_effort', 'volatile')
    assert adapt_qos([latched]) == ('reliable', 'transient_local')
    assert adapt_qos([latched, rel]) == ('reliable', 'volatile')


def test_default_topic_selection():
    assert is_stack_topic('/clock') and is_stack_topic('/diagnostics')
    assert is_stack_topic('/landair/anything') and is_stack_topic('/landair/mode')
    assert not is_stack_topic('/rosout') and not is_stack_topic('/parameter_events')


def test_hidden_topics_only_when_asked_for():
    """rosbag2's rule: a path element starting with '_' hides a topic (the action internals
    whose type names mcap-ros2-support refuses) unless include_hidden_topics."""
    for hidden in ('/landair/mission/_action/feedback', '/landair/mission/_action/status',
                   '/landair/_private', '/_hidden/x'):
        assert is_hidden_topic(hidden)
        assert not is_stack_topic(hidden)
        assert is_stack_topic(hidden, include_hidden=True) == hidden.startswith('/landair/')
    for visible in ('/landair/mode', '/landair/mission_x/a_b', '/clock'):
        assert not is_hidden_topic(visible) and is_stack_topic(visible)


def test_folder_output_reads_with_rosbags_and_its_hash_check(tmp_path):
    rec, sent = _record(tmp_path / 'bag', 50, folder=True)
    rec.close({})
    # rosbags' folder reader checks every topic's type_description_hash against the hash it
    # computes from the stored definition; a wrong definition text would fail here.
    with AnyReader([pathlib.Path(tmp_path / 'bag')]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns['/landair/plant_state'].digest.startswith('RIHS01_')
        assert conns['/landair/plant_state'].msgcount == 50
        steps = [reader.deserialize(raw, c.msgtype).step
                 for c, _, raw in reader.messages([conns['/landair/plant_state']])]
    assert steps == list(range(50))
