"""Arm-dependent geometry of the land-air robot: rotor positions and axes, inertia, span, area.

Pure functions of `PlantParams` and the arm fold angles (4,) rad (FL, FR, RL, RR; 0 = unfolded,
positive towards folded). No rclpy.

Frames. The *chassis frame* (FLU) has its origin at the centre of the body cuboid; all lengths in
params.arms / params.chassis are given in it. The *body frame* used by the plant (base_link) is
parallel to it with its origin at the centre of mass of the whole robot. Because folding moves the
arms' mass, the centre of mass moves with the arm angles (a few mm in x, up to about 2 cm in z for
the default parameters); every ``*_body`` function here returns vectors relative to the centre of
mass *for the arm angles given*. `reference_com_chassis` is the centre of mass with the arms
unfolded, `com_offset` the shift of the centre of mass from it.

Arm kinematics. Each arm is a cuboid from its pivot to its tip, where the rotor hub sits (motor and
propeller lumped into a point mass at the tip). Seen from above the arm points along azimuth
``psi_i = psi0_i + sign_i * fold_i``; unfolded, the tips sit at (+-span/2, +-span/2): an X
quadrotor with 45 deg half angle seen from the centre. Folded (fold = params.folded_angles), the
front arms point backwards and the rear arms forwards, lying along the body sides. The dual-axis
servo also tilts the arm up by ``tilt_i`` about the horizontal axis across it; nominally (the
servo's schedule) ``tilt_i = folded_tilt_i * fold_i / folded_angle_i``, which ends at 20 deg up for
the front arms and 0 for the rear arms (staggered folding, so the crossing arms do not collide).
The rotor axis is perpendicular to the arm: ``n = (-sin(tilt) cos(psi), -sin(tilt) sin(psi),
cos(tilt))``.

What "span" and "projected area" measure: the horizontal outline of the robot is the set of the
four corners of the body footprint (params.body.length x params.body.width, centred on the chassis
origin) and the four rotor hubs (arm tips), projected on the body x-y plane. ``span`` is the
larger of its extents along body x and body y (length and width, as the paper quotes them),
``projected_area`` the area of its convex hull. Propeller discs are not included (the paper's
1250 mm are the hub-to-hub frame size; the 26-inch discs reach beyond it). With the defaults:
unfolded span 1.25 m (hubs at +-0.625 m), folded span 0.70 m (the body length; the folded tips lie
inside the footprint), projected area 1.5625 m^2 -> 0.329 m^2, i.e. 78.9 % smaller.

Ride heights (for controllers and planners, no need to copy the plant's placement):
``contact_height(params, arm_angles=None)`` is the CoM height above flat ground when the wheels
first touch (body level, struts fully extended, tires undeflected; ``wheel_contact_points`` are
those wheel bottoms); ``static_ride_height(params, arm_angles=None)`` the CoM height at rest on
the wheels, with ``static_wheel_loads`` the tire loads (see their docstrings for how closely
they match the plant's exact equilibrium).
"""
import collections
import math

import numpy as np

# Fold direction of each arm (FL, FR, RL, RR): sign of the azimuth change when folding.
FOLD_SIGN = (1.0, -1.0, -1.0, 1.0)
# Corner signs of the pivots and wheels in x and y.
CORNER_X = (1.0, 1.0, -1.0, -1.0)
CORNER_Y = (1.0, -1.0, 1.0, -1.0)


def _angles(arm_angles, name='arm_angles'):
    a = np.asarray(arm_angles, dtype=float)
    if a.shape != (4,) or not np.all(np.isfinite(a)):
        raise ValueError(f'{name} must be 4 finite angles in rad, got {arm_angles!r}')
    return a


def arm_length(params):
    """m, distance from an arm's pivot to its rotor hub."""
    half = params.arms.span_unfolded / 2.0
    return math.hypot(half - params.arms.pivot_x, half - params.arms.pivot_y)


def unfolded_azimuths(params):
    """(4,) rad, azimuth of each arm (seen from above, from body +x) in the unfolded state."""
    half = params.arms.span_unfolded / 2.0
    a = math.atan2(half - params.arms.pivot_y, half - params.arms.pivot_x)
    return np.array([a, -a, math.pi - a, -(math.pi - a)])


def arm_azimuths(params, arm_angles):
    """(4,) rad, azimuth of each arm for the given fold angles."""
    return unfolded_azimuths(params) + np.array(FOLD_SIGN) * _angles(arm_angles)


def nominal_tilts(params, arm_angles):
    """(4,) rad, the servo's tilt schedule: folded_tilt * clip(fold / folded_angle, 0, 1)."""
    a = _angles(arm_angles)
    frac = np.clip(a / np.array(params.folded_angles), 0.0, 1.0)
    return np.array(params.folded_tilts) * frac


