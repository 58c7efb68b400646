"""The plant core's fast paths give the same numbers as the general ones: the inline evaluation
of smooth terrain (Terrain.planar) against calls of Terrain.surface, plain-float input checks
against numpy and integer inputs, the positional PlantOutput against the state it reports, and
geometry.hull_area_floats against convex_hull_area."""
import dataclasses
import math

import numpy as np
import pytest

from landair_model import geometry
from landair_model.params import PlantParams
from landair_sim.plant import (DRIVE_WHEEL_SPEED, ActuatorInput, Disturbance, Plant,
                               PlantOutput, ServoInput)
from landair_model.terrain import Terrain, TerrainParams

P = PlantParams()
FIELDS = [f.name for f in dataclasses.fields(PlantOutput)]


def _flat(out):
    return np.concatenate([np.asarray(getattr(out, k), dtype=float).ravel() for k in FIELDS])


def _called(terrain):
    """The same terrain, evaluated through a plain function (the plant's general path)."""
    own = terrain.surface
    terrain.surface = lambda x, y: own(x, y)
    return terrain


def _run(terrain, start, n, actuator, servo):
    plant = Plant(P, terrain)
    start = dict(start)
    flip = start.pop('flip', False)
    plant.reset(**start)
    if flip:
        plant._q = [1.0, 0.0, 0.0, 0.0]     # on its back (as the bench's upside_down case)
    outs = [_flat(plant.output())]
    for k in range(n):
        outs.append(_flat(plant.step(actuator(k), servo, Disturbance(torque=(0.0, 0.0, 0.0)))))
    return np.array(outs)


W = P.hover_rotor_speed
CASES = {
    'drive flat': (TerrainParams(), dict(arms='folded'), 150,
                   lambda k: ActuatorInput(drive_mode=DRIVE_WHEEL_SPEED, wheel_speed=30.0,
                                           steering_angle=0.2 if k < 80 else -0.1),
                   ServoInput.hold(P.folded_angles)),
    'drive onto a ramp': (TerrainParams(slope_deg=20.0, slope_start=0.5, slope_heading=0.3),
                          dict(arms='folded', yaw=0.3), 300,
                          lambda k: ActuatorInput(drive_mode=DRIVE_WHEEL_SPEED, wheel_speed=40.0),
                          ServoInput.hold(P.folded_angles)),
    'land on a slope': (TerrainParams(slope_deg=25.0, slope_start=-2.0, slope_heading=-0.7),
                        dict(position=(0.0, 0.0, 1.2), on_ground=False, rotor_speed=[W] * 4),
                        300,
                        lambda k: ActuatorInput(rotor_speed=(max(0.0, W * (0.95 - k / 150.0)),)
                                                * 4),
                        ServoInput.hold([0.0] * 4)),
    'upside down on a slope': (TerrainParams(slope_deg=15.0, slope_start=-5.0),
                               dict(position=(0.0, 0.0, 1.6), on_ground=False, flip=True), 250,
                               lambda k: ActuatorInput(), ServoInput((0.6,) * 4, (False,) * 4)),
}


@pytest.mark.parametrize('name', sorted(CASES))
def test_inline_smooth_terrain_is_bit_identical_to_terrain_calls(name):
    tp, start, n, actuator, servo = CASES[name]
    fast = _run(Terrain(tp), start, n, actuator, servo)
    slow = _run(_called(Terrain(tp)), start, n, actuator, servo)
    np.testing.assert_array_equal(fast, slow)


def test_planar_pieces_reproduce_surface():
    assert Terrain(TerrainParams(roughness_class='B')).planar() is None
    t = Terrain(TerrainParams(slope_deg=12.0, slope_heading=1.1, slope_start=-3.0,
                              friction_flat=0.8, friction_slope=0.6))
    ch, sh, d0, tan, mu_flat, mu_slope = t.planar()
    rng = np.random.default_rng(4)
    for x, y in rng.uniform(-20.0, 20.0, (200, 2)).tolist():
        d = x * ch + y * sh - d0
        want = (tan * d, tan * ch, tan * sh, mu_slope) if d > 0.0 else (0.0, 0.0, 0.0, mu_flat)
        assert t.surface(x, y) == want


