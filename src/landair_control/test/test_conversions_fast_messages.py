"""actuator_msg and planner_status_msg build their messages without the generated __init__ (see
landair_control.conversions): the messages equal, field by field and Python type by type, the
ones the constructor and setters build, and serialize and read back the same."""
import numpy as np
import pytest
from builtin_interfaces.msg import Time
from landair_msgs.msg import ActuatorCommand, PlannerStatus
from std_msgs.msg import Header

from landair_control import conversions
from landair_model.commands import DRIVE_TORQUE, DRIVE_WHEEL_SPEED, ActuatorInput
from landair_common.testing import assert_same_message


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
        assert_same_message(conversions.actuator_msg(command, k, stamp),
                            ref_actuator_msg(command, k, stamp))


def test_planner_status_messages_equal_the_constructor_built_ones():
    for k, (revision, planning, reason) in enumerate(
            [(0, False, 'not planning in HOVERING'), (3, True, 'trajectory in force'),
             (np.int64(2), np.bool_(True), ''), (0, 0, 'no feasible trajectory')]):
        stamp = Time(sec=k, nanosec=12)
        step = np.uint64(k)
        assert_same_message(
            conversions.planner_status_msg(step, stamp, revision, planning, reason),
            ref_planner_status_msg(step, stamp, revision, planning, reason))
