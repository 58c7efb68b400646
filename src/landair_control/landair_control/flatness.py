"""Differential flatness of the multirotor: thrust, attitude and body rates from the flat outputs
(position and yaw) and their derivatives. Pure: no rclpy.

With the thrust vector c = a + g e_z (m/s^2), the collective thrust is f = m |c| and the body z
axis is z_b = c / |c|. Its derivative follows from the jerk j:

    dz_b/dt = (I - z_b z_b^T) j / |c|,  omega_perp = z_b x dz_b/dt,  |omega_perp| = |c x j|/|c|^2

(yaw held constant, so the body-rate component along z_b is zero). Quaternions are [x, y, z, w]
(ROS order); rotation matrices map body FLU to world ENU.
"""
import math

import numpy as np

from landair_model import rotations

E_Z = np.array([0.0, 0.0, 1.0])


def cross3(a, b):
    """a x b for two 3-vectors, (3,) array. np.cross costs ~25 us per call on small vectors
    (axis handling); the control step needs a handful of these."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def thrust_vector(acceleration, gravity):
    """c = a + g e_z, m/s^2, shape of ``acceleration`` (..., 3)."""
    c = np.array(acceleration, dtype=float)
    c[..., 2] += gravity
    return c


def collective_thrust(acceleration, mass, gravity):
    """f = m |a + g e_z|, N, shape (...)."""
    return mass * np.linalg.norm(thrust_vector(acceleration, gravity), axis=-1)


def body_rate_norm(acceleration, jerk, gravity):
    """|omega_perp| = |c x j| / |c|^2, rad/s, for arrays (..., 3)."""
    c = thrust_vector(acceleration, gravity)
    cross = np.cross(c, np.asarray(jerk, dtype=float))
    return np.linalg.norm(cross, axis=-1) / np.sum(c * c, axis=-1)


def body_rate_vector(acceleration, jerk, gravity):
    """omega_perp = z_b x dz_b/dt in the world frame, rad/s, (3,)."""
    return np.array(body_rate_floats(acceleration, jerk, gravity))


def body_rate_floats(acceleration, jerk, gravity):
    """body_rate_vector as a tuple of 3 floats (acceleration, jerk: 3 numbers each). The two
    dot products stay numpy's, so the rounding is that of body_rate_vector."""
    c = np.array((float(acceleration[0]), float(acceleration[1]),
                  float(acceleration[2]) + gravity))
    n = math.sqrt(float(c @ c))
    z = c / n
    j = np.asarray(jerk, dtype=float)
    zj = float(z @ j)
    z0, z1, z2 = z.tolist()
    j0, j1, j2 = j.tolist()
    d0, d1, d2 = (j0 - zj * z0) / n, (j1 - zj * z1) / n, (j2 - zj * z2) / n
    return (z1 * d2 - z2 * d1, z2 * d0 - z0 * d2, z0 * d1 - z1 * d0)


def rotation_from_thrust(z_b, yaw):
    """Rotation matrix (3, 3) with body z along z_b (unit (3,)) and heading ``yaw`` (rad).

    The body x axis is the projection of (cos yaw, sin yaw, 0) onto the plane normal to z_b; near
    a singular case (z_b horizontal along the heading) the heading's normal is used instead.
    """
    z0, z1, z2 = float(z_b[0]), float(z_b[1]), float(z_b[2])
    cy, sy = math.cos(yaw), math.sin(yaw)
    # y_b = z_b x x_c with x_c = (cos yaw, sin yaw, 0), normalised.
    y0, y1, y2 = -z2 * sy, z2 * cy, z0 * sy - z1 * cy
    norm = math.sqrt(y0 * y0 + y1 * y1 + y2 * y2)
    if norm < 1e-6:
        y0, y1, y2 = -sy, cy, 0.0
    else:
        y0, y1, y2 = y0 / norm, y1 / norm, y2 / norm
    x0, x1, x2 = y1 * z2 - y2 * z1, y2 * z0 - y0 * z2, y0 * z1 - y1 * z0
    return np.array([[x0, y0, z0], [x1, y1, z1], [x2, y2, z2]])


def quat_to_matrix(q):
    """Rotation matrix (3, 3) of a unit quaternion [x, y, z, w] (landair_model.rotations)."""
    return np.array(rotations.rotation(*map(float, q))).reshape(3, 3)


def matrix_to_quat(r):
    """Unit quaternion [x, y, z, w] of a rotation matrix (3, 3), w >= 0."""
    m = np.asarray(r, dtype=float)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0.0:
        s = math.sqrt(tr + 1.0) * 2.0
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, s / 4]
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2]) * 2.0
        q = [s / 4, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s]
    elif m[1, 1] > m[2, 2]:
        s = math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2]) * 2.0
        q = [(m[0, 1] + m[1, 0]) / s, s / 4, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s]
    else:
        s = math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1]) * 2.0
        q = [(m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, s / 4, (m[1, 0] - m[0, 1]) / s]
    q = np.array(q)
    q /= np.linalg.norm(q)
    return q if q[3] >= 0.0 else -q


def euler_from_matrix(r):
    """(roll, pitch, yaw) in rad, ZYX convention (R = Rz(yaw) Ry(pitch) Rx(roll))."""
    m = np.asarray(r, dtype=float)
    pitch = math.asin(max(-1.0, min(1.0, -m[2, 0])))
    roll = math.atan2(m[2, 1], m[2, 2])
    yaw = math.atan2(m[1, 0], m[0, 0])
    return roll, pitch, yaw


def roll_pitch_from_z(z_b, yaw):
    """(roll, pitch) in rad of the attitude with body z along z_b (3,) at heading yaw (ZYX)."""
    c, s = math.cos(yaw), math.sin(yaw)
    zx = c * z_b[0] + s * z_b[1]
    zy = -s * z_b[0] + c * z_b[1]
    pitch = math.atan2(zx, z_b[2])
    roll = math.asin(max(-1.0, min(1.0, -zy / np.linalg.norm(z_b))))
    return roll, pitch


def slope_normal(slope_angle, slope_heading):
    """Unit upward normal (3,) of a plane rising at ``slope_angle`` (rad) along ``slope_heading``.

    The surface z = tan(angle) (x cos(heading) + y sin(heading)) has the normal
    (-sin(angle) cos(heading), -sin(angle) sin(heading), cos(angle)).
    """
    s = math.sin(slope_angle)
    return np.array([-s * math.cos(slope_heading), -s * math.sin(slope_heading),
                     math.cos(slope_angle)])


TOUCHDOWN_MODES = ('glide', 'level')


def touchdown_acceleration(normal, gravity, mode='glide'):
    """Acceleration a (3,) with a + g e_z parallel to the unit (upward) normal n.

    Every such a is lambda n - g e_z (lambda > 0): its tangential part is g sin(angle) down the
    slope whatever lambda is. mode 'glide': lambda = g (n . e_z), the smallest |a|; the thrust
    carries exactly the normal component of gravity, the normal acceleration is zero, so the
    approach along the normal runs at constant speed. mode 'level': lambda = g / (n . e_z), the
    vertical acceleration is zero (constant descent rate, horizontal braking g tan(angle)).
    """
    n = np.asarray(normal, dtype=float)
    if mode == 'glide':
        lam = gravity * n[2]
    elif mode == 'level':
        lam = gravity / n[2]
    else:
        raise ValueError(f"mode must be one of {TOUCHDOWN_MODES}, got {mode!r}")
    return lam * n - gravity * E_Z
