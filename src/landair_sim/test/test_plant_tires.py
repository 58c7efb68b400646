"""Tires and chassis: magic formula against its closed form, friction circle, and the plant's
ground behaviour against analytic mechanics (parked, braked on a slope, sliding, rolling)."""
import math

import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from landair_model import tires
from landair_model.params import PlantParams, load_plant_params
from landair_sim.plant import (DRIVE_TORQUE, DRIVE_WHEEL_SPEED, ActuatorInput, Disturbance,
                               Plant, ServoInput)
from landair_model.terrain import Terrain, TerrainParams

P = PlantParams()
TP = P.tires
FOLDED = ServoInput.hold(P.folded_angles)
NO_AERO = {'aero.linear_drag_xy': 0.0, 'aero.linear_drag_z': 0.0,
           'aero.rotational_damping': 0.0, 'aero.drag_coefficient': 0.0}


def mf_reference(x, b, c, d, e):
    x = np.asarray(x, dtype=float)
    return d * np.sin(c * np.arctan(b * x - e * (b * x - np.arctan(b * x))))


def test_lateral_force_curve_is_the_magic_formula():
    fz, mu = 55.0, 0.9
    alphas = np.linspace(-0.8, 0.8, 161)
    got = [tires.lateral_force(a, fz, mu, TP) for a in alphas]
    assert got == pytest.approx(mf_reference(alphas, TP.B_y, TP.C_y, mu * fz, TP.E_y),
                                rel=1e-12, abs=1e-12)
    # odd, zero at zero, cornering stiffness B C D at the origin
    assert tires.lateral_force(0.0, fz, mu, TP) == 0.0
    eps = 1e-7
    slope = (tires.lateral_force(eps, fz, mu, TP) - tires.lateral_force(-eps, fz, mu, TP)) / (
        2 * eps)
    assert slope == pytest.approx(TP.B_y * TP.C_y * mu * fz, rel=1e-6)


@pytest.mark.parametrize('b,c,e', [(TP.B_y, TP.C_y, TP.E_y), (TP.B_x, TP.C_x, TP.E_x),
                                   (10.0, 1.9, 0.97), (6.0, 1.3, -0.5)])
def test_peak_value_is_d_at_the_analytic_slip(b, c, e):
    d = 0.9 * 55.0
    res = minimize_scalar(lambda x: -mf_reference(x, b, c, d, e), bounds=(0.0, 2.0),
                          method='bounded', options={'xatol': 1e-10})
    x_peak = tires.magic_formula_peak_slip(b, c, e)
    assert x_peak == pytest.approx(res.x, abs=1e-5)
    assert d * tires.magic_formula(x_peak, b, c, e) == pytest.approx(d, rel=1e-12)
    assert -res.fun == pytest.approx(d, rel=1e-9)
    # defining equation of the peak
    bx = b * x_peak
    assert bx - e * (bx - math.atan(bx)) == pytest.approx(math.tan(math.pi / (2 * c)))


def test_longitudinal_curve_and_locked_wheel_value():
    fz, mu = 50.0, 0.7
    for k in (-1.0, -0.2, 0.05, 0.3):
        assert tires.longitudinal_force(k, fz, mu, TP) == pytest.approx(
            mf_reference(k, TP.B_x, TP.C_x, mu * fz, TP.E_x))


def test_friction_circle_limits_the_combination():
    fz, mu = 60.0, 0.8
    cap = mu * fz
    for kappa, alpha in [(0.1, 0.2), (1.0, 0.5), (-0.3, -0.05), (0.0, 0.3), (0.04, 0.0)]:
        fx, fy = tires.combined_forces(kappa, alpha, fz, mu, TP)
        assert fx == pytest.approx(tires.longitudinal_force(kappa, fz, mu, TP))
        assert math.hypot(fx, fy) <= cap * (1 + 1e-12)
        assert abs(fy) <= math.sqrt(max(cap ** 2 - fx ** 2, 0.0)) + 1e-12
        pure = tires.lateral_force(alpha, fz, mu, TP)
        assert abs(fy) <= abs(pure) + 1e-12
    # with a large damping term the longitudinal force saturates at mu F_N, lateral then 0
    fx, fy = tires.combined_forces(0.0, 0.3, fz, mu, TP, damp_x=1e4)
    assert fx == pytest.approx(cap) and fy == pytest.approx(0.0, abs=1e-6)


