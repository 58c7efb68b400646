"""Marker descriptions of the robot and the terrain, for the `viz` node. Pure: no rclpy.

The functions here turn the plant's published state (pose, arm fold angles, lock pins, steering,
suspension strokes) and the geometry of `landair_model.geometry` into a list of `MarkerSpec`: plain
descriptions (namespace, id, shape, pose in the world frame, scale, colours, points) that the node
copies into visualization_msgs/Marker one to one. Everything is in the world frame (odom, ENU);
``in_body_frame`` re-expresses the robot's markers in base_link, where the viz node publishes
them (the terrain stays in odom).

Frames. base_link sits at the centre of mass (which moves with the arms, see geometry.py); the
chassis frame is parallel to it with its origin at the centre of the body cuboid. A body-frame
vector v is placed in the world as ``p + R v`` with R the rotation of the quaternion [x, y, z, w].

Robot markers (namespace, ids, shape):

- ``body`` 0: CUBE of body.length x body.width x body.height at the chassis origin.
- ``arm`` 0..3 (FL, FR, RL, RR): CUBE from the pivot to the rotor hub, its x axis along the arm,
  its z axis along the rotor axis (so the fold angle and the front arms' tilt are visible). Given
  the state's rotor positions, the arms end exactly there and the servo tilts (not in PlantState)
  are recovered from them, so an arm that thrust pushes up shows it; else the nominal tilts.
- ``rotor`` 0..3: CYLINDER disc of the propeller radius centred on the hub, axis = rotor axis.
  Green when all four pins are engaged, else red for an arm whose pin is not engaged and amber for
  an arm whose pin is engaged while another is not.
- ``wheel`` 0..3: CYLINDER of the wheel radius at the wheel centre, axis along the axle, turned
  by the front wheels' Ackermann angles. Darker when in contact with the ground.

Terrain marker: ``terrain`` 0, a TRIANGLE_LIST over a square patch aligned with the slope heading
(u along the heading, v across it), coloured per triangle by its slope angle. Smooth terrain is
piecewise planar (flat up to the slope foot, a plane beyond), so its mesh has vertices only at the
patch edges and on the foot line and is exact; rough terrain is sampled on a grid. Every vertex
height is `Terrain.height` at that vertex.
"""
import dataclasses
import math

import numpy as np
from scipy.spatial.transform import Rotation

from landair_model import geometry

CUBE = 'CUBE'
CYLINDER = 'CYLINDER'
TRIANGLE_LIST = 'TRIANGLE_LIST'
KINDS = (CUBE, CYLINDER, TRIANGLE_LIST)

ROBOT_NAMESPACES = (('body', 1), ('arm', 4), ('rotor', 4), ('wheel', 4))
ROBOT_MARKER_COUNT = sum(n for _, n in ROBOT_NAMESPACES)
TERRAIN_NS = 'terrain'
# Upper bound on the terrain mesh, so a bad resolution cannot build a message of gigabytes.
MAX_TERRAIN_TRIANGLES = 200_000


class MarkerInputError(ValueError):
    """A state array or a terrain-mesh argument is malformed; the message names it."""


