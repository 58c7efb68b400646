"""Control allocation: body wrench -> rotor thrusts -> rotor speeds, from the arm geometry.
Pure: no rclpy.

Rotor i sits at r_i (body, relative to the CoM), thrusts along the unit axis n_i (body) with
T_i = c_T Omega_i^2 and reacts with the drag torque -s_i (c_Q / c_T) T_i n_i (s_i = +1 spins
counter-clockwise seen from above, its drag torque on the body is clockwise). The effectiveness
matrix E (4, 4) maps the thrusts to the wrench w = [F_z, tau_x, tau_y, tau_z] (collective along
body z, body torques):

    column i = [n_i . e_z, (r_i x n_i + k_q (-s_i) n_i)]

The geometry comes from landair_model.geometry for the *current* arm angles. With the arms not
unfolded (any |fold| above the tolerance) the mixer refuses (AllocationError): the safety rule
keeps the rotors at idle then, and a folded X is no flight configuration.

A wrench the rotors can produce is allocated exactly (E^-1 w). Otherwise saturation keeps
priorities: collective thrust first (clipped into the feasible range), then
roll/pitch torque (the collective may shift by up to ``collective_shift`` of its value to make
room, and the roll/pitch torque is scaled down uniformly only if that is not enough), then yaw
torque with whatever room is left.
"""
from dataclasses import dataclass
import math

import numpy as np

from landair_model import geometry


class AllocationError(ValueError):
    """The geometry cannot allocate a wrench (arms not unfolded, singular effectiveness)."""


@dataclass(frozen=True)
class MixResult:
    """thrust (4,) N per rotor; wrench (4,) achieved [F_z N, tau N m (3,)]; roll_pitch_scale and
    yaw_scale in [0, 1] (1 = fully achieved); saturated: any rotor at a bound."""

    thrust: np.ndarray
    wrench: np.ndarray
    roll_pitch_scale: float
    yaw_scale: float
    saturated: bool


def effectiveness(positions, axes, spin, yaw_moment_per_thrust):
    """E (4, 4): wrench [F_z, tau_x, tau_y, tau_z] per newton of each rotor's thrust."""
    r = np.asarray(positions, dtype=float)
    n = np.asarray(axes, dtype=float)
    s = np.asarray(spin, dtype=float)
    torque = np.cross(r, n) - (s * yaw_moment_per_thrust)[:, None] * n
    return np.vstack([n[:, 2], torque.T])


