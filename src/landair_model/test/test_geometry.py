"""Arm geometry against the paper's numbers and independent references (sampled-mass inertia,
hand-derived arm kinematics, the Ackermann turn centre)."""
import math

import numpy as np
import pytest

from landair_model import geometry as g
from landair_model.params import PlantParams, load_plant_params

P = PlantParams()
UNFOLDED = np.zeros(4)
FOLDED = np.array(P.folded_angles)


def test_span_unfolded_and_folded_match_the_paper():
    assert g.span(P, UNFOLDED) == pytest.approx(1.250, abs=1e-9)
    assert g.span(P, FOLDED) == pytest.approx(0.700, abs=1e-9)


def test_projected_area_is_about_79_percent_smaller_folded():
    a_unf, a_fold = g.projected_area(P, UNFOLDED), g.projected_area(P, FOLDED)
    assert a_unf == pytest.approx(1.25 ** 2)            # hubs on the corners of a 1.25 m square
    assert 1.0 - a_fold / a_unf == pytest.approx(0.79, abs=0.01)


def test_mid_fold_arms_swing_out_sideways():
    # half-way (azimuth ~90 deg) an arm points sideways: width = 2 (pivot_y + L cos(tilt))
    angles = np.array([math.pi / 2 - g.unfolded_azimuths(P)[0]] * 4)
    tilts = np.zeros(4)
    expect = 2.0 * (P.arms.pivot_y + g.arm_length(P))
    pts = g.outline_points(P, angles, tilts)
    assert pts[:, 1].max() - pts[:, 1].min() == pytest.approx(expect)
    assert g.span(P, angles, tilts) == pytest.approx(max(expect, P.body.length))


def test_unfolded_is_an_x_with_45_degree_half_angle_around_the_com():
    r = g.rotor_positions_body(P, UNFOLDED)
    half_angles = np.degrees(np.arctan2(np.abs(r[:, 1]), np.abs(r[:, 0])))
    assert half_angles == pytest.approx([45.0] * 4, abs=1e-9)
    assert np.sign(r[:, 0]).tolist() == [1, 1, -1, -1]     # FL, FR, RL, RR
    assert np.sign(r[:, 1]).tolist() == [1, -1, 1, -1]
    assert g.rotor_axes_body(P, UNFOLDED) == pytest.approx(np.tile([0.0, 0.0, 1.0], (4, 1)))


def test_staggered_folding_front_arms_tilt_20_degrees_rear_stay_horizontal():
    axes = g.rotor_axes_body(P, FOLDED)
    tilt = np.degrees(np.arccos(axes[:, 2]))
    assert tilt == pytest.approx([20.0, 20.0, 0.0, 0.0], abs=1e-9)
    tips = g.tip_positions_chassis(P, FOLDED)
    piv = g.pivot_positions_chassis(P)
    length = g.arm_length(P)
    # front tips rise by L sin 20 deg and point backwards; rear tips stay level, point forwards
    assert tips[:2, 2] - piv[:2, 2] == pytest.approx([length * math.sin(math.radians(20))] * 2)
    assert tips[2:, 2] == pytest.approx(piv[2:, 2])
    assert np.all(tips[:2, 0] < piv[:2, 0]) and np.all(tips[2:, 0] > piv[2:, 0])
    # folded tips lie inside the body footprint (they set neither span nor area)
    assert np.all(np.abs(tips[:, 0]) <= P.body.length / 2 + 1e-12)
    assert np.all(np.abs(tips[:, 1]) <= P.body.width / 2 + 1e-12)


def test_rotor_axis_is_perpendicular_to_the_arm_for_any_angles():
    rng = np.random.default_rng(3)
    for _ in range(20):
        a = rng.uniform(0.0, FOLDED)
        t = rng.uniform(-0.1, 0.6, 4)
        tips = g.tip_positions_chassis(P, a, t)
        arm = tips - g.pivot_positions_chassis(P)
        axes = g.rotor_axes_body(P, a, t)
        assert np.einsum('ij,ij->i', arm, axes) == pytest.approx(np.zeros(4), abs=1e-12)
        assert np.linalg.norm(axes, axis=1) == pytest.approx(np.ones(4))
        assert np.linalg.norm(arm, axis=1) == pytest.approx([g.arm_length(P)] * 4)


def sampled_inertia(params, angles, tilts, n=12):
    """Independent reference: every cuboid as an n^3 grid of equal point masses."""
    body = params.body
    d, lat, nrm = g._arm_frames(params, angles, tilts)
    pts, ms = [], []
    grid = (np.arange(n) + 0.5) / n - 0.5
    cube = np.stack(np.meshgrid(grid, grid, grid, indexing='ij'), axis=-1).reshape(-1, 3)
    for mass, z in ((params.body_core_mass, body.core_com_z),
                    (body.flight_electronics_mass, 0.0)):
        pts.append(cube * [body.length, body.width, body.height] + [0.0, 0.0, z])
        ms.append(np.full(len(cube), mass / len(cube)))
    length = g.arm_length(params)
    piv = g.pivot_positions_chassis(params)
    ar = params.arms
    for i in range(4):
        local = cube * [length, ar.section_width, ar.section_height] + [length / 2, 0, 0]
        rot = np.stack([d[i], lat[i], nrm[i]], axis=1)
        pts.append(piv[i] + local @ rot.T)
        ms.append(np.full(len(cube), ar.arm_mass / len(cube)))
        pts.append((piv[i] + length * d[i])[None, :])
        ms.append(np.array([ar.tip_mass]))
    wc = g.wheel_attach_chassis(params) - [0, 0, params.suspension.strut_length]
    pts.append(wc)
    ms.append(np.full(4, params.suspension.unsprung_mass))
    pts, ms = np.vstack(pts), np.concatenate(ms)
    com = (ms[:, None] * pts).sum(0) / ms.sum()
    r = pts - com
    inertia = np.einsum('i,ij,ik->jk', ms, r, r)
    inertia = np.trace(inertia) * np.eye(3) - inertia
    return inertia, com, ms.sum()