def pivot_positions_chassis(params):
    """(4,3) m, arm pivots in the chassis frame."""
    ar = params.arms
    return np.array([[sx * ar.pivot_x, sy * ar.pivot_y, ar.pivot_z]
                     for sx, sy in zip(CORNER_X, CORNER_Y)])


def _arm_frames(params, arm_angles, arm_tilts):
    a = _angles(arm_angles)
    t = nominal_tilts(params, a) if arm_tilts is None else _angles(arm_tilts, 'arm_tilts')
    psi = unfolded_azimuths(params) + np.array(FOLD_SIGN) * a
    cp, sp, ct, st = np.cos(psi), np.sin(psi), np.cos(t), np.sin(t)
    d = np.stack([ct * cp, ct * sp, st], axis=1)          # along the arm, outwards
    lat = np.stack([-sp, cp, np.zeros(4)], axis=1)         # across the arm, horizontal
    n = np.stack([-st * cp, -st * sp, ct], axis=1)         # rotor axis, perpendicular to the arm
    return d, lat, n


def tip_positions_chassis(params, arm_angles, arm_tilts=None):
    """(4,3) m, rotor hubs in the chassis frame."""
    d, _, _ = _arm_frames(params, arm_angles, arm_tilts)
    return pivot_positions_chassis(params) + arm_length(params) * d


def wheel_attach_chassis(params):
    """(4,3) m, suspension attachment points in the chassis frame."""
    ch = params.chassis
    xs = (ch.wheel_x_front, ch.wheel_x_front, ch.wheel_x_rear, ch.wheel_x_rear)
    return np.array([[x, sy * ch.wheel_y, ch.wheel_attach_z] for x, sy in zip(xs, CORNER_Y)])


def _point_masses(params, arm_angles, arm_tilts):
    """Masses (n,), positions (n,3) in the chassis frame, and local inertia tensors (n,3,3)."""
    ar, body = params.arms, params.body
    length = arm_length(params)
    d, lat, n = _arm_frames(params, arm_angles, arm_tilts)
    piv = pivot_positions_chassis(params)
    masses, pos, local = [], [], []
    # Body cuboid: the core (chassis + battery) body.core_com_z above the chassis origin, the
    # flight electronics at the origin; the cuboid's own inertia split between them by mass.
    lx, ly, lz = body.length, body.width, body.height
    cuboid = np.diag([ly ** 2 + lz ** 2, lx ** 2 + lz ** 2, lx ** 2 + ly ** 2]) / 12.0
    for mass, z in ((params.body_core_mass, body.core_com_z),
                    (body.flight_electronics_mass, 0.0)):
        masses.append(mass)
        pos.append(np.array([0.0, 0.0, z]))
        local.append(mass * cuboid)
    w, h = ar.section_width, ar.section_height
    arm_local = ar.arm_mass / 12.0 * np.diag([w ** 2 + h ** 2, length ** 2 + h ** 2,
                                              length ** 2 + w ** 2])
    for i in range(4):
        rot = np.stack([d[i], lat[i], n[i]], axis=1)      # columns: arm axes in the chassis frame
        masses.append(ar.arm_mass)
        pos.append(piv[i] + 0.5 * length * d[i])
        local.append(rot @ arm_local @ rot.T)
        masses.append(ar.tip_mass)
        pos.append(piv[i] + length * d[i])
        local.append(np.zeros((3, 3)))
    # Unsprung masses lumped at the wheel centres with the struts fully extended.
    drop = np.array([0.0, 0.0, params.suspension.strut_length])
    wheel_centres = wheel_attach_chassis(params) - drop
    for i in range(4):
        masses.append(params.suspension.unsprung_mass)
        pos.append(wheel_centres[i])
        local.append(np.zeros((3, 3)))
    return np.array(masses), np.array(pos), np.array(local)


def com_chassis(params, arm_angles, arm_tilts=None):
    """(3,) m, centre of mass of the whole robot in the chassis frame."""
    m, p, _ = _point_masses(params, arm_angles, arm_tilts)
    return (m[:, None] * p).sum(axis=0) / m.sum()


def reference_com_chassis(params):
    """(3,) m, centre of mass with the arms unfolded, in the chassis frame."""
    return com_chassis(params, np.zeros(4), np.zeros(4))


def com_offset(params, arm_angles, arm_tilts=None):
    """(3,) m, shift of the centre of mass from its unfolded position (chassis axes)."""
    return com_chassis(params, arm_angles, arm_tilts) - reference_com_chassis(params)


def rotor_positions_body(params, arm_angles, arm_tilts=None):
    """(4,3) m, rotor hub positions in the body frame (FLU) relative to the centre of mass."""
    return (tip_positions_chassis(params, arm_angles, arm_tilts)
            - com_chassis(params, arm_angles, arm_tilts))


