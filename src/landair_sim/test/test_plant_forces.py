"""The plant's force modules (landair_sim.forces) run the laws of landair_model.aero and
landair_model.tires, the functions the other tests check: the plant's thrust is c_T Omega^2 times
the aero ground-effect ratio exactly, the tire forces are the tires functions' exactly, and
each law is called by the plant (a spy on the module function), so an inline copy in the plant
fails here."""
import math

import numpy as np
import pytest

from landair_model import aero, tires
from landair_sim.forces.ground import Ground
from landair_sim.forces.suspension import QuarterCars
from landair_model.params import PlantParams
from landair_sim.plant import DRIVE_WHEEL_SPEED, ActuatorInput, Disturbance, Plant, ServoInput
from landair_model.terrain import Terrain, TerrainParams

P = PlantParams()
RP = P.rotors
W = P.hover_rotor_speed
FOLDED = tuple(P.folded_angles)


def _hover_low(velocity=(0.0, 0.0, 0.0)):
    """A plant ~0.2 m above a 20 deg ramp (the four rotors at different heights), rotors at
    four different speeds, with the given CoM velocity (m/s, world), forces evaluated."""
    terrain = Terrain(TerrainParams(slope_deg=20.0, slope_heading=0.3, slope_start=-10.0))
    plant = Plant(P, terrain)
    plant.reset(position=(0.0, 0.0, terrain.height(0.0, 0.0) + 0.45), on_ground=False,
                rotor_speed=[0.9 * W, W, 1.05 * W, 0.95 * W])
    plant._v = list(velocity)
    plant._evaluate()
    return plant, plant._make_output()


@pytest.mark.parametrize('velocity', [(0.0, 0.0, 0.0), (3.0, -1.5, -0.4)])
def test_rotor_thrust_is_c_t_omega_squared_times_the_aero_ground_effect_ratio(velocity):
    plant, out = _hover_low(velocity)
    vx, vy, _ = velocity
    speed = math.hypot(vx, vy)
    v_i = P.hover_induced_velocity
    for i in range(4):
        z, om = out.rotor_height[i], out.rotor_speed[i]
        assert z < 1.0
        reference = aero.ground_effect_ratio(z, speed, RP.radius, v_i, RP.ground_effect_z_min)
        assert reference > 1.005
        # the physics step: the law in its evaluation order, exactly
        ratio = aero.ground_effect_ratio_sq(z, (RP.radius / 4.0) ** 2,
                                            1.0 + (vx * vx + vy * vy) * (1.0 / (v_i * v_i)),
                                            RP.ground_effect_z_min)
        assert plant._thrust[i] == aero.rotor_thrust(RP.c_T, om) * ratio
        assert ratio == pytest.approx(reference, rel=1e-14)
        # the output: ground_effect_ratio's own evaluation, exactly
        assert out.ground_effect_ratio[i] == aero.ground_effect_ratio_s2(
            z, (vx * vx + vy * vy) / (v_i * v_i), RP.radius, RP.ground_effect_z_min)
        assert out.ground_effect_ratio[i] == pytest.approx(reference, rel=1e-14)
        assert out.rotor_thrust[i] == aero.rotor_thrust(RP.c_T, om) * out.ground_effect_ratio[i]
        assert out.rotor_thrust[i] == pytest.approx(RP.c_T * om * om * reference, rel=1e-14)
    if speed == 0.0:
        # ground_effect_ratio_s2 with s2 = 0 is ground_effect_ratio bit for bit
        for z in out.rotor_height:
            assert aero.ground_effect_ratio_s2(z, 0.0, RP.radius, RP.ground_effect_z_min) == \
                aero.ground_effect_ratio(z, 0.0, RP.radius, v_i, RP.ground_effect_z_min)


def test_ground_effect_forms_agree_and_clamp_alike():
    r, vi, zmin = RP.radius, P.hover_induced_velocity, RP.ground_effect_z_min
    for z in (-1.0, 0.05, zmin, 0.2, 0.5, 1.0, 3.0):
        for v in (0.0, 2.0, vi, 20.0):
            ref = aero.ground_effect_ratio(z, v, r, vi, zmin)
            s = v / vi
            assert aero.ground_effect_ratio_s2(z, s * s, r, zmin) == ref
            assert aero.ground_effect_ratio_sq(z, (r / 4.0) ** 2, 1.0 + v * v / (vi * vi),
                                               zmin) == pytest.approx(ref, rel=1e-14)
    assert aero.rotor_drag_torque_pow(RP.c_Q, W) == pytest.approx(
        aero.rotor_drag_torque(RP.c_Q, W), rel=1e-15)


