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


# -- HeldInputs: what the plant node and the pure loop hold between commands -------------------

def _actuator(**kw):
    from types import SimpleNamespace
    return SimpleNamespace(**dict(GOOD, **kw))


def test_held_inputs_keep_the_last_valid_command_and_name_the_bad_field():
    import numpy as np

    from landair_sim.held_inputs import HeldInputs
    from landair_model.params import PlantParams
    params = PlantParams()
    held = HeldInputs(params, params.folded_angles)
    # Before any command: rotors idle, the arms held where they are with pins engaged.
    assert list(held.actuator.rotor_speed) == [0.0] * 4
    assert np.array_equal(held.servo.fold_target, params.folded_angles)
    assert held.servo.lock_engage.all()
    held.accept_actuator(_actuator())
    assert list(held.actuator.rotor_speed) == GOOD['rotor_speed']
    with pytest.raises(CommandRejected, match=r'rotor_speed\[2\]: not finite'):
        held.accept_actuator(_actuator(rotor_speed=[300.0, 300.0, math.nan, 300.0]))
    assert list(held.actuator.rotor_speed) == GOOD['rotor_speed']     # nothing half-applied
    limit = params.max_rotor_speed
    with pytest.raises(CommandRejected, match=r'rotor_speed\[0\]'):
        held.accept_actuator(_actuator(rotor_speed=[limit + 1.0, 0.0, 0.0, 0.0]))
    from types import SimpleNamespace
    with pytest.raises(CommandRejected, match='fold_target: expected 4 values, got 2'):
        held.accept_servo(SimpleNamespace(fold_target=[0.0, 0.0], lock_engage=[True] * 4))
    held.accept_servo(SimpleNamespace(fold_target=[0.0] * 4, lock_engage=[False] * 4))
    assert not held.servo.lock_engage.any() and not held.servo.fold_target.any()


def test_held_inputs_scenario_force_acts_in_its_window_with_the_seeded_direction():
    import numpy as np

    from landair_sim.held_inputs import HeldInputs
    from landair_model.params import PlantParams
    from landair_sim.plant import random_disturbance
    params = PlantParams()
    held = HeldInputs(params, np.zeros(4), seed=7, disturbance_force=60.0,
                      disturbance_start=2.0, disturbance_duration=5.0)
    expected = random_disturbance(np.random.default_rng(7), 60.0)
    assert np.linalg.norm(expected) == pytest.approx(60.0)
    for t, on in ((1.999, False), (2.0, True), (6.999, True), (7.0, False)):
        assert np.array_equal(held.scenario_force(t), expected if on else np.zeros(3)), t
    forever = HeldInputs(params, np.zeros(4), seed=7, disturbance_force=60.0)
    assert np.array_equal(forever.scenario_force(1e6), expected)
    assert not HeldInputs(params, np.zeros(4), seed=7).scenario_force(3.0).any()


def test_disturbance_until_touchdown_ends_at_the_first_four_wheel_contact_after_the_start():
    import numpy as np

    from landair_sim.held_inputs import HeldInputs
    from landair_model.params import PlantParams
    from landair_sim.plant import random_disturbance
    params = PlantParams()
    held = HeldInputs(params, np.zeros(4), seed=3, disturbance_force=80.0,
                      disturbance_start=2.0, until_touchdown=True)
    expected = random_disturbance(np.random.default_rng(3), 80.0)
    down, up, one = [True] * 4, [False] * 4, [True, False, True, False]
    # Parked before the onset (all four down): nothing, and the window is not closed by it.
    assert not held.scenario_force(1.0, down).any()
    for t, contact, on in ((2.0, up, True), (3.0, one, True), (3.5, down, False),
                           (3.6, up, False), (9.0, up, False)):
        assert np.array_equal(held.scenario_force(t, contact),
                              expected if on else np.zeros(3)), t
    assert held.disturbance_end == 3.5
    # Without until_touchdown the contact is ignored.
    plain = HeldInputs(params, np.zeros(4), seed=3, disturbance_force=80.0,
                       disturbance_start=2.0)
    assert np.array_equal(plain.scenario_force(3.5, down), expected)
