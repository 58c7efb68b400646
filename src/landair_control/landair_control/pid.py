"""PID building block and the cascade flight controller (the paper's "normal controller").
Pure: no rclpy.

``Pid``: derivative on the measurement (no derivative kick on setpoint steps), optionally the
measured rate itself (a gyro) instead of a differentiated signal, first-order derivative filter,
integrator clamped to |i| <= i_limit, output clamp with conditional integration (the integrator
freezes while the output is saturated in the direction the error pushes it).

``Cascade``: position -> velocity -> acceleration/attitude -> body rate -> wrench, run in parallel
on the three axes:

    v_cmd = P_pos(p_ref - p) + v_ff            (limited: max_speed_xy, climb/descent limits)
    a_cmd = PID_vel(v_cmd, v) + a_ff           (horizontal limited by max_tilt)
    thrust vector c = a_cmd + g e_z            -> desired attitude R_d (body z along c, yaw ref)
    e_R = vee(R_d^T R - R^T R_d) / 2           (body frame)
    omega_cmd = -k_att e_R                     (limited: max_rate)
    alpha = PID_rate(omega_cmd, omega)         (derivative on the measured rate)
    torque = J alpha + omega x J omega,  collective f = m (c . z_b)

No ground-effect model and no slope alignment: it is the baseline.
"""
from dataclasses import dataclass, field
import math

import numpy as np

from landair_control import flatness


class PidConfigError(ValueError):
    """A PID gain or limit is outside its allowed range (the message names it)."""


@dataclass(frozen=True)
class PidGains:
    """kp (out/err), ki (out/(err s)), kd (out s/err); i_limit: |integral term| bound (out);
    out_limit: |output| bound (out, inf = none); d_tau: s, derivative filter time constant."""

    kp: float
    ki: float = 0.0
    kd: float = 0.0
    i_limit: float = math.inf
    out_limit: float = math.inf
    d_tau: float = 0.0

    def __post_init__(self):
        for name in ('kp', 'ki', 'kd', 'i_limit', 'out_limit', 'd_tau'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v) or v < 0:
                raise PidConfigError(f'{name} must be a number >= 0, got {v!r}')


class Pid:
    """Scalar PID with derivative on measurement and anti-windup (see the module docstring)."""

    def __init__(self, gains):
        if not isinstance(gains, PidGains):
            raise PidConfigError(f'gains must be PidGains, got {type(gains)!r}')
        self.gains = gains
        self.reset()

    def reset(self, integral=0.0):
        self.integral = float(integral)
        self._prev = None
        self._d = 0.0
        self.hold = False  # True freezes the integral (e.g. while the ground carries the robot)

    def update(self, setpoint, measurement, dt, rate=None, feedforward=0.0):
        """Output for one step of dt (s). ``rate``: measured d(measurement)/dt if available."""
        g = self.gains
        error = setpoint - measurement
        if rate is not None:
            d_raw = -rate
        elif self._prev is None:
            d_raw = 0.0
        else:
            d_raw = -(measurement - self._prev) / dt
        self._prev = measurement
        if g.d_tau > 0.0:
            alpha = dt / (g.d_tau + dt)
            self._d += alpha * (d_raw - self._d)
        else:
            self._d = d_raw
        unsat = g.kp * error + self.integral + g.kd * self._d + feedforward
        out = min(max(unsat, -g.out_limit), g.out_limit)
        # Conditional integration: hold the integral while saturated in the error's direction.
        if g.ki > 0.0 and not self.hold and not ((out != unsat) and (error * unsat > 0.0)):
            self.integral = min(max(self.integral + g.ki * error * dt, -g.i_limit), g.i_limit)
        return out


def _gains(kp, ki=0.0, kd=0.0, i_limit=math.inf, out_limit=math.inf, d_tau=0.0):
    return field(default_factory=lambda: PidGains(kp, ki, kd, i_limit, out_limit, d_tau))