def test_tire_forces_in_the_quarter_car_are_the_tires_laws():
    tp = P.tires
    cars = QuarterCars(P, 1e-3, Ground(Terrain()))
    d = 0.9 * 180.0
    for u, y in ((0.0, 0.0), (0.004, -0.01), (-0.02, 0.03), (0.05, 0.05)):
        fx, fy = tires.deflection_forces(u, y, d, cars.tc)
        # the lateral curve is magic_formula at alpha' = atan(v / sigma_y), bit for bit
        assert fy == d * tires.magic_formula(math.atan(y / tp.relaxation_length_y), tp.B_y,
                                             tp.C_y, tp.E_y)
        assert fy == pytest.approx(tires.lateral_force(
            math.atan(y / tp.relaxation_length_y), 1.0, d, tp), rel=1e-14, abs=1e-12)
        # the longitudinal one at kappa' = u / sigma_x (B kappa' formed as B u / sigma_x)
        kappa = u / tp.relaxation_length_x
        assert fx == pytest.approx(tires.longitudinal_force(kappa, 1.0, d, tp), rel=1e-14,
                                   abs=1e-12)
        # the friction circle is combined_forces' own
        alpha = math.atan(y / tp.relaxation_length_y)
        for damp in (0.0, 120.0, -300.0):
            assert tires.friction_circle(fx + damp, fy, d) == pytest.approx(
                tires.combined_forces(kappa, alpha, 1.0, d, tp, damp_x=damp), rel=1e-13,
                abs=1e-9)


def test_a_wheel_in_contact_gets_exactly_the_tires_forces():
    # one wheel, pressed 5 mm into flat ground, rolling at 3 m/s along body x with slip in
    # the carcass: the quarter car's tire force is friction_circle(deflection_forces(...))
    cars = QuarterCars(P, 1e-3, Ground(Terrain()))
    ident = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
    below = cars.ground.below(0.3, 0.2)
    fn_out, contact = [0.0] * 4, [False] * 4
    u, y = 0.01, -0.004
    v = (3.0, 0.0, 0.0)
    ft, _, _, fx, geo = cars.tire(2, (0.3, 0.2, -0.2), P.chassis.wheel_radius - 0.005, 0.005,
                                  below, 0.0, v, ident, (0.0, 0.0, 0.0), (1.0, 0.0, 1.0, 0.0),
                                  3.0 / P.chassis.wheel_radius, u, y, fn_out, contact)
    assert contact[2] and fn_out[2] == P.tires.vertical_stiffness * 0.005
    d = below[5] * fn_out[2]
    expect = tires.friction_circle(*tires.deflection_forces(u, y, d, cars.tc), d)
    assert 3.0 > P.tires.low_speed             # no low-speed damping at this speed
    assert fx == expect[0]
    # flat ground, wheel along x: (F_x, F_y, F_N) in the world
    assert ft == (expect[0], expect[1], fn_out[2])
    assert geo is not None


def _driving(n=30):
    plant = Plant(P, Terrain(TerrainParams(slope_deg=10.0, slope_start=0.3)))
    plant.reset(arms='folded')
    act = ActuatorInput(drive_mode=DRIVE_WHEEL_SPEED, wheel_speed=30.0, steering_angle=0.2)
    return [plant.step(act, ServoInput.hold(FOLDED), Disturbance.none()) for _ in range(n)]


def _hover(n=10):
    plant = Plant(P, Terrain())
    plant.reset(position=(0.0, 0.0, 0.8), on_ground=False, rotor_speed=[W] * 4)
    act = ActuatorInput(rotor_speed=(1.02 * W, 0.98 * W, W, W))
    return [plant.step(act, ServoInput.hold([0.0] * 4),
                       Disturbance((20.0, 0.0, 0.0))) for _ in range(n)]


def _unlocked_arm(n=200):
    plant = Plant(P, Terrain())
    plant.reset()
    return [plant.step(ActuatorInput(rotor_speed=(0.8 * W,) * 4, brake=1.0),
                       ServoInput((0.0,) * 4, (False, True, True, True)), Disturbance.none())
            for _ in range(n)]


@pytest.mark.parametrize('module, name, run', [
    (aero, 'ground_effect_ratio_sq', _hover),
    (aero, 'ground_effect_ratio_s2', _hover),
    (aero, 'rotor_thrust', _hover),
    (aero, 'rotor_drag_torque', _hover),
    (aero, 'rotor_drag_torque_pow', _unlocked_arm),
    (tires, 'deflection_forces', _driving),
    (tires, 'magic_formula_scaled', _driving),
    (tires, 'friction_circle', _driving),
])
def test_the_plant_calls_the_law_and_a_changed_law_changes_the_plant(
        monkeypatch, module, name, run):
    reference = run()
    law = getattr(module, name)
    calls = []

    def scaled(*args):
        calls.append(1)
        out = law(*args)
        return tuple(0.8 * x for x in out) if isinstance(out, tuple) else 0.8 * out

    monkeypatch.setattr(module, name, scaled)
    changed = run()
    assert calls, f'the plant does not call {module.__name__}.{name}'
    assert any(not np.array_equal(_state(a), _state(b)) for a, b in zip(reference, changed))


def _state(out):
    return np.concatenate([out.position, out.quaternion, out.rotor_thrust, out.rotor_speed,
                           out.arm_fold_angle, out.arm_tilt_angle, out.wheel_speed])
