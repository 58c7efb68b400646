"""Plant rigid-body, rotor, suspension and integrator behaviour against analytic truth."""
import math

import numpy as np
import pytest

from landair_model import geometry
from landair_model.aero import ground_effect_ratio
from landair_model.params import PlantParams, load_plant_params
from landair_model.commands import ActuatorInput, Disturbance, ServoInput
from landair_sim.plant import Plant
from landair_model.terrain import Terrain, TerrainParams

P = PlantParams()
NO_AERO = {'aero': {'linear_drag_xy': 0.0, 'linear_drag_z': 0.0, 'rotational_damping': 0.0,
                    'drag_coefficient': 0.0}}
UNFOLDED_HOLD = ServoInput.hold([0.0] * 4)


def run(plant, n, actuator=None, servo=UNFOLDED_HOLD, disturbance=None):
    actuator = actuator or ActuatorInput.idle()
    disturbance = disturbance or Disturbance.none()
    return [plant.step(actuator, servo, disturbance) for _ in range(n)]


def test_free_fall_matches_the_parabola_to_integrator_accuracy():
    params = load_plant_params(overrides=NO_AERO)
    plant = Plant(params, Terrain())
    z0 = 100.0
    plant.reset(position=(1.0, 2.0, z0), on_ground=False)
    outs = run(plant, 250)                        # 1 s, rotors off, ground ~99 m below
    dt, g = plant.dt_physics, params.gravity
    for out in outs[::25]:
        t = out.t
        n = round(t / dt)
        # semi-implicit Euler with constant acceleration: z_n = z0 - g dt^2 n (n + 1) / 2
        assert out.position[2] == pytest.approx(z0 - g * dt * dt * n * (n + 1) / 2.0, abs=1e-9)
        assert abs(out.position[2] - (z0 - 0.5 * g * t * t)) <= 0.5 * g * t * dt + 1e-9
        assert out.velocity_world[2] == pytest.approx(-g * t, abs=1e-9)
        assert out.position[:2] == pytest.approx([1.0, 2.0], abs=1e-12)
        assert out.specific_force == pytest.approx(np.zeros(3), abs=1e-9)   # weightless
        assert not out.wheel_contact.any()


def test_hover_speed_out_of_ground_effect_holds_altitude():
    plant = Plant(P, Terrain())
    w = P.hover_rotor_speed
    plant.reset(position=(0.0, 0.0, 60.0), on_ground=False, rotor_speed=[w] * 4)
    outs = run(plant, 1250, ActuatorInput(rotor_speed=(w,) * 4))      # 5 s
    last = outs[-1]
    # out of ground effect (z = 60 m: (R/4z)^2 = 2e-6) the thrust sum is the weight
    assert last.rotor_thrust.sum() == pytest.approx(P.mass * P.gravity, rel=1e-5)
    assert last.rotor_thrust == pytest.approx([P.hover_thrust] * 4, rel=1e-5)
    assert last.ground_effect_ratio == pytest.approx(np.ones(4), abs=1e-5)
    assert abs(last.position[2] - 60.0) < 2e-3
    assert np.abs(last.velocity_world).max() < 2e-3
    assert abs(last.roll) < 1e-9 and abs(last.pitch) < 1e-9 and abs(last.yaw) < 1e-9
    assert last.specific_force[2] == pytest.approx(P.gravity, rel=1e-4)


def test_rotor_lag_is_first_order_with_the_motor_time_constant():
    params = load_plant_params(overrides={'rotors.motor_torque_max': 100.0})
    plant = Plant(params, Terrain())
    w0 = params.hover_rotor_speed
    plant.reset(position=(0.0, 0.0, 60.0), on_ground=False, rotor_speed=[w0] * 4)
    w1 = 1.1 * w0
    outs = run(plant, 50, ActuatorInput(rotor_speed=(w1,) * 4))
    tau = params.rotors.motor_time_constant
    for out in outs[::10]:
        expect = w1 + (w0 - w1) * math.exp(-out.t / tau)
        assert out.rotor_speed == pytest.approx([expect] * 4, rel=1e-9)


def test_motor_torque_limit_bounds_the_spin_up():
    plant = Plant(P, Terrain())
    plant.reset(position=(0.0, 0.0, 60.0), on_ground=False)
    outs = run(plant, 25, ActuatorInput(rotor_speed=(P.max_rotor_speed,) * 4))
    # from rest at most (Q_max) / J_r, less the aero drag torque
    w = outs[-1].rotor_speed[0]
    assert w < P.rotors.motor_torque_max / P.rotors.rotor_inertia * outs[-1].t
    assert w > 0.5 * P.rotors.motor_torque_max / P.rotors.rotor_inertia * outs[-1].t


