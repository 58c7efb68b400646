"""LQR auxiliary controller of attitude and height in the ground-effect zone. Pure: no rclpy.

Linearised model (about hover at CoM height h above flat ground, level attitude, small angles).
State x (13,), all deviations from the reference:

    [z, vz, roll, pitch, yaw, p, q, r, iz, T1, T2, T3, T4]

z m, vz m/s (world z), roll/pitch/yaw rad, p/q/r rad/s (body), iz m s (integral of the height
error), T_i N the rotors' out-of-ground-effect thrust c_T Omega_i^2 (actuator states: the motor lag
tau_m makes dT_i/dt = (U_i - T_i) / tau_m to first order). Input U (4,) N: commanded rotor thrusts
(out of ground effect). Rotor i at body (x_i, y_i) has hub height z_i = h + rz_i + y_i roll -
x_i pitch and produces kappa(z_i) T_i, kappa the ground-effect ratio of landair_model.aero. The
linearisation keeps the ground-effect thrust gain dT/dz = T0_i kappa'(z_i) < 0, which grows as the
robot nears the ground; it stiffens the height loop and couples pitch/roll with the rotor heights.
The equilibrium thrust is T0_i = m g / (4 kappa_i). With contact (after the first wheel touches)
each wheel corner *in contact* adds a spring-damper (suspension in series with the tire) acting on
the corner's height z + y_k roll - x_k pitch: these are the suspension states' forces in the
quasi-static approximation (the unsprung masses are light and fast compared with the body
modes). The model is linearised at the instant of contact, so a wheel that is not touching gets
no spring: a model with springs under all four corners would "hold" the robot's pitch with a
spring that is not there and, used after a one-axle contact, rolls the robot over that axle.

Gains: control.lqr (infinite horizon, continuous time) on a grid of heights at construction
(configure) time, never per tick; the gain in force is linearly interpolated in height (clamped to
the grid). A separate gain for each of the 15 sets of wheels in contact. The integrator has
anti-windup: it integrates only while the commanded collective is not saturated in the direction
the error pushes it, and is clamped to |iz| <= integrator_limit.

Inputs each tick: U = U_ff - K x, then

1. soft state constraints: with the model's prediction over ``horizon`` seconds with U held
   (x+ = Phi x + Gamma U), limits |roll|, |pitch| <= tilt_error_limit, |p|, |q| <= rate_limit and
   the absolute vertical speed vz_ref + vz >= -descent_speed_limit are written G x+ <= d + s with
   slack s >= 0. The correction solves min_U (U - U_lqr)^T R (U - U_lqr) + rho |s|^2, i.e. for
   the set A of violated rows: (R + rho M_A^T M_A) dU = -rho M_A^T g_A, M = G Gamma, g the
   violation at U_lqr (one active-set pass, then one re-check pass);
2. rate limits |U - U_prev| <= max_thrust_rate * dt;
3. saturation 0 <= U <= U_max.

Steps 2-3 are a projection on a box, so they never undo each other.
"""
from bisect import bisect_left
from dataclasses import dataclass
import functools
import math

import control
import numpy as np
import scipy.linalg

from landair_model import aero, geometry
from landair_model.checks import positive_fields
from landair_model.params import described

N_STATE = 13
N_INPUT = 4
IZ, IVZ, IROLL, IPITCH, IYAW, IP, IQ, IR, IINT = range(9)
ITHRUST = slice(9, 13)


class LqrConfigError(ValueError):
    """An LQR parameter is outside its allowed range (the message names it)."""


