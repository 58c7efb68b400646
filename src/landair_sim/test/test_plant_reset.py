"""Plant.reset: the robot placed on the ground is at the model's static equilibrium and the
output at t = 0 is computed from the model's forces (contact, tire loads, accelerometer)."""
import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from landair_model.params import PlantParams, load_plant_params
from landair_model.commands import ActuatorInput, Disturbance, ServoInput
from landair_sim.plant import Plant
from landair_model.terrain import Terrain, TerrainParams

P = PlantParams()
WEIGHT = P.mass * P.gravity
CASES = [  # arms, slope deg, yaw rad, roughness class
    ('unfolded', 0.0, 0.0, None), ('folded', 0.0, 0.0, None), ('unfolded', 10.0, 0.0, None),
    ('folded', 10.0, 0.4, None), ('folded', 30.0, 0.0, None), ('unfolded', 30.0, math.pi, None),
    ('folded', 12.0, 0.3, 'C'), ('unfolded', 0.0, 1.0, 'D')]


def make(slope_deg, rough):
    return Terrain(TerrainParams(slope_deg=slope_deg, slope_start=-20.0, roughness_class=rough,
                                 seed=5, roughness_grid_points=256))


@pytest.mark.parametrize('arms,slope_deg,yaw,rough', CASES)
def test_reset_on_ground_reports_the_resting_robot_and_it_stays(arms, slope_deg, yaw, rough):
    plant = Plant(P, make(slope_deg, rough))
    first = plant.reset(arms=arms, yaw=yaw)
    # wheels in contact and loaded, no body contact, upright
    assert first.wheel_contact.all() and np.all(first.tire_normal_force > 0.0)
    assert not first.body_contact and first.upright
    # a resting accelerometer reads +g along the world vertical, in body axes
    r = Rotation.from_quat(first.quaternion).as_matrix()
    assert first.specific_force == pytest.approx(r.T @ [0.0, 0.0, P.gravity], abs=1e-9)
    # and it really rests: two seconds with the brakes on change nothing
    servo = ServoInput.hold(first.arm_fold_angle)
    outs = [plant.step(ActuatorInput(brake=1.0), servo, Disturbance.none())
            for _ in range(500)]
    for out in outs[::50] + [outs[-1]]:
        assert np.abs(out.position - first.position).max() < 1e-9
        assert np.abs(out.quaternion - first.quaternion).max() < 1e-9
        assert out.tire_normal_force == pytest.approx(first.tire_normal_force, abs=1e-6)
        assert out.suspension_stroke == pytest.approx(first.suspension_stroke, abs=1e-9)
        assert out.specific_force == pytest.approx(first.specific_force, abs=1e-6)
        assert out.wheel_contact.all()


@pytest.mark.parametrize('arms,slope_deg,yaw', [('unfolded', 0.0, 0.0), ('folded', 10.0, 0.0),
                                                ('folded', 30.0, 0.0),
                                                ('unfolded', 30.0, math.pi)])
def test_reset_on_a_slope_transfers_the_load_downhill_by_moment_balance(arms, slope_deg, yaw):
    theta = math.radians(slope_deg)
    terrain = make(slope_deg, None)
    out = Plant(P, terrain).reset(arms=arms, yaw=yaw)
    n = terrain.normal(*out.position[:2])
    fn = out.tire_normal_force
    # normal forces carry the weight's normal component, the tires' grip the rest
    assert fn.sum() == pytest.approx(WEIGHT * math.cos(theta), rel=1e-9)
    # moment balance about the CoM in the slope's plane: the normal loads' moment sum(x_i fn_i)
    # (x uphill from the CoM) balances the grip m g sin(theta) acting h below the CoM
    uphill = np.array([math.cos(theta), 0.0, math.sin(theta)])
    # the tire's contact point is at the deflected radius: wheel centre - (r - delta) n
    delta = fn / P.tires.vertical_stiffness
    contact = out.wheel_position - (P.chassis.wheel_radius - delta)[:, None] * n
    x = (contact - out.position) @ uphill
    h = (out.position - contact) @ n
    grip = WEIGHT * math.sin(theta)
    assert np.sum(x * fn) == pytest.approx(-np.sum(h * fn) / fn.sum() * grip, abs=1e-6)
    if slope_deg > 0.0:
        facing_up = math.cos(yaw) > 0.0
        front, rear = fn[:2].sum(), fn[2:].sum()
        assert (rear > front) == facing_up


def test_reset_in_the_air_reports_thrust_and_free_fall():
    plant = Plant(P, Terrain())
    out = plant.reset(position=(0.0, 0.0, 5.0), on_ground=False)
    assert out.specific_force == pytest.approx([0.0, 0.0, 0.0], abs=1e-12)   # weightless
    assert not out.wheel_contact.any() and np.all(out.tire_normal_force == 0.0)
    w = P.hover_rotor_speed
    out = plant.reset(position=(0.0, 0.0, 60.0), on_ground=False, rotor_speed=[w] * 4)
    # rotor thrust over mass along body z (out of ground effect, level)
    assert out.rotor_thrust == pytest.approx(P.c_T * w * w * out.ground_effect_ratio)
    assert out.specific_force == pytest.approx([0.0, 0.0, out.rotor_thrust.sum() / P.mass],
                                               abs=1e-9)


def test_reset_where_friction_cannot_hold_starts_sliding():
    # 30 deg with friction 0.3 < tan 30: no static equilibrium; it is placed on its wheels
    # (normal balance only) and slides from the start
    terrain = Terrain(TerrainParams(slope_deg=30.0, slope_start=-20.0, friction_slope=0.3))
    plant = Plant(P, terrain)
    first = plant.reset(arms='folded')
    assert first.wheel_contact.all() and not first.body_contact
    # (balanced along body z, which the load split tilts 0.3 deg from the slope normal)
    assert first.tire_normal_force.sum() == pytest.approx(WEIGHT * math.cos(math.radians(30)),
                                                          rel=2e-3)
    outs = [plant.step(ActuatorInput(brake=1.0), ServoInput.hold(first.arm_fold_angle),
                       Disturbance.none()) for _ in range(100)]
    assert outs[-1].position[0] < first.position[0] - 0.05            # slid downhill


def test_reset_with_the_com_far_off_centre_pitches_to_its_equilibrium():
    # axles at +0.22 / -0.34 m: the front springs carry more and compress more, the body rests
    # nose down; reset finds that rest (the level placement would leave the front wheels in the
    # air). Lever rule: per corner the sprung load differs by m_s g (0.34 - 0.22) / 0.56 / 2
    # between the axles, deflecting strut and tire in series: pitch ~ dN (1/k_s + 1/k_t) / L.
    params = load_plant_params(overrides={'chassis.wheel_x_front': 0.22,
                                          'chassis.wheel_x_rear': -0.34})
    plant = Plant(params, Terrain())
    first = plant.reset()
    sprung = (params.mass - 4.0 * params.suspension.unsprung_mass) * params.gravity
    d_n = sprung * (0.34 - 0.22) / 0.56 / 2.0
    compliance = 1.0 / params.suspension.stiffness + 1.0 / params.tires.vertical_stiffness
    expect = d_n * compliance / 0.56
    assert first.wheel_contact.all() and first.pitch == pytest.approx(expect, rel=0.15)
    outs = [plant.step(ActuatorInput.idle(), ServoInput.hold([0.0] * 4), Disturbance.none())
            for _ in range(250)]
    assert np.abs(outs[-1].position - first.position).max() < 1e-9
    assert outs[-1].pitch == pytest.approx(first.pitch, abs=1e-9)
