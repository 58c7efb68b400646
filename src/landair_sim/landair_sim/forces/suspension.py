"""The quarter car per corner: each wheel (mass m_u) slides along its strut (body z through the
attachment point), pushed by the strut's spring and damper with end stops; the tire is a
spring-damper to the terrain along its normal (normal force >= 0, zero off the ground) with the
magic-formula tire forces on the carcass deflections (landair_model.tires) at the contact point.
Pure: no rclpy; plain floats.
"""
import math

from landair_model import tires


class QuarterCars:
    """The four corners of one plant (suspension, tire and wheel constants, physics step).

    The per-wheel state lives in the plant's (4,) lists, updated in place: s, sd m and m/s
    (stroke, compression positive), ub, yb m (tire carcass deflections), fn N (tire normal
    force), contact bool, fx N (longitudinal tire force), q 1 (generalised stroke force, N),
    geo (tire frame and contact point of the step, None off the ground).
    """
    __slots__ = ('mu_w', 'mug', 'k_s', 'c_s', 's_max', 'k_stop', 'c_stop', 'strut', 'rw',
                 'k_t', 'c_tire', 'tc', 'cdx', 'cdy', 'v_low', 'sig_x', 'sig_y', 'u_lim',
                 'y_lim', 'dt', 'ground')

    def __init__(self, params, dt, ground):
        """params: landair_model.params PlantParams; dt: s, physics step; ground:
        forces.ground.Ground."""
        sp, tp = params.suspension, params.tires
        self.mu_w = sp.unsprung_mass
        self.mug = sp.unsprung_mass * params.gravity
        self.k_s, self.c_s, self.s_max = sp.stiffness, sp.damping, sp.stroke_max
        self.k_stop, self.c_stop, self.strut = sp.stop_stiffness, sp.stop_damping, sp.strut_length
        self.rw = params.chassis.wheel_radius
        self.k_t, self.c_tire = tp.vertical_stiffness, tp.vertical_damping
        self.tc = (tp.B_x, tp.C_x, tp.E_x, tp.B_y, tp.C_y, tp.E_y, tp.relaxation_length_x,
                   tp.relaxation_length_y)
        self.cdx, self.cdy, self.v_low = tp.low_speed_damping_x, tp.low_speed_damping_y, \
            tp.low_speed
        self.sig_x, self.sig_y = tp.relaxation_length_x, tp.relaxation_length_y
        self.u_lim = tp.relaxation_length_x * tp.max_slip_ratio
        self.y_lim = tp.relaxation_length_y * math.tan(tp.max_slip_angle)
        self.dt = dt
        self.ground = ground

    def forces(self, wheels, st, p, v, r, ow, w, wr2, steer_cs, fw, mw):
        """Strut and tire forces of the four corners for one step.

        wheels: (((a_x, a_y, a_z), index), ...) strut attachment points m (body, rel. CoM);
        st: (s, sd, wheel spin rad/s, ub, yb, fn, contact, fx, q, geo) lists (see the class);
        p, v: (3,) m, m/s CoM position and velocity (world); r: 9-tuple body -> world; ow,
        w: (3,) rad/s angular velocity in world and body axes; wr2: |w|^2; steer_cs: (cos,
        sin) of the left and right front wheel angles; fw, mw: (3,) N, N m world force and
        moment (about the CoM) so far. Sets fn, contact, fx, q, geo (and ub = yb = 0 off the
        ground); returns (fw, mw, (sum q_i, sum a_y q_i, -sum a_x q_i)).
        """
        s, sd, wheel, ub, yb, fn_out, contact, fx_w, q_l, tl = st
        px, py, pz = p
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        wx, wy, wz = w
        fwx, fwy, fwz = fw
        mwx, mwy, mwz = mw
        mu_w, strut, rw, ground = self.mu_w, self.strut, self.rw, self.ground
        k_s, c_s, s_max, k_stop, c_stop = self.k_s, self.c_s, self.s_max, self.k_stop, self.c_stop
        flat0 = ground.flat0
        mgr = self.mug * r22
        q_sum = qc_x = qc_y = 0.0
        for (ax, ay, az), i in wheels:
            si = s[i]
            sdi = sd[i]
            # wheel centre relative to the CoM, world axes
            cz_b = az - (strut - si)
            rcz = r20 * ax + r21 * ay + r22 * cz_b
            # strut force (compression positive): k s + c s', stiff end stops below 0 (full
            # extension) and above stroke_max
            fs = k_s * si + c_s * sdi
            if si < 0.0:
                fs += k_stop * si + c_stop * sdi
            elif si > s_max:
                fs += k_stop * (si - s_max) + c_stop * sdi
            # generalised force on the stroke: -spring, gravity, centripetal (tire below)
            qi = -fs - mgr - mu_w * (wz * (wx * ax + wy * ay + wz * cz_b) - cz_b * wr2)
            if flat0 and pz + rcz >= rw:
                # flat ground (h = 0, normal z) and the wheel clears it: the rest of the
                # wheel's geometry is needed only in contact
                pen = 0.0
            else:
                rcx = r00 * ax + r01 * ay + r02 * cz_b
                rcy = r10 * ax + r11 * ay + r12 * cz_b
                below = ground.below(px + rcx, py + rcy)
                dist = (pz + rcz - below[0]) * below[1]
                pen = rw - dist
            if pen <= 0.0:
                contact[i] = False
                fn_out[i] = 0.0
                fx_w[i] = 0.0
                tl[i] = None
                ub[i] = 0.0
                yb[i] = 0.0
            else:
                ft, m, dq, fx, geo = self.tire(i, (rcx, rcy, rcz), dist, pen, below, sdi, v, r,
                                               ow, steer_cs, wheel[i], ub[i], yb[i], fn_out,
                                               contact)
                fx_w[i] = fx
                tl[i] = geo
                if geo is None:
                    ub[i] = 0.0
                    yb[i] = 0.0
                qi += dq
                fwx += ft[0]
                fwy += ft[1]
                fwz += ft[2]
                mwx += m[0]
                mwy += m[1]
                mwz += m[2]
            q_l[i] = qi
            q_sum += qi
            qc_x += ay * qi
            qc_y -= ax * qi
        return (fwx, fwy, fwz), (mwx, mwy, mwz), (q_sum, qc_x, qc_y)

    def tire(self, i, rc, dist, pen, below, sdi, v, r, ow, steer_cs, spin, u, y, fn_out,
             contact):
        """Tire forces of wheel i in contact (pen m > 0 the tire's compression at its distance
        dist m from the terrain along the normal): normal force k_t pen - c_t v_n >= 0 (sets
        fn_out[i], contact[i]), magic-formula forces on the deflections u, y m, low-speed
        damping faded out by |V_x| / low_speed, friction circle.

        rc: (3,) m wheel centre rel. CoM (world axes); below: Ground.below at the wheel; sdi:
        m/s stroke rate; v, ow: (3,) CoM velocity, world angular velocity; r: 9-tuple; steer_cs:
        (cos l, sin l, cos r, sin r); spin: rad/s wheel spin. Returns (force (3,) N world,
        moment (3,) N m about the CoM, its stroke component N, F_x N, geo) with geo = (tire
        frame l (3,), t (3,), rc (3,)) for the deflection update, None when the wheel heading is
        along the terrain normal (robot on its nose or tail: normal force only).
        """
        rcx, rcy, rcz = rc
        _, _, nx, ny, nz, mu = below
        vx, vy, vz = v
        owx, owy, owz = ow
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        e0, e1, e2 = r02, r12, r22
        # contact-point velocity (wheel centre: body point + strut motion)
        vcx = vx + owy * rcz - owz * rcy + e0 * sdi
        vcy = vy + owz * rcx - owx * rcz + e1 * sdi
        vcz = vz + owx * rcy - owy * rcx + e2 * sdi
        vn = vcx * nx + vcy * ny + vcz * nz
        fn = self.k_t * pen - self.c_tire * vn
        if fn < 0.0:
            fn = 0.0
        # in contact while the compressed tire pushes (not while it lifts off faster than it
        # springs back)
        contact[i] = fn > 0.0
        fn_out[i] = fn
        # wheel heading in the world (rear wheels: body x), projected on the terrain plane
        if i >= 2:
            fx_, fy_, fz_ = r00, r10, r20
        else:
            cs, sn = (steer_cs[0], steer_cs[1]) if i == 0 else (steer_cs[2], steer_cs[3])
            fx_ = r00 * cs + r01 * sn
            fy_ = r10 * cs + r11 * sn
            fz_ = r20 * cs + r21 * sn
        fdn = fx_ * nx + fy_ * ny + fz_ * nz
        lx, ly, lz = fx_ - fdn * nx, fy_ - fdn * ny, fz_ - fdn * nz
        ln = lx * lx + ly * ly + lz * lz
        # contact patch: the wheel centre's foot on the terrain (deflected radius)
        cpx, cpy, cpz = rcx - dist * nx, rcy - dist * ny, rcz - dist * nz
        if ln < 1e-12:
            # wheel heading along the terrain normal: the tire presses with its side, no
            # rolling direction, normal force only
            return ((fn * nx, fn * ny, fn * nz),
                    (fn * (cpy * nz - cpz * ny), fn * (cpz * nx - cpx * nz),
                     fn * (cpx * ny - cpy * nx)),
                    fn * (nx * e0 + ny * e1 + nz * e2), 0.0, None)
        ln = 1.0 / math.sqrt(ln)
        lx, ly, lz = lx * ln, ly * ln, lz * ln
        tx, ty, tz = ny * lz - nz * ly, nz * lx - nx * lz, nx * ly - ny * lx
        vlong = vcx * lx + vcy * ly + vcz * lz
        vlat = vcx * tx + vcy * ty + vcz * tz
        # magic formula on the carcass deflections, low-speed damping, friction circle
        d_peak = mu * fn
        fx, fy = tires.deflection_forces(u, y, d_peak, self.tc)
        avx = abs(vlong)
        if avx < self.v_low:
            fade = 1.0 - avx / self.v_low
            fx += self.cdx * fade * (spin * self.rw - vlong)
            fy -= self.cdy * fade * vlat
        fx, fy = tires.friction_circle(fx, fy, d_peak)
        ftx = fn * nx + fx * lx + fy * tx
        fty = fn * ny + fx * ly + fy * ty
        ftz = fn * nz + fx * lz + fy * tz
        # the whole tire force acts on the system at the contact point; its component along
        # the strut also drives the stroke
        return ((ftx, fty, ftz), (cpy * ftz - cpz * fty, cpz * ftx - cpx * ftz,
                                  cpx * fty - cpy * ftx),
                ftx * e0 + fty * e1 + ftz * e2, fx, (lx, ly, lz, tx, ty, tz, rcx, rcy, rcz))

    def update_deflections(self, st, v, ow, e):
        """Advance the tire carcass deflections ub, yb of the wheels in contact (geo not None)
        by one step (implicit decay, clamped to the slip limits), from the contact-point
        velocities with the new body, stroke and wheel velocities and the step's tire frames.

        st: the per-wheel lists (see forces; sd and the wheel spins already advanced); v: (3,)
        m/s new CoM velocity; ow: (3,) rad/s new world angular velocity; e: (3,) body z in the
        world (the step's rotation).
        """
        _, sd, wheel, ub, yb, _, _, _, _, tl = st
        vx, vy, vz = v
        owx, owy, owz = ow
        e0, e1, e2 = e
        dt, rw, sig_x, sig_y = self.dt, self.rw, self.sig_x, self.sig_y
        u_lim, y_lim = self.u_lim, self.y_lim
        for i in range(4):
            geo = tl[i]
            if geo is None:
                continue
            lx, ly, lz, tx, ty, tz, rcx, rcy, rcz = geo
            sdi = sd[i]
            vcx = vx + owy * rcz - owz * rcy + e0 * sdi
            vcy = vy + owz * rcx - owx * rcz + e1 * sdi
            vcz = vz + owx * rcy - owy * rcx + e2 * sdi
            vl = vcx * lx + vcy * ly + vcz * lz
            vt = vcx * tx + vcy * ty + vcz * tz
            avl = abs(vl)
            u = (ub[i] + dt * (wheel[i] * rw - vl)) / (1.0 + dt * avl / sig_x)
            ub[i] = u_lim if u > u_lim else (-u_lim if u < -u_lim else u)
            yv = (yb[i] - dt * vt) / (1.0 + dt * avl / sig_y)
            yb[i] = y_lim if yv > y_lim else (-y_lim if yv < -y_lim else yv)
