"""Body and rotor-hub contact with the terrain, wheel contact and the upright flag, against
statics (force and moment balance on the contact points), Coulomb sliding and energy."""
import math

import numpy as np
import pytest

from landair_model import geometry
from landair_model.params import PlantParams, load_plant_params
from landair_model.commands import ActuatorInput, Disturbance, ServoInput
from landair_sim.plant import Plant, _rot
from landair_model.terrain import Terrain, TerrainParams

P = PlantParams()
FOLDED = np.array(P.folded_angles)
NO_AERO = {'aero': {'linear_drag_xy': 0.0, 'linear_drag_z': 0.0, 'rotational_damping': 0.0,
                    'drag_coefficient': 0.0}}
# 180 deg about body x: roof down
UPSIDE_DOWN = [1.0, 0.0, 0.0, 0.0]


def run(plant, n, servo, actuator=None):
    actuator = actuator or ActuatorInput.idle()
    return [plant.step(actuator, servo, Disturbance.none()) for _ in range(n)]


def contact_points_world(plant):
    """(12,3) m: body box corners and rotor hubs in the world."""
    r = np.array(_rot(plant._q))
    return plant.contact_points_body() @ r.T + np.array(plant._p)


def drop(params, terrain, arms, quaternion, clearance, position=(0.0, 0.0), rate=1000.0):
    """A plant released at rest with the given attitude, its lowest contact point clearance m
    above the terrain under the CoM."""
    plant = Plant(params, terrain, physics_rate_hz=rate)
    plant.reset(position=(position[0], position[1], 10.0), on_ground=False, arms=arms)
    plant._q = list(quaternion)
    low = contact_points_world(plant)[:, 2].min() - plant._p[2]
    plant._p[2] = terrain.height(*position) + clearance - low
    return plant


def test_robot_dropped_upside_down_rests_on_its_roof_corners():
    plant = drop(P, Terrain(), 'unfolded', UPSIDE_DOWN, 0.3)
    outs = run(plant, 750, ServoInput.hold([0.0] * 4))                # 3 s
    last = outs[-1]
    weight = P.mass * P.gravity
    assert np.abs(last.velocity_world).max() < 1e-6
    assert np.abs(last.angular_velocity_body).max() < 1e-6
    # it stands on the body, not on its wheels
    assert last.body_contact and not last.wheel_contact.any()
    assert np.all(last.tire_normal_force == 0.0)
    assert last.body_contact_force == pytest.approx(weight, rel=1e-6)
    assert last.tilt == pytest.approx(math.pi, abs=1e-6) and not last.upright
    # the four roof corners carry a quarter of the weight each (the unfolded CoM is centred)
    # and sink by that over the contact stiffness; the CoM sits at its distance from the roof
    com_z = geometry.com_chassis(P, np.zeros(4))[2]
    pen = weight / 4.0 / P.contact.stiffness
    roof = P.body.height / 2.0 - com_z
    assert last.position[2] == pytest.approx(roof - pen, abs=1e-9)
    z = np.sort(contact_points_world(plant)[:, 2])
    assert z[:4] == pytest.approx([-pen] * 4, abs=1e-9)
    assert z[4] > 0.02                                  # the hubs hang 25 mm above the ground
    # the wheels point up and stay far from the ground
    assert np.all(last.wheel_position[:, 2] > 0.3)