def settle(plant, n, act=None, servo=FOLDED):
    act = act or ActuatorInput.idle()
    return [plant.step(act, servo, Disturbance.none()) for _ in range(n)]


def test_parked_car_is_still_and_does_not_jitter():
    plant = Plant(P, Terrain())
    start = plant.reset(arms='folded')
    outs = settle(plant, 1250)                                     # 5 s, no brakes
    # reset places it at the model's static equilibrium (slightly pitched: folding moved the
    # CoM 3 mm forward), so it stays: round-off motion only, no creep, no limit cycle
    v = np.array([np.abs(o.velocity_world).max() for o in outs])
    w = np.array([np.abs(o.wheel_speed).max() for o in outs])
    assert v.max() < 1e-12 and w.max() < 1e-10
    assert np.abs(outs[-1].position - start.position).max() < 1e-12
    # and a push settles back to rest without jitter: after 1 N s along x it rolls, then
    # rolling resistance and the tire damping bring it to a stop, monotonically
    plant._v = [0.05, 0.0, 0.0]
    outs = settle(plant, 1250)
    vx = np.array([o.velocity_world[0] for o in outs])
    assert np.abs(vx[-1]) < 1e-4
    assert np.all(np.abs(vx[250:]) <= np.abs(vx[250]) + 1e-9)


def test_braked_car_holds_on_a_10_degree_slope():
    terrain = Terrain(TerrainParams(slope_deg=10.0, slope_start=-50.0))
    plant = Plant(P, terrain)
    plant.reset(arms='folded')
    brake = ActuatorInput(brake=1.0)
    outs = settle(plant, 1500, brake)                              # 6 s
    # after the first second (tires and springs take up the slope load) it must stay put
    p1, p6 = outs[249].position, outs[-1].position
    assert np.linalg.norm(p6 - p1) < 1e-3                          # < 1 mm in 5 s
    assert np.abs(outs[-1].velocity_world).max() < 1e-5
    assert np.all(outs[-1].wheel_speed == 0.0)                     # brakes hold exactly
    # the tires carry the slope: sum of normal forces = m g cos(theta)
    assert outs[-1].tire_normal_force.sum() == pytest.approx(
        P.mass * P.gravity * math.cos(math.radians(10.0)), rel=0.02)


def test_braked_car_slides_on_a_steep_low_friction_slope():
    theta, mu = math.radians(30.0), 0.3
    params = load_plant_params(overrides=NO_AERO)
    terrain = Terrain(TerrainParams(slope_deg=30.0, slope_start=-200.0, friction_flat=mu,
                                    friction_slope=mu))
    plant = Plant(params, terrain)
    plant.reset(arms='folded')
    outs = settle(plant, 500, ActuatorInput(brake=1.0))           # 2 s
    speed = np.array([np.linalg.norm(o.velocity_world) for o in outs])
    assert np.all(outs[-1].wheel_speed == 0.0)                     # locked wheels
    # locked wheels slide at slip ratio -1: friction mu * |MF(-1)| (the formula's slide value)
    mu_slide = mu * abs(tires.magic_formula(-params.tires.max_slip_ratio, params.tires.B_x,
                                            params.tires.C_x, params.tires.E_x))
    expect = params.gravity * (math.sin(theta) - mu_slide * math.cos(theta))
    accel = (speed[-1] - speed[250]) / (outs[-1].t - outs[250].t)
    assert accel == pytest.approx(expect, rel=0.02)
    # and it is much less than the frictionless g sin(theta), more than with the peak mu
    assert accel < params.gravity * math.sin(theta)
    assert accel > params.gravity * (math.sin(theta) - mu * math.cos(theta))
    # downhill, along the slope
    v = outs[-1].velocity_world
    assert v[0] < 0.0 and v[2] < 0.0 and v[2] / v[0] == pytest.approx(math.tan(theta), rel=0.02)