@dataclasses.dataclass(frozen=True)
class MarkerStyle:
    """Colours (RGBA, each in [0, 1]) and the sizes the plant parameters do not give (m)."""
    body_color: tuple = (0.22, 0.25, 0.30, 1.0)
    arm_color: tuple = (0.72, 0.72, 0.75, 1.0)
    rotor_locked_color: tuple = (0.10, 0.80, 0.25, 0.55)
    rotor_pin_engaged_color: tuple = (1.00, 0.65, 0.00, 0.55)
    rotor_unlocked_color: tuple = (0.90, 0.10, 0.10, 0.55)
    wheel_contact_color: tuple = (0.06, 0.06, 0.06, 1.0)
    wheel_air_color: tuple = (0.35, 0.40, 0.55, 1.0)
    terrain_flat_color: tuple = (0.55, 0.60, 0.52, 1.0)
    terrain_steep_color: tuple = (0.62, 0.42, 0.22, 1.0)
    terrain_steep_deg: float = 35.0    # slope angle that gets the full steep colour
    disc_thickness: float = 0.01
    wheel_width: float = 0.06
    pin_engaged_min: float = 1.0       # pin travel counted as engaged (the plant's pin_engaged)

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if f.name.endswith('_color'):
                if (len(value) != 4 or not all(isinstance(c, (int, float)) for c in value)
                        or not all(0.0 <= c <= 1.0 for c in value)):
                    raise MarkerInputError(
                        f'MarkerStyle.{f.name} = {value!r} must be 4 numbers (RGBA) in [0, 1]')
        for name, lo, hi in (('terrain_steep_deg', 0.1, 90.0), ('disc_thickness', 1e-4, 1.0),
                             ('wheel_width', 1e-3, 2.0), ('pin_engaged_min', 0.0, 1.0)):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and lo <= value <= hi):
                raise MarkerInputError(f'MarkerStyle.{name} = {value!r} must be in [{lo}, {hi}]')


@dataclasses.dataclass(frozen=True, eq=False)
class MarkerSpec:
    """One marker in the world frame (or in base_link, after ``in_body_frame``).

    position (3,) m; orientation (4,) unit quaternion [x, y, z, w]; scale (3,) m (CUBE: edge
    lengths along its own x, y, z; CYLINDER: diameter x, diameter y, height along its z;
    TRIANGLE_LIST: 1, 1, 1); color (4,) RGBA; points (3n, 3) m and colors (3n, 4) RGBA for a
    TRIANGLE_LIST (three consecutive points per triangle, given in the world frame), else None.
    """
    ns: str
    id: int
    kind: str
    position: np.ndarray
    orientation: np.ndarray
    scale: np.ndarray
    color: tuple
    points: np.ndarray = None
    colors: np.ndarray = None


def _array(value, shape, name):
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise MarkerInputError(f'{name} must be a numeric array of shape {shape}') from exc
    if a.shape != shape:
        raise MarkerInputError(f'{name} must have shape {shape}, got {a.shape}')
    if not np.all(np.isfinite(a)):
        raise MarkerInputError(f'{name} must be finite, got {a.tolist()!r}')
    return a


def _unit_quaternion(q, name='orientation'):
    q = _array(q, (4,), name)
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > 1e-3:
        raise MarkerInputError(f'{name} must be a unit quaternion [x, y, z, w] (norm within '
                               f'1e-3 of 1), got norm {norm:.6g}')
    return q / norm


def _frame_quaternion(x_axis, z_axis):
    """[x, y, z, w] of the right-handed frame with the given x axis and (orthogonalised) z axis."""
    x = x_axis / np.linalg.norm(x_axis)
    z = z_axis - np.dot(z_axis, x) * x
    z = z / np.linalg.norm(z)
    return Rotation.from_matrix(np.column_stack([x, np.cross(z, x), z])).as_quat()


def _z_quaternion(z_axis):
    """[x, y, z, w] of a frame with z axis z_axis (the rotation of least angle from world z)."""
    z = z_axis / np.linalg.norm(z_axis)
    axis = np.cross([0.0, 0.0, 1.0], z)
    s = float(np.linalg.norm(axis))
    angle = math.atan2(s, float(z[2]))
    if s < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0]) if z[2] < 0.0 else np.array([0.0, 0.0, 0.0, 1.0])
    return Rotation.from_rotvec(axis / s * angle).as_quat()


@dataclasses.dataclass(frozen=True, eq=False)
class ArmGeometry:
    """Arm ends and axes in the world frame, each (4, 3): pivots, hubs (rotor positions), the unit
    vector along each arm (pivot to hub) and the unit rotor axis; body_center (3,) m, the centre
    of the body cuboid; tilts (4,) rad, the arm tilts used."""
    pivots: np.ndarray
    hubs: np.ndarray
    along: np.ndarray
    rotor_axes: np.ndarray
    body_center: np.ndarray
    tilts: np.ndarray