@pytest.mark.parametrize('frac', [0.0, 0.4, 1.0])
def test_inertia_tensor_matches_sampled_mass_reference(frac):
    angles = frac * FOLDED
    tilts = g.nominal_tilts(P, angles)
    ref, com, mass = sampled_inertia(P, angles, tilts)
    assert mass == pytest.approx(P.mass)
    got = g.inertia_tensor(P, angles)
    # the midpoint grid underestimates a cuboid's own inertia by 1/n^2 of it: 0.7 %
    assert got == pytest.approx(ref, rel=0.01, abs=2e-3)
    assert g.com_chassis(P, angles) == pytest.approx(com, abs=1e-12)
    assert np.all(np.linalg.eigvalsh(got) > 0.0)
    ev = np.linalg.eigvalsh(got)
    assert ev[0] + ev[1] >= ev[2]                           # triangle inequality of inertia


def test_folding_reduces_roll_and_yaw_inertia_and_shifts_the_com_slightly():
    i_u, i_f = g.inertia_tensor(P, UNFOLDED), g.inertia_tensor(P, FOLDED)
    assert i_f[0, 0] < i_u[0, 0] and i_f[2, 2] < i_u[2, 2]
    off = g.com_offset(P, FOLDED)
    assert off[1] == pytest.approx(0.0, abs=1e-12) and 0.0 < off[2] < 0.03
    assert g.com_offset(P, UNFOLDED) == pytest.approx(np.zeros(3))


def test_positions_are_relative_to_the_com_of_the_given_configuration():
    angles = 0.7 * FOLDED
    off = g.com_offset(P, angles)
    wheels_unf = g.wheel_positions_body(P)
    assert g.wheel_positions_body(P, angles) == pytest.approx(wheels_unf - off)
    assert g.rotor_positions_body(P, angles) == pytest.approx(
        g.tip_positions_chassis(P, angles) - g.com_chassis(P, angles))


def test_wheel_positions_and_track():
    w = g.wheel_positions_body(P)
    assert w[0, 0] - w[2, 0] == pytest.approx(P.wheelbase)
    assert w[0, 1] - w[1, 1] == pytest.approx(P.track)


@pytest.mark.parametrize('delta', [-0.45, -0.2, 0.05, 0.3, 0.5])
def test_ackermann_wheels_share_one_turn_centre_on_the_rear_axle(delta):
    left, right = g.ackermann_angles(P, delta)
    lb, half = P.wheelbase, P.chassis.wheel_y
    # turn centre on the rear-axle line at lateral offset R from the axle centre
    radius = lb / math.tan(delta)
    assert lb / math.tan(left) == pytest.approx(radius - half)
    assert lb / math.tan(right) == pytest.approx(radius + half)
    assert abs(left) > abs(right) if delta > 0 else abs(right) > abs(left)


def test_ackermann_straight_ahead():
    assert g.ackermann_angles(P, 0.0) == (0.0, 0.0)


def test_bad_angle_arrays_raise():
    with pytest.raises(ValueError, match='arm_angles'):
        g.rotor_positions_body(P, [0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match='arm_angles'):
        g.inertia_tensor(P, [0.0, np.nan, 0.0, 0.0])


def test_geometry_follows_the_parameters():
    p2 = load_plant_params(overrides={'arms.span_unfolded': 1.5})
    assert g.span(p2, UNFOLDED) == pytest.approx(1.5)


def test_contact_height_is_where_the_extended_wheels_touch():
    for arms in ('unfolded', 'folded'):
        angles = UNFOLDED if arms == 'unfolded' else FOLDED
        com_z = g.com_chassis(P, angles)[2]
        expect = P.suspension.strut_length + P.chassis.wheel_radius - (
            P.chassis.wheel_attach_z - com_z)
        h = g.contact_height(P, angles)
        assert h == pytest.approx(expect, abs=1e-12)
        bottoms = g.wheel_contact_points(P, angles)
        assert bottoms[:, 2] == pytest.approx([-h] * 4, abs=1e-12)


def test_static_wheel_loads_balance_weight_and_moment():
    for over in ({}, {'chassis.wheel_x_front': 0.22, 'chassis.wheel_x_rear': -0.34}):
        params = load_plant_params(overrides=over)
        for angles in (UNFOLDED, FOLDED):
            loads = g.static_wheel_loads(params, angles)
            x = g.wheel_positions_body(params, angles)[:, 0]
            assert loads.sum() == pytest.approx(params.mass * params.gravity, rel=1e-12)
            assert float(loads @ x) == pytest.approx(0.0, abs=1e-9)


def test_static_ride_height_of_the_symmetric_robot_is_analytic():
    # centred CoM: a quarter of the weight per corner; the spring takes it less the wheel
    quarter = P.mass * P.gravity / 4.0
    stroke = (quarter - P.suspension.unsprung_mass * P.gravity) / P.suspension.stiffness
    tire = quarter / P.tires.vertical_stiffness
    assert g.static_ride_height(P) == pytest.approx(g.contact_height(P) - stroke - tire,
                                                    abs=1e-12)
