"""Bad input to the plant core raises ValueError naming the field; random disturbances are
uniform on the sphere; the state is untouched by a rejected step."""
import math

import numpy as np
import pytest
from scipy import stats

from landair_model.params import PlantParams
from landair_sim.plant import (ActuatorInput, Disturbance, Plant, ServoInput,
                               random_disturbance)
from landair_model.terrain import Terrain

P = PlantParams()
GOOD_SERVO = ServoInput.hold([0.0] * 4)


@pytest.fixture()
def plant():
    p = Plant(P, Terrain())
    p.reset()
    return p


@pytest.mark.parametrize('kwargs,field', [
    ({'rotor_speed': (1.0, 2.0, 3.0)}, 'actuator.rotor_speed'),
    ({'rotor_speed': np.zeros((4, 1))}, 'actuator.rotor_speed'),
    ({'rotor_speed': (0.0, math.nan, 0.0, 0.0)}, 'actuator.rotor_speed'),
    ({'rotor_speed': (0.0, 0.0, math.inf, 0.0)}, 'actuator.rotor_speed'),
    ({'rotor_speed': (0.0, 0.0, -1.0, 0.0)}, 'actuator.rotor_speed[2]'),
    ({'rotor_speed': (0.0, 0.0, 0.0, 1e4)}, 'actuator.rotor_speed[3]'),
    ({'rotor_speed': 'fast'}, 'actuator.rotor_speed'),
    ({'drive_mode': 2}, 'actuator.drive_mode'),
    ({'drive_mode': True}, 'actuator.drive_mode'),
    ({'drive_torque': math.nan}, 'actuator.drive_torque'),
    ({'drive_torque': 13.0}, 'actuator.drive_torque'),
    ({'wheel_speed': -1e3}, 'actuator.wheel_speed'),
    ({'steering_angle': 0.6}, 'actuator.steering_angle'),
    ({'steering_angle': None}, 'actuator.steering_angle'),
    ({'brake': 1.5}, 'actuator.brake'),
    ({'brake': -math.inf}, 'actuator.brake'),
])
def test_bad_actuator_input_raises_naming_the_field(plant, kwargs, field):
    before = plant.output()
    with pytest.raises(ValueError) as info:
        plant.step(ActuatorInput(**kwargs), GOOD_SERVO, Disturbance.none())
    assert field in str(info.value)
    assert plant.step_index == 0 and plant.output() is before


@pytest.mark.parametrize('servo,field', [
    (ServoInput((0.0, 0.0, 0.0), (True,) * 4), 'servo.fold_target'),
    (ServoInput((0.0, math.nan, 0.0, 0.0), (True,) * 4), 'servo.fold_target'),
    (ServoInput((0.0, 0.0, -0.1, 0.0), (True,) * 4), 'servo.fold_target[2]'),
    (ServoInput((0.0, 0.0, 0.0, 3.0), (True,) * 4), 'servo.fold_target[3]'),
    (ServoInput((0.0,) * 4, (True, True, True)), 'servo.lock_engage'),
    (ServoInput((0.0,) * 4, (1, 0, 1, 1)), 'servo.lock_engage'),
])
def test_bad_servo_input_raises_naming_the_field(plant, servo, field):
    with pytest.raises(ValueError) as info:
        plant.step(ActuatorInput.idle(), servo, Disturbance.none())
    assert field in str(info.value)


@pytest.mark.parametrize('dist,field', [
    (Disturbance((0.0, 0.0)), 'disturbance.force'),
    (Disturbance((0.0, math.nan, 0.0)), 'disturbance.force'),
    (Disturbance((0.0, 0.0, 0.0), (math.inf, 0.0, 0.0)), 'disturbance.torque'),
    (Disturbance((0.0, 0.0, 0.0), np.zeros((3, 3))), 'disturbance.torque'),
])
def test_bad_disturbance_raises_naming_the_field(plant, dist, field):
    with pytest.raises(ValueError) as info:
        plant.step(ActuatorInput.idle(), GOOD_SERVO, dist)
    assert field in str(info.value)