# Largest accepted gap between a published rotor position and the arm's reach (m). The plant
# publishes rotor positions of the arm angles at the start of a control step (up to a few mm
# behind the fold angles while an arm moves); a larger gap means the state is inconsistent.
ROTOR_POSITION_TOLERANCE = 0.02


def arm_tilts_from_rotor_positions(params, position, orientation, arm_fold_angle,
                                   rotor_position):
    """(4,) rad, the arm tilts that put the rotor hubs at rotor_position (4, 3) m in odom.

    PlantState carries the rotor positions but not the tilt angles of the dual-axis servos, which
    lag their schedule and are pushed up by thrust on an unlocked arm; this recovers them. With
    the pivot and the fold angle known, the hub's elevation above the pivot gives the tilt; the
    centre of mass depends weakly on the tilts (tip masses are 4 % of the total), so a
    fixed-point iteration from the nominal tilts converges in a few passes. Raises
    MarkerInputError if a hub is further than ROTOR_POSITION_TOLERANCE from the arm's reach.
    """
    p = _array(position, (3,), 'position')
    rot = Rotation.from_quat(_unit_quaternion(orientation))
    angles = _array(arm_fold_angle, (4,), 'arm_fold_angle')
    hubs_b = rot.inv().apply(_array(rotor_position, (4, 3), 'rotor_position') - p)
    pivots_c = geometry.pivot_positions_chassis(params)
    length = geometry.arm_length(params)
    tilts = geometry.nominal_tilts(params, angles)
    for _ in range(20):
        d = hubs_b + geometry.com_chassis(params, angles, tilts) - pivots_c
        new = np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1]))
        done = np.max(np.abs(new - tilts)) < 1e-13
        tilts = new
        if done:
            break
    d = hubs_b + geometry.com_chassis(params, angles, tilts) - pivots_c
    reach = geometry.tip_positions_chassis(params, angles, tilts) - pivots_c
    gap = np.linalg.norm(d - reach, axis=1)
    if np.max(gap) > ROTOR_POSITION_TOLERANCE:
        i = int(np.argmax(gap))
        raise MarkerInputError(
            f'rotor_position[{i}] is {gap[i]:.3f} m from where an arm of length {length:.3f} m '
            f'at arm_fold_angle[{i}] = {angles[i]:.4f} rad can put it (allowed '
            f'{ROTOR_POSITION_TOLERANCE} m)')
    return tilts


def arm_geometry_world(params, position, orientation, arm_fold_angle, arm_tilts=None,
                       rotor_position=None):
    """Pivots, rotor hubs and axes of the four arms in the world frame (see ArmGeometry).

    params: PlantParams; position (3,) m, the centre of mass in odom; orientation (4,) [x, y, z, w]
    of base_link in odom; arm_fold_angle (4,) rad; arm_tilts (4,) rad or None; rotor_position
    (4, 3) m in odom or None. With rotor_position the hubs are exactly those points and the tilts
    (unless given) are recovered from them; without it the hubs follow from the geometry and the
    tilts (unless given) from the servo's nominal schedule (geometry.nominal_tilts).
    """
    p = _array(position, (3,), 'position')
    q = _unit_quaternion(orientation)
    rot = Rotation.from_quat(q)
    angles = _array(arm_fold_angle, (4,), 'arm_fold_angle')
    if arm_tilts is not None:
        tilts = _array(arm_tilts, (4,), 'arm_tilts')
    elif rotor_position is not None:
        tilts = arm_tilts_from_rotor_positions(params, p, q, angles, rotor_position)
    else:
        tilts = geometry.nominal_tilts(params, angles)
    com = geometry.com_chassis(params, angles, tilts)
    pivots = p + rot.apply(geometry.pivot_positions_chassis(params) - com)
    if rotor_position is None:
        hubs = p + rot.apply(geometry.rotor_positions_body(params, angles, tilts))
    else:
        hubs = _array(rotor_position, (4, 3), 'rotor_position')
    along = hubs - pivots
    along /= np.linalg.norm(along, axis=1, keepdims=True)
    axes = rot.apply(geometry.rotor_axes_body(params, angles, tilts))
    return ArmGeometry(pivots=pivots, hubs=hubs, along=along, rotor_axes=axes,
                       body_center=p + rot.apply(-com), tilts=tilts)


