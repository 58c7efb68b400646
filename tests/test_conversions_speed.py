"""landair_sim.conversions builds its messages without the generated __init__ (see the comment
above conversions.new_message): the result must be the message the constructors and setters build.

The reference functions below are the constructor-based implementation the fast one replaced,
kept verbatim. For outputs of a real plant run and for random outputs (same field types and
shapes, special floats included) every conversion must serialize (rclpy's CDR serializer, as
publish and write_bag do) to the same bytes, and the message must hold the same Python types in
every field at every nesting level, with no array shared with the plant output and no nested
message shared between two messages (only the stamp passed in is shared, as before).

"The same bytes" excludes the alignment padding: rclpy's serializer does not write the padding
bytes of its (freshly allocated) buffer, so they hold whatever the heap held; two serializations
of one message can differ there, and two runs of the old code did in about every message of a
bag. cdr_padding finds those positions from the message definition; every other byte must match.
"""
import array
import dataclasses
import importlib
import math
import struct

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from geometry_msgs.msg import (Point, Pose, PoseWithCovariance, Quaternion, Transform,
                               TransformStamped, Twist, TwistWithCovariance, Vector3)
from landair_msgs.msg import PlantState, ServoFeedback
from nav_msgs.msg import Odometry
from rclpy.serialization import serialize_message
from rosidl_parser.definition import (AbstractSequence, AbstractString, Array, BasicType,
                                      NamespacedType)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, JointState
from std_msgs.msg import Header, String
from tf2_msgs.msg import TFMessage

from landair_sim import conversions as conv
from landair_model.params import PlantParams
from landair_model.commands import ActuatorInput, Disturbance, ServoInput
from landair_sim.plant import Plant, PlantOutput
from landair_sim.robot_model import TF_EVERY, WheelAngles, robot_model
from landair_model.terrain import Terrain, TerrainParams

BUILT = (PlantState, ServoFeedback, Odometry, Imu, JointState, Clock, Time, Header, Pose, Twist,
         Point, Vector3, Quaternion, PoseWithCovariance, TwistWithCovariance, TFMessage,
         TransformStamped, Transform, String)
MODEL = robot_model(PlantParams())
WHEELS = (0.25, -1.5, 1e3, 0.0)      # wheel spin angles, rad


# --- the reference: the constructor-based conversions (verbatim, before the fast path) --------
def ref_time_msg(t):
    ns = int(round(t * 1e9))
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def ref_clock_msg(t):
    return Clock(clock=ref_time_msg(t))


