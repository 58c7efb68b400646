"""The rigid body with the four strut strokes: rotation matrix (landair_model.rotations), the
coupled accelerations (the strokes eliminated exactly, see landair_sim.plant's module docstring)
and the attitude update. Pure: no rclpy; plain floats.
"""
import math

from landair_model.rotations import rotation  # noqa: F401 (the plant takes it from here)


def loads(r, v, w, dist_f, dist_t, drag):
    """(fb, mb, fw): the force and moment accumulators' start values of a step, (3,) each:
    linear damping -D v (body axes, v in body axes) and the disturbance torque less the
    rotational damping D_rot w in body axes (N, N m); the disturbance force less the quadratic
    drag 1/2 rho c_w A |v| v in the world (N).

    r: 9-tuple body -> world; v: (3,) m/s CoM velocity (world); w: (3,) rad/s body angular
    velocity; dist_f: (3,) N world; dist_t: (3,) N m body; drag: (D_xy N s/m, D_z N s/m, D_rot
    N m s/rad, 1/2 rho c_w A kg/m).
    """
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    vx, vy, vz = v
    wx, wy, wz = w
    d_xy, d_z, d_rot, k_quad = drag
    dfx, dfy, dfz = dist_f
    dtx, dty, dtz = dist_t
    kv = k_quad * math.sqrt(vx * vx + vy * vy + vz * vz)
    return ((-d_xy * (r00 * vx + r10 * vy + r20 * vz), -d_xy * (r01 * vx + r11 * vy + r21 * vz),
             -d_z * (r02 * vx + r12 * vy + r22 * vz)),
            (dtx - d_rot * wx, dty - d_rot * wy, dtz - d_rot * wz),
            (dfx - kv * vx, dfy - kv * vy, dfz - kv * vz))


def accelerations(fb, mb, fw, mw, r, w, sd, qs, body):
    """(a_x, a_y, a_z, dw_x, dw_y, dw_z): CoM acceleration m/s^2 and angular acceleration
    rad/s^2 in body axes.

    fb, mb: (3,) N, N m body-axes force and moment; fw, mw: (3,) N, N m world force and moment
    about the CoM (gravity is added here); r: 9-tuple body -> world; w: (3,) rad/s body angular
    velocity; sd: (4,) m/s stroke rates; qs: (sum q_i, sum a_y,i q_i, -sum a_x,i q_i) N, N m of
    the generalised stroke forces (QuarterCars.forces); body: (m kg, m g N, m_u kg, a_0x, a_0y,
    ..., a_3y m strut attachment points, the inertia tensor (9 floats, kg m^2, rows), the
    inverse of the 4x4 block K (16 floats, rows)) of the current geometry.
    Mass matrix [[m I, 0, m_u z], [0, I, m_u c_i], [m_u z^T, m_u c_i^T, m_u]], c_i = r_i x z =
    (y_i, -x_i, 0); the strokes are eliminated exactly, leaving K (body z translation +
    rotation), with the Coriolis terms of the stroke motion.
    """
    (m, mg, mu_w, a0x, a0y, a1x, a1y, a2x, a2y, a3x, a3y, i00, i01, i02, i10, i11, i12, i20,
     i21, i22, k00, k01, k02, k03, k10, k11, k12, k13, k20, k21, k22, k23, k30, k31, k32,
     k33) = body
    r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
    fbx, fby, fbz = fb
    mbx, mby, mbz = mb
    fwx, fwy, fwz = fw
    mwx, mwy, mwz = mw
    wx, wy, wz = w
    q_sum, qc_x, qc_y = qs
    fbx += r00 * fwx + r10 * fwy + r20 * fwz - mg * r20
    fby += r01 * fwx + r11 * fwy + r21 * fwz - mg * r21
    fbz += r02 * fwx + r12 * fwy + r22 * fwz - mg * r22
    mbx += r00 * mwx + r10 * mwy + r20 * mwz
    mby += r01 * mwx + r11 * mwy + r21 * mwz
    mbz += r02 * mwx + r12 * mwy + r22 * mwz
    # relative momentum of the strokes: m_u sum(s') z and m_u sum(c_i s'_i)
    sd0, sd1, sd2, sd3 = sd
    pz_rel = mu_w * (0.0 + sd0 + sd1 + sd2 + sd3)
    hcx = mu_w * (sd0 * a0y + sd1 * a1y + sd2 * a2y + sd3 * a3y)
    hcy = -mu_w * (sd0 * a0x + sd1 * a1x + sd2 * a2x + sd3 * a3x)
    fbx -= wy * pz_rel
    fby += wx * pz_rel
    lwx = i00 * wx + i01 * wy + i02 * wz + hcx
    lwy = i10 * wx + i11 * wy + i12 * wz + hcy
    lwz = i20 * wx + i21 * wy + i22 * wz
    tqx = mbx - (wy * lwz - wz * lwy) - qc_x
    tqy = mby - (wz * lwx - wx * lwz) - qc_y
    tqz = mbz - (wx * lwy - wy * lwx)
    rz_ = fbz - q_sum
    return (fbx / m, fby / m,
            k00 * rz_ + k01 * tqx + k02 * tqy + k03 * tqz,
            k10 * rz_ + k11 * tqx + k12 * tqy + k13 * tqz,
            k20 * rz_ + k21 * tqx + k22 * tqy + k23 * tqz,
            k30 * rz_ + k31 * tqx + k32 * tqy + k33 * tqz)


def stroke_accelerations(q, mu_w, acc, wa):
    """(4,) m/s^2, the stroke accelerations of the corners: generalised stroke force q_i N
    (q (4,)) over m_u kg, less the body's acceleration along body z at the attachment point
    (wa: (4,3) m body axes rel. CoM; acc: (a_z m/s^2, dw_x, dw_y rad/s^2) body axes)."""
    abz, dwx, dwy = acc
    (a0x, a0y, _), (a1x, a1y, _), (a2x, a2y, _), (a3x, a3y, _) = wa
    q0, q1, q2, q3 = q
    return (q0 / mu_w - abz - (a0y * dwx - a0x * dwy),
            q1 / mu_w - abz - (a1y * dwx - a1x * dwy),
            q2 / mu_w - abz - (a2y * dwx - a2x * dwy),
            q3 / mu_w - abz - (a3y * dwx - a3x * dwy))


def rotate(q, w, wr2, dt):
    """[x, y, z, w] the attitude after one step of the body angular velocity w (3,) rad/s
    (wr2 = |w|^2) over dt s (exact rotation, renormalised); q: (4,) unit quaternion."""
    qx, qy, qz, qw = q
    th = math.sqrt(wr2) * dt
    if not th > 0.0:
        return q
    wx, wy, wz = w
    k = math.sin(0.5 * th) / (th / dt)
    dqx, dqy, dqz, dqw = wx * k, wy * k, wz * k, math.cos(0.5 * th)
    qx, qy, qz, qw = (qw * dqx + qx * dqw + qy * dqz - qz * dqy,
                      qw * dqy - qx * dqz + qy * dqw + qz * dqx,
                      qw * dqz + qx * dqy - qy * dqx + qz * dqw,
                      qw * dqw - qx * dqx - qy * dqy - qz * dqz)
    qn = 1.0 / math.sqrt(qx * qx + qy * qy + qz * qz + qw * qw)
    return qx * qn, qy * qn, qz * qn, qw * qn