def test_yaw_torque_from_rotor_drag_spins_the_body_the_right_way():
    plant = Plant(load_plant_params(overrides=NO_AERO), Terrain())
    w = P.hover_rotor_speed
    plant.reset(position=(0.0, 0.0, 60.0), on_ground=False, rotor_speed=[w] * 4)
    # speed up the CCW rotors (+1): their reaction turns the body clockwise (negative yaw rate)
    cmd = [w * (1.05 if d > 0 else 0.95) for d in P.spin_direction]
    outs = run(plant, 50, ActuatorInput(rotor_speed=tuple(cmd)))
    assert outs[-1].angular_velocity_body[2] < -1e-3
    assert abs(outs[-1].angular_velocity_body[0]) < 1e-6


def test_static_suspension_deflection_is_supported_weight_over_stiffness():
    # asymmetric axles so the static split matters: the front axle, nearer the CoM, carries more
    params = load_plant_params(overrides={'chassis.wheel_x_front': 0.22,
                                          'chassis.wheel_x_rear': -0.34})
    plant = Plant(params, Terrain())
    plant.reset()
    plant._s = [0.0] * 4            # start out of equilibrium and let the damped corners settle
    last = run(plant, 1250)[-1]                                 # 5 s
    assert np.abs(last.suspension_rate).max() < 1e-6 and np.abs(last.velocity_world).max() < 1e-6
    g, mu_g = params.gravity, params.suspension.unsprung_mass * params.gravity
    weight = params.mass * g
    # split from the CoM position: moment balance about the CoM with the contact points where
    # they are (the body pitches ~1.5 deg nose down because the front springs compress more)
    xc = last.wheel_position[:, 0]                  # flat ground: contact right below the centre
    front_x, rear_x, com_x = xc[0], xc[2], last.position[0]
    front = weight * (rear_x - com_x) / (rear_x - front_x) / 2.0
    rear = weight * (com_x - front_x) / (rear_x - front_x) / 2.0
    assert last.tire_normal_force == pytest.approx([front, front, rear, rear], rel=1e-4)
    assert last.tire_normal_force.sum() == pytest.approx(weight, rel=1e-6)
    # each spring supports its corner's load less the wheel's own weight, along the strut
    cos_p = math.cos(last.pitch)
    supported = (np.array([front, front, rear, rear]) - mu_g) * cos_p
    k = params.suspension.stiffness
    assert last.suspension_stroke == pytest.approx(supported / k, rel=2e-3)
    # and to first order the level-body split of the lever rule holds
    wheels = geometry.wheel_positions_body(params)
    xf, xr = wheels[0, 0], wheels[2, 0]
    level = weight * (-xr) / (xf - xr) / 2.0
    assert last.tire_normal_force[0] == pytest.approx(level, rel=0.03)
    assert last.pitch > 0.0 and last.wheel_contact.all()


def test_reset_on_ground_starts_at_static_equilibrium():
    plant = Plant(P, Terrain())
    first = plant.reset()
    outs = run(plant, 250)
    assert np.abs(outs[-1].position - first.position).max() < 1e-6
    assert outs[-1].suspension_stroke == pytest.approx(first.suspension_stroke, abs=1e-6)


def energy_plant(rate):
    over = dict(NO_AERO)
    # The integrator's energy bounds below were measured with a 1500 N/m strut; the re-derived
    # 4300 N/m one (issue 18) raises the undamped O((omega dt)^2) error ~2.9x at 1 kHz, so these
    # integrator tests keep the spring rate they were measured at (stiffness is not what they
    # test; the 4 kHz comparisons check the order).
    over.update({'suspension': {'damping': 0.0, 'stop_damping': 0.0, 'stiffness': 1500.0},
                 'tires': {'vertical_damping': 0.0, 'low_speed_damping_x': 0.0,
                           'low_speed_damping_y': 0.0},
                 'chassis': {'rolling_resistance': 0.0}})
    params = load_plant_params(overrides=over)
    terrain = Terrain(TerrainParams(friction_flat=0.0, friction_slope=0.0))
    return Plant(params, terrain, physics_rate_hz=rate), params


