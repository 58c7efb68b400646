"""Marker geometry (landair_sim.markers) against the plant geometry, the terrain and the spec.

- Arm CUBEs run from the pivot to exactly the rotor hub that geometry.rotor_positions_body gives
  (placed in the world by the pose), unfolded, folded and in between, for arbitrary poses; the
  unfolded hubs sit at the X quadrotor's corners (+-span/2, +-span/2) of SPEC section 1; folded,
  the front arms tilt 20 deg up and the rear arms stay level.
- Rotor discs sit on the hubs with the rotor axis as their axis and the propeller radius; their
  colour follows the lock pins (all engaged / this one engaged / this one not).
- Wheels hang a strut length below their attachment points, rise by the suspension stroke, and
  their axles turn with the Ackermann angles.
- Terrain mesh vertex heights equal Terrain.height; the triangles' normals equal Terrain.normal
  and the analytic slope normal; the mesh tiles the square patch with no triangle across the
  slope foot.
- The sim-time decimator passes exactly one state per period; bad inputs raise MarkerInputError
  naming the field.
"""
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial.transform import Rotation

from landair_model import geometry
from landair_sim import markers
from landair_model.params import PlantParams
from landair_model.commands import ActuatorInput, Disturbance, ServoInput
from landair_sim.plant import Plant
from landair_model.terrain import Terrain, TerrainParams

PARAMS = PlantParams()
FOLDED = np.array(PARAMS.folded_angles)
LEVEL = np.array([0.0, 0.0, 0.0, 1.0])


def by_ns(specs):
    return {(s.ns, s.id): s for s in specs}


def cube_ends(spec):
    """The two end centres of a CUBE along its own x axis."""
    half = Rotation.from_quat(spec.orientation).apply([0.5 * spec.scale[0], 0.0, 0.0])
    return spec.position - half, spec.position + half


def local_axis(spec, k):
    return Rotation.from_quat(spec.orientation).as_matrix()[:, k]


def robot(position=(0.0, 0.0, 0.5), orientation=LEVEL, angles=np.zeros(4), pins=np.ones(4),
          steer=(0.0, 0.0), stroke=np.zeros(4), contact=None):
    return by_ns(markers.robot_markers(PARAMS, position, orientation, angles, pins, steer, stroke,
                                       wheel_contact=contact))


def test_namespaces_ids_and_shapes_are_stable():
    specs = markers.robot_markers(PARAMS, (1.0, 2.0, 0.3), LEVEL, FOLDED, np.ones(4), (0.0, 0.0),
                                  np.zeros(4))
    keys = [(s.ns, s.id) for s in specs]
    assert keys == [('body', 0)] + [(ns, i) for ns in ('arm', 'rotor', 'wheel') for i in range(4)]
    assert len(specs) == markers.ROBOT_MARKER_COUNT == 13
    kinds = {s.ns: s.kind for s in specs}
    assert kinds == {'body': markers.CUBE, 'arm': markers.CUBE, 'rotor': markers.CYLINDER,
                     'wheel': markers.CYLINDER}


@pytest.mark.parametrize('angles', [np.zeros(4), FOLDED, 0.5 * FOLDED,
                                    np.array([0.0, 0.3, 1.2, FOLDED[3]])])
def test_arm_markers_end_at_the_geometry_rotor_positions(angles):
    position = np.array([3.0, -1.0, 0.8])
    q = Rotation.from_euler('ZYX', [0.7, -0.2, 0.15]).as_quat()
    specs = robot(position, q, angles)
    rot = Rotation.from_quat(q)
    hubs = position + rot.apply(geometry.rotor_positions_body(PARAMS, angles))
    com = geometry.com_chassis(PARAMS, angles)
    pivots = position + rot.apply(geometry.pivot_positions_chassis(PARAMS) - com)
    axes = rot.apply(geometry.rotor_axes_body(PARAMS, angles))
    for i in range(4):
        arm = specs[('arm', i)]
        inner, outer = cube_ends(arm)
        np.testing.assert_allclose(outer, hubs[i], atol=1e-12)
        np.testing.assert_allclose(inner, pivots[i], atol=1e-12)
        assert arm.scale[0] == pytest.approx(geometry.arm_length(PARAMS))
        # The arm's z axis is the rotor axis, so a tilted arm shows its tilt.
        np.testing.assert_allclose(local_axis(arm, 2), axes[i], atol=1e-12)
        rotor = specs[('rotor', i)]
        np.testing.assert_allclose(rotor.position, hubs[i], atol=1e-12)
        np.testing.assert_allclose(local_axis(rotor, 2), axes[i], atol=1e-12)
        assert rotor.scale[0] == rotor.scale[1] == pytest.approx(2.0 * PARAMS.rotors.radius)