def test_folded_robot_upside_down_rests_on_its_front_corners_and_folded_front_hubs():
    # folded, the front arms tilt 20 deg up, so their hubs (now pointing backwards) stick out
    # above the roof: upside down the robot lies on the facet of its side outline through the
    # front roof corners and those hubs, the facet above the CoM
    plant = drop(P, Terrain(), 'folded', UPSIDE_DOWN, 0.2)
    last = run(plant, 750, ServoInput.hold(FOLDED))[-1]
    hub = geometry.tip_positions_chassis(P, FOLDED)[0]
    hx, hz = P.body.length / 2.0, P.body.height / 2.0
    facet = math.atan2(hub[2] - hz, hx - hub[0])
    com_x = geometry.com_chassis(P, FOLDED)[0]
    assert hub[0] < com_x < hx                           # the CoM is above the facet: stable
    assert last.tilt == pytest.approx(math.pi - facet, abs=2e-3)
    assert np.abs(last.velocity_world).max() < 1e-6
    assert last.body_contact_force == pytest.approx(P.mass * P.gravity, rel=1e-6)
    assert not last.wheel_contact.any() and not last.upright
    z = contact_points_world(plant)[:, 2]
    order = np.argsort(z)
    # the lowest four: FL/FR hubs (indices 8, 9) and the two front roof corners (+z, +x)
    lowest = set(order[:4].tolist())
    front_roof = {k for k, c in enumerate(plant.contact_points_body()[:8])
                  if c[0] > 0 and c[2] > 0}
    assert lowest == {8, 9} | front_roof
    assert z[order[4]] > 0.02


@pytest.mark.parametrize('slope_deg,arms', [(0.0, 'unfolded'), (0.0, 'folded'),
                                            (30.0, 'folded'), (30.0, 'unfolded')])
def test_robot_on_its_wheels_has_no_body_contact(slope_deg, arms):
    terrain = Terrain(TerrainParams(slope_deg=slope_deg, slope_start=-20.0))
    plant = Plant(P, terrain)
    first = plant.reset(arms=arms)
    servo = ServoInput.hold(first.arm_fold_angle)
    outs = [first] + run(plant, 250, servo, ActuatorInput(brake=1.0))
    for out in outs:
        assert not out.body_contact and out.body_contact_force == 0.0
        # on the slope the body pitches back by the load transfer onto the rear wheels
        assert out.upright and out.tilt < 0.1 and out.wheel_contact.all()
    # every contact point stays clear of the terrain
    pts = contact_points_world(plant)
    assert all(p[2] > terrain.height(p[0], p[1]) + 0.1 for p in pts)


def test_tipped_over_robot_slides_down_a_steep_low_friction_slope_like_a_coulomb_block():
    theta = math.radians(30.0)
    terrain = Terrain(TerrainParams(slope_deg=30.0, slope_start=-20.0, friction_slope=0.3))
    params = load_plant_params(overrides=NO_AERO)
    # roof on the slope: upside down, then pitched with the slope (uphill along world +x)
    q_slope = [0.0, -math.sin(theta / 2.0), 0.0, math.cos(theta / 2.0)]
    qx, qy, qz, qw = q_slope
    quat = [qw, qz, -qy, -qx]                          # q_slope * (180 deg about x)
    plant = drop(params, terrain, 'unfolded', quat, 0.002)
    outs = run(plant, 500, ServoInput.hold([0.0] * 4))
    mu_b = 0.3 * params.contact.friction_factor
    expect = params.gravity * (math.sin(theta) - mu_b * math.cos(theta))
    downhill = np.array([-math.cos(theta), 0.0, -math.sin(theta)])
    v1, v2 = outs[250].velocity_world @ downhill, outs[-1].velocity_world @ downhill
    accel = (v2 - v1) / (outs[-1].t - outs[250].t)
    assert accel == pytest.approx(expect, rel=0.03)
    assert all(o.body_contact and not o.wheel_contact.any() for o in outs[250:])


def test_tipped_over_robot_holds_on_a_moderate_slope():
    # tan(10 deg) = 0.18 < mu_b = 0.72: it stays, apart from the slow creep of the regularized
    # friction (regularization speed ~0.015 m/s at this load -> creep ~ eps tan/mu ~ 4 mm/s)
    theta = math.radians(10.0)
    terrain = Terrain(TerrainParams(slope_deg=10.0, slope_start=-20.0))
    q_slope = [0.0, -math.sin(theta / 2.0), 0.0, math.cos(theta / 2.0)]
    qx, qy, qz, qw = q_slope
    plant = drop(P, terrain, 'unfolded', [qw, qz, -qy, -qx], 0.002)
    outs = run(plant, 750, ServoInput.hold([0.0] * 4))
    start = outs[250].position
    assert np.linalg.norm(outs[-1].position - start) < 0.01          # < 1 cm in 2 s
    assert np.linalg.norm(outs[-1].velocity_world) < 5e-3
    assert outs[-1].tilt == pytest.approx(math.pi, abs=1e-3)