def wheel_centers_body(params, arm_fold_angle, suspension_stroke, arm_tilts=None):
    """(4, 3) m, wheel centres in base_link: each strut runs down body z from its attachment point,
    strut_length long at full extension and shortened by its stroke (compression, m, (4,))."""
    angles = _array(arm_fold_angle, (4,), 'arm_fold_angle')
    stroke = _array(suspension_stroke, (4,), 'suspension_stroke')
    attach = geometry.wheel_positions_body(params, angles, arm_tilts)
    drop = params.suspension.strut_length - stroke
    return attach - np.outer(drop, [0.0, 0.0, 1.0])


def robot_markers(params, position, orientation, arm_fold_angle, lock_pin, front_wheel_steer,
                  suspension_stroke, wheel_contact=None, rotor_position=None, arm_tilts=None,
                  style=None):
    """The 13 robot markers (see the module docstring) for one plant state.

    position (3,) m and orientation (4,) [x, y, z, w]: base_link (centre of mass) in odom;
    arm_fold_angle (4,) rad; lock_pin (4,) normalized pin travel in [0, 1]; front_wheel_steer (2,)
    rad (FL, FR, + = left); suspension_stroke (4,) m; wheel_contact (4,) bool or None (all in
    contact); rotor_position (4, 3) m in odom or None: the arms end there and their tilts are
    recovered from it (see arm_geometry_world); arm_tilts (4,) rad or None; style: MarkerStyle.
    Returns a list of MarkerSpec in the order body, arms, rotors, wheels.
    """
    style = MarkerStyle() if style is None else style
    pins = _array(lock_pin, (4,), 'lock_pin')
    if np.any(pins < -1e-9) or np.any(pins > 1.0 + 1e-9):
        raise MarkerInputError(f'lock_pin must be in [0, 1], got {pins.tolist()!r}')
    steer = _array(front_wheel_steer, (2,), 'front_wheel_steer')
    contact = (np.ones(4, dtype=bool) if wheel_contact is None
               else np.asarray(wheel_contact, dtype=bool))
    if contact.shape != (4,):
        raise MarkerInputError(f'wheel_contact must have shape (4,), got {contact.shape}')
    q = _unit_quaternion(orientation)
    rot = Rotation.from_quat(q)
    arms = arm_geometry_world(params, position, q, arm_fold_angle, arm_tilts, rotor_position)
    body = params.body
    specs = [MarkerSpec('body', 0, CUBE, arms.body_center, q,
                        np.array([body.length, body.width, body.height]), style.body_color)]

    for i in range(4):
        length = float(np.linalg.norm(arms.hubs[i] - arms.pivots[i]))
        specs.append(MarkerSpec(
            'arm', i, CUBE, 0.5 * (arms.pivots[i] + arms.hubs[i]),
            _frame_quaternion(arms.along[i], arms.rotor_axes[i]),
            np.array([length, params.arms.section_width, params.arms.section_height]),
            style.arm_color))

    engaged = pins >= style.pin_engaged_min
    radius = params.rotors.radius
    disc = np.array([2.0 * radius, 2.0 * radius, style.disc_thickness])
    for i in range(4):
        color = (style.rotor_locked_color if engaged.all() else
                 style.rotor_pin_engaged_color if engaged[i] else style.rotor_unlocked_color)
        specs.append(MarkerSpec('rotor', i, CYLINDER, arms.hubs[i].copy(),
                                _z_quaternion(arms.rotor_axes[i]), disc, color))

    centers = np.asarray(position, dtype=float) + rot.apply(
        wheel_centers_body(params, arm_fold_angle, suspension_stroke, arms.tilts))
    wheel_radius = params.chassis.wheel_radius
    wheel = np.array([2.0 * wheel_radius, 2.0 * wheel_radius, style.wheel_width])
    steer_angles = (steer[0], steer[1], 0.0, 0.0)
    # The cylinder's z axis along the axle (body y), turned about body z by the steering angle.
    axle_up = Rotation.from_rotvec([-math.pi / 2.0, 0.0, 0.0])
    for i in range(4):
        local = Rotation.from_rotvec([0.0, 0.0, steer_angles[i]]) * axle_up
        specs.append(MarkerSpec(
            'wheel', i, CYLINDER, centers[i], (rot * local).as_quat(), wheel,
            style.wheel_contact_color if contact[i] else style.wheel_air_color))
    return specs


