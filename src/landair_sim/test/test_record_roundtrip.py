"""Round trip through the real ``record`` executable, read back by two independent readers.

A ``record`` process (installed entry point, private loopback domain) records every message type
the stack uses, each on its topic with the stack's QoS role, filled with seeded random values in
every field (negative and extreme integers, float32-exact floats, unicode strings, sequences of
nested messages). Then:

- SIGINT finishes the file (exit 0, no .part left); SIGTERM does the same for folder output.
- rosbags (AnyReader, no default typestore: it only has the file's definitions) and
  mcap_ros2 (DecoderFactory: builds decoders from the schema text only) decode every message;
  each decoded message equals the published one field by field, in publish order per topic.
- The latched /landair/mode sample published before the recorder started is recorded.
- The stats metadata and --stats file count exactly what was published, with no loss.
- Definitions come from the file, not from installed packages: a file whose stored definitions
  rename a field (top level and nested) decodes with the renamed fields in both readers.
"""
import json
import os
import pathlib
import random
import signal

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import WrenchStamped
from landair_msgs.action import Mission
from landair_msgs.msg import (ActuatorCommand, Mode, PlannerStatus, PlantState, ServoCommand,
                              ServoFeedback, Trajectory)
from mcap.reader import make_reader
from mcap_ros2._dynamic import generate_dynamic
from mcap_ros2.decoder import DecoderFactory
from nav_msgs.msg import Odometry
from rclpy.duration import Duration
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosgraph_msgs.msg import Clock
from rosidl_parser import definition as idl
from sensor_msgs.msg import Imu, JointState
from visualization_msgs.msg import MarkerArray

from landair_common import qos, topics
from landair_sim.bag_reader import BagReader
from landair_sim.msgdefs import DefinitionSource, import_type
from landair_common.process import ManagedProcess, executable_path, wait_until
from landair_sim.recorder import McapRecorder, RecorderConfig, resolve_output

FEEDBACK_TOPIC = topics.MISSION_ACTION + '/_action/feedback'
# (topic, class, QoS role); every custom message and every standard one the stack uses.
STREAMS = [
    (topics.ODOM, Odometry, qos.STATE), (topics.JOINT_STATES, JointState, qos.STATE),
    (topics.IMU, Imu, qos.STATE), (topics.DISTURBANCE, WrenchStamped, qos.COMMAND),
    (topics.PLANT_STATE, PlantState, qos.STATE),
    (topics.SERVO_FEEDBACK, ServoFeedback, qos.STATE),
    (topics.ACTUATOR_COMMAND, ActuatorCommand, qos.COMMAND),
    (topics.SERVO_COMMAND, ServoCommand, qos.COMMAND), (topics.MODE, Mode, qos.LATCHED),
    (topics.TRAJECTORY, Trajectory, qos.COMMAND),
    (topics.PLANNER_STATUS, PlannerStatus, qos.STATE),
    (topics.DIAGNOSTICS, DiagnosticArray, qos.EVENTS), (topics.MARKERS, MarkerArray, qos.EVENTS),
    (FEEDBACK_TOPIC, Mission.Impl.FeedbackMessage, qos.EVENTS),
]
PER_TOPIC = 4
_INTS = {'int8': (-2**7, 2**7 - 1), 'uint8': (0, 2**8 - 1), 'int16': (-2**15, 2**15 - 1),
         'uint16': (0, 2**16 - 1), 'int32': (-2**31, 2**31 - 1), 'uint32': (0, 2**32 - 1),
         'int64': (-2**63, 2**63 - 1), 'uint64': (0, 2**64 - 1), 'char': (0, 255),
         'octet': (0, 255)}


def _class(nested):
    return import_type('/'.join([*nested.namespaces, nested.name]))


def _value(kind, rng):
    if isinstance(kind, idl.BasicType):
        name = kind.typename
        if name == 'boolean':
            return rng.random() < 0.5
        if name == 'double':
            return rng.choice([rng.uniform(-1e6, 1e6), -0.0, 1e-300, rng.uniform(-1, 1)])
        if name == 'float':
            return float(np.float32(rng.uniform(-1e4, 1e4)))
        lo, hi = _INTS[name]
        value = rng.choice([lo, hi, rng.randint(lo, hi)])
        return bytes([value]) if name == 'octet' else value
    if isinstance(kind, (idl.UnboundedString, idl.BoundedString)):
        return ''.join(rng.choice('abcXYZ 019_/éü') for _ in range(rng.randint(0, 12)))
    if isinstance(kind, idl.NamespacedType):
        return fill(_class(kind)(), rng)
    if isinstance(kind, idl.Array):
        return [_value(kind.value_type, rng) for _ in range(kind.size)]
    if isinstance(kind, idl.AbstractSequence):
        return [_value(kind.value_type, rng) for _ in range(rng.randint(0, 3))]
    raise TypeError(f'unhandled field type {kind}')


