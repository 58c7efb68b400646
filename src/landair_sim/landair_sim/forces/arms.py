"""Arms: each arm folds about a vertical axis and tilts about the horizontal axis across it,
both driven by the dual-axis servo's velocity loop within +-torque_max and +-rate_max, with end
stops; thrust, drag torque and apparent gravity act on the joints; a lock pin makes the arm
rigid. Pure: no rclpy; plain floats.
"""
import math

from landair_model import aero


def servo_torques(fold_target, phi, phid, beta, betad, f_end, f_tilt, gains):
    """(fold torque, tilt torque) N m of an arm's dual-axis servo. Each axis: rate demand kp
    (target - angle) within +-r_max (rad/s), torque kv (demand - rate) within +-t_max. The fold
    target is fold_target rad; the tilt target follows the fold angle (staggered folding):
    f_tilt times phi / f_end clamped to [0, 1] (f_end, f_tilt: the arm's folded angle and tilt,
    rad). phi, beta rad and phid, betad rad/s: fold and tilt angles and rates; gains: (kp 1/s,
    kv N m s/rad, r_max rad/s, t_max N m)."""
    kp, kv, r_max, t_max = gains
    c = phi / f_end
    beta_t = f_tilt * (0.0 if c < 0.0 else (1.0 if c > 1.0 else c))
    wd = kp * (fold_target - phi)
    wd = r_max if wd > r_max else (-r_max if wd < -r_max else wd)
    tau = kv * (wd - phid)
    tau_f = t_max if tau > t_max else (-t_max if tau < -t_max else tau)
    wd = kp * (beta_t - beta)
    wd = r_max if wd > r_max else (-r_max if wd < -r_max else wd)
    tau = kv * (wd - betad)
    return tau_f, t_max if tau > t_max else (-t_max if tau < -t_max else tau)