def in_body_frame(specs, position, orientation):
    """``specs`` (world-frame MarkerSpecs, e.g. of robot_markers) re-expressed in base_link:
    position R^T (p_w - p), orientation q^-1 q_w, for the base_link pose ``position`` (3,) m and
    ``orientation`` (4,) [x, y, z, w] in odom. TRIANGLE_LIST points are moved the same way.
    Placing the result with that pose (the plant's odom -> base_link transform) gives the input
    back."""
    p = np.asarray(position, dtype=float)
    inverse = Rotation.from_quat(_unit_quaternion(orientation)).inv()
    out = []
    for spec in specs:
        points = None if spec.points is None else inverse.apply(spec.points - p)
        out.append(dataclasses.replace(
            spec, position=inverse.apply(spec.position - p),
            orientation=(inverse * Rotation.from_quat(spec.orientation)).as_quat(),
            points=points))
    return out


def _breaks(lo, hi, step, extra):
    """Sorted grid coordinates from lo to hi: every `step` (None = ends only), plus `extra`."""
    if step is None:
        pts = [lo, hi]
    else:
        n = max(1, int(math.ceil((hi - lo) / step - 1e-9)))
        pts = list(np.linspace(lo, hi, n + 1))
    # The extra points (the slope foot) are kept exactly; grid points within 1 mm of one are
    # dropped, so no sliver triangles appear.
    extra = [e for e in extra if lo + 1e-3 < e < hi - 1e-3]
    out = [p for p in pts if all(abs(p - e) > 1e-3 for e in extra)] + extra
    return np.unique(np.asarray(out, dtype=float))


def terrain_mesh(terrain, extent, resolution=None, center=(0.0, 0.0)):
    """Triangle mesh of a square terrain patch aligned with the slope heading.

    terrain: landair_model.terrain.Terrain; extent m, half the side of the square; center (2,) m,
    its centre in odom x, y; resolution m, grid spacing used on rough terrain (None: 0.25 m).
    Smooth terrain (no roughness) is meshed exactly with vertices at the square's edges and on the
    slope foot only. Returns vertices (n, 3) m in odom and triangles (m, 3) vertex indices, each
    triangle counter-clockwise seen from above (its normal points up).
    """
    if not (isinstance(extent, (int, float)) and math.isfinite(extent) and extent > 0.0):
        raise MarkerInputError(f'terrain extent must be a finite number > 0 m, got {extent!r}')
    cx, cy = _array(center, (2,), 'terrain center')
    tp = terrain.params
    rough = tp.roughness_class is not None
    if rough:
        step = 0.25 if resolution is None else resolution
        if not (isinstance(step, (int, float)) and math.isfinite(step) and step > 0.0):
            raise MarkerInputError(
                f'terrain resolution must be a finite number > 0 m, got {resolution!r}')
        cells = math.ceil(2.0 * extent / step - 1e-9)
        if 2 * (cells + 1) ** 2 > MAX_TERRAIN_TRIANGLES:
            raise MarkerInputError(
                f'terrain mesh of extent {extent:g} m at resolution {step:g} m would have about '
                f'{2 * (cells + 1) ** 2} triangles; allowed at most {MAX_TERRAIN_TRIANGLES} '
                '(use a coarser resolution or a smaller extent)')
    else:
        step = None
    ch, sh = math.cos(tp.slope_heading), math.sin(tp.slope_heading)
    # Patch coordinates: u along the heading, v across it, both relative to the world origin.
    u0 = cx * ch + cy * sh
    v0 = -cx * sh + cy * ch
    us = _breaks(u0 - extent, u0 + extent, step, [tp.slope_start])
    vs = _breaks(v0 - extent, v0 + extent, step, [])
    uu, vv = np.meshgrid(us, vs, indexing='ij')
    x = uu * ch - vv * sh
    y = uu * sh + vv * ch
    z = np.array([terrain.height(xi, yi) for xi, yi in zip(x.ravel(), y.ravel())])
    vertices = np.column_stack([x.ravel(), y.ravel(), z])
    nu, nv = len(us), len(vs)
    idx = np.arange(nu * nv).reshape(nu, nv)
    a, b = idx[:-1, :-1].ravel(), idx[1:, :-1].ravel()
    c, d = idx[1:, 1:].ravel(), idx[:-1, 1:].ravel()
    # (u, v) is right-handed like (x, y), so a -> b -> c is counter-clockwise from above.
    triangles = np.concatenate([np.column_stack([a, b, c]), np.column_stack([a, c, d])])
    return vertices, triangles