@dataclass(frozen=True)
class CascadeConfig:
    """Gains and limits of the cascade (SI; outputs: pos -> m/s, vel -> m/s^2, rate -> rad/s^2).

    max_speed_xy m/s; max_climb / max_descent m/s; max_tilt rad; tilt_margin rad (tilt allowed
    beyond a feedforward's own); max_rate rad/s (roll/pitch);
    max_yaw_rate rad/s; att_gain 1/s (roll, pitch); yaw_gain 1/s.
    """

    pos_xy: PidGains = _gains(2.0)
    pos_z: PidGains = _gains(1.6)
    vel_xy: PidGains = _gains(4.0, 1.2, 0.0, 1.5, 6.0)
    vel_z: PidGains = _gains(4.0, 2.0, 0.0, 3.0, 8.0)
    rate_rp: PidGains = _gains(14.0, 4.0, 0.0, 4.0, 40.0)
    rate_yaw: PidGains = _gains(6.0, 1.0, 0.0, 1.0, 8.0)
    att_gain: float = 7.0
    yaw_gain: float = 2.5
    max_speed_xy: float = 3.0
    max_climb: float = 1.5
    max_descent: float = 1.0
    max_tilt: float = 0.6
    tilt_margin: float = 0.2
    max_rate: float = 2.5
    max_yaw_rate: float = 1.0

    def __post_init__(self):
        for name in ('att_gain', 'yaw_gain', 'max_speed_xy', 'max_climb', 'max_descent',
                     'max_tilt', 'tilt_margin', 'max_rate', 'max_yaw_rate'):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (
                    math.isfinite(v) and v > 0.0):
                raise PidConfigError(f'{name} must be a finite number > 0, got {v!r}')
        if self.max_tilt >= math.pi / 2:
            raise PidConfigError(f'max_tilt must be in (0, pi/2) rad, got {self.max_tilt!r}')


@dataclass(frozen=True)
class Wrench:
    """Collective thrust along body z (N) and body torque (3,) N m, plus the attitude target."""

    collective: float
    torque: np.ndarray
    rotation_ref: np.ndarray
    accel_cmd: np.ndarray


def attitude_error(r, r_ref):
    """e_R = vee(R_ref^T R - R^T R_ref) / 2, (3,) rad (body frame), for (3,3) rotations."""
    m = r_ref.T @ r  # R^T R_ref is its transpose: one product suffices
    return 0.5 * np.array([m[2, 1] - m[1, 2], m[0, 2] - m[2, 0], m[1, 0] - m[0, 1]])


