"""actuator_msg and planner_status_msg build their messages without the generated __init__ (see
landair_control.conversions): the messages equal, field by field and Python type by type, the
ones the constructor and setters build, and serialize and read back the same."""
import numpy as np
import pytest
from builtin_interfaces.msg import Time
from landair_msgs.msg import ActuatorCommand, PlannerStatus
from rclpy.serialization import deserialize_message, serialize_message
from std_msgs.msg import Header

from landair_control import conversions
from landair_sim.plant import DRIVE_TORQUE, DRIVE_WHEEL_SPEED, ActuatorInput


def ref_actuator_msg(command, step, stamp):
    """conversions.actuator_msg as it was: constructor and setters."""
    msg = ActuatorCommand()
    msg.header.stamp = stamp
    msg.step = int(step)
    msg.rotor_speed = [float(w) for w in command.rotor_speed]
    msg.drive_mode = int(command.drive_mode)
    msg.drive_torque = float(command.drive_torque)
    msg.wheel_speed = float(command.wheel_speed)
    msg.steering_angle = float(command.steering_angle)
    msg.brake = float(command.brake)
    return msg


def ref_planner_status_msg(step, stamp, revision, planning, reason):
    msg = PlannerStatus()
    msg.header.stamp = stamp
    msg.step = int(step)
    msg.revision = int(revision)
    msg.planning = bool(planning)
    msg.reason = reason
    return msg


def message_key(msg):
    """Every field, recursively, as (name, type, exact value); raises for an unwritten slot."""
    if hasattr(msg, 'get_fields_and_field_types'):
        return (type(msg).__name__,) + tuple(
            (name, message_key(getattr(msg, '_' + name)))
            for name in msg.get_fields_and_field_types())
    if isinstance(msg, np.ndarray):
        return ('ndarray', msg.dtype.str, msg.shape, msg.tobytes())
    if isinstance(msg, (list, tuple)):
        return (type(msg).__name__,) + tuple(message_key(v) for v in msg)
    return (type(msg).__name__, repr(msg))


def assert_same(fast, ref):
    assert fast == ref
    assert message_key(fast) == message_key(ref)
    assert fast._check_fields == ref._check_fields
    data = serialize_message(fast)   # CDR padding bytes are not initialized: compare read-back
    assert len(data) == len(serialize_message(ref))
    assert deserialize_message(data, type(ref)) == ref


@pytest.mark.parametrize('cls', [ActuatorCommand, PlannerStatus, Header])
def test_slot_layout_the_fast_builders_assume(cls):
    assert set(cls.__slots__) == {'_' + f for f in cls.get_fields_and_field_types()} | {
        '_check_fields'}


def test_actuator_messages_equal_the_constructor_built_ones():
    rng = np.random.default_rng(0)
    for k in range(300):
        speeds = rng.uniform(0.0, 900.0, 4)
        rotor = (tuple(speeds.tolist()), tuple(speeds), speeds, (0.0, 0.0, 0.0, 0.0))[k % 4]
        command = ActuatorInput(
            rotor_speed=rotor, drive_mode=(DRIVE_TORQUE, DRIVE_WHEEL_SPEED)[k % 2],
            drive_torque=float(rng.normal()), wheel_speed=np.float64(rng.normal()),
            steering_angle=(0.0, -0.0, 0.3)[k % 3], brake=(0, 1.0)[k % 2])
        stamp = Time(sec=k, nanosec=4_000_000 * (k % 250))
        assert_same(conversions.actuator_msg(command, k, stamp),
                    ref_actuator_msg(command, k, stamp))


def test_planner_status_messages_equal_the_constructor_built_ones():
    for k, (revision, planning, reason) in enumerate(
            [(0, False, 'not planning in HOVERING'), (3, True, 'trajectory in force'),
             (np.int64(2), np.bool_(True), ''), (0, 0, 'no feasible trajectory')]):
        stamp = Time(sec=k, nanosec=12)
        assert_same(conversions.planner_status_msg(np.uint64(k), stamp, revision, planning,
                                                   reason),
                    ref_planner_status_msg(np.uint64(k), stamp, revision, planning, reason))