def energy_error(params, rate, duration):
    """Largest |E(t) - E(0)| J, checked every control step, after dropping the robot roof down
    from 5 cm, and the drop energy m g 0.05 J."""
    plant = drop(params, Terrain(), 'unfolded', UPSIDE_DOWN, 0.05, rate=rate)
    e0 = sum(plant.energy())
    seen = set()
    err = 0.0
    servo = ServoInput.hold([0.0] * 4)
    for _ in range(duration):
        out = plant.step(ActuatorInput.idle(), servo, Disturbance.none())
        err = max(err, abs(sum(plant.energy()) - e0))
        seen.add(out.body_contact)
    assert seen == {True, False}                                   # it bounces
    return err, params.mass * params.gravity * 0.05


def test_body_contact_conserves_energy_without_damping_and_friction():
    # Every damping and friction off (also the struts': upside down the wheels fall onto their
    # stops and rattle). Semi-implicit Euler conserves a shadow energy, so the measured energy
    # oscillates by O(omega dt) while the stiff contact and stop springs are loaded: at 1 kHz
    # within 20 % of the drop energy (measured 14 %), shrinking with the step (first order,
    # measured 4.5x for a 4x smaller step), and it does not drift over 6 s.
    over = dict(NO_AERO)
    over['contact'] = {'damping': 0.0, 'friction_factor': 0.0}
    over['suspension'] = {'damping': 0.0, 'stop_damping': 0.0}
    params = load_plant_params(overrides=over)
    err_1k, scale = energy_error(params, 1000.0, 500)
    err_4k, _ = energy_error(params, 4000.0, 500)
    err_6s, _ = energy_error(params, 1000.0, 1500)
    assert err_1k < 0.2 * scale
    assert err_4k < 0.3 * err_1k
    assert err_6s < 1.5 * err_1k


def test_robot_on_its_nose_does_not_break_the_tires_and_falls_back():
    # pitched 90 deg nose down: the wheel headings point along the terrain normal
    q = [0.0, math.sin(math.pi / 4.0), 0.0, math.cos(math.pi / 4.0)]
    plant = drop(P, Terrain(), 'unfolded', q, 0.01)
    outs = run(plant, 750, ServoInput.hold([0.0] * 4))
    assert all(np.all(np.isfinite(o.position)) for o in outs)
    assert any(o.body_contact for o in outs[:50])
    pts_low = min(contact_points_world(plant)[:, 2])
    assert pts_low > -0.005


def test_wheel_contact_means_the_tire_pushes():
    # a drop onto the wheels from 10 cm, pitched 2.9 deg: wheels touch, leave and touch the
    # ground again; in contact exactly while the tire normal force is positive
    plant = Plant(P, Terrain())
    z_rest = plant.reset().position[2]
    plant.reset(position=(0.0, 0.0, z_rest + 0.1), on_ground=False)
    plant._q = [0.0, math.sin(0.025), 0.0, math.cos(0.025)]
    outs = run(plant, 250, ServoInput.hold([0.0] * 4))
    states = set()
    for o in outs:
        assert np.array_equal(o.wheel_contact, o.tire_normal_force > 0.0)
        states.add(tuple(o.wheel_contact))
        assert not o.body_contact
    assert len(states) >= 3


def test_upside_down_on_rough_ground_does_not_sink():
    terrain = Terrain(TerrainParams(roughness_class='E', seed=3, roughness_grid_points=256))
    plant = drop(P, terrain, 'unfolded', UPSIDE_DOWN, 0.1, position=(1.0, 2.0))
    run(plant, 750, ServoInput.hold([0.0] * 4))
    pts = contact_points_world(plant)
    depth = [terrain.height(p[0], p[1]) - p[2] for p in pts]
    # the deepest point sinks no deeper than the whole weight on one spring would push it
    assert max(depth) < P.mass * P.gravity / P.contact.stiffness
    assert max(depth) > 0.0
    assert plant.output().body_contact and not plant.output().wheel_contact.any()
