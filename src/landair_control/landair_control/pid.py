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
from landair_model.checks import positive_fields
from landair_model.params import described


class PidConfigError(ValueError):
    """A PID gain or limit is outside its allowed range (the message names it)."""


@dataclass(frozen=True)
class PidGains:
    """kp (out/err), ki (out/(err s)), kd (out s/err); i_limit: |integral term| bound (out);
    out_limit: |output| bound (out, inf = none); d_tau: s, derivative filter time constant."""

    kp: float = field(metadata={'doc': 'proportional gain', 'unit': 'out/err'})
    ki: float = described(0.0, 'integral gain', 'out/err/s')
    kd: float = described(0.0, 'derivative gain', 'out s/err')
    i_limit: float = described(math.inf, 'bound of the integral term (1e9 = none)', 'out')
    out_limit: float = described(math.inf, 'bound of the output (1e9 = none)', 'out')
    d_tau: float = described(0.0, 'derivative filter time constant', 's')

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


def _gains(doc, kp, ki=0.0, kd=0.0, i_limit=math.inf, out_limit=math.inf, d_tau=0.0):
    """A PidGains field of CascadeConfig; doc: the loop, ending 'err unit -> out unit'."""
    return field(default_factory=lambda: PidGains(kp, ki, kd, i_limit, out_limit, d_tau),
                 metadata={'doc': doc, 'unit': ''})


@dataclass(frozen=True)
class CascadeConfig:
    """Gains and limits of the cascade (SI; outputs: pos -> m/s, vel -> m/s^2, rate -> rad/s^2).

    max_speed_xy m/s; max_climb / max_descent m/s; max_tilt rad; tilt_margin rad (tilt allowed
    beyond a feedforward's own); max_rate rad/s (roll/pitch);
    max_yaw_rate rad/s; att_gain 1/s (roll, pitch); yaw_gain 1/s.
    """

    pos_xy: PidGains = _gains('horizontal position loop, m -> m/s', 2.0)
    pos_z: PidGains = _gains('height loop, m -> m/s', 1.6)
    vel_xy: PidGains = _gains('horizontal velocity loop, m/s -> m/s^2', 4.0, 1.2, 0.0, 1.5, 6.0)
    vel_z: PidGains = _gains('vertical velocity loop, m/s -> m/s^2', 4.0, 2.0, 0.0, 3.0, 8.0)
    rate_rp: PidGains = _gains('roll/pitch rate loop, rad/s -> rad/s^2', 14.0, 4.0, 0.0, 4.0,
                               40.0)
    rate_yaw: PidGains = _gains('yaw rate loop, rad/s -> rad/s^2', 6.0, 1.0, 0.0, 1.0, 8.0)
    att_gain: float = described(7.0, 'roll/pitch attitude gain (angle error -> rate)', '1/s')
    yaw_gain: float = described(2.5, 'yaw attitude gain (angle error -> rate)', '1/s')
    max_speed_xy: float = described(3.0, 'horizontal speed limit', 'm/s')
    max_climb: float = described(1.5, 'climb speed limit', 'm/s')
    max_descent: float = described(1.0, 'descent speed limit', 'm/s')
    max_tilt: float = described(0.6, 'tilt limit', 'rad')
    tilt_margin: float = described(0.2, "tilt allowed beyond a feedforward's own", 'rad')
    max_rate: float = described(2.5, 'roll/pitch rate limit', 'rad/s')
    max_yaw_rate: float = described(1.0, 'yaw rate limit', 'rad/s')

    def __post_init__(self):
        positive_fields(self, ('att_gain', 'yaw_gain', 'max_speed_xy', 'max_climb',
                               'max_descent', 'max_tilt', 'tilt_margin', 'max_rate',
                               'max_yaw_rate'), PidConfigError)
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
    return np.array(_attitude_error_floats(r, r_ref))


def _attitude_error_floats(r, r_ref):
    m = (r_ref.T @ r).tolist()  # R^T R_ref is its transpose: one product suffices
    return (0.5 * (m[2][1] - m[1][2]), 0.5 * (m[0][2] - m[2][0]), 0.5 * (m[1][0] - m[0][1]))


