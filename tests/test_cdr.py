"""landair_bringup.cdr (the metrics reader's XCDR1 decoder) against two independent codecs:
rclpy's serializer (messages of every recorded type, random contents) and mcap_ros2's
DecoderFactory (every message of a pure run's bag), plus hand-built bytes for the big-endian
case and the errors."""
import array
import os
import random
import struct

import pytest

from landair_bringup.cdr import CdrError, MessageDecoder, MessageEncoder

pytest.importorskip('rclpy')

from rclpy.serialization import deserialize_message, serialize_message  # noqa: E402

from landair_bringup.orchestra import TOPIC_TYPES  # noqa: E402
from landair_sim.msgdefs import DefinitionSource, import_type  # noqa: E402

INTS = {'int8': (-128, 127), 'uint8': (0, 255), 'int16': (-2**15, 2**15 - 1),
        'uint16': (0, 2**16 - 1), 'int32': (-2**31, 2**31 - 1), 'uint32': (0, 2**32 - 1),
        'int64': (-2**63, 2**63 - 1), 'uint64': (0, 2**64 - 1)}
BYTES = ('octet', 'uint8', 'char')


def _type_name(cls):
    return f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'


def _scalar(kind, rng):
    if kind == 'boolean':
        return rng.random() < 0.5
    if kind == 'double':
        return rng.uniform(-1e6, 1e6) * 10.0 ** rng.randint(-8, 8)
    if kind == 'float':
        return rng.randint(-2**20, 2**20) / 64.0          # exact in float32
    if kind == 'string':
        return ''.join(rng.choice('abcé_/ 9') for _ in range(rng.randint(0, 9)))
    if kind == 'octet':
        return bytes([rng.randint(0, 255)])
    if kind == 'char':
        return rng.randint(0, 127)
    lo, hi = INTS[kind]
    return rng.randint(lo, hi)


def _fill(msg, rng):
    """Random contents in every field; sequences of 0-3 elements."""
    for name, ftype in msg.get_fields_and_field_types().items():
        base, n = ftype, None
        if ftype.startswith('sequence<'):
            base = ftype[len('sequence<'):-1].split(',')[0]
            n = rng.randint(0, 3)
        elif ftype.endswith(']'):
            base, _, dim = ftype[:-1].partition('[')
            n = int(dim)
        if base.startswith('string<='):
            base = 'string'
        if '/' in base:
            cls = import_type(base)
            if n is None:
                _fill(getattr(msg, name), rng)
                continue
            items = [cls() for _ in range(n)]
            for item in items:
                _fill(item, rng)
            setattr(msg, name, items)
        elif n is None:
            setattr(msg, name, _scalar(base, rng))
        elif base == 'octet':
            setattr(msg, name, [bytes([rng.randint(0, 255)]) for _ in range(n)])
        else:
            setattr(msg, name, [_scalar(base, rng) for _ in range(n)])
    return msg


def _expected(msg):
    """What MessageDecoder.decode gives for ``msg`` (the module docstring's rules)."""
    out = []
    for name, ftype in msg.get_fields_and_field_types().items():
        value = getattr(msg, name)
        base = ftype[len('sequence<'):-1].split(',')[0] if ftype.startswith('sequence<') else (
            ftype.partition('[')[0])
        nested = '/' in base
        if ftype.startswith('sequence<'):
            if nested:
                out.append(tuple(tuple(_expected(v)) for v in value))
            elif base in BYTES:
                out.append(b''.join(value) if base == 'octet' else bytes(value))
            else:
                out.append(tuple(value))
        elif ftype.endswith(']'):
            for v in value:
                if nested:
                    out.extend(_expected(v))
                elif base == 'octet':
                    out.append(v[0])
                else:
                    out.append(v.item() if hasattr(v, 'item') else v)
        elif nested:
            out.extend(_expected(value))
        elif base == 'octet':
            out.append(value[0])
        elif base == 'char' and isinstance(value, str):
            out.append(ord(value))
        else:
            out.append(value)
    return out


def _normalize(values):
    return [tuple(v) if isinstance(v, array.array) else v for v in values]


@pytest.mark.parametrize('topic', sorted(TOPIC_TYPES))
def test_every_recorded_type_decodes_as_rclpy_serialized_it(topic):
    cls = TOPIC_TYPES[topic][0]
    name = _type_name(cls)
    decoder = MessageDecoder(DefinitionSource().full_text(name), name)
    rng = random.Random(hash(topic) & 0xffff)
    for _ in range(40):      # strings of 0-9 bytes move every later field's alignment
        msg = _fill(cls(), rng)
        got = decoder.decode(serialize_message(msg))
        assert len(got) == decoder.width
        assert list(got) == _normalize(_expected(msg)), topic


def test_field_slices_name_the_plant_state_layout():
    from landair_msgs.msg import PlantState
    name = 'landair_msgs/msg/PlantState'
    decoder = MessageDecoder(DefinitionSource().full_text(name), name)
    msg = _fill(PlantState(), random.Random(3))
    got = decoder.decode(serialize_message(msg))
    assert got[decoder.field('step')] == (msg.step,)
    p, r = msg.pose.position, msg.rotor_position[2]
    assert got[decoder.field('pose.position')] == (p.x, p.y, p.z)
    assert got[decoder.field('rotor_position[2]')] == (r.x, r.y, r.z)
    assert got[decoder.field('header.frame_id')] == (msg.header.frame_id,)
    assert got[decoder.field('wheel_contact')] == tuple(msg.wheel_contact)
    with pytest.raises(CdrError, match='PlantState has no field .nope.'):
        decoder.field('nope')