@dataclass(frozen=True)
class LqrModelParams:
    """Physical parameters of the linear model (SI). Arrays are tuples of floats.

    rotor_positions: (4, 3) m, hubs relative to the CoM (body); wheel_positions: (4, 3) m, tire
    contact corners relative to the CoM (x, y used); inertia: (3, 3) kg m^2; spin_direction (4,)
    +1 = counter-clockwise seen from above; yaw_moment_per_thrust = c_Q / c_T (m);
    contact_stiffness N/m and contact_damping N s/m per corner (suspension in series with the
    tire); motor_time_constant s; linear_drag_z N s/m; rotational_damping N m s/rad.
    """

    mass: float
    gravity: float
    inertia: tuple
    rotor_positions: tuple
    wheel_positions: tuple
    spin_direction: tuple
    yaw_moment_per_thrust: float
    rotor_radius: float
    induced_velocity: float
    ground_effect_z_min: float
    motor_time_constant: float
    linear_drag_z: float
    rotational_damping: float
    contact_stiffness: float
    contact_damping: float
    max_rotor_thrust: float

    @classmethod
    def from_plant(cls, params, arm_angles=(0.0, 0.0, 0.0, 0.0)):
        """Model parameters of a landair_sim PlantParams for the given arm angles (rad)."""
        angles = np.asarray(arm_angles, dtype=float)
        rotors = geometry.rotor_positions_body(params, angles)
        wheels = geometry.wheel_positions_body(params, angles)
        k_s, k_t = params.suspension.stiffness, params.tires.vertical_stiffness
        return cls(
            mass=params.mass, gravity=params.gravity,
            inertia=tuple(map(tuple, geometry.inertia_tensor(params, angles))),
            rotor_positions=tuple(map(tuple, rotors)),
            wheel_positions=tuple(map(tuple, wheels)),
            spin_direction=tuple(params.spin_direction),
            yaw_moment_per_thrust=params.c_Q / params.c_T,
            rotor_radius=params.rotor_radius,
            induced_velocity=params.hover_induced_velocity,
            ground_effect_z_min=params.rotors.ground_effect_z_min,
            motor_time_constant=params.rotors.motor_time_constant,
            linear_drag_z=params.aero.linear_drag_z,
            rotational_damping=params.aero.rotational_damping,
            contact_stiffness=k_s * k_t / (k_s + k_t),
            contact_damping=params.suspension.damping,
            max_rotor_thrust=params.c_T * params.max_rotor_speed ** 2)


@dataclass(frozen=True)
class LqrConfig:
    """Weights, schedule and limits of the LQR (SI units).

    Weights follow Bryson's rule: q = 1 / (largest acceptable deviation)^2.
    heights: m, CoM heights above ground of the gain schedule (increasing, >= 2 points);
    contact_height: m, height at which the contact model is linearised;
    max_thrust_rate: N/s per rotor (rate limit); tilt_error_limit rad; rate_limit rad/s;
    descent_speed_limit m/s; slack_weight rho (1/N^2 scale of R); horizon s (prediction of the
    soft constraints); integrator_limit m s.
    """

    heights: tuple = (0.3, 0.4, 0.5, 0.6, 0.8, 1.0, 1.3, 1.7, 2.2, 3.0)
    contact_height: float = described(
        0.35, 'CoM height at which the contact model is linearised', 'm')
    dev_z: float = described(0.05, "Bryson's rule: largest acceptable height error", 'm')
    dev_vz: float = described(
        0.15, "Bryson's rule: largest acceptable vertical speed error", 'm/s')
    dev_tilt: float = described(0.03, "Bryson's rule: largest acceptable roll/pitch error", 'rad')
    dev_yaw: float = described(0.15, "Bryson's rule: largest acceptable yaw error", 'rad')
    dev_rate: float = described(
        0.25, "Bryson's rule: largest acceptable roll/pitch rate error", 'rad/s')
    dev_yaw_rate: float = described(
        0.5, "Bryson's rule: largest acceptable yaw rate error", 'rad/s')
    dev_integral: float = described(
        0.05, "Bryson's rule: largest acceptable height-error integral", 'm s')
    dev_thrust: float = described(
        40.0, "Bryson's rule: largest acceptable rotor-thrust deviation", 'N')
    dev_input: float = described(
        12.0, "Bryson's rule: largest acceptable thrust command deviation", 'N')
    max_thrust_rate: float = described(1500.0, 'rotor thrust command rate limit, per rotor', 'N/s')
    tilt_error_limit: float = described(
        0.15, 'soft constraint on the predicted roll/pitch error', 'rad')
    rate_limit: float = described(1.5, 'soft constraint on the predicted roll/pitch rate', 'rad/s')
    descent_speed_limit: float = described(
        0.9, 'soft constraint on the predicted descent speed', 'm/s')
    slack_weight: float = described(
        1.0e4, 'weight rho of the constraint slack (scale of R)', '1/N^2')
    horizon: float = described(0.12, 'prediction horizon of the soft constraints', 's')
    integrator_limit: float = described(0.3, 'clamp of the height-error integral', 'm s')

    def __post_init__(self):
        positive_fields(self, ('contact_height', 'dev_z', 'dev_vz', 'dev_tilt', 'dev_yaw',
                               'dev_rate', 'dev_yaw_rate', 'dev_integral', 'dev_thrust',
                               'dev_input', 'max_thrust_rate', 'tilt_error_limit', 'rate_limit',
                               'descent_speed_limit', 'slack_weight', 'horizon',
                               'integrator_limit'), LqrConfigError)
        h = tuple(float(x) for x in self.heights)
        if len(h) < 2 or not all(math.isfinite(x) and x > 0.0 for x in h) or any(
                b <= a for a, b in zip(h, h[1:])):
            raise LqrConfigError(f'heights must be >= 2 increasing positive numbers (m), got '
                                 f'{self.heights!r}')
        object.__setattr__(self, 'heights', h)

    def weights(self):
        """(Q (13, 13), R (4, 4)) from the deviations (Bryson's rule)."""
        dev = [self.dev_z, self.dev_vz, self.dev_tilt, self.dev_tilt, self.dev_yaw,
               self.dev_rate, self.dev_rate, self.dev_yaw_rate, self.dev_integral]
        dev += [self.dev_thrust] * 4
        q = np.diag([1.0 / d ** 2 for d in dev])
        r = np.eye(N_INPUT) / self.dev_input ** 2
        return q, r