def energy_drift(rate, drop, tilt, duration=500):
    """Largest |E(t) - E(0)| J over duration control steps after releasing the robot drop m
    above its rest height (struts at full extension) with the given pitch tilt rad."""
    plant, params = energy_plant(rate)
    z_eq = plant.reset().position[2]
    plant.reset(position=(0.0, 0.0, z_eq + drop), on_ground=False)
    plant._q = [0.0, math.sin(tilt / 2.0), 0.0, math.cos(tilt / 2.0)]
    e0 = sum(plant.energy())
    worst = 0.0
    contacts = set()
    for _ in range(duration):
        # energy after every control step (not of the final state only)
        out = plant.step(ActuatorInput.idle(), UNFOLDED_HOLD, Disturbance.none())
        worst = max(worst, abs(sum(plant.energy()) - e0))
        contacts.add(tuple(out.wheel_contact))
    return worst, params.mass * params.gravity * drop, contacts


def test_energy_is_conserved_without_damping_and_friction():
    # a 3 cm drop onto the wheels, bouncing on tires, springs and stops for 2 s with every
    # damping, drag and friction switched off: the symplectic integrator keeps the total
    # energy within 1 % of the drop energy at 1 kHz and the error shrinks with the step
    worst_1k, scale, contacts = energy_drift(1000.0, 0.03, 0.0)
    assert (False,) * 4 in contacts and (True,) * 4 in contacts    # it really bounces
    assert worst_1k < 0.01 * scale
    worst_4k, _, _ = energy_drift(4000.0, 0.03, 0.0)
    assert worst_4k < 0.4 * worst_1k


def test_energy_error_stays_bounded_while_rocking():
    # released with 1.2 deg pitch: it rocks and bounces on the wheels; bounded error (measured
    # 2.8 % of the drop energy after 2 s, 4.7 % after 6 s, 5.1 % after 12 s and the same after
    # 24 s at 1 kHz), shrinking with the step, no drift
    worst_2s, scale, contacts = energy_drift(1000.0, 0.03, 0.02, 500)
    worst_6s, _, _ = energy_drift(1000.0, 0.03, 0.02, 1500)
    worst_24s, _, _ = energy_drift(1000.0, 0.03, 0.02, 6000)
    worst_4k, _, _ = energy_drift(4000.0, 0.03, 0.02, 500)
    assert len(contacts) >= 3                                      # wheels lift and land
    assert worst_6s < 0.06 * scale
    assert worst_24s < 1.2 * worst_6s
    assert worst_4k < 0.4 * worst_2s


def test_energy_components_at_rest():
    plant = Plant(P, Terrain())
    out = plant.reset()
    kin, pot, ela = plant.energy()
    assert kin == 0.0
    sp, tp = P.suspension, P.tires
    expect_ela = sum(0.5 * sp.stiffness * s * s for s in out.suspension_stroke)
    expect_ela += sum(0.5 * f * f / tp.vertical_stiffness for f in out.tire_normal_force)
    assert ela == pytest.approx(expect_ela, rel=1e-6)
    assert pot == pytest.approx(P.mass * P.gravity * out.position[2]
                                + sum(sp.unsprung_mass * P.gravity * s
                                      for s in out.suspension_stroke))


def scripted_run(seed):
    terrain = Terrain(TerrainParams(roughness_class='D', seed=seed, roughness_grid_points=256,
                                    slope_deg=12.0, slope_start=3.0))
    plant = Plant(P, terrain)
    plant.reset(arms='folded')
    rng = np.random.default_rng(seed)
    folded = ServoInput.hold(P.folded_angles)
    rows = []
    for k in range(300):
        act = ActuatorInput(drive_mode=1, wheel_speed=30.0, steering_angle=0.1 * math.sin(k / 40))
        force = rng.normal(0.0, 20.0, 3)
        out = plant.step(act, folded, Disturbance(tuple(force), (0.0, 0.0, 0.5)))
        rows.append(np.concatenate([out.position, out.quaternion, out.suspension_stroke,
                                    out.wheel_speed, out.tire_normal_force, out.rotor_height]))
    return np.array(rows)


def test_determinism_same_seed_gives_bit_identical_arrays():
    a, b = scripted_run(11), scripted_run(11)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, scripted_run(12))


def test_time_is_step_index_times_control_period():
    plant = Plant(P, Terrain(), physics_rate_hz=1000.0, control_rate_hz=250.0)
    assert plant.substeps == 4 and plant.dt_physics == pytest.approx(1e-3)
    assert plant.dt_control == 1.0 / 250.0
    outs = run(plant, 1000)
    assert plant.step_index == 1000 and outs[-1].step == 1000
    assert plant.time == 1000 * (1.0 / 250.0) == outs[-1].t
    assert plant.output() is outs[-1]
    plant.reset()
    assert plant.time == 0.0 and plant.step_index == 0