def test_big_endian_and_alignment_after_a_string():
    definition = 'string s\nfloat64 d\nuint16 h\nint32[] v\n'
    decoder = MessageDecoder(definition, 'pkg/msg/T')
    for s in ('', 'a', 'abc', 'abcd', 'abcdefg'):
        for endian, flag in (('<', 1), ('>', 0)):
            body = struct.pack(endian + 'I', len(s) + 1) + s.encode() + b'\0'
            body += b'\0' * (-len(body) % 8) + struct.pack(endian + 'd', -2.5)
            body += struct.pack(endian + 'H', 7)
            body += b'\0' * (-len(body) % 4) + struct.pack(endian + 'I3i', 3, -1, 0, 9)
            data = bytes([0, flag, 0, 0]) + body
            assert decoder.decode(data) == (s, -2.5, 7, (-1, 0, 9)), (s, endian)


def test_bad_definitions_and_data_are_named_errors():
    with pytest.raises(CdrError, match='wstring'):
        MessageDecoder('wstring w\n', 'pkg/msg/W')
    looped = 'pkg/Loop a\n' + '=' * 80 + '\nMSG: pkg/Loop\npkg/Loop b\n'
    with pytest.raises(CdrError, match='nest deeper than 50'):
        MessageDecoder(looped, 'pkg/msg/Loop')
    with pytest.raises(CdrError, match='no definition of other/Thing'):
        MessageDecoder('other/Thing t\n', 'pkg/msg/T')
    decoder = MessageDecoder('float64[3] x\nstring s\n', 'pkg/msg/T')
    with pytest.raises(CdrError, match='pkg/T: data does not match the definition'):
        decoder.decode(bytes([0, 1, 0, 0]) + struct.pack('<2d', 1.0, 2.0))
    with pytest.raises(CdrError, match='runs past the end'):
        decoder.decode(bytes([0, 1, 0, 0]) + struct.pack('<3dI', 1, 2, 3, 99) + b'ab')
    with pytest.raises(CdrError, match='not a plain CDR message'):
        decoder.decode(b'\x00\x07\x00\x00' + bytes(40))


def test_every_message_of_a_pure_run_bag_decodes_as_mcap_ros2_decodes_it(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from landair_bringup.execute import write_bag
    from landair_bringup.pure_loop import run_pure
    from landair_bringup.scenario import find_scenario

    run = find_scenario('slope_landing_10').runs(controllers=['fusion'])[0]
    bag = write_bag(run_pure(run, say=lambda _: None), os.fspath(tmp_path / 'run.mcap'))

    def flat(v):
        if isinstance(v, (list, tuple)):
            return [x for item in v for x in flat(item)]
        if hasattr(v, '__slots__'):
            return [x for s in v.__slots__ for x in flat(getattr(v, s))]
        return [v]

    decoders, n = {}, 0
    with open(bag, 'rb') as f:
        for schema, channel, message, decoded in make_reader(
                f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            if channel.topic not in decoders:
                decoders[channel.topic] = MessageDecoder(schema.data.decode(), schema.name)
            assert flat(decoders[channel.topic].decode(message.data)) == flat(decoded), (
                channel.topic)
            n += 1
    assert n > 10 * 1000 and '/landair/trajectory' in decoders


@pytest.mark.parametrize('slots', (False, True), ids=('attributes', 'slots'))
@pytest.mark.parametrize('topic', sorted(TOPIC_TYPES))
def test_every_recorded_type_encodes_as_rclpy_serializes_it(topic, slots):
    """MessageEncoder's bytes: rclpy reads them back as the same message, the independent
    decoder reads the same values from them as from rclpy's bytes, and they are rclpy's bytes
    up to the padding (zero here, uninitialised there) and rclpy's trailing bytes."""
    cls = TOPIC_TYPES[topic][0]
    name = _type_name(cls)
    text = DefinitionSource().full_text(name)
    encoder, decoder = MessageEncoder(text, name, slots=slots), MessageDecoder(text, name)
    rng = random.Random(hash(topic) & 0xffff)
    for _ in range(40):      # strings of 0-9 bytes move every later field's alignment
        msg = _fill(cls(), rng)
        data, ref = encoder.encode(msg), serialize_message(msg)
        assert deserialize_message(data, cls) == msg, topic
        assert decoder.decode(data) == decoder.decode(ref), topic
        assert len(data) <= len(ref), topic
        assert data[:4] == b'\x00\x01\x00\x00'


def test_encoder_alignment_after_a_string_and_an_empty_sequence():
    from types import SimpleNamespace
    encoder = MessageEncoder('string s\nfloat64 d\nuint16 h\nint32[] v\nfloat64[] e\nuint8 b\n',
                             'pkg/msg/T')
    decoder = MessageDecoder('string s\nfloat64 d\nuint16 h\nint32[] v\nfloat64[] e\nuint8 b\n',
                             'pkg/msg/T')
    for s in ('', 'a', 'abc', 'abcd', 'abcdefg'):
        msg = SimpleNamespace(s=s, d=-2.5, h=7, v=[-1, 0, 9], e=[], b=3)
        body = struct.pack('<I', len(s) + 1) + s.encode() + b'\0'
        body += b'\0' * (-len(body) % 8) + struct.pack('<d', -2.5) + struct.pack('<H', 7)
        body += b'\0' * (-len(body) % 4) + struct.pack('<I3i', 3, -1, 0, 9)
        body += struct.pack('<I', 0) + struct.pack('<B', 3)   # no alignment of an empty one
        assert encoder.encode(msg) == b'\x00\x01\x00\x00' + body, s
        assert decoder.decode(encoder.encode(msg)) == (s, -2.5, 7, (-1, 0, 9), (), 3)
