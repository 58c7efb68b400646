"""Validation of the commands the plant receives (pure: plain values in, typed verdict out).

A command is accepted whole or rejected whole; a rejection names the first bad field and why.
The plant node holds the last valid command on a rejection and counts rejections per field.
"""
import dataclasses
import math
from landair_model.checks import finite_number


@dataclasses.dataclass(frozen=True)
class Limits:
    max_rotor_speed: float          # rad/s
    max_drive_torque: float         # N m, total at the rear axle, either sign
    max_wheel_speed: float          # rad/s, either sign
    max_steering_angle: float       # rad, either sign
    max_fold_angle: float           # rad, fold servo targets in [min_fold_angle, max_fold_angle]
    min_fold_angle: float = 0.0     # rad


class CommandRejected(ValueError):
    """A command field is invalid. ``field`` names it (e.g. 'rotor_speed[2]')."""

    def __init__(self, field, reason):
        super().__init__(f'{field}: {reason}')
        self.field = field
        self.reason = reason


def _finite(field, value):
    return finite_number(field, value, CommandRejected)


def _in_range(field, value, lo, hi):
    value = _finite(field, value)
    if value < lo or value > hi:
        raise CommandRejected(field, f'{value:.15g} out of range [{lo:g}, {hi:g}]')
    return value


def _vector(field, values, n):
    values = list(values)
    if len(values) != n:
        raise CommandRejected(field, f'expected {n} values, got {len(values)}')
    return values


def check_actuator(limits, rotor_speed, drive_mode, drive_torque, wheel_speed, steering_angle,
                   brake):
    """Validate an actuator command; returns the cleaned values or raises CommandRejected."""
    speeds = _vector('rotor_speed', rotor_speed, 4)
    speeds = [_finite(f'rotor_speed[{i}]', s) for i, s in enumerate(speeds)]
    for i, s in enumerate(speeds):
        if s < 0.0:
            raise CommandRejected(f'rotor_speed[{i}]', f'negative ({s:g} rad/s)')
        _in_range(f'rotor_speed[{i}]', s, 0.0, limits.max_rotor_speed)
    if drive_mode not in (0, 1):
        raise CommandRejected('drive_mode', f'{drive_mode!r} is neither DRIVE_TORQUE (0) nor '
                              'DRIVE_WHEEL_SPEED (1)')
    torque = _in_range('drive_torque', drive_torque, -limits.max_drive_torque,
                       limits.max_drive_torque)
    wheel = _in_range('wheel_speed', wheel_speed, -limits.max_wheel_speed, limits.max_wheel_speed)
    steer = _in_range('steering_angle', steering_angle, -limits.max_steering_angle,
                      limits.max_steering_angle)
    brake = _in_range('brake', brake, 0.0, 1.0)
    return speeds, int(drive_mode), torque, wheel, steer, brake


def check_servo(limits, fold_target, lock_engage):
    """Validate a servo command; returns (fold_target list, lock_engage list)."""
    targets = _vector('fold_target', fold_target, 4)
    targets = [_in_range(f'fold_target[{i}]', t, limits.min_fold_angle, limits.max_fold_angle)
               for i, t in enumerate(targets)]
    locks = _vector('lock_engage', lock_engage, 4)
    return targets, [bool(x) for x in locks]


def check_disturbance(force, torque, frame_id, max_force, max_torque):
    """Validate a disturbance wrench (force in the world frame); returns (force, torque)."""
    if frame_id not in ('', 'odom', 'map'):
        raise CommandRejected('header.frame_id', f"'{frame_id}' is not the world frame 'odom' "
                              '(force at the centre of mass, world axes)')
    f = [_finite(f'force.{a}', v) for a, v in zip('xyz', force)]
    t = [_finite(f'torque.{a}', v) for a, v in zip('xyz', torque)]
    if math.sqrt(sum(x * x for x in f)) > max_force:
        raise CommandRejected('force', f'magnitude above {max_force:g} N')
    if math.sqrt(sum(x * x for x in t)) > max_torque:
        raise CommandRejected('torque', f'magnitude above {max_torque:g} N m')
    return f, t