class Mixer:
    """Allocation for one arm geometry (see the module docstring)."""

    def __init__(self, positions, axes, spin, yaw_moment_per_thrust, c_t, max_thrust,
                 min_thrust=0.0, collective_shift=0.15):
        self.matrix = effectiveness(positions, axes, spin, yaw_moment_per_thrust)
        sv = np.linalg.svd(self.matrix, compute_uv=False)
        self.condition = float(sv[0] / sv[-1]) if sv[-1] > 0.0 else math.inf
        if not self.condition < 1e8:
            raise AllocationError(f'effectiveness matrix is singular (condition '
                                  f'{self.condition:.3g}): this geometry cannot allocate')
        if not (0.0 <= min_thrust < max_thrust):
            raise AllocationError(f'thrust bounds must satisfy 0 <= min_thrust < max_thrust, '
                                  f'got [{min_thrust}, {max_thrust}] N')
        self.inverse = np.linalg.inv(self.matrix)
        self.c_t = float(c_t)
        self.t_min = float(min_thrust)
        self.t_max = float(max_thrust)
        self.collective_shift = float(collective_shift)
        self._v = self.inverse[:, 0].copy()          # thrusts per newton of collective
        if np.any(self._v <= 0.0):
            raise AllocationError('a rotor would need negative thrust for positive collective')

    @classmethod
    def from_plant(cls, params, arm_angles, fold_tolerance=0.02, **kwargs):
        """Mixer for PlantParams and the current arm angles (4,) rad; refuses unless unfolded."""
        angles = np.asarray(arm_angles, dtype=float)
        if angles.shape != (4,) or not np.all(np.isfinite(angles)):
            raise AllocationError(f'arm_angles must be 4 finite angles (rad), got {arm_angles!r}')
        bad = [i for i in range(4) if abs(angles[i]) > fold_tolerance]
        if bad:
            names = ', '.join(f'arm_fold_angle[{i}] = {angles[i]:.3f} rad' for i in bad)
            raise AllocationError(f'arms not unfolded ({names}; allowed |angle| <= '
                                  f'{fold_tolerance} rad): no flight allocation')
        return cls(geometry.rotor_positions_body(params, angles),
                   geometry.rotor_axes_body(params, angles), params.spin_direction,
                   params.c_Q / params.c_T, params.c_T,
                   params.c_T * params.max_rotor_speed ** 2, **kwargs)

    def wrench(self, thrust):
        """(4,) wrench of rotor thrusts (4,) N."""
        return self.matrix @ np.asarray(thrust, dtype=float)

    def allocate_floats(self, collective, torque):
        """``allocate(collective, torque).thrust`` as a list of 4 floats (the controller's
        per-tick path: the exact inverse when it is feasible, else ``allocate``)."""
        wrench = np.array([collective, torque[0], torque[1], torque[2]], dtype=float)
        full = (self.inverse @ wrench).tolist()
        if self.t_min <= min(full) and max(full) <= self.t_max:
            return full
        return self.allocate(collective, torque).thrust.tolist()

    def allocate(self, collective, torque):
        """Thrusts for a wrench with saturation priorities. collective N, torque (3,) N m."""
        v = self._v
        lo, hi = self.t_min, self.t_max
        inv = self.inverse
        wrench = np.array([collective, torque[0], torque[1], torque[2]], dtype=float)
        full = inv @ wrench
        if lo <= float(full.min()) and float(full.max()) <= hi:
            # Feasible as asked: the exact inverse (the usual case).
            return MixResult(full, wrench, 1.0, 1.0, False)
        # 1. Collective alone, clipped so that every rotor is within its bounds.
        f_lo = float(np.max(lo / v))
        f_hi = float(np.min(hi / v))
        f = min(max(float(collective), f_lo), f_hi)
        t_rp = inv[:, 1] * torque[0] + inv[:, 2] * torque[1]
        t_y = inv[:, 3] * torque[2]
        # 2. Largest roll/pitch scale alpha in [0, 1] for which some collective F' within the
        # allowed shift keeps every rotor in bounds: linear inequalities c alpha <= d.
        shift = self.collective_shift * f
        window_lo, window_hi = max(f - shift, f_lo), min(f + shift, f_hi)
        r = t_rp / v
        c_pair = r[None, :] - r[:, None]               # from (lo - a r_i)/v_i <= (hi - a r_j)/v_j
        d_pair = hi / v[None, :] - lo / v[:, None]
        c = np.concatenate([c_pair.ravel(), -r, r])
        d = np.concatenate([d_pair.ravel(), window_hi - lo / v, hi / v - window_lo])
        pos = c > 1e-12
        alpha = 1.0
        if np.any(pos):
            alpha = float(min(1.0, max(0.0, np.min(d[pos] / c[pos]))))
        lower = float(np.max((lo - alpha * t_rp) / v))
        upper = float(np.min((hi - alpha * t_rp) / v))
        f2 = min(max(f, lower, window_lo), upper, window_hi)
        base = f2 * v + alpha * t_rp
        # 3. Yaw with the room that is left.
        beta = 1.0
        up = t_y > 1e-12
        down = t_y < -1e-12
        if np.any(up):
            beta = min(beta, float(np.min((hi - base[up]) / t_y[up])))
        if np.any(down):
            beta = min(beta, float(np.min((lo - base[down]) / t_y[down])))
        beta = max(0.0, beta)
        thrust = np.clip(base + beta * t_y, lo, hi)
        saturated = bool(np.any(thrust >= hi - 1e-9) or np.any(thrust <= lo + 1e-9))
        return MixResult(thrust, self.matrix @ thrust, alpha, beta, saturated)

    def rotor_speeds(self, thrust, ground_effect=None):
        """(4,) rad/s for thrusts (4,) N; dividing by the ground-effect ratio (4,) if given."""
        t = np.asarray(thrust, dtype=float)
        if ground_effect is not None:
            t = t / np.asarray(ground_effect, dtype=float)
        return np.sqrt(np.clip(t, 0.0, self.t_max) / self.c_t)