def triangle_normals(vertices, triangles):
    """(m, 3) unit normals of the triangles (right-hand rule on the vertex order)."""
    v = np.asarray(vertices, dtype=float)[np.asarray(triangles)]
    n = np.cross(v[:, 1] - v[:, 0], v[:, 2] - v[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def terrain_marker(terrain, extent, resolution=None, center=(0.0, 0.0), style=None):
    """The terrain as one TRIANGLE_LIST MarkerSpec (namespace 'terrain', id 0), each triangle
    coloured between the flat and the steep colour by its slope angle (0 .. terrain_steep_deg)."""
    style = MarkerStyle() if style is None else style
    vertices, triangles = terrain_mesh(terrain, extent, resolution, center)
    normals = triangle_normals(vertices, triangles)
    slope = np.degrees(np.arccos(np.clip(normals[:, 2], -1.0, 1.0)))
    frac = np.clip(slope / style.terrain_steep_deg, 0.0, 1.0)[:, None]
    flat = np.asarray(style.terrain_flat_color)
    steep = np.asarray(style.terrain_steep_color)
    tri_colors = flat + frac * (steep - flat)
    return MarkerSpec(TERRAIN_NS, 0, TRIANGLE_LIST, np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0]),
                      np.ones(3), style.terrain_flat_color,
                      points=vertices[triangles].reshape(-1, 3),
                      colors=np.repeat(tri_colors, 3, axis=0))


class SimTimeDecimator:
    """Decides which states to publish: at most one per period of simulation time.

    Time is cut into slots [k T, (k+1) T) in integer nanoseconds; the first state taken in a new
    slot is due. A state older than the last one taken (a restarted plant or a replay looping
    back) starts over, so its slot is due again. `due` only asks; `take` records a published
    state, so a state that turns out unpublishable leaves its slot open for the next one.
    """

    def __init__(self, period):
        if not (isinstance(period, (int, float)) and math.isfinite(period) and period > 0.0):
            raise MarkerInputError(f'decimation period must be a finite number > 0 s, '
                                   f'got {period!r}')
        self.period_ns = max(1, int(round(period * 1e9)))
        self._last_ns = None

    def due(self, t_ns):
        """True if the state at simulation time t_ns (int, ns) should be published."""
        t_ns = int(t_ns)
        last = self._last_ns
        return last is None or t_ns < last or t_ns // self.period_ns != last // self.period_ns

    def take(self, t_ns):
        """Record that the state at t_ns (int, ns) was published."""
        self._last_ns = int(t_ns)