def ground_effect_and_slope(model, z):
    """(kappa, dkappa/dz) at rotor height z (m), hover (speed 0), from landair_model.aero."""
    args = (0.0, model.rotor_radius, model.induced_velocity, model.ground_effect_z_min)
    k = aero.ground_effect_ratio(z, *args)
    if z <= model.ground_effect_z_min:
        return k, 0.0  # clamped: flat
    dz = 1e-5 * max(1.0, z)
    lo = max(z - dz, model.ground_effect_z_min)
    slope = (aero.ground_effect_ratio(z + dz, *args) - aero.ground_effect_ratio(lo, *args)) / (
        z + dz - lo)
    return k, slope


def _wheels(contact):
    """Tuple of the wheel indices a contact argument selects (False/None: none, True: all)."""
    if contact is None or contact is False:
        return ()
    if contact is True:
        return (0, 1, 2, 3)
    mask = tuple(bool(c) for c in contact)
    if len(mask) != 4:
        raise ValueError(f'contact must be a bool or 4 booleans, got {contact!r}')
    return tuple(i for i in range(4) if mask[i])


def linear_model(model, height, contact=False):
    """(A (13, 13), B (13, 4), kappa (4,)) of the model at CoM height ``height`` (m).

    contact: False (airborne), True (all four wheels on the ground) or 4 booleans (FL, FR, RL,
    RR) naming the wheels in contact: only those corners get their spring-damper.
    """
    m, g = model.mass, model.gravity
    rp = np.asarray(model.rotor_positions, dtype=float)
    inv_j = np.linalg.inv(np.asarray(model.inertia, dtype=float))
    kap = np.zeros(4)
    dkap = np.zeros(4)
    for i in range(4):
        kap[i], dkap[i] = ground_effect_and_slope(model, height + rp[i, 2])
    t0 = m * g / (4.0 * kap)
    # Rotor-height sensitivities: dz_i = dz + y_i droll - x_i dpitch.
    sens = np.zeros((4, N_STATE))
    sens[:, IZ] = 1.0
    sens[:, IROLL] = rp[:, 1]
    sens[:, IPITCH] = -rp[:, 0]
    # Rotor force deviations dF = Fx x: kappa_i dT_i + T0_i kappa'_i dz_i.
    f_x = (t0 * dkap)[:, None] * sens
    f_x[np.arange(4), 9 + np.arange(4)] += kap
    torque_x = np.vstack([rp[:, 1] @ f_x, -rp[:, 0] @ f_x, np.zeros(N_STATE)])
    # Yaw: reaction to the rotor drag, opposite to the spin; drag does not see ground effect.
    spin = np.asarray(model.spin_direction, dtype=float)
    torque_x[2, ITHRUST] = -spin * model.yaw_moment_per_thrust
    force_z = f_x.sum(axis=0)
    force_z[IVZ] -= model.linear_drag_z
    torque_x[0, IP] -= model.rotational_damping
    torque_x[1, IQ] -= model.rotational_damping
    torque_x[2, IR] -= model.rotational_damping
    wheels = _wheels(contact)
    if wheels:
        wp = np.asarray(model.wheel_positions, dtype=float)
        for k in wheels:
            corner = np.zeros(N_STATE)
            corner[IZ], corner[IROLL], corner[IPITCH] = 1.0, wp[k, 1], -wp[k, 0]
            corner_rate = np.zeros(N_STATE)
            corner_rate[IVZ], corner_rate[IP], corner_rate[IQ] = 1.0, wp[k, 1], -wp[k, 0]
            fk = -model.contact_stiffness * corner - model.contact_damping * corner_rate
            force_z += fk
            torque_x[0] += wp[k, 1] * fk
            torque_x[1] += -wp[k, 0] * fk
    a = np.zeros((N_STATE, N_STATE))
    a[IZ, IVZ] = 1.0
    a[IVZ] = force_z / m
    a[IROLL, IP] = a[IPITCH, IQ] = a[IYAW, IR] = 1.0
    a[IP:IR + 1] = inv_j @ torque_x
    a[IINT, IZ] = 1.0
    tau = model.motor_time_constant
    a[ITHRUST, ITHRUST] = -np.eye(4) / tau
    b = np.zeros((N_STATE, N_INPUT))
    b[ITHRUST, :] = np.eye(4) / tau
    return a, b, kap


