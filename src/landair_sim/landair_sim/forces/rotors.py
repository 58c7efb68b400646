"""Rotors: first-order motor lag with the motor torque limit, thrust c_T Omega^2 times the
ground-effect ratio from each hub's own height above the terrain below it (landair_model.aero),
drag torque c_Q Omega^2 and the reaction torque on the body, angular momentum of the spinning
rotors for the gyroscopic torque. Pure: no rclpy; plain floats.
"""
import math

from landair_model import aero


class Rotors:
    """The four rotors of one plant (constants of its parameters and physics step).

    Per rotor the geometry tuple (r_x, r_y, r_z, n_x, n_y, n_z, -spin, J_r spin): hub position m
    relative to the CoM and unit axis in body axes, the reaction-torque sign and the rotor
    inertia times the spin direction (kg m^2).
    """
    __slots__ = ('c_q', 'c_t', 'jr', 'tq_max', 'alpha', 'dt', 'r4_sq', 'z_min', 'ground')

    def __init__(self, rotor_params, dt, ground):
        """rotor_params: landair_model.params RotorParams; dt: s, physics step; ground:
        forces.ground.Ground."""
        rp = rotor_params
        self.c_q, self.c_t = rp.c_Q, rp.c_T
        self.jr, self.tq_max = rp.rotor_inertia, rp.motor_torque_max
        # exact discrete first-order response over one step
        self.alpha = 1.0 - math.exp(-dt / rp.motor_time_constant)
        self.dt = dt
        self.r4_sq = (rp.radius / 4.0) ** 2
        self.z_min = rp.ground_effect_z_min
        self.ground = ground

    def forces(self, rotors, om, omd, thrust, p, r, wake, w, fb, mb, advance):
        """Add the rotors' thrust and torques to the body-axes accumulators.

        rotors: ((geometry tuple, target rad/s, index), ...) of the rotors to evaluate; om,
        omd, thrust: (4,) lists of speed rad/s, acceleration rad/s^2 and thrust N, updated in
        place (om advanced by one step when advance); p: (3,) m CoM in the world; r: 9-tuple
        rotation body -> world; wake: 1, 1 + V_xy^2 / v_i^2; w: (3,) rad/s body angular
        velocity; fb, mb: (3,) N and N m, body-axes force and moment so far. Returns (fb (3,),
        mb (3,)) with thrust, reaction torque and the gyroscopic torque -w x h of the rotors'
        angular momentum h = sum(J_r spin Omega n) added.
        """
        fbx, fby, fbz = fb
        mbx, mby, mbz = mb
        px, py, pz = p
        r00, r01, r02, r10, r11, r12, r20, r21, r22 = r
        ground, c_t, r4_sq, z_min, dt = self.ground, self.c_t, self.r4_sq, self.z_min, self.dt
        c_q, jr, tq_max, alpha = self.c_q, self.jr, self.tq_max, self.alpha
        flat0 = ground.flat0
        hx = hy = hz = 0.0
        for (rx, ry, rz, nx, ny, nz, nsgn, jr_sgn), target, i in rotors:
            o = om[i]
            if o == 0.0 and target == 0.0:
                omd[i] = 0.0
                thrust[i] = 0.0
                continue
            # exact first-order lag, then the motor torque limit |Q + J_r dOmega/dt| <= max
            q_aero = aero.rotor_drag_torque(c_q, o)
            acc = (target - o) * alpha / dt
            tq = q_aero + jr * acc
            if tq > tq_max:
                acc = (tq_max - q_aero) / jr
                tq = q_aero + jr * acc
            elif tq < -tq_max:
                acc = (-tq_max - q_aero) / jr
                tq = q_aero + jr * acc
            omd[i] = acc
            # ground effect from the hub's height above the terrain below it
            hub_z = pz + r20 * rx + r21 * ry + r22 * rz
            if flat0:
                zr = hub_z
            else:
                zr = hub_z - ground.height(px + r00 * rx + r01 * ry + r02 * rz,
                                           py + r10 * rx + r11 * ry + r12 * rz)
            t = aero.rotor_thrust(c_t, o) * aero.ground_effect_ratio_sq(zr, r4_sq, wake, z_min)
            thrust[i] = t
            fbx += t * nx
            fby += t * ny
            fbz += t * nz
            react = nsgn * tq
            rtx, rty, rtz = rx * t, ry * t, rz * t
            mbx += rty * nz - rtz * ny + react * nx
            mby += rtz * nx - rtx * nz + react * ny
            mbz += rtx * ny - rty * nx + react * nz
            hj = jr_sgn * o
            hx += hj * nx
            hy += hj * ny
            hz += hj * nz
            if advance:
                o += acc * dt
                om[i] = o if o > 0.0 else 0.0
        # gyroscopic torque of the spinning rotors: -w x h
        wx, wy, wz = w
        mbx -= wy * hz - wz * hy
        mby -= wz * hx - wx * hz
        mbz -= wx * hy - wy * hx
        return (fbx, fby, fbz), (mbx, mby, mbz)