class Cascade:
    """Cascade PID flight controller producing a body wrench (see the module docstring)."""

    def __init__(self, config, mass, gravity, inertia):
        if not isinstance(config, CascadeConfig):
            raise PidConfigError(f'config must be a CascadeConfig, got {type(config)!r}')
        self.config = config
        self.mass = float(mass)
        self.gravity = float(gravity)
        self.inertia = np.asarray(inertia, dtype=float)
        c = config
        self._pos = [Pid(c.pos_xy), Pid(c.pos_xy), Pid(c.pos_z)]
        self._vel = [Pid(c.vel_xy), Pid(c.vel_xy), Pid(c.vel_z)]
        self._rate = [Pid(c.rate_rp), Pid(c.rate_rp), Pid(c.rate_yaw)]

    def reset(self):
        for pid in self._pos + self._vel + self._rate:
            pid.reset()

    def hold_integrators(self, hold, rates=True):
        """Freeze (True) or release (False) the integrators of the position and velocity loops
        and, if ``rates``, of the body-rate loop."""
        for pid in self._pos + self._vel + (self._rate if rates else []):
            pid.hold = bool(hold)
        if not rates:
            for pid in self._rate:
                pid.hold = False

    def velocity_command(self, dt, position, position_ref, velocity_ff=None):
        """(3,) m/s: position-loop output (limited: max_speed_xy, climb/descent) plus the
        feedforward, which is not limited (a planned trajectory brings its own limits)."""
        c = self.config
        v = np.array([self._pos[k].update(position_ref[k], position[k], dt) for k in range(3)])
        speed = math.hypot(v[0], v[1])
        if speed > c.max_speed_xy:
            v[:2] *= c.max_speed_xy / speed
        v[2] = min(max(v[2], -c.max_descent), c.max_climb)
        if velocity_ff is not None:
            v = v + velocity_ff
        return v

    def acceleration_command(self, dt, velocity, velocity_cmd, accel_ff=None):
        """(3,) m/s^2: velocity-loop output plus feedforward; the tilt of the thrust vector is
        limited to max_tilt, or to the feedforward's own tilt plus tilt_margin if larger."""
        c = self.config
        a = np.array([self._vel[k].update(velocity_cmd[k], velocity[k], dt) for k in range(3)])
        tilt = c.max_tilt
        if accel_ff is not None:
            a = a + accel_ff
            ff_tilt = math.atan2(math.hypot(accel_ff[0], accel_ff[1]),
                                 max(accel_ff[2] + self.gravity, 1e-6))
            tilt = min(max(tilt, ff_tilt + c.tilt_margin), 1.3)
        a[2] = max(a[2], -0.8 * self.gravity)  # keep a positive collective
        limit = (a[2] + self.gravity) * math.tan(tilt)
        horiz = math.hypot(a[0], a[1])
        if horiz > limit:
            a[:2] *= limit / horiz
        return a

    def attitude_wrench(self, dt, rotation, omega, accel_cmd, yaw_ref, omega_ff=None):
        """Wrench that tracks the thrust vector accel_cmd + g e_z (3,) at heading yaw_ref;
        omega_ff (3,) rad/s: body-rate feedforward (from the trajectory's jerk), body axes."""
        c = self.config
        thrust = flatness.thrust_vector(accel_cmd, self.gravity)
        norm = float(np.linalg.norm(thrust))
        z_ref = thrust / norm if norm > 1e-6 else flatness.E_Z
        r_ref = flatness.rotation_from_thrust(z_ref, yaw_ref)
        e_r = attitude_error(rotation, r_ref).tolist()
        lim, ylim = c.max_rate, c.max_yaw_rate
        w_cmd = [min(max(-c.att_gain * e_r[0], -lim), lim),
                 min(max(-c.att_gain * e_r[1], -lim), lim),
                 min(max(-c.yaw_gain * e_r[2], -ylim), ylim)]
        if omega_ff is not None:
            w_cmd = [w_cmd[k] + float(omega_ff[k]) for k in range(3)]
        om = omega.tolist() if isinstance(omega, np.ndarray) else list(omega)
        alpha = np.array([self._rate[k].update(w_cmd[k], om[k], dt) for k in range(3)])
        torque = self.inertia @ alpha + flatness.cross3(omega, self.inertia @ omega)
        collective = self.mass * float(thrust @ rotation[:, 2])
        return Wrench(max(collective, 0.0), torque, r_ref, accel_cmd)

    def yield_wrench(self, dt, rotation, omega, omega_ref=None):
        """Wrench that holds no attitude (reference = present attitude), only body rates
        (omega_ref (3,) rad/s, default zero), with the collective of hover (m g along world z).
        For ground contact."""
        w_ref = np.zeros(3) if omega_ref is None else omega_ref
        alpha = np.array([self._rate[k].update(w_ref[k], omega[k], dt) for k in range(3)])
        torque = self.inertia @ alpha + flatness.cross3(omega, self.inertia @ omega)
        collective = self.mass * self.gravity * float(rotation[2, 2])
        return Wrench(max(collective, 0.0), torque, rotation, np.zeros(3))

    def step(self, dt, position, velocity, rotation, omega, position_ref, yaw_ref,
             velocity_ff=None, accel_ff=None):
        """Full cascade for one step dt (s): returns a Wrench.

        position, velocity: (3,) world; rotation: (3,3) body->world; omega: (3,) rad/s body;
        position_ref: (3,) m; yaw_ref: rad; velocity_ff (3,) m/s and accel_ff (3,) m/s^2 optional.
        """
        v_cmd = self.velocity_command(dt, position, position_ref, velocity_ff)
        a_cmd = self.acceleration_command(dt, velocity, v_cmd, accel_ff)
        return self.attitude_wrench(dt, rotation, omega, a_cmd, yaw_ref)