def test_unfolded_hubs_are_the_x_quadrotor_corners_and_folded_front_arms_tilt_up():
    # Level pose with the body-cuboid centre (chassis origin) at the world origin.
    com = geometry.com_chassis(PARAMS, np.zeros(4))
    specs = robot(com, LEVEL, np.zeros(4))
    half = PARAMS.arms.span_unfolded / 2.0
    for i, (sx, sy) in enumerate(zip(geometry.CORNER_X, geometry.CORNER_Y)):
        _, outer = cube_ends(specs[('arm', i)])
        np.testing.assert_allclose(outer, [sx * half, sy * half, PARAMS.arms.pivot_z],
                                   atol=1e-12)
        # Unfolded, each arm points outwards at 45 deg +- a little (pivots are off the diagonal).
        along = local_axis(specs[('arm', i)], 0)
        assert along[2] == pytest.approx(0.0, abs=1e-12)
        assert np.sign(along[0]) == sx and np.sign(along[1]) == sy
    np.testing.assert_allclose(specs[('body', 0)].position, 0.0, atol=1e-12)
    folded = robot(geometry.com_chassis(PARAMS, FOLDED), LEVEL, FOLDED)
    for i in range(4):
        along = local_axis(folded[('arm', i)], 0)
        tilt = math.degrees(math.asin(along[2]))
        expected = PARAMS.arms.folded_tilt_front_deg if i < 2 else PARAMS.arms.folded_tilt_rear_deg
        assert tilt == pytest.approx(expected, abs=1e-9)
        # Front arms point backwards, rear arms forwards, along the body sides.
        assert np.sign(along[0]) == (-1.0 if i < 2 else 1.0)
        _, outer = cube_ends(folded[('arm', i)])
        assert abs(outer[0]) <= PARAMS.body.length / 2.0 + 1e-9


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(0.0, float(FOLDED[0])), min_size=4, max_size=4),
       st.tuples(st.floats(-math.pi, math.pi), st.floats(-1.2, 1.2), st.floats(-math.pi, math.pi)),
       st.tuples(*[st.floats(-50.0, 50.0)] * 3))
def test_arm_ends_follow_any_pose_and_fold(angles, euler, position):
    angles = np.array(angles)
    q = Rotation.from_euler('ZYX', euler).as_quat()
    specs = robot(np.array(position), q, angles)
    hubs = np.array(position) + Rotation.from_quat(q).apply(
        geometry.rotor_positions_body(PARAMS, angles))
    for i in range(4):
        np.testing.assert_allclose(cube_ends(specs[('arm', i)])[1], hubs[i], atol=1e-9)
        # Orientations are unit quaternions and the arm frame is right-handed.
        assert np.linalg.norm(specs[('arm', i)].orientation) == pytest.approx(1.0)
        r = Rotation.from_quat(specs[('arm', i)].orientation).as_matrix()
        assert np.linalg.det(r) == pytest.approx(1.0)
    body = specs[('body', 0)]
    assert abs(abs(np.dot(body.orientation, q)) - 1.0) < 1e-12


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.0, float(FOLDED[0])), min_size=4, max_size=4),
       st.tuples(st.floats(-math.pi, math.pi), st.floats(-1.2, 1.2), st.floats(-math.pi, math.pi)),
       st.tuples(*[st.floats(-50.0, 50.0)] * 3))