def rotor_axes_body(params, arm_angles, arm_tilts=None):
    """(4,3) unit thrust directions in the body frame."""
    _, _, n = _arm_frames(params, arm_angles, arm_tilts)
    return n


def inertia_tensor(params, arm_angles, arm_tilts=None):
    """(3,3) kg m^2, inertia of the whole robot about its centre of mass, body axes.

    Body cuboid + four arm cuboids (rotated with the arm, parallel-axis terms) + four tip point
    masses (motor and rotor) + four unsprung point masses at the wheel centres.
    """
    m, p, local = _point_masses(params, arm_angles, arm_tilts)
    c = (m[:, None] * p).sum(axis=0) / m.sum()
    r = p - c
    inertia = local.sum(axis=0)
    for mi, ri in zip(m, r):
        inertia += mi * (np.dot(ri, ri) * np.eye(3) - np.outer(ri, ri))
    return 0.5 * (inertia + inertia.T)


def wheel_positions_body(params, arm_angles=None, arm_tilts=None):
    """(4,3) m, suspension attachment points in the body frame, relative to the centre of mass
    (of the unfolded robot when arm_angles is None, else of the given arm configuration)."""
    if arm_angles is None:
        com = reference_com_chassis(params)
    else:
        com = com_chassis(params, arm_angles, arm_tilts)
    return wheel_attach_chassis(params) - com


def outline_points(params, arm_angles, arm_tilts=None):
    """(8,2) m, body footprint corners and rotor hubs projected on the body x-y plane."""
    hx, hy = params.body.length / 2.0, params.body.width / 2.0
    corners = np.array([[hx, hy], [hx, -hy], [-hx, -hy], [-hx, hy]])
    tips = tip_positions_chassis(params, arm_angles, arm_tilts)[:, :2]
    return np.vstack([corners, tips])


def span(params, arm_angles, arm_tilts=None):
    """m, larger of the outline's extents along body x and body y (see module docstring)."""
    pts = outline_points(params, arm_angles, arm_tilts)
    ext = pts.max(axis=0) - pts.min(axis=0)
    return float(max(ext[0], ext[1]))


def convex_hull_area(points):
    """m^2, area of the convex hull of (n,2) points (Andrew's monotone chain + shoelace).

    points: (n,2) array or a sequence of (x, y) pairs (plain floats: the plant's fast path)."""
    return hull_area_floats([(float(x), float(y)) for x, y in points])


def hull_area_floats(points):
    """convex_hull_area of a list of (x, y) tuples of plain floats (the plant's fast path)."""
    pts = sorted(set(points))
    if len(pts) < 3:
        return 0.0
    lower, upper = [], []
    for chain, seq in ((lower, pts), (upper, reversed(pts))):
        for p in seq:
            px, py = p
            while len(chain) >= 2:
                (ox, oy), (ax, ay) = chain[-2], chain[-1]
                if (ax - ox) * (py - oy) - (ay - oy) * (px - ox) > 0.0:
                    break
                chain.pop()
            chain.append(p)
    hull = lower[:-1] + upper[:-1]
    area = 0.0
    for (x1, y1), (x2, y2) in zip(hull, hull[1:] + hull[:1]):
        area += x1 * y2 - x2 * y1
    return abs(area) / 2.0


def projected_area(params, arm_angles, arm_tilts=None):
    """m^2, area of the convex hull of the outline (vertical projection in body axes)."""
    return convex_hull_area(outline_points(params, arm_angles, arm_tilts))


Configuration = collections.namedtuple(
    'Configuration', 'rotor_positions rotor_axes wheel_positions inertia com span projected_area')


def arm_configuration(params, arm_angles, arm_tilts=None):
    """Everything above for one arm configuration, computed once (the plant's refresh).

    Returns Configuration(rotor_positions (4,3), rotor_axes (4,3), wheel_positions (4,3) body,
    relative to the CoM; inertia (3,3) about the CoM; com (3,) chassis frame; span m;
    projected_area m^2).
    """
    a = _angles(arm_angles)
    t = nominal_tilts(params, a) if arm_tilts is None else _angles(arm_tilts, 'arm_tilts')
    m, p, local = _point_masses(params, a, t)
    com = (m[:, None] * p).sum(axis=0) / m.sum()
    r = p - com
    rr = np.einsum('i,ij,ik->jk', m, r, r)
    inertia = local.sum(axis=0) + np.trace(rr) * np.eye(3) - rr
    inertia = 0.5 * (inertia + inertia.T)
    _, _, axes = _arm_frames(params, a, t)
    tips = pivot_positions_chassis(params) + arm_length(params) * _arm_frames(params, a, t)[0]
    hx, hy = params.body.length / 2.0, params.body.width / 2.0
    outline = np.vstack([[[hx, hy], [hx, -hy], [-hx, -hy], [-hx, hy]], tips[:, :2]])
    ext = outline.max(axis=0) - outline.min(axis=0)
    return Configuration(tips - com, axes, wheel_attach_chassis(params) - com, inertia, com,
                         float(max(ext[0], ext[1])), convex_hull_area(outline))