@pytest.mark.parametrize('fp,fc', [(1000.0, 300.0), (1000.0, 2000.0), (999.0, 250.0)])
def test_physics_rate_must_be_an_integer_multiple_of_the_control_rate(fp, fc):
    with pytest.raises(ValueError, match=r'physics_rate_hz.*control_rate_hz'):
        Plant(P, Terrain(), physics_rate_hz=fp, control_rate_hz=fc)


def test_other_integer_ratios_work():
    plant = Plant(P, Terrain(), physics_rate_hz=2000.0, control_rate_hz=100.0)
    assert plant.substeps == 20


def test_too_coarse_physics_step_is_refused():
    with pytest.raises(ValueError, match='stiffest mode'):
        Plant(P, Terrain(), physics_rate_hz=250.0, control_rate_hz=250.0)


def test_disturbance_force_accelerates_the_com_in_world_frame():
    params = load_plant_params(overrides=NO_AERO)
    plant = Plant(params, Terrain())
    w = params.hover_rotor_speed
    plant.reset(position=(0.0, 0.0, 60.0), on_ground=False, rotor_speed=[w] * 4, yaw=1.0)
    f = (40.0, -20.0, 0.0)
    outs = run(plant, 50, ActuatorInput(rotor_speed=(w,) * 4), disturbance=Disturbance(f))
    t = outs[-1].t
    assert outs[-1].velocity_world[:2] == pytest.approx(np.array(f[:2]) / params.mass * t,
                                                        rel=1e-3)
    assert outs[-1].disturbance_force == pytest.approx(f)


def test_ground_effect_in_the_plant_follows_the_formula_from_rotor_heights():
    terrain = Terrain(TerrainParams(slope_deg=20.0, slope_heading=0.3, slope_start=-10.0))
    plant = Plant(P, terrain)
    w = P.hover_rotor_speed
    out = plant.reset(position=(0.0, 0.0, terrain.height(0.0, 0.0) + 0.55), on_ground=False,
                      rotor_speed=[w] * 4)
    heights = [p[2] - terrain.height(p[0], p[1]) for p in out.rotor_position]
    assert out.rotor_height == pytest.approx(heights)
    assert len(set(np.round(out.ground_effect_ratio, 9))) == 4      # four different ratios
    for z, ratio in zip(heights, out.ground_effect_ratio):
        assert ratio == pytest.approx(1.0 / (1.0 - (P.rotor_radius / (4.0 * z)) ** 2))
    assert out.rotor_thrust == pytest.approx(P.c_T * w * w * out.ground_effect_ratio)
    # the uphill rotors see the ground closer and push harder
    uphill = np.array([math.cos(0.3), math.sin(0.3)])
    order = np.argsort([p[:2] @ uphill for p in out.rotor_position])
    assert np.all(np.diff(out.ground_effect_ratio[order]) > 0.0)


def test_ground_effect_ratio_function():
    r, vi, zmin = 0.33, 7.77, 0.15
    for z in (0.2, 0.5, 1.0, 3.0):
        for v in (0.0, 2.0, 7.77, 20.0):
            expect = 1.0 / (1.0 - (r / (4 * z)) ** 2 / (1.0 + (v / vi) ** 2))
            assert ground_effect_ratio(z, v, r, vi, zmin) == pytest.approx(expect)
    # speed washes the effect out; at V = v_i the excess is roughly halved
    base = ground_effect_ratio(0.3, 0.0, r, vi, zmin) - 1.0
    assert ground_effect_ratio(0.3, vi, r, vi, zmin) - 1.0 == pytest.approx(
        1.0 / (1.0 - 0.5 * (r / 1.2) ** 2) - 1.0)
    assert ground_effect_ratio(0.3, vi, r, vi, zmin) - 1.0 < 0.55 * base
    # clamped below z_min, finite at and below R/4
    at_clamp = ground_effect_ratio(zmin, 0.0, r, vi, zmin)
    assert ground_effect_ratio(0.05, 0.0, r, vi, zmin) == at_clamp
    assert math.isfinite(ground_effect_ratio(-1.0, 0.0, r, vi, zmin))
    assert ground_effect_ratio(100.0, 0.0, r, vi, zmin) == pytest.approx(1.0, abs=1e-5)
    with pytest.raises(ValueError, match='z_min'):
        ground_effect_ratio(1.0, 0.0, r, vi, 0.05)