def fill(msg, rng):
    """Every field of ``msg`` set to a seeded random value of its type."""
    for field, kind in zip(msg.get_fields_and_field_types(), msg.SLOT_TYPES):
        setattr(msg, field, _value(kind, rng))
    return msg


def _plain(x):
    if hasattr(x, 'tolist'):
        return x.tolist()
    if isinstance(x, (bytes, bytearray)):
        return list(x)
    return x


def assert_same(orig, decoded, path='msg'):
    """Field by field equality of an rclpy message and a decoded object of either reader."""
    for field, kind in zip(orig.get_fields_and_field_types(), orig.SLOT_TYPES):
        a, b = getattr(orig, field), getattr(decoded, field)
        where = f'{path}.{field}'
        if isinstance(kind, idl.NamespacedType):
            assert_same(a, b, where)
        elif isinstance(kind, (idl.Array, idl.AbstractSequence)) and isinstance(
                kind.value_type, idl.NamespacedType):
            assert len(a) == len(b), where
            for i, (x, y) in enumerate(zip(a, b)):
                assert_same(x, y, f'{where}[{i}]')
        else:
            a, b = _plain(a), _plain(b)
            if isinstance(kind, idl.BasicType) and kind.typename == 'octet':
                # ROS 2 'byte' is an octet; rosbags reads it as int8 (ROS 1 meaning): same bits.
                a = (a[0] if isinstance(a, list) else a) & 0xff
                b = (b[0] if isinstance(b, list) else b) & 0xff
            if isinstance(a, (list, tuple)) and a and isinstance(a[0], bytes):
                a = [v[0] for v in a]
            if isinstance(b, (list, tuple)) and b and isinstance(b[0], bytes):
                b = [v[0] for v in b]
            assert list(a) == list(b) if isinstance(a, (list, tuple)) else a == b, (
                f'{where}: {a!r} != {b!r}')


@pytest.fixture
def ros(ros_domain):
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('roundtrip_publisher', context=context)
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def stats_written(path):
    try:
        with open(path) as f:
            return {t: v['written'] for t, v in json.load(f)['topics'].items()}
    except (OSError, ValueError, KeyError):
        return {}


def stamped(msg, sec):
    """Header stamps increase per topic, so log-time order is publish order (--log-time stamp);
    messages without a header are logged at the latest /clock, which increases too."""
    if hasattr(msg, 'header'):
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, 0
    return msg


def publish_all(node, proc, stats_path, rng):
    """Publish PER_TOPIC messages per stream (plus clocks); returns {topic: [messages]}."""
    pubs = {t: node.create_publisher(cls, t, profile) for t, cls, profile in STREAMS}
    clock = node.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
    sent = {t: [] for t, _, _ in STREAMS}
    sent[topics.CLOCK] = []
    # One latched sample before the recorder exists: it must still reach the file.
    early = stamped(fill(Mode(), rng), 99)
    pubs[topics.MODE].publish(early)
    sent[topics.MODE].append(early)
    proc.start()
    everything = [*pubs.values(), clock]
    wait_until(lambda: all(p.get_subscription_count() > 0 for p in everything)
               or not proc.running(), 60.0, 'the recorder to subscribe to every topic')
    assert proc.running(), proc.read_log()
    mode_written = (lambda: stats_written(stats_path).get(topics.MODE, 0)
                    == len(sent[topics.MODE]))
    # The latched topic keeps one sample (depth 1): the next may only be published once the
    # recorder has this one, or the publisher drops it (and the recorder reports it lost).
    wait_until(mode_written, 30.0, 'the recorder to write the latched mode', interval=0.02)
    for k in range(PER_TOPIC):
        c = Clock()
        c.clock.sec = 100 + k
        clock.publish(c)
        sent[topics.CLOCK].append(c)
        for topic, cls, _ in STREAMS:
            if topic == topics.MODE and k == PER_TOPIC - 1:
                continue            # PER_TOPIC mode samples in total, the early one included
            msg = stamped(fill(cls(), rng), 100 + k)
            if hasattr(msg, 'step'):
                # Distinct steps: the recorder drops a lockstep re-send (the same step and
                # size as the message before on its topic), and a random uint64 is its lowest
                # or highest value a third of the time each.
                msg.step = 1000 + k
            pubs[topic].publish(msg)
            sent[topic].append(msg)
        wait_until(mode_written, 30.0, 'the recorder to write the mode', interval=0.02)
    for pub in everything:
        assert pub.wait_for_all_acked(Duration(seconds=20))
    expected = {t: len(m) for t, m in sent.items()}
    wait_until(lambda: stats_written(stats_path) == expected, 30.0,
               f'the recorder to write {expected} (has {stats_written(stats_path)})',
               interval=0.05)
    return sent