def arm_inertia_about_pivot(params):
    """kg m^2, arm cuboid (m L^2 / 3) plus tip mass (m L^2), used for both servo axes."""
    length = arm_length(params)
    return params.arms.arm_mass * length ** 2 / 3.0 + params.arms.tip_mass * length ** 2


def wheel_contact_points(params, arm_angles=None, arm_tilts=None):
    """(4,3) m, the wheel bottoms relative to the centre of mass, body axes, struts fully
    extended and tires undeflected (arm_angles None: unfolded)."""
    a = np.zeros(4) if arm_angles is None else arm_angles
    pts = wheel_positions_body(params, a, arm_tilts).copy()
    pts[:, 2] -= params.suspension.strut_length + params.chassis.wheel_radius
    return pts


def contact_height(params, arm_angles=None, arm_tilts=None):
    """m, height of the centre of mass above flat ground at the instant the first wheel touches
    it: body level, struts fully extended, tires undeflected (arm_angles None: unfolded). What
    a landing aims at; below it the tires push (the plant's wheel_contact turns true)."""
    return float(-wheel_contact_points(params, arm_angles, arm_tilts)[:, 2].min())


def static_wheel_loads(params, arm_angles=None, arm_tilts=None):
    """(4,) N, tire loads of the robot resting level on flat ground: the weight split front /
    rear by the lever arms of the axles about the centre of mass (moment balance of the whole
    robot), equally left / right."""
    wa = wheel_positions_body(params, np.zeros(4) if arm_angles is None else arm_angles,
                              arm_tilts)
    xf = 0.5 * (wa[0, 0] + wa[1, 0])
    xr = 0.5 * (wa[2, 0] + wa[3, 0])
    weight = params.mass * params.gravity
    front, rear = weight * -xr / (xf - xr) / 2.0, weight * xf / (xf - xr) / 2.0
    return np.array([front, front, rear, rear])


def static_ride_height(params, arm_angles=None, arm_tilts=None):
    """m, height of the centre of mass above flat ground with the robot resting on its wheels
    (arm_angles None: unfolded), by the lever rule: each corner's tire load
    (static_wheel_loads) deflects its tire by load / vertical stiffness, its spring carries it
    less the wheel's own weight (stroke = that / stiffness, within [0, stroke_max]); the body
    pitches and rolls by the small angles that let all four corners reach the ground (least
    squares over the corners), and the CoM height is that fit's value at the CoM.

    This is where Plant.reset(on_ground=True) starts before it solves the model's exact static
    equilibrium (which also tilts the struts and the tire forces with the body). With the CoM
    centred between the axles (unfolded arms) the two agree to 1e-12 m, folded to 1e-6 m, and
    for a CoM far off centre (axles at +0.22 / -0.34 m, 1.5 deg pitch) to 0.3 mm."""
    a = np.zeros(4) if arm_angles is None else arm_angles
    wa = wheel_positions_body(params, a, arm_tilts)
    sp = params.suspension
    loads = static_wheel_loads(params, a, arm_tilts)
    heights = []
    for i in range(4):
        fs = loads[i] - sp.unsprung_mass * params.gravity
        s = min(max(fs / sp.stiffness, 0.0), sp.stroke_max)
        delta = loads[i] / params.tires.vertical_stiffness
        heights.append(params.chassis.wheel_radius - delta + (sp.strut_length - s) - wa[i, 2])
    # heights_i + x_i pitch - y_i roll = h (same fit as the plant's placement)
    fit = np.linalg.lstsq(np.column_stack([np.ones(4), -wa[:, 0], wa[:, 1]]),
                          np.array(heights), rcond=None)[0]
    return float(fit[0])


def ackermann_angles(params, steering_angle):
    """(left, right) rad: Ackermann angles of the FL and FR wheels for a bicycle angle (+ = left).

    Both wheels turn about the same centre on the rear-axle line: tan(d_l) = l tan(d) / (l - w/2
    tan(d)), tan(d_r) = l tan(d) / (l + w/2 tan(d)), l = wheelbase, w = track.
    """
    if steering_angle == 0.0:
        return 0.0, 0.0
    lb, half_w = params.wheelbase, params.chassis.wheel_y
    t = math.tan(steering_angle)
    return math.atan(lb * t / (lb - half_w * t)), math.atan(lb * t / (lb + half_w * t))