def lqr_gain(a, b, q, r):
    """Infinite-horizon continuous LQR gain K (u = -K x) from python-control."""
    k, _, _ = control.lqr(a, b, q, r)
    return np.asarray(k, dtype=float)


def prediction(a, b, horizon):
    """(Phi, Gamma): x(t + horizon) = Phi x(t) + Gamma u for u held constant (exact, expm)."""
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n] = a
    big[:n, n:] = b
    e = scipy.linalg.expm(big * horizon)
    return e[:n, :n], e[:n, n:]


@dataclass(frozen=True)
class LqrOutput:
    """One LQR step: thrust (4,) N commanded (out of ground effect), the unconstrained LQR
    thrust (4,) N, whether saturation or rate limits clipped, which soft constraints were active
    and the largest slack (in the constrained quantity's unit)."""

    thrust: np.ndarray
    thrust_lqr: np.ndarray
    clipped: bool
    active_constraints: tuple
    max_slack: float


CONSTRAINT_NAMES = ('roll>', 'roll<', 'pitch>', 'pitch<', 'p>', 'p<', 'q>', 'q<', 'descent')


class _Tables:
    """The gain-schedule tables of one (LqrConfig, LqrModelParams), read-only (see _tables)."""
    __slots__ = ('r_diag', 'heights', 'gains', 'contact_gains', 'limits', 'stacked', 'splits',
                 'heights_list', 'contact_stacked')


def _read_only(arr):
    arr.setflags(write=False)
    return arr


@functools.lru_cache(maxsize=16)
def _tables_of(_key, config, model):
    """_tables, cached by the exact text of both parameter sets (_key)."""
    t = _Tables()
    q, r = config.weights()
    t.r_diag = float(r[0, 0])
    heights = np.asarray(config.heights)
    gains, phis, gammas = [], [], []
    for h in heights:
        a, b, _ = linear_model(model, h)
        gains.append(lqr_gain(a, b, q, r))
        phi, gamma = prediction(a, b, config.horizon)
        phis.append(phi)
        gammas.append(gamma)
    t.heights = _read_only(heights)
    t.gains = _read_only(np.array(gains))
    rows = LqrController._constraint_rows()
    # Prediction of the constrained quantities only (G Phi, G Gamma), precomputed per grid
    # point: the step interpolates these small matrices instead of multiplying per tick.
    g_phis = np.array([rows @ phi for phi in phis])
    g_gammas = np.array([rows @ gamma for gamma in gammas])
    # One gain per set of wheels in contact (15 non-empty subsets of FL, FR, RL, RR): a
    # spring that is not touching the ground must not be assumed to hold the robot.
    contact_gains, contact_pred = {}, {}
    for code in range(1, 16):
        mask = tuple(bool(code >> i & 1) for i in range(4))
        a, b, _ = linear_model(model, config.contact_height, contact=mask)
        contact_gains[mask] = _read_only(lqr_gain(a, b, q, r))
        phi, gamma = prediction(a, b, config.horizon)
        contact_pred[mask] = (rows @ phi, rows @ gamma)
    t.contact_gains = contact_gains
    t.limits = _read_only(np.array([config.tilt_error_limit] * 4 + [config.rate_limit] * 4
                                   + [config.descent_speed_limit]))
    # The three airborne tables side by side, one row per grid height: the step
    # interpolates one row (the same element-wise arithmetic as table by table).
    n_k, n_phi = t.gains[0].size, g_phis[0].size
    t.stacked = _read_only(np.concatenate([t.gains.reshape(len(heights), -1),
                                           g_phis.reshape(len(heights), -1),
                                           g_gammas.reshape(len(heights), -1)], axis=1))
    t.splits = (n_k, n_k + n_phi)
    t.heights_list = tuple(heights.tolist())
    # Per contact set: [K; G Phi] (13, 13) stacked (one matrix-vector product gives both,
    # row by row the same as two) and G Gamma.
    t.contact_stacked = {mask: (_read_only(np.vstack([contact_gains[mask], g_phi])),
                                _read_only(g_gamma))
                         for mask, (g_phi, g_gamma) in contact_pred.items()}
    return t