def decode_rosbags(path):
    out = {}
    with AnyReader([pathlib.Path(path)]) as reader:
        for conn, _, raw in reader.messages():
            out.setdefault(conn.topic, []).append(reader.deserialize(raw, conn.msgtype))
    return out


def decode_mcap_ros2(path, skip=()):
    out = {}
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        topics_ = [c.topic for c in reader.get_summary().channels.values() if c.topic not in skip]
        for _, channel, _, msg in reader.iter_decoded_messages(topics=topics_):
            out.setdefault(channel.topic, []).append(msg)
    return out


def decode_action_with_mcap_ros2(path, topic):
    """mcap_ros2's vendored rosidl parser rejects '_' in type names, so action types are decoded
    from the same stored text with the names' underscores removed (structure unchanged)."""
    with open(path, 'rb') as f:
        reader = make_reader(f)
        out = []
        decoder = None
        for schema, _, message in reader.iter_messages(topics=[topic]):
            if decoder is None:
                name = schema.name.replace('Mission_', 'Mission')
                decoder = generate_dynamic(name, schema.data.decode().replace(
                    'Mission_', 'Mission'))[name]
            out.append(decoder(message.data))
    return out


def test_round_trip_of_every_stack_type(ros, tmp_path, ros_domain):
    out, stats = tmp_path / 'rt.mcap', tmp_path / 'stats.json'
    # --include-hidden-topics: the stream list has the mission action's hidden feedback topic,
    # which the default selection leaves out (as rosbag2 does); here its type must round-trip.
    proc = ManagedProcess('record', [executable_path('landair_sim', 'record'), '--output',
                                     str(out), '--stats', str(stats), '--stats-interval', '0.1',
                                     '--log-time', 'stamp', '--include-hidden-topics'],
                          env=ros_domain.env(), cwd=str(tmp_path),
                          log_path=str(tmp_path / 'record.log'))
    try:
        sent = publish_all(ros, proc, stats, random.Random(6))
        proc.signal(signal.SIGINT)
        wait_until(lambda: proc.poll() is not None, 30.0, 'record to exit on SIGINT')
        assert proc.poll() == 0, proc.read_log()
    finally:
        proc.stop()
    assert out.exists() and not os.path.exists(str(out) + '.part')

    by_rosbags = decode_rosbags(out)
    by_mcap = decode_mcap_ros2(out, skip=(FEEDBACK_TOPIC,))
    by_mcap[FEEDBACK_TOPIC] = decode_action_with_mcap_ros2(out, FEEDBACK_TOPIC)
    assert set(by_rosbags) == set(sent) == set(by_mcap)
    for topic, msgs in sent.items():
        for reader_name, decoded in (('rosbags', by_rosbags), ('mcap_ros2', by_mcap)):
            assert len(decoded[topic]) == len(msgs), (reader_name, topic)
            for i, (orig, dec) in enumerate(zip(msgs, decoded[topic])):
                assert_same(orig, dec, f'{reader_name}:{topic}[{i}]')

    with BagReader(out) as bag:
        doc = bag.stats()
        assert bag.topics[topics.MODE].latched
        assert bag.topics[topics.PLANT_STATE].type_hash.startswith('RIHS01_')
    assert doc['complete'] and doc['selected_not_seen'] == []
    for topic, msgs in sent.items():
        t = doc['topics'][topic]
        assert (t['received'], t['written'], t['lost']) == (len(msgs), len(msgs), 0), topic
    with open(stats) as f:
        assert json.load(f)['topics'] == doc['topics']