def test_body_frame_markers_placed_with_the_pose_are_the_world_markers(angles, euler, position):
    """in_body_frame, then p + R v: every marker's position, orientation (as a rotation) and
    scale come back; the body-frame arms end at geometry.rotor_positions_body, independently of
    the pose; the body cube sits unrotated in base_link."""
    angles = np.array(angles)
    q = Rotation.from_euler('ZYX', euler).as_quat()
    world = robot(np.array(position), q, angles)
    body = by_ns(markers.in_body_frame(list(world.values()), position, q))
    pose = Rotation.from_quat(q)
    for key, spec in world.items():
        b = body[key]
        np.testing.assert_allclose(np.array(position) + pose.apply(b.position), spec.position,
                                   atol=1e-9)
        back = (pose * Rotation.from_quat(b.orientation)).as_matrix()
        np.testing.assert_allclose(back, Rotation.from_quat(spec.orientation).as_matrix(),
                                   atol=1e-9)
        np.testing.assert_array_equal(b.scale, spec.scale)
    hubs = geometry.rotor_positions_body(PARAMS, angles)
    for i in range(4):
        np.testing.assert_allclose(cube_ends(body[('arm', i)])[1], hubs[i], atol=1e-9)
    np.testing.assert_allclose(Rotation.from_quat(body[('body', 0)].orientation).as_matrix(),
                               np.eye(3), atol=1e-9)


def test_tilts_are_recovered_from_the_published_rotor_positions():
    # A tilt the nominal schedule would not give (thrust lifting an unlocked arm, servo lag).
    angles = np.array([0.0, 0.8, 1.5, FOLDED[3]])
    tilts = np.array([0.3, 0.05, -0.04, 0.5])
    position = np.array([-2.0, 4.0, 1.3])
    q = Rotation.from_euler('ZYX', [-1.1, 0.25, -0.1]).as_quat()
    rot = Rotation.from_quat(q)
    hubs = position + rot.apply(geometry.rotor_positions_body(PARAMS, angles, tilts))
    found = markers.arm_tilts_from_rotor_positions(PARAMS, position, q, angles, hubs)
    np.testing.assert_allclose(found, tilts, atol=1e-10)
    specs = by_ns(markers.robot_markers(PARAMS, position, q, angles, np.ones(4), (0.0, 0.0),
                                        np.zeros(4), rotor_position=hubs))
    axes = rot.apply(geometry.rotor_axes_body(PARAMS, angles, tilts))
    com = geometry.com_chassis(PARAMS, angles, tilts)
    pivots = position + rot.apply(geometry.pivot_positions_chassis(PARAMS) - com)
    for i in range(4):
        inner, outer = cube_ends(specs[('arm', i)])
        np.testing.assert_allclose(outer, hubs[i], atol=1e-12)
        np.testing.assert_allclose(inner, pivots[i], atol=1e-9)
        np.testing.assert_allclose(local_axis(specs[('arm', i)], 2), axes[i], atol=1e-9)
        np.testing.assert_allclose(local_axis(specs[('rotor', i)], 2), axes[i], atol=1e-9)
    # Rotor positions the arms cannot reach (e.g. a state without them: all zeros) are refused.
    with pytest.raises(markers.MarkerInputError, match=r'rotor_position\[\d\] is .* m from'):
        markers.arm_tilts_from_rotor_positions(PARAMS, position, q, angles, np.zeros((4, 3)))


def plant_markers(out):
    return by_ns(markers.robot_markers(
        PARAMS, out.position, out.quaternion, out.arm_fold_angle, out.lock_pin,
        out.front_wheel_steer, out.suspension_stroke, wheel_contact=out.wheel_contact,
        rotor_position=out.rotor_position))