class Arms:
    """Arm joints and lock pins of one plant (servo and arm parameters).

    Per arm the tuple (index, folded angle rad, folded tilt rad, fold sign, unfolded azimuth
    rad, -spin direction). The joint state is the plant's (4,) lists, updated in place.
    """
    __slots__ = ('pin_time', 'pb', 'L', 'J', 'lump', 'kp', 'kv', 'r_max', 't_max', 'k_stop',
                 'c_stop', 'c_joint', 'tilt_min', 'tilt_max', 'tol', 'c_q', 'j_r', 'geo')

    def __init__(self, params, arm_length, arm_inertia, arm_geo):
        """params: PlantParams; arm_length: m, pivot to rotor axis; arm_inertia: kg m^2 about
        the pivot; arm_geo: the per-arm tuples (see the class)."""
        sv, ar = params.servos, params.arms
        self.pin_time, self.pb = sv.pin_stroke_time, sv.pin_block_travel
        self.L, self.J = arm_length, arm_inertia
        self.lump = ar.tip_mass + 0.5 * ar.arm_mass
        self.kp, self.kv, self.r_max, self.t_max = (sv.position_gain, sv.velocity_gain,
                                                    sv.rate_max, sv.torque_max)
        self.k_stop, self.c_stop, self.c_joint = sv.stop_stiffness, sv.stop_damping, \
            sv.joint_damping
        self.tilt_min, self.tilt_max, self.tol = sv.tilt_min, sv.tilt_max, sv.lock_tolerance
        self.c_q, self.j_r = params.rotors.c_Q, params.rotors.rotor_inertia
        self.geo = tuple(arm_geo)

    def pin(self, pin, engage, pin_rate, phi, beta, f_end, f_tilt):
        """(new pin travel 1, lock) after one step of a pin at travel pin (0 retracted, 1
        engaged) moving by pin_rate toward engage (bool). The pin passes the block travel only
        when the arm (phi, beta rad) is within lock_tolerance of a lock position (unfolded, or
        folded with its folded tilt): lock is then that position (phi, beta), which the chamfer
        centres the arm on; otherwise it stalls at the block travel. lock is None otherwise."""
        pb = self.pb
        if engage:
            if pin >= 1.0:
                return pin, None
            new = pin + pin_rate
            if new > 1.0:
                new = 1.0
            lock = None
            if pin <= pb < new:
                tol = self.tol
                for a, b in ((0.0, 0.0), (f_end, f_tilt)):     # Plant._lock_positions
                    if abs(phi - a) <= tol and abs(beta - b) <= tol:
                        lock = (a, b)
                if lock is None:
                    new = pb          # pin stalls against the arm
            return new, lock
        if pin > 0.0:
            pin -= pin_rate
            if pin < 0.0:
                pin = 0.0
        return pin, None

    def step(self, dt, fold_target, lock_engage, gab, st):
        """One physics step of the four arms and pins.

        fold_target: (4,) rad; lock_engage: (4,) bool; gab: (3,) m/s^2 apparent gravity in
        body axes; st: (pin, phi, beta, phid, betad, rotor speed rad/s, rotor acceleration
        rad/s^2, thrust N) (4,) lists (the first five updated in place). A free arm (pin at or
        below the block travel): servo torques (servo_torques),
        the thrust moment T L and the arm's apparent weight moment on the tilt axis, the rotor's
        drag and reaction torque and the weight across the arm on the fold axis, end stops,
        joint damping. Returns True when the arm geometry changed (an arm moved, or a pin
        centred it).
        """
        pins, phis, betas, phids, betads, oms, omds, thrusts = st
        pin_rate = dt / self.pin_time
        gains = (self.kp, self.kv, self.r_max, self.t_max)
        L, lump, k_stop, c_stop, c_q, j_r = (self.L, self.lump, self.k_stop, self.c_stop,
                                             self.c_q, self.j_r)
        c_joint, J, pb = self.c_joint, self.J, self.pb
        cos, sin = math.cos, math.sin
        gx, gy, gz = gab
        moved = False
        for i, f_end, f_tilt, fsign, psi0, nspin in self.geo:
            pin = pins[i]
            if (pin < 1.0) if lock_engage[i] else (pin > 0.0):     # the pin is travelling
                pin, lock = self.pin(pin, lock_engage[i], pin_rate, phis[i], betas[i], f_end,
                                     f_tilt)
                pins[i] = pin
                if lock is not None:      # chamfer centres the arm, then it is rigid
                    phis[i], betas[i] = lock
                    phids[i] = betads[i] = 0.0
                    moved = True
            if pin > pb:
                phids[i] = betads[i] = 0.0
                continue
            moved = True
            phi, beta = phis[i], betas[i]
            phid, betad = phids[i], betads[i]
            tau_f, tau_t = servo_torques(fold_target[i], phi, phid, beta, betad, f_end, f_tilt,
                                         gains)
            psi = psi0 + fsign * phi
            cp, spn, cb, sb = cos(psi), sin(psi), cos(beta), sin(beta)
            nsb = -sb
            g_n = gx * (nsb * cp) + gy * (nsb * spn) + gz * cb
            g_l = gx * (-spn) + gy * cp
            react = nspin * (aero.rotor_drag_torque_pow(c_q, oms[i]) + j_r * omds[i])
            q_tilt = L * thrusts[i] + L * lump * g_n
            q_fold = fsign * (L * cb * lump * g_l + react * cb)
            # end stops
            if phi < 0.0:
                q_fold += -k_stop * phi - c_stop * phid
            elif phi > f_end:
                q_fold += -k_stop * (phi - f_end) - c_stop * phid
            if beta < self.tilt_min:
                q_tilt += -k_stop * (beta - self.tilt_min) - c_stop * betad
            elif beta > self.tilt_max:
                q_tilt += -k_stop * (beta - self.tilt_max) - c_stop * betad
            phid += dt * (tau_f + q_fold - c_joint * phid) / J
            betad += dt * (tau_t + q_tilt - c_joint * betad) / J
            phids[i], betads[i] = phid, betad
            phis[i] = phi + dt * phid
            betas[i] = beta + dt * betad
        return moved