def _tables(config, model):
    """The LQR tables of (config, model): gains on the height grid and per contact set, the
    soft constraints' prediction matrices. 25 Riccati solutions and matrix exponentials (~0.1-
    0.4 s), so they are computed once per process for each parameter set and shared read-only
    by every LqrController built with equal parameters (a sweep worker builds one controller
    per run). The cache key is the repr of both frozen dataclasses: exact float text, so two
    parameter sets share tables only when every value is the same float."""
    return _tables_of((repr(config), repr(model)), config, model)


class LqrController:
    """Gain-scheduled LQR of height and attitude with soft state limits and input limits."""

    def __init__(self, config, model):
        if not isinstance(config, LqrConfig):
            raise LqrConfigError(f'config must be an LqrConfig, got {type(config)!r}')
        self.config = config
        self.model = model
        t = _tables(config, model)
        self._r_diag = t.r_diag
        self.heights = t.heights
        self.gains = t.gains
        self.contact_gains = dict(t.contact_gains)
        self.contact_gain = self.contact_gains[(True, True, True, True)]
        self._limits = t.limits
        self._stacked = t.stacked
        self._splits = t.splits
        self._heights_list = list(t.heights_list)
        self._contact_stacked = dict(t.contact_stacked)
        self.u_max = model.max_rotor_thrust
        self.reset()

    @staticmethod
    def _constraint_rows():
        """G (9, 13): the quantities with soft limits, in CONSTRAINT_NAMES order."""
        rows = np.zeros((len(CONSTRAINT_NAMES), N_STATE))
        for i, idx in enumerate((IROLL, IPITCH, IP, IQ)):
            rows[2 * i, idx] = 1.0
            rows[2 * i + 1, idx] = -1.0
        rows[8, IVZ] = -1.0
        return rows

    def reset(self, thrust=None):
        """Clear the integrator; the rate limiter starts from ``thrust`` (4,) N (or none)."""
        self.integral = 0.0
        self._u_prev = None if thrust is None else np.array(thrust, dtype=float)
        self._u_prev_list = None if thrust is None else self._u_prev.tolist()

    def gain(self, height, contact=False):
        """K (4, 13) in force at CoM height ``height`` (m): interpolated, clamped to the grid;
        with contact (True or 4 booleans) the gain of that contact set."""
        wheels = _wheels(contact)
        if wheels:
            return self.contact_gains[tuple(i in wheels for i in range(4))]
        return self._interp(self.gains, height)

    def _interp(self, table, height):
        hs = self.heights
        if height <= hs[0]:
            return table[0]
        if height >= hs[-1]:
            return table[-1]
        i = int(np.searchsorted(hs, height)) - 1
        w = (height - hs[i]) / (hs[i + 1] - hs[i])
        return (1.0 - w) * table[i] + w * table[i + 1]

    def _interp_airborne(self, height):
        """([K; G Phi] (13, 13), G Gamma (9, 4)) interpolated at ``height``: the same element-wise
        arithmetic as _interp on each table."""
        hs = self._heights_list
        table = self._stacked
        if height <= hs[0]:
            row = table[0]
        elif height >= hs[-1]:
            row = table[-1]
        else:
            i = bisect_left(hs, height) - 1
            w = (height - hs[i]) / (hs[i + 1] - hs[i])
            row = (1.0 - w) * table[i] + w * table[i + 1]
        b = self._splits[1]
        return row[:b].reshape(-1, N_STATE), row[b:].reshape(-1, N_INPUT)

    def step(self, dt, height, error, thrust_state, thrust_ff, vz_ref=0.0, contact=False):
        """One control step.

        dt: s (> 0); height: m, CoM height above ground (schedules the gain); error: (8,) state
        minus reference [z, vz, roll, pitch, yaw, p, q, r] (m, m/s, rad, rad/s); thrust_state:
        (4,) N, present rotor thrusts c_T Omega^2; thrust_ff: (4,) N feedforward (the reference
        of the actuator states); vz_ref: m/s, reference vertical speed (for the descent limit);
        contact: False, True (all four) or 4 booleans: the wheels in contact (their contact
        model's gain is used). Returns LqrOutput.
        """
        if not (math.isfinite(dt) and dt > 0.0):
            raise ValueError(f'dt must be finite and > 0, got {dt!r}')
        wheels = _wheels(contact)
        return self.step_floats(dt, height, [float(e) for e in error],
                                [float(t) for t in thrust_state], [float(f) for f in thrust_ff],
                                float(vz_ref),
                                tuple(i in wheels for i in range(4)) if wheels else None)

    def step_floats(self, dt, height, error, thrust_state, thrust_ff, vz_ref, contact_set):
        """``step`` with its arguments as Python floats: error a list of 8, thrust_state and
        thrust_ff lists of 4, vz_ref a float; contact_set None (airborne) or the 4 booleans of
        the wheels in contact (at least one True). The controller's per-tick path."""
        cfg = self.config
        ff = np.array(thrust_ff)
        x = np.array(error + [self.integral]
                     + [a - b for a, b in zip(thrust_state, thrust_ff)])
        if contact_set is not None:
            kg, m_all = self._contact_stacked[contact_set]
        else:
            kg, m_all = self._interp_airborne(height)
        kgx = kg @ x  # [K x; G Phi x]
        u_lqr = ff + -kgx[:N_INPUT]
        # Soft state constraints on the prediction (see the module docstring).
        limits = self._limits.copy()
        limits[8] += vz_ref
        base = kgx[N_INPUT:] - m_all @ ff  # G x+ with U = 0 in deviation coords
        active = ()
        max_slack = 0.0
        # The first pass has no correction yet (u_lqr + 0 is u_lqr, up to the sign of a zero,
        # which no comparison or product below can see).
        u = u_lqr
        for _ in range(2):
            viol = base + m_all @ u - limits
            rows = viol > 0.0
            if not rows.any():
                break
            active = tuple(n for n, on in zip(CONSTRAINT_NAMES, rows.tolist()) if on)
            m_a = m_all[rows]
            g_a = base[rows] + m_a @ u_lqr - limits[rows]
            lhs = self._r_diag * np.eye(4) + cfg.slack_weight * m_a.T @ m_a
            u = u_lqr + np.linalg.solve(lhs, -cfg.slack_weight * m_a.T @ g_a)
        if active:
            s = base + m_all @ u - limits
            max_slack = float(max(0.0, np.max(s)))
        u = u.tolist()
        # Rate limits and saturation, a box projection (element-wise, on floats).
        u_max = self.u_max
        if self._u_prev_list is not None:
            step = cfg.max_thrust_rate * dt
            lo = [max(0.0, x - step) for x in self._u_prev_list]
            hi = [min(u_max, x + step) for x in self._u_prev_list]
        else:
            lo = [0.0] * 4
            hi = [u_max] * 4
        u_out = [min(max(a, b), c) for a, b, c in zip(u, lo, hi)]
        clipped = u_out != u
        # Anti-windup: integrate unless the collective is clipped in the direction that more
        # integral would push it (a height error below the reference asks for more thrust).
        push_up = error[0] < 0.0
        at_hi = any(a >= c - 1e-9 for a, c in zip(u_out, hi))
        at_lo = any(a <= b + 1e-9 for a, b in zip(u_out, lo))
        if not ((push_up and at_hi) or ((not push_up) and at_lo)):
            lim = cfg.integrator_limit
            self.integral = min(max(self.integral + error[0] * dt, -lim), lim)
        self._u_prev = np.array(u_out)
        self._u_prev_list = u_out
        return LqrOutput(self._u_prev, u_lqr, clipped, active, max_slack)