@pytest.mark.parametrize('arms', ['unfolded', 'folded'])
def test_markers_match_the_plant_on_a_slope(arms):
    """Against the plant's own outputs: wheel centres, rotor hubs and tilts, while settling."""
    plant = Plant(PARAMS, Terrain(TerrainParams(slope_deg=10.0, slope_heading=0.5,
                                                slope_start=-5.0)))
    out = plant.reset(position=(1.0, 2.0, None), yaw=0.4, arms=arms)
    fold = np.array(out.arm_fold_angle)
    checked = []
    for k in range(60):  # settle on the suspension: strokes and pose change, arms stay
        if k % 20 == 0:
            checked.append(np.array(out.suspension_stroke))
            specs = plant_markers(out)
            for i in range(4):
                np.testing.assert_allclose(specs[('wheel', i)].position, out.wheel_position[i],
                                           atol=1e-12)
                np.testing.assert_allclose(cube_ends(specs[('arm', i)])[1], out.rotor_position[i],
                                           atol=1e-12)
            np.testing.assert_allclose(
                markers.arm_tilts_from_rotor_positions(PARAMS, out.position, out.quaternion,
                                                       out.arm_fold_angle, out.rotor_position),
                out.arm_tilt_angle, atol=1e-9)
        out = plant.step(ActuatorInput.idle(), ServoInput(fold_target=tuple(fold)),
                         Disturbance())
    assert np.max(np.abs(checked[-1] - checked[0])) > 1e-6  # the wheels really moved


def test_markers_follow_the_plant_while_the_arms_fold():
    plant = Plant(PARAMS, Terrain())
    out = plant.reset(arms='unfolded')
    command = ServoInput(fold_target=tuple(FOLDED), lock_engage=(False,) * 4)
    moved = 0
    for _ in range(400):
        out = plant.step(ActuatorInput.idle(), command, Disturbance())
        specs = plant_markers(out)
        tilts = markers.arm_tilts_from_rotor_positions(
            PARAMS, out.position, out.quaternion, out.arm_fold_angle, out.rotor_position)
        # The plant publishes the hubs of its own arm angles and tilts at the end of the step,
        # so the recovered tilts are exactly the published ones.
        np.testing.assert_allclose(tilts, out.arm_tilt_angle, atol=1e-9)
        moved += bool(np.any(out.arm_fold_rate != 0.0))
        for i in range(4):
            np.testing.assert_allclose(cube_ends(specs[('arm', i)])[1], out.rotor_position[i],
                                       atol=1e-12)
    assert moved > 50 and np.max(out.arm_fold_angle) > 0.5
    # The servo tilts lag their schedule, so nominal tilts would draw the arms wrongly.
    assert np.max(np.abs(out.arm_tilt_angle
                         - geometry.nominal_tilts(PARAMS, out.arm_fold_angle))) > 0.02


def test_body_cube_is_the_body_cuboid_at_the_chassis_origin():
    angles = FOLDED
    q = Rotation.from_euler('z', 1.0).as_quat()
    specs = robot((2.0, 1.0, 0.4), q, angles)
    body = specs[('body', 0)]
    com = geometry.com_chassis(PARAMS, angles)
    expected = np.array([2.0, 1.0, 0.4]) + Rotation.from_quat(q).apply(-com)
    np.testing.assert_allclose(body.position, expected, atol=1e-12)
    np.testing.assert_allclose(body.scale, [PARAMS.body.length, PARAMS.body.width,
                                            PARAMS.body.height])


def test_wheels_hang_below_the_struts_and_steer():
    com = geometry.com_chassis(PARAMS, np.zeros(4))
    ch, su = PARAMS.chassis, PARAMS.suspension
    stroke = np.array([0.0, 0.01, 0.03, 0.08])
    left, right = 0.3, 0.25
    specs = robot(com, LEVEL, np.zeros(4), steer=(left, right), stroke=stroke)
    xs = (ch.wheel_x_front, ch.wheel_x_front, ch.wheel_x_rear, ch.wheel_x_rear)
    for i in range(4):
        w = specs[('wheel', i)]
        expected = [xs[i], geometry.CORNER_Y[i] * ch.wheel_y,
                    ch.wheel_attach_z - su.strut_length + stroke[i]]
        np.testing.assert_allclose(w.position, expected, atol=1e-12)
        assert w.scale[0] == pytest.approx(2.0 * ch.wheel_radius)
        axle = local_axis(w, 2)
        steer = (left, right, 0.0, 0.0)[i]
        np.testing.assert_allclose(axle, [-math.sin(steer), math.cos(steer), 0.0], atol=1e-12)