def test_unbraked_car_rolls_down_with_the_rolling_body_acceleration():
    theta = math.radians(8.0)
    params = load_plant_params(overrides=NO_AERO)
    terrain = Terrain(TerrainParams(slope_deg=8.0, slope_start=-200.0))
    plant = Plant(params, terrain)
    plant.reset(arms='folded')
    outs = settle(plant, 500)
    speed = np.array([np.linalg.norm(o.velocity_world) for o in outs])
    g, m, r = params.gravity, params.mass, params.chassis.wheel_radius
    j = params.chassis.wheel_inertia
    # m a = m g sin - c_rr m g cos, with the wheels' rotational inertia 4 J / r^2 added
    expect = g * m * (math.sin(theta) - params.chassis.rolling_resistance * math.cos(theta)) / (
        m + 4.0 * j / r ** 2)
    accel = (speed[-1] - speed[250]) / (outs[-1].t - outs[250].t)
    assert accel == pytest.approx(expect, rel=0.02)
    # rolling, not sliding: wheel speed ~ ground speed / r
    assert outs[-1].wheel_speed == pytest.approx([-speed[-1] / r] * 4, rel=0.02)


def test_drive_torque_accelerates_with_force_torque_over_radius():
    params = load_plant_params(overrides=NO_AERO)
    plant = Plant(params, Terrain())
    plant.reset(arms='folded')
    torque = 6.0
    outs = settle(plant, 250, ActuatorInput(drive_mode=DRIVE_TORQUE, drive_torque=torque))
    g, m, r = params.gravity, params.mass, params.chassis.wheel_radius
    j = params.chassis.wheel_inertia
    v1, v2 = outs[100].velocity_world[0], outs[-1].velocity_world[0]
    accel = (v2 - v1) / (outs[-1].t - outs[100].t)
    # the motor's available torque fades with wheel speed; here it still exceeds the command
    w_max = outs[-1].wheel_speed[2]
    assert torque < params.chassis.drive_torque_max * (1 - w_max
                                                       / params.chassis.drive_no_load_speed)
    expect = (torque / r - params.chassis.rolling_resistance * m * g) / (m + 4.0 * j / r ** 2)
    assert accel == pytest.approx(expect, rel=0.03)
    assert outs[-1].wheel_speed[0] < outs[-1].wheel_speed[2]      # rear-wheel drive slips a bit


def test_wheel_speed_mode_tracks_the_target():
    plant = Plant(P, Terrain())
    plant.reset(arms='folded')
    outs = settle(plant, 1500, ActuatorInput(drive_mode=DRIVE_WHEEL_SPEED, wheel_speed=40.0))
    last = outs[-1]
    assert last.wheel_speed[2:] == pytest.approx([40.0, 40.0], rel=1e-3)
    assert last.velocity_world[0] == pytest.approx(40.0 * P.chassis.wheel_radius, rel=0.02)


def test_low_speed_cornering_follows_the_ackermann_geometry():
    plant = Plant(P, Terrain())
    plant.reset(arms='folded')
    delta = 0.1
    act = ActuatorInput(drive_mode=DRIVE_WHEEL_SPEED, wheel_speed=20.0, steering_angle=delta)
    last = settle(plant, 1500, act)[-1]                            # 6 s, ~2 m/s
    speed = np.linalg.norm(last.velocity_world[:2])
    # neutral steer (equal axles and tires): yaw rate = v / R, R = wheelbase / tan(delta)
    assert last.angular_velocity_body[2] == pytest.approx(speed * math.tan(delta) / P.wheelbase,
                                                          rel=0.03)
    assert last.steering_angle == pytest.approx(delta)
    left, right = last.front_wheel_steer
    assert left > delta > right > 0.0


def test_brakes_stop_a_moving_car_within_the_friction_limit():
    plant = Plant(P, Terrain())
    plant.reset(arms='folded')
    settle(plant, 750, ActuatorInput(drive_mode=DRIVE_WHEEL_SPEED, wheel_speed=30.0))
    outs = settle(plant, 1250, ActuatorInput(brake=1.0))
    speeds = np.array([o.velocity_world[0] for o in outs])
    decel = -np.diff(speeds) / plant.dt_control
    # never more than the friction of the normal force the tires have (it varies in the dive)
    grip = np.array([0.9 * o.tire_normal_force.sum() for o in outs[:-1]]) / P.mass
    assert np.all(decel <= grip * 1.03 + 0.3)
    assert decel.max() > 0.6 * P.gravity                          # and the brakes really bite
    # the tall, short robot pitches onto its front wheels under full braking (rear unloads)
    assert min(o.tire_normal_force[2] for o in outs) < 0.2 * outs[0].tire_normal_force[2]
    # stopped, the pitch rocking on tires and springs dies out within the 5 s
    assert abs(speeds[-1]) < 1e-4 and np.all(outs[-1].wheel_speed == 0.0)