def test_wrong_input_types_raise(plant):
    with pytest.raises(ValueError, match='ActuatorInput'):
        plant.step({'rotor_speed': (0.0,) * 4}, GOOD_SERVO, Disturbance.none())
    with pytest.raises(ValueError, match='ServoInput'):
        plant.step(ActuatorInput.idle(), None, Disturbance.none())
    with pytest.raises(ValueError, match='Disturbance'):
        plant.step(ActuatorInput.idle(), GOOD_SERVO, (0.0, 0.0, 0.0))


def test_numpy_inputs_are_accepted(plant):
    out = plant.step(ActuatorInput(rotor_speed=np.zeros(4)),
                     ServoInput(np.zeros(4), np.ones(4, dtype=bool)),
                     Disturbance(np.zeros(3), np.zeros(3)))
    assert out.step == 1


def test_fold_targets_at_the_folded_angle_within_float_slack_are_accepted(plant):
    plant.step(ActuatorInput.idle(), ServoInput(tuple(a + 1e-10 for a in P.folded_angles),
                                                (False,) * 4), Disturbance.none())


@pytest.mark.parametrize('kwargs,needle', [
    ({'position': (0.0, 0.0, 1.0)}, 'on_ground'),
    ({'position': (0.0, 0.0, None), 'on_ground': False}, 'required'),
    ({'position': (0.0, math.nan, None)}, 'position[1]'),
    ({'position': (0.0, 0.0)}, 'position'),
    ({'arms': 'half'}, 'arms'),
    ({'arms': (0.0, 0.0, 0.0, 9.0)}, 'arms[3]'),
    ({'yaw': math.inf}, 'yaw'),
    ({'position': (0.0, 0.0, 5.0), 'on_ground': False, 'rotor_speed': (1e4,) * 4},
     'rotor_speed[0]'),
])
def test_bad_reset_arguments_raise(kwargs, needle):
    plant = Plant(P, Terrain())
    with pytest.raises(ValueError) as info:
        plant.reset(**kwargs)
    assert needle in str(info.value)


def test_constructor_checks_its_arguments():
    with pytest.raises(ValueError, match='PlantParams'):
        Plant({'mass': 20.0}, Terrain())
    with pytest.raises(ValueError, match='Terrain'):
        Plant(P, None)
    with pytest.raises(ValueError, match='physics_rate_hz'):
        Plant(P, Terrain(), physics_rate_hz=math.nan)


def test_random_disturbance_is_uniform_on_the_sphere_with_the_given_magnitude():
    rng = np.random.default_rng(2024)
    forces = np.array([random_disturbance(rng, 60.0) for _ in range(4000)])
    assert np.linalg.norm(forces, axis=1) == pytest.approx(np.full(4000, 60.0))
    unit = forces / 60.0
    # Archimedes: each coordinate of a uniform point on the sphere is uniform on [-1, 1]
    for k in range(3):
        assert stats.kstest(unit[:, k], 'uniform', args=(-1.0, 2.0)).pvalue > 1e-3
    # azimuth uniform as well
    az = np.arctan2(unit[:, 1], unit[:, 0])
    assert stats.kstest(az, 'uniform', args=(-math.pi, 2 * math.pi)).pvalue > 1e-3
    # seeded: the same generator state gives the same forces
    again = np.array([random_disturbance(np.random.default_rng(2024), 60.0)])
    assert again[0] == pytest.approx(forces[0])


def test_random_disturbance_rejects_bad_arguments():
    with pytest.raises(ValueError, match='rng'):
        random_disturbance(np.random.RandomState(1), 10.0)
    with pytest.raises(ValueError, match='magnitude'):
        random_disturbance(np.random.default_rng(1), -1.0)