def test_rotor_colours_follow_the_lock_pins():
    style = markers.MarkerStyle()
    locked = robot(pins=np.ones(4))
    assert all(locked[('rotor', i)].color == style.rotor_locked_color for i in range(4))
    partial = robot(pins=np.array([1.0, 1.0, 0.4, 0.0]))
    colors = [partial[('rotor', i)].color for i in range(4)]
    assert colors == [style.rotor_pin_engaged_color] * 2 + [style.rotor_unlocked_color] * 2
    air = robot(contact=[True, False, True, False])
    assert air[('wheel', 1)].color == style.wheel_air_color
    assert air[('wheel', 0)].color == style.wheel_contact_color


@pytest.mark.parametrize('slope_deg,heading,start', [(10.0, 0.0, 5.0), (30.0, 0.6, 2.0),
                                                     (35.0, -2.5, -3.0), (0.0, 0.0, 5.0),
                                                     (20.0, 1.0, 40.0)])
def test_smooth_terrain_mesh_is_exact(slope_deg, heading, start):
    terrain = Terrain(TerrainParams(slope_deg=slope_deg, slope_heading=heading,
                                    slope_start=start))
    extent = 12.0
    vertices, triangles = markers.terrain_mesh(terrain, extent, center=(1.0, -2.0))
    for x, y, z in vertices:
        assert z == terrain.height(x, y)
    normals = markers.triangle_normals(vertices, triangles)
    a = math.radians(slope_deg)
    slope_normal = np.array([-math.sin(a) * math.cos(heading), -math.sin(a) * math.sin(heading),
                             math.cos(a)])
    e = np.array([math.cos(heading), math.sin(heading)])
    foot_side = []
    for tri, n in zip(triangles, normals):
        corners = vertices[tri]
        centroid = corners.mean(axis=0)
        np.testing.assert_allclose(n, terrain.normal(centroid[0], centroid[1]), atol=1e-12)
        # A triangle lies wholly on one side of the slope foot (no kink inside a triangle).
        d = corners[:, :2] @ e - start
        assert np.all(d <= 1e-9) or np.all(d >= -1e-9)
        on_slope = bool(d.mean() > 0.0)
        foot_side.append(on_slope)
        np.testing.assert_allclose(n, slope_normal if on_slope and slope_deg else [0, 0, 1],
                                   atol=1e-12)
    # The triangles' horizontal projections tile the square patch.
    xy = vertices[triangles][:, :, :2]
    e1, e2 = xy[:, 1] - xy[:, 0], xy[:, 2] - xy[:, 0]
    area = 0.5 * (e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])
    assert np.all(area > 0.0)  # counter-clockwise from above
    assert area.sum() == pytest.approx((2.0 * extent) ** 2)
    centre_u = np.array([1.0, -2.0]) @ e
    assert any(foot_side) == (start < centre_u + extent)


def test_rough_terrain_mesh_samples_the_height_field():
    terrain = Terrain(TerrainParams(slope_deg=15.0, slope_heading=0.3, slope_start=1.1,
                                    roughness_class='D', seed=7, roughness_grid_points=256))
    vertices, triangles = markers.terrain_mesh(terrain, 3.0, resolution=0.2)
    assert len(vertices) == 31 * 31 + 31  # 30 cells per side, plus the foot line across
    # A foot on a grid line adds no line.
    on_grid = Terrain(TerrainParams(slope_deg=15.0, slope_start=1.0, roughness_class='A',
                                    roughness_grid_points=64))
    assert len(markers.terrain_mesh(on_grid, 3.0, resolution=0.2)[0]) == 31 * 31
    for x, y, z in vertices:
        assert z == terrain.height(x, y)
    assert np.ptp(vertices[:, 2] - [Terrain(TerrainParams(
        slope_deg=15.0, slope_heading=0.3, slope_start=1.1)).height(x, y)
        for x, y, _ in vertices]) > 1e-3  # the roughness is really there
    spec = markers.terrain_marker(terrain, 3.0, resolution=0.2)
    assert spec.kind == markers.TRIANGLE_LIST and spec.ns == markers.TERRAIN_NS
    assert spec.points.shape == (3 * len(triangles), 3) and spec.colors.shape == (
        3 * len(triangles), 4)
    np.testing.assert_array_equal(spec.points, vertices[triangles].reshape(-1, 3))