def test_input_types_give_the_same_step():
    """Plain floats (fast path), numpy scalars and arrays, ints and numpy bools agree."""
    outs = []
    for conv, lock in ((float, (True,) * 4), (np.float64, (np.True_,) * 4),
                       (lambda v: np.array([v])[0], np.array([True] * 4))):
        plant = Plant(P, Terrain())
        plant.reset()
        act = ActuatorInput(rotor_speed=np.array([100.0, 110.0, 120.0, 130.0]) if conv is not
                            float else (100.0, 110.0, 120.0, 130.0),
                            drive_torque=conv(2.0), wheel_speed=conv(0.0),
                            steering_angle=conv(0.1), brake=conv(0.0))
        servo = ServoInput([conv(0.0)] * 4, lock)
        outs.append(_flat(plant.step(act, servo, Disturbance(force=[conv(1.0), 0.0, 0.0]))))
    plant = Plant(P, Terrain())
    plant.reset()
    outs.append(_flat(plant.step(ActuatorInput(rotor_speed=(100, 110, 120, 130), drive_torque=2,
                                               wheel_speed=0, steering_angle=0.1, brake=0),
                                 ServoInput((0, 0, 0, 0), [True] * 4),
                                 Disturbance(force=(1, 0, 0)))))
    for o in outs[1:]:
        np.testing.assert_array_equal(o, outs[0])


@pytest.mark.parametrize('field,value', [('drive_torque', math.inf), ('brake', math.nan),
                                         ('steering_angle', -math.inf)])
def test_fast_path_rejects_non_finite_floats(field, value):
    plant = Plant(P, Terrain())
    plant.reset()
    with pytest.raises(ValueError, match=f'actuator.{field}'):
        plant.step(ActuatorInput(**{field: value}), ServoInput.hold([0.0] * 4), Disturbance())


def test_output_fields_report_their_own_state():
    plant = Plant(P, Terrain())
    plant.reset(arms=(0.3, 0.2, 0.1, 0.4))
    for _ in range(20):
        out = plant.step(ActuatorInput(rotor_speed=(50.0, 60.0, 70.0, 80.0), drive_torque=1.0,
                                       steering_angle=0.2, brake=0.1),
                         ServoInput((0.5, 0.4, 0.3, 0.6), (False,) * 4),
                         Disturbance(force=(1.0, 2.0, 3.0), torque=(0.1, 0.2, 0.3)))
    state = {'position': plant._p, 'quaternion': plant._q, 'velocity_world': plant._v,
             'angular_velocity_body': plant._wv, 'arm_fold_angle': plant._phi,
             'arm_fold_rate': plant._phid, 'lock_pin': plant._pin, 'rotor_speed': plant._om,
             'wheel_speed': plant._wheel, 'suspension_stroke': plant._s,
             'suspension_rate': plant._sd, 'tire_normal_force': plant._fn,
             'arm_tilt_angle': plant._beta, 'arm_tilt_rate': plant._betad,
             'front_wheel_steer': plant._steer, 'disturbance_force': (1.0, 2.0, 3.0),
             'disturbance_torque': (0.1, 0.2, 0.3), 'wheel_contact': plant._contact,
             'pin_engaged': [p >= 1.0 for p in plant._pin],
             'pin_retracted': [p <= 0.0 for p in plant._pin]}
    for name, value in state.items():
        np.testing.assert_array_equal(getattr(out, name), np.asarray(value), err_msg=name)
    assert out.steering_angle == plant._delta and out.total_mass == P.mass
    assert out.span == plant._span and out.projected_area == plant._area
    assert out.t == plant.time and out.step == plant.step_index == 20
    assert out.rotor_position.shape == out.wheel_position.shape == (4, 3)
    np.testing.assert_allclose(out.velocity_body, np.asarray(out.velocity_world) @
                               _rotation(out.quaternion), atol=1e-12)
    assert out.height_above_ground == pytest.approx(out.position[2] - out.terrain_height)


def _rotation(q):
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def test_hull_area_floats_equals_convex_hull_area():
    rng = np.random.default_rng(2)
    for n in (3, 5, 8, 13):
        pts = rng.normal(size=(n, 2))
        assert geometry.hull_area_floats([tuple(p) for p in pts.tolist()]) == \
            geometry.convex_hull_area(pts)
    square = [(0.0, 0.0), (1.0, 0.0), (1.0, 1.0), (0.0, 1.0), (0.5, 0.5)]
    assert geometry.hull_area_floats(square) == 1.0
