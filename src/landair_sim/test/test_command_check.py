"""Command validation names the bad field and never lets a bad value through."""
import math

import pytest

from landair_sim.command_check import (CommandRejected, Limits, check_actuator,
                                       check_disturbance, check_servo)

LIMITS = Limits(max_rotor_speed=500.0, max_drive_torque=12.0, max_wheel_speed=100.0,
                max_steering_angle=0.5, max_fold_angle=1.6)
GOOD = dict(rotor_speed=[300.0, 300.0, 300.0, 300.0], drive_mode=0, drive_torque=1.0,
            wheel_speed=0.0, steering_angle=0.1, brake=0.0)


def test_valid_actuator_command_passes_unchanged():
    speeds, mode, torque, wheel, steer, brake = check_actuator(LIMITS, **GOOD)
    assert speeds == GOOD['rotor_speed'] and (mode, torque, wheel, steer, brake) == (
        0, 1.0, 0.0, 0.1, 0.0)


@pytest.mark.parametrize('field,value,expected', [
    ('rotor_speed', [300.0, math.nan, 300.0, 300.0], r'rotor_speed\[1\]: not finite'),
    ('rotor_speed', [300.0, 300.0, math.inf, 300.0], r'rotor_speed\[2\]: not finite'),
    ('rotor_speed', [300.0, 300.0, 300.0, -1.0], r'rotor_speed\[3\]: negative'),
    ('rotor_speed', [300.0, 900.0, 300.0, 300.0], r'rotor_speed\[1\]: 900 out of range'),
    ('rotor_speed', [300.0, 300.0, 300.0], r'rotor_speed: expected 4 values, got 3'),
    ('drive_mode', 7, 'drive_mode: 7 is neither'),
    ('drive_torque', 50.0, 'drive_torque: 50 out of range'),
    ('steering_angle', math.nan, 'steering_angle: not finite'),
    ('brake', 1.5, r'brake: 1.5 out of range \[0, 1\]'),
])
def test_bad_actuator_field_is_named(field, value, expected):
    cmd = dict(GOOD, **{field: value})
    with pytest.raises(CommandRejected, match=expected) as info:
        check_actuator(LIMITS, **cmd)
    assert info.value.field.startswith(field)


def test_servo_targets_checked_against_the_fold_range():
    assert check_servo(LIMITS, [0.0, 0.0, 1.6, 1.6], [1, 0, 1, 0]) == (
        [0.0, 0.0, 1.6, 1.6], [True, False, True, False])
    with pytest.raises(CommandRejected, match=r'fold_target\[0\]: -0.1 out of range'):
        check_servo(LIMITS, [-0.1, 0.0, 0.0, 0.0], [True] * 4)
    with pytest.raises(CommandRejected, match='lock_engage: expected 4 values'):
        check_servo(LIMITS, [0.0] * 4, [True] * 5)


def test_disturbance_frame_and_magnitude():
    assert check_disturbance((3.0, 4.0, 0.0), (0.0, 0.0, 0.0), 'odom', 10.0, 1.0)[0] == [
        3.0, 4.0, 0.0]
    with pytest.raises(CommandRejected, match="'base_link' is not the world frame"):
        check_disturbance((1.0, 0.0, 0.0), (0.0, 0.0, 0.0), 'base_link', 10.0, 1.0)
    with pytest.raises(CommandRejected, match='force: magnitude above 4 N'):
        check_disturbance((3.0, 4.0, 0.0), (0.0, 0.0, 0.0), 'odom', 4.0, 1.0)
    with pytest.raises(CommandRejected, match='force.y: not finite'):
        check_disturbance((3.0, math.nan, 0.0), (0.0, 0.0, 0.0), '', 4.0, 1.0)