def test_terrain_colour_grows_with_the_slope():
    style = markers.MarkerStyle()
    terrain = Terrain(TerrainParams(slope_deg=35.0, slope_start=0.0))
    spec = markers.terrain_marker(terrain, 5.0, style=style)
    flat = spec.points[:, 0].reshape(-1, 3).mean(axis=1) < 0.0
    tri_colors = spec.colors[::3]
    np.testing.assert_allclose(tri_colors[flat], [style.terrain_flat_color] * flat.sum())
    np.testing.assert_allclose(tri_colors[~flat], [style.terrain_steep_color] * (~flat).sum())


def test_terrain_mesh_size_is_bounded():
    terrain = Terrain(TerrainParams(roughness_class='A', roughness_grid_points=64))
    with pytest.raises(markers.MarkerInputError, match='resolution'):
        markers.terrain_mesh(terrain, 100.0, resolution=0.05)
    with pytest.raises(markers.MarkerInputError, match='extent'):
        markers.terrain_mesh(terrain, -1.0)


def take_if_due(dec, t_ns):
    if dec.due(t_ns):
        dec.take(t_ns)
        return True
    return False


def test_decimator_passes_one_state_per_period_of_sim_time():
    dec = markers.SimTimeDecimator(1.0 / 25.0)
    step_ns = 4_000_000  # 250 Hz states
    due = [k * step_ns for k in range(250) if take_if_due(dec, k * step_ns)]
    assert due == [k * 40_000_000 for k in range(25)]
    assert not dec.due(due[-1] + step_ns)
    # A state sent again (lockstep resend) is not published twice.
    again = markers.SimTimeDecimator(0.04)
    assert take_if_due(again, 0) and not take_if_due(again, 0)
    # Time running backwards (plant restarted, replay looped) starts over.
    assert take_if_due(again, 80_000_000) and take_if_due(again, 0)
    assert not take_if_due(again, 4_000_000)
    # Asking does not use up the slot: a state that was not taken leaves it open.
    fresh = markers.SimTimeDecimator(0.04)
    assert fresh.due(0) and fresh.due(4_000_000)
    with pytest.raises(markers.MarkerInputError, match='period'):
        markers.SimTimeDecimator(0.0)


@pytest.mark.parametrize('field,kwargs', [
    ('position', dict(position=(0.0, math.nan, 0.0))),
    ('orientation', dict(orientation=(0.0, 0.0, 0.0, 2.0))),
    ('arm_fold_angle', dict(angles=np.zeros(3))),
    ('lock_pin', dict(pins=np.array([1.0, 1.0, 1.5, 1.0]))),
    ('front_wheel_steer', dict(steer=(0.0, math.inf))),
    ('suspension_stroke', dict(stroke=np.zeros(5))),
    ('wheel_contact', dict(contact=[True, True])),
])
def test_bad_state_raises_naming_the_field(field, kwargs):
    with pytest.raises(markers.MarkerInputError, match=field):
        robot(**kwargs)


def test_bad_style_raises_naming_the_field():
    with pytest.raises(markers.MarkerInputError, match='body_color'):
        markers.MarkerStyle(body_color=(1.0, 0.0, 0.0, 2.0))
    with pytest.raises(markers.MarkerInputError, match='pin_engaged_min'):
        markers.MarkerStyle(pin_engaged_min=1.5)