def test_folder_output_and_sigterm(ros, tmp_path, ros_domain):
    folder, stats = tmp_path / 'bag', tmp_path / 'stats.json'
    proc = ManagedProcess('record', [executable_path('landair_sim', 'record'), '-o',
                                     str(folder), '--folder', '--topics', topics.PLANT_STATE,
                                     topics.MODE, topics.CLOCK, '/landair/never', '--stats',
                                     str(stats), '--stats-interval', '0.1', '--compression',
                                     'lz4'], env=ros_domain.env(), cwd=str(tmp_path),
                          log_path=str(tmp_path / 'record.log'))
    pub = ros.create_publisher(PlantState, topics.PLANT_STATE, qos.STATE)
    other = ros.create_publisher(Odometry, topics.ODOM, qos.STATE)   # not selected
    try:
        proc.start()
        wait_until(lambda: pub.get_subscription_count() > 0 or not proc.running(), 60.0,
                   'the recorder to subscribe')
        assert proc.running(), proc.read_log()
        for k in range(30):
            pub.publish(PlantState(step=k))
            other.publish(Odometry())
        assert pub.wait_for_all_acked(Duration(seconds=20))
        wait_until(lambda: stats_written(stats).get(topics.PLANT_STATE) == 30, 30.0,
                   'the recorder to write 30 states')
        proc.signal(signal.SIGTERM)
        wait_until(lambda: proc.poll() is not None, 30.0, 'record to exit on SIGTERM')
        assert proc.poll() == 0, proc.read_log()
    finally:
        proc.stop()
    assert sorted(os.listdir(folder)) == ['bag_0.mcap', 'metadata.yaml']
    with AnyReader([pathlib.Path(folder)]) as reader:   # checks the RIHS01 hashes, too
        # /landair/odom had a publisher all along but was not selected.
        assert [c.topic for c in reader.connections] == [topics.PLANT_STATE]
        steps = [reader.deserialize(raw, c.msgtype).step for c, _, raw in reader.messages()]
    assert steps == list(range(30))
    with open(stats) as f:
        doc = json.load(f)
    assert doc['selected_not_seen'] == ['/landair/mode', '/clock', '/landair/never']
    assert doc['topics'][topics.PLANT_STATE]['step_gaps'] == 0
    assert 'asked for, but no publisher was ever seen' in proc.read_log()


def test_every_delivered_message_is_in_the_bag_after_an_immediate_sigint(
        ros, tmp_path, ros_domain):
    """A stop right after a burst: every message the recorder's reliable reader has
    acknowledged is in the bag, in order (finish() takes what is still waiting on each
    subscription before destroying it; a contract test: on the SingleThreadedExecutor the
    recorder had usually taken them all by then anyway, 4 of 4 runs without finish's take)."""
    out, stats = tmp_path / 'burst.mcap', tmp_path / 'stats.json'
    proc = ManagedProcess('record', [executable_path('landair_sim', 'record'), '-o', str(out),
                                     '--topics', topics.PLANT_STATE, '--stats', str(stats)],
                          env=ros_domain.env(), cwd=str(tmp_path),
                          log_path=str(tmp_path / 'record.log'))
    pub = ros.create_publisher(PlantState, topics.PLANT_STATE, qos.STATE)
    n = 400
    try:
        proc.start()
        wait_until(lambda: pub.get_subscription_count() > 0 or not proc.running(), 60.0,
                   'the recorder to subscribe')
        assert proc.running(), proc.read_log()
        for k in range(n):
            pub.publish(PlantState(step=k))
        assert pub.wait_for_all_acked(Duration(seconds=20))
        proc.signal(signal.SIGINT)
        wait_until(lambda: proc.poll() is not None, 30.0, 'record to exit on SIGINT')
        assert proc.poll() == 0, proc.read_log()
    finally:
        proc.stop()
    with BagReader(out) as bag:
        doc = bag.stats()
    state = doc['topics'][topics.PLANT_STATE]
    assert (state['received'], state['written'], state['lost']) == (n, n, 0), state
    with open(out, 'rb') as f:
        steps = [deserialize_message(m.data, PlantState).step
                 for _s, _c, m in make_reader(f).iter_messages()]
    assert steps == list(range(n))


def test_readers_use_the_stored_definitions_only(tmp_path):
    """A stored definition with renamed fields (top level and in a nested type) decodes with
    those names: neither reader falls back on the installed message packages."""
    defs = DefinitionSource()
    text = defs.full_text('landair_msgs/msg/PlantState')
    top, rest = text.split('\n' + '=' * 80 + '\n', 1)
    assert 'float64 x\n' in rest
    tampered = (top.replace('uint64 step', 'uint64 step_from_file')
                + '\n' + '=' * 80 + '\n' + rest.replace('float64 x\n', 'float64 x_from_file\n'))
    rec = McapRecorder(resolve_output(str(tmp_path / 't.mcap')), RecorderConfig())
    ch = rec.add_channel(topics.PLANT_STATE, 'landair_msgs/msg/PlantState', tampered)
    msg = PlantState(step=42)
    msg.twist.linear.x = 2.5
    rec.write(ch.id, serialize_message(msg), 1, 1)
    rec.close({})
    a = decode_rosbags(rec.paths.final)[topics.PLANT_STATE][0]
    b = decode_mcap_ros2(rec.paths.final)[topics.PLANT_STATE][0]
    for m in (a, b):
        assert m.step_from_file == 42 and m.twist.linear.x_from_file == 2.5
        assert not hasattr(m, 'step')