def _ref_vec(v, cls=Vector3):
    return cls(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _ref_fill_pose(pose, out):
    pose.position = _ref_vec(out.position, Point)
    q = out.quaternion
    pose.orientation.x, pose.orientation.y = float(q[0]), float(q[1])
    pose.orientation.z, pose.orientation.w = float(q[2]), float(q[3])


def ref_plant_state_msg(out, stamp=None):
    msg = PlantState()
    msg.header.stamp = stamp or ref_time_msg(out.t)
    msg.header.frame_id = conv.WORLD_FRAME
    msg.step = int(out.step)
    _ref_fill_pose(msg.pose, out)
    msg.twist.linear = _ref_vec(out.velocity_body)
    msg.twist.angular = _ref_vec(out.angular_velocity_body)
    msg.velocity_world = _ref_vec(out.velocity_world)
    msg.specific_force = _ref_vec(out.specific_force)
    msg.arm_fold_angle = np.asarray(out.arm_fold_angle, dtype=float)
    msg.arm_fold_rate = np.asarray(out.arm_fold_rate, dtype=float)
    msg.arm_servo_torque = np.asarray(out.arm_servo_torque, dtype=float)
    msg.lock_pin = np.asarray(out.lock_pin, dtype=float)
    msg.rotor_speed = np.asarray(out.rotor_speed, dtype=float)
    msg.rotor_thrust = np.asarray(out.rotor_thrust, dtype=float)
    msg.rotor_height = np.asarray(out.rotor_height, dtype=float)
    msg.ground_effect_ratio = np.asarray(out.ground_effect_ratio, dtype=float)
    msg.rotor_position = [_ref_vec(p, Point) for p in out.rotor_position]
    msg.wheel_speed = np.asarray(out.wheel_speed, dtype=float)
    msg.steering_angle = float(out.steering_angle)
    msg.front_wheel_steer = np.asarray(out.front_wheel_steer, dtype=float)
    msg.suspension_stroke = np.asarray(out.suspension_stroke, dtype=float)
    msg.suspension_rate = np.asarray(out.suspension_rate, dtype=float)
    msg.tire_normal_force = np.asarray(out.tire_normal_force, dtype=float)
    msg.wheel_contact = [bool(c) for c in out.wheel_contact]
    msg.height_above_ground = float(out.height_above_ground)
    msg.terrain_height = float(out.terrain_height)
    msg.terrain_normal = _ref_vec(out.terrain_normal)
    msg.span = float(out.span)
    msg.projected_area = float(out.projected_area)
    msg.total_mass = float(out.total_mass)
    msg.disturbance_force = _ref_vec(out.disturbance_force)
    msg.disturbance_torque = _ref_vec(out.disturbance_torque)
    return msg


def ref_odometry_msg(out, stamp=None):
    msg = Odometry()
    msg.header.stamp = stamp or ref_time_msg(out.t)
    msg.header.frame_id = conv.WORLD_FRAME
    msg.child_frame_id = conv.BODY_FRAME
    _ref_fill_pose(msg.pose.pose, out)
    msg.twist.twist.linear = _ref_vec(out.velocity_body)
    msg.twist.twist.angular = _ref_vec(out.angular_velocity_body)
    return msg


def ref_imu_msg(out, stamp=None):
    msg = Imu()
    msg.header.stamp = stamp or ref_time_msg(out.t)
    msg.header.frame_id = conv.BODY_FRAME
    q = out.quaternion
    msg.orientation.x, msg.orientation.y = float(q[0]), float(q[1])
    msg.orientation.z, msg.orientation.w = float(q[2]), float(q[3])
    msg.angular_velocity = _ref_vec(out.angular_velocity_body)
    msg.linear_acceleration = _ref_vec(out.specific_force)
    return msg


def ref_joint_state_msg(out, stamp=None, wheel_angles=None):
    msg = JointState()
    msg.header.stamp = stamp or ref_time_msg(out.t)
    msg.name = list(conv.JOINT_NAMES)
    msg.position = ([float(a) for a in out.arm_fold_angle] + [float(p) for p in out.lock_pin]
                    + [float(a) for a in (wheel_angles or [0.0] * 4)]
                    + [float(s) for s in out.front_wheel_steer])
    msg.velocity = ([float(r) for r in out.arm_fold_rate] + [0.0] * 4
                    + [float(w) for w in out.wheel_speed] + [0.0, 0.0])
    msg.effort = ([float(e) for e in out.arm_servo_torque] + [0.0] * 10)
    return msg


def ref_servo_feedback_msg(out, stamp=None):
    msg = ServoFeedback()
    msg.header.stamp = stamp or ref_time_msg(out.t)
    msg.fold_angle = np.asarray(out.arm_fold_angle, dtype=float)
    msg.fold_rate = np.asarray(out.arm_fold_rate, dtype=float)
    msg.fold_torque = np.asarray(out.arm_servo_torque, dtype=float)
    msg.fold_saturated = [bool(b) for b in out.fold_saturated]
    msg.lock_pin = np.asarray(out.lock_pin, dtype=float)
    msg.pin_engaged = [bool(b) for b in out.pin_engaged]
    msg.pin_retracted = [bool(b) for b in out.pin_retracted]
    return msg


def _ref_transform(stamp, parent, child, xyz, quat):
    t = TransformStamped()
    t.header.stamp = stamp
    t.header.frame_id = parent
    t.child_frame_id = child
    t.transform.translation = Vector3(x=float(xyz[0]), y=float(xyz[1]), z=float(xyz[2]))
    t.transform.rotation = Quaternion(x=float(quat[0]), y=float(quat[1]), z=float(quat[2]),
                                      w=float(quat[3]))
    return t


def ref_tf_msg(out, stamp=None):
    """/tf with the constructors: odom -> base_link, then the model's moving joints."""
    stamp = stamp or ref_time_msg(out.t)
    pos = dict(zip(conv.FOLD_JOINTS, (float(a) for a in out.arm_fold_angle)))
    pos.update(zip(conv.WHEEL_JOINTS, WHEELS))
    pos.update(zip(conv.STEER_JOINTS, (float(a) for a in out.front_wheel_steer)))
    return TFMessage(transforms=[_ref_transform(stamp, 'odom', 'base_link', out.position,
                                                out.quaternion)]
                     + [_ref_transform(stamp, *t) for t in MODEL.transforms(pos)])


def fast_tf_msg(out, stamp=None):
    return conv.tf_msg(out, MODEL, WHEELS, stamp)


def fast_joint_state_with_wheels(out, stamp=None):
    return conv.joint_state_msg(out, stamp, WHEELS)


def ref_joint_state_with_wheels(out, stamp=None):
    return ref_joint_state_msg(out, stamp, WHEELS)


PAIRS = [(conv.plant_state_msg, ref_plant_state_msg), (conv.odometry_msg, ref_odometry_msg),
         (conv.imu_msg, ref_imu_msg), (conv.joint_state_msg, ref_joint_state_msg),
         (conv.servo_feedback_msg, ref_servo_feedback_msg),
         (fast_joint_state_with_wheels, ref_joint_state_with_wheels), (fast_tf_msg, ref_tf_msg)]


def test_static_messages_match_constructors():
    stamp = ref_time_msg(0.0)
    static = conv.tf_static_msg(MODEL, stamp)
    ref = TFMessage(transforms=[_ref_transform(stamp, *t) for t in MODEL.transforms(
        {}, fixed=True)])
    assert same_cdr(serialize_message(static), serialize_message(ref), TFMessage)
    _same(static, ref, 'tf_static')
    desc = conv.robot_description_msg(MODEL)
    assert serialize_message(desc) == serialize_message(String(data=MODEL.urdf()))


# --- outputs -----------------------------------------------------------------------------------
def _plant_outputs():
    """A real run: in the air on a 20 deg slope with the rotors below hover, arms folding and the
    pins retracting, a disturbance, then touchdown (contacts, tire forces, saturated servos)."""
    P = PlantParams()
    plant = Plant(P, Terrain(TerrainParams(slope_deg=20.0)))
    outs = [plant.reset(position=(0.0, 0.0, 0.6), on_ground=False,
                        rotor_speed=[P.hover_rotor_speed] * 4)]
    for k in range(400):
        w = P.hover_rotor_speed * (0.9 if k < 200 else 0.3)
        act = ActuatorInput(rotor_speed=(w, 1.01 * w, 0.99 * w, w), drive_torque=1.0,
                            steering_angle=0.1)
        servo = ServoInput((0.4, 0.4, 0.0, 0.0), (k < 100, k < 100, True, True))
        outs.append(plant.step(act, servo, Disturbance(force=(2.0, -1.0, 0.0))))
    return outs


SPECIAL = [0.0, -0.0, 1.0, -1.5, 1e-310, -1e-310, 1.7976931348623157e308, -2.5e300, math.inf,
           -math.inf, math.nan, math.pi, 1e-17]


def _random_output(rng, base):
    """base with every field replaced by random values of the same type, dtype and shape."""
    def draw(shape):
        x = rng.normal(0.0, 10.0 ** rng.integers(-3, 4), size=shape)
        mask = rng.random(shape) < 0.2
        x[mask] = rng.choice(SPECIAL, size=int(mask.sum()))
        return x

    values = {}
    for f in dataclasses.fields(PlantOutput):
        v = getattr(base, f.name)
        if isinstance(v, np.ndarray):
            values[f.name] = (rng.random(v.shape) < 0.5 if v.dtype == bool
                              else draw(v.shape).astype(v.dtype))
        elif isinstance(v, bool):
            values[f.name] = bool(rng.random() < 0.5)
        elif isinstance(v, int):
            values[f.name] = int(rng.integers(0, 2 ** 40))
        else:
            values[f.name] = float(draw(()))
    values['t'] = float(rng.integers(0, 10 ** 6)) * 0.004 + float(rng.random()) * 1e-3
    return PlantOutput(**values)


@pytest.fixture(scope='module')
def outputs():
    real = _plant_outputs()
    rng = np.random.default_rng(20240611)
    return real + [_random_output(rng, real[i % len(real)]) for i in range(400)]


# --- comparisons ---------------------------------------------------------------------------
_SIZES = {'boolean': 1, 'octet': 1, 'char': 1, 'int8': 1, 'uint8': 1, 'int16': 2, 'uint16': 2,
          'int32': 4, 'uint32': 4, 'int64': 8, 'uint64': 8, 'float': 4, 'double': 8}


def cdr_padding(data, cls):
    """The positions in data (cls serialized as XCDR1 by rclpy) that are alignment padding: the
    gap before a primitive of size n up to the next multiple of n counted from the end of the
    4-byte encapsulation header, and a tail after the last field (< 4 bytes)."""
    endian = '<' if data[1] == 1 else '>'
    pad, pos = [], 4

    def align(n):
        nonlocal pos
        new = 4 + -(-(pos - 4) // n) * n
        pad.extend(range(pos, new))
        pos = new

    def uint32():
        nonlocal pos
        align(4)
        (n,) = struct.unpack_from(endian + 'I', data, pos)
        pos += 4
        return n

    def value(t, count=1):
        nonlocal pos
        if isinstance(t, BasicType):
            if count:
                align(_SIZES[t.typename])
                pos += _SIZES[t.typename] * count
        elif isinstance(t, AbstractString):
            for _ in range(count):
                n = uint32()                # (not pos += uint32(): uint32 moves pos)
                pos += n                    # the length includes the terminating NUL
        elif isinstance(t, NamespacedType):
            nested = getattr(importlib.import_module('.'.join(t.namespaces)), t.name)
            for _ in range(count):
                for member in nested.SLOT_TYPES:
                    value(member)
        elif isinstance(t, Array):
            value(t.value_type, count * t.size)
        elif isinstance(t, AbstractSequence):
            for _ in range(count):
                value(t.value_type, uint32())
        else:
            raise TypeError(f'no CDR layout for {t}')

    for member in cls.SLOT_TYPES:
        value(member)
    assert 0 <= len(data) - pos < 4, (cls.__name__, pos, len(data))
    return set(pad) | set(range(pos, len(data)))


def same_cdr(a, b, cls):
    """a, b serialized messages of cls: equal length and equal bytes outside the padding."""
    if a == b:
        return True
    pad = cdr_padding(a, cls)
    return (len(a) == len(b) and pad == cdr_padding(b, cls)
            and all(x == y for i, (x, y) in enumerate(zip(a, b)) if i not in pad))


def _same(a, b, where):
    """a and b hold the same Python types and the same bits at every nesting level."""
    assert type(a) is type(b), f'{where}: {type(a)} != {type(b)}'
    if isinstance(a, np.ndarray):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        assert a.tobytes() == b.tobytes(), where
    elif isinstance(a, array.array):
        assert a.typecode == b.typecode and a.tobytes() == b.tobytes(), where
    elif isinstance(a, float):
        assert struct.pack('<d', a) == struct.pack('<d', b), f'{where}: {a!r} != {b!r}'
    elif isinstance(a, (list, tuple)):
        assert len(a) == len(b), where
        for i, (x, y) in enumerate(zip(a, b)):
            _same(x, y, f'{where}[{i}]')
    elif hasattr(type(a), 'get_fields_and_field_types'):
        assert a._check_fields == b._check_fields, where
        for name in type(a).get_fields_and_field_types():
            _same(getattr(a, name), getattr(b, name), f'{where}.{name}')
    else:
        assert a == b, f'{where}: {a!r} != {b!r}'


def _arrays(msg):
    """Every numpy array held in msg, at any nesting level."""
    if isinstance(msg, np.ndarray):
        yield msg
    elif isinstance(msg, list):
        for x in msg:
            yield from _arrays(x)
    elif hasattr(type(msg), 'get_fields_and_field_types'):
        for name in type(msg).get_fields_and_field_types():
            yield from _arrays(getattr(msg, name))


def _nested(msg):
    """Every mutable object (message, list, array) held in msg below the top level."""
    for name in type(msg).get_fields_and_field_types():
        v = getattr(msg, name)
        if isinstance(v, (list, np.ndarray, array.array)) or hasattr(v, '_check_fields'):
            yield v
            if hasattr(v, '_check_fields'):
                yield from _nested(v)
            elif isinstance(v, list):
                for x in v:
                    if hasattr(x, '_check_fields'):
                        yield x
                        yield from _nested(x)


# --- tests ------------------------------------------------------------------------------------
@pytest.mark.parametrize('cls', BUILT, ids=lambda c: c.__name__)
def test_slot_layout(cls):
    """The fast path writes '_' + field into __slots__ and sets _check_fields: the generated
    classes' layout. A message with a new field fails here (and, unset, in the serializer)."""
    fields = list(cls.get_fields_and_field_types())
    assert list(cls.__slots__) == ['_' + f for f in fields] + ['_check_fields']
    assert conv.new_message(cls)._check_fields == cls()._check_fields


def test_time_and_clock_match_constructors():
    rng = np.random.default_rng(7)
    times = [0.0, 0.004, 1e-9, 0.5e-9, 1.5e-9, 2 ** 31 - 1.0, 21.208, 1e9 - 1e-9]
    times += list(rng.random(300) * 1e4) + list(np.arange(0, 6000) * 0.004)
    for t in times:
        t = float(t)
        _same(conv.time_msg(t), ref_time_msg(t), f'time_msg({t!r})')
        assert same_cdr(serialize_message(conv.time_msg(t)), serialize_message(ref_time_msg(t)),
                        Time), t
        _same(conv.clock_msg(t), ref_clock_msg(t), f'clock_msg({t!r})')
        assert same_cdr(serialize_message(conv.clock_msg(t)),
                        serialize_message(ref_clock_msg(t)), Clock), t


@pytest.mark.parametrize('fast, ref', PAIRS, ids=lambda f: f.__name__)
def test_messages_match_constructors(outputs, fast, ref):
    for i, out in enumerate(outputs):
        for stamp in (None, ref_time_msg(out.t + 0.25)):
            a, b = fast(out, stamp), ref(out, stamp)
            assert same_cdr(serialize_message(a), serialize_message(b), type(a)), \
                f'output {i}, stamp {stamp}'
            _same(a, b, f'output {i}: {type(a).__name__}')
            if stamp is not None:
                headers = [t.header for t in a.transforms] if hasattr(a, 'transforms') else [
                    a.header]
                assert all(h.stamp is stamp for h in headers)
            source = [getattr(out, f.name) for f in dataclasses.fields(PlantOutput)]
            for arr in _arrays(a):
                assert not any(isinstance(s, np.ndarray) and np.shares_memory(arr, s)
                               for s in source)


@pytest.mark.parametrize('fast, ref', PAIRS, ids=lambda f: f.__name__)
def test_padding_finder(outputs, fast, ref):
    """cdr_padding covers the alignment gaps only: it ends at the message's end, and changing
    any one data byte of a field is seen outside it."""
    out = outputs[0]
    data = serialize_message(ref(out))
    pad = cdr_padding(data, type(ref(out)))
    for i in range(4, len(data)):
        if i not in pad:
            changed = data[:i] + bytes([data[i] ^ 0x01]) + data[i + 1:]
            try:
                cdr_padding(changed, type(ref(out)))
            except (AssertionError, struct.error):
                continue                # a string or sequence length: the layout breaks
            assert not same_cdr(data, changed, type(ref(out))), i


@pytest.mark.parametrize('fast, ref', PAIRS, ids=lambda f: f.__name__)
def test_messages_share_no_mutable_parts(outputs, fast, ref):
    out = outputs[-1]
    stamp = conv.time_msg(out.t)
    a, b = fast(out, stamp), fast(out, stamp)
    ids_b = {id(x) for x in _nested(b)}
    shared = [x for x in _nested(a) if id(x) in ids_b and x is not stamp]
    assert not shared
    if fast is conv.joint_state_msg:
        a.name.append('extra')
        assert len(b.name) == len(conv.JOINT_NAMES) == 14


def test_write_bag_payloads_match_constructor_built_messages(tmp_path):
    """write_bag (fast conversions, /clock from recorder.clock_cdr) writes, per step and in the
    nodes' order, the bytes of the messages built with the constructors."""
    from mcap.reader import make_reader

    from landair_bringup.execute import write_bag
    from landair_bringup.pure_loop import run_pure
    from landair_bringup.scenario import find_scenario
    from landair_common import topics

    run = find_scenario('slope_landing_10').runs(controllers=['fusion'])[0]
    result = run_pure(run, say=lambda _: None)
    first = next(k for k, r in enumerate(result.records) if r.trajectory is not None)
    result = dataclasses.replace(result, records=result.records[:first + 500])   # (time)
    model = robot_model(PlantParams())
    zero = ref_time_msg(0.0)
    expected = [(topics.ROBOT_DESCRIPTION, 0, String(data=model.urdf())),
                (topics.TF_STATIC, 0, TFMessage(transforms=[
                    _ref_transform(zero, *t) for t in model.transforms({}, fixed=True)]))]
    wheels = WheelAngles()
    for r in result.records:
        out, stamp = r.output, r.state.header.stamp
        ns = stamp.sec * 10 ** 9 + stamp.nanosec
        angles = wheels.update(out.step, out.t, out.wheel_speed)
        pos = dict(zip(conv.FOLD_JOINTS, (float(a) for a in out.arm_fold_angle)))
        pos.update(zip(conv.WHEEL_JOINTS, angles))
        pos.update(zip(conv.STEER_JOINTS, (float(a) for a in out.front_wheel_steer)))
        tf = TFMessage(transforms=[_ref_transform(stamp, 'odom', 'base_link', out.position,
                                                  out.quaternion)]
                       + [_ref_transform(stamp, *t) for t in model.transforms(pos)])
        step = [(topics.CLOCK, Clock(clock=stamp)),
                (topics.SERVO_FEEDBACK, ref_servo_feedback_msg(out, stamp)),
                (topics.ODOM, ref_odometry_msg(out, stamp)), (topics.IMU, ref_imu_msg(out, stamp)),
                (topics.JOINT_STATES, ref_joint_state_msg(out, stamp, angles)),
                (topics.TF, tf if out.step % TF_EVERY == 0 else None),
                (topics.PLANT_STATE, ref_plant_state_msg(out, stamp)),
                (topics.MODE, r.mode), (topics.SERVO_COMMAND, r.servo),
                (topics.TRAJECTORY, r.trajectory), (topics.PLANNER_STATUS, r.status),
                (topics.ACTUATOR_COMMAND, r.command)]
        expected += [(topic, ns, msg) for topic, msg in step if msg is not None]
    _same([r.state for r in result.records],
          [ref_plant_state_msg(r.output, r.state.header.stamp) for r in result.records], 'state')
    bag = write_bag(result, str(tmp_path / 'run.mcap'))
    with open(bag, 'rb') as f:
        written = [(ch.topic, m.log_time, m.publish_time, m.data)
                   for _, ch, m in make_reader(f).iter_messages(log_time_order=False)]
    assert len(written) == len(expected)
    for i, ((topic, ns, msg), (w_topic, log_time, publish_time, data)) in enumerate(
            zip(expected, written)):
        assert (w_topic, log_time, publish_time) == (topic, ns, ns), i
        assert same_cdr(data, serialize_message(msg), type(msg)), (i, topic)