class Cascade:
    """Cascade PID flight controller producing a body wrench (see the module docstring).

    The public methods return arrays; the controller's per-tick path uses the ``*_floats``
    variants, which do the same arithmetic in the same order on Python floats (identical
    results, no small-array overhead). Matrix products stay numpy (BLAS) so that their rounding
    is unchanged too.
    """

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
        self._hold_key = None

    def reset(self):
        for pid in self._pos + self._vel + self._rate:
            pid.reset()
        self._hold_key = None  # Pid.reset released the holds

    def hold_integrators(self, hold, rates=True):
        """Freeze (True) or release (False) the integrators of the position and velocity loops
        and, if ``rates``, of the body-rate loop."""
        key = (bool(hold), bool(rates))
        if key == self._hold_key:  # called every tick with the same flags: nothing to change
            return
        for pid in self._pos + self._vel + (self._rate if rates else []):
            pid.hold = bool(hold)
        if not rates:
            for pid in self._rate:
                pid.hold = False
        self._hold_key = key

    def velocity_command(self, dt, position, position_ref, velocity_ff=None):
        """(3,) m/s: position-loop output (limited: max_speed_xy, climb/descent) plus the
        feedforward, which is not limited (a planned trajectory brings its own limits)."""
        return np.array(self.velocity_floats(dt, position, position_ref, velocity_ff))

    def velocity_floats(self, dt, position, position_ref, velocity_ff=None):
        """velocity_command as a tuple of 3 floats."""
        c = self.config
        pos = self._pos
        vx = pos[0].update(position_ref[0], position[0], dt)
        vy = pos[1].update(position_ref[1], position[1], dt)
        vz = pos[2].update(position_ref[2], position[2], dt)
        speed = math.hypot(vx, vy)
        if speed > c.max_speed_xy:
            scale = c.max_speed_xy / speed
            vx, vy = vx * scale, vy * scale
        vz = min(max(vz, -c.max_descent), c.max_climb)
        if velocity_ff is not None:
            vx, vy, vz = vx + velocity_ff[0], vy + velocity_ff[1], vz + velocity_ff[2]
        return vx, vy, vz

    def acceleration_command(self, dt, velocity, velocity_cmd, accel_ff=None):
        """(3,) m/s^2: velocity-loop output plus feedforward; the tilt of the thrust vector is
        limited to max_tilt, or to the feedforward's own tilt plus tilt_margin if larger."""
        return np.array(self.acceleration_floats(dt, velocity, velocity_cmd, accel_ff))

    def acceleration_floats(self, dt, velocity, velocity_cmd, accel_ff=None):
        """acceleration_command as a tuple of 3 floats."""
        c = self.config
        g = self.gravity
        vel = self._vel
        ax = vel[0].update(velocity_cmd[0], velocity[0], dt)
        ay = vel[1].update(velocity_cmd[1], velocity[1], dt)
        az = vel[2].update(velocity_cmd[2], velocity[2], dt)
        tilt = c.max_tilt
        if accel_ff is not None:
            fx, fy, fz = accel_ff[0], accel_ff[1], accel_ff[2]
            ax, ay, az = ax + fx, ay + fy, az + fz
            ff_tilt = math.atan2(math.hypot(fx, fy), max(fz + g, 1e-6))
            tilt = min(max(tilt, ff_tilt + c.tilt_margin), 1.3)
        az = max(az, -0.8 * g)  # keep a positive collective
        limit = (az + g) * math.tan(tilt)
        horiz = math.hypot(ax, ay)
        if horiz > limit:
            scale = limit / horiz
            ax, ay = ax * scale, ay * scale
        return ax, ay, az

    def attitude_wrench(self, dt, rotation, omega, accel_cmd, yaw_ref, omega_ff=None):
        """Wrench that tracks the thrust vector accel_cmd + g e_z (3,) at heading yaw_ref;
        omega_ff (3,) rad/s: body-rate feedforward (from the trajectory's jerk), body axes."""
        collective, torque, r_ref = self.attitude_floats(dt, rotation, omega, accel_cmd,
                                                         yaw_ref, omega_ff)
        return Wrench(collective, np.array(torque), r_ref, accel_cmd)

    def attitude_floats(self, dt, rotation, omega, accel_cmd, yaw_ref, omega_ff=None):
        """attitude_wrench as (collective N, torque (3 floats) N m, rotation_ref (3, 3))."""
        c = self.config
        ax, ay, az = accel_cmd[0], accel_cmd[1], accel_cmd[2] + self.gravity
        thrust = np.array((ax, ay, az), dtype=float)
        norm = math.sqrt(float(thrust.dot(thrust)))  # np.linalg.norm, without its overhead
        z_ref = (ax / norm, ay / norm, az / norm) if norm > 1e-6 else flatness.E_Z
        r_ref = flatness.rotation_from_thrust(z_ref, yaw_ref)
        e0, e1, e2 = _attitude_error_floats(rotation, r_ref)
        lim, ylim = c.max_rate, c.max_yaw_rate
        w0 = min(max(-c.att_gain * e0, -lim), lim)
        w1 = min(max(-c.att_gain * e1, -lim), lim)
        w2 = min(max(-c.yaw_gain * e2, -ylim), ylim)
        if omega_ff is not None:
            w0, w1, w2 = w0 + float(omega_ff[0]), w1 + float(omega_ff[1]), w2 + float(omega_ff[2])
        om = omega.tolist() if isinstance(omega, np.ndarray) else list(omega)
        rate = self._rate
        alpha = np.array((rate[0].update(w0, om[0], dt), rate[1].update(w1, om[1], dt),
                          rate[2].update(w2, om[2], dt)))
        torque = self._torque(alpha, omega, om)
        collective = self.mass * float(thrust @ rotation[:, 2])
        return max(collective, 0.0), torque, r_ref

    def _torque(self, alpha, omega, om):
        """J alpha + omega x J omega as 3 floats (omega the array, om its floats)."""
        ja = (self.inertia @ alpha).tolist()
        jw0, jw1, jw2 = (self.inertia @ omega).tolist()
        o0, o1, o2 = om
        return (ja[0] + (o1 * jw2 - o2 * jw1), ja[1] + (o2 * jw0 - o0 * jw2),
                ja[2] + (o0 * jw1 - o1 * jw0))

    def yield_wrench(self, dt, rotation, omega, omega_ref=None):
        """Wrench that holds no attitude (reference = present attitude), only body rates
        (omega_ref (3,) rad/s, default zero), with the collective of hover (m g along world z).
        For ground contact."""
        collective, torque = self.yield_floats(dt, rotation, omega, omega_ref)
        return Wrench(collective, np.array(torque), rotation, np.zeros(3))

    def yield_floats(self, dt, rotation, omega, omega_ref=None):
        """yield_wrench as (collective N, torque (3 floats) N m)."""
        w_ref = (0.0, 0.0, 0.0) if omega_ref is None else omega_ref
        om = omega.tolist() if isinstance(omega, np.ndarray) else list(omega)
        rate = self._rate
        alpha = np.array((rate[0].update(w_ref[0], om[0], dt),
                          rate[1].update(w_ref[1], om[1], dt),
                          rate[2].update(w_ref[2], om[2], dt)))
        torque = self._torque(alpha, omega, om)
        collective = self.mass * self.gravity * float(rotation[2, 2])
        return max(collective, 0.0), torque

    def step(self, dt, position, velocity, rotation, omega, position_ref, yaw_ref,
             velocity_ff=None, accel_ff=None):
        """Full cascade for one step dt (s): returns a Wrench.

        position, velocity: (3,) world; rotation: (3,3) body->world; omega: (3,) rad/s body;
        position_ref: (3,) m; yaw_ref: rad; velocity_ff (3,) m/s and accel_ff (3,) m/s^2 optional.
        """
        v_cmd = self.velocity_floats(dt, position, position_ref, velocity_ff)
        a_cmd = self.acceleration_floats(dt, velocity, v_cmd, accel_ff)
        return self.attitude_wrench(dt, rotation, omega, np.array(a_cmd), yaw_ref)
