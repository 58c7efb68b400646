"""Chassis: rate-limited Ackermann steering, rear-wheel drive torque (open differential,
torque mode or a PI loop on the mean rear wheel speed), wheel spin with rolling resistance and
stiction brakes. Pure: no rclpy; plain floats.
"""
import math

from landair_model import geometry
from landair_model.commands import DRIVE_WHEEL_SPEED


class Chassis:
    """Drive train and steering constants of one plant (chassis parameters, physics step)."""
    __slots__ = ('params', 'dt', 'steer_step', 't_max', 'w0', 'kp', 'ki', 'rw', 'jw', 'c_rr',
                 'v_eps')

    def __init__(self, params, dt):
        """params: landair_model.params PlantParams; dt: s, physics step."""
        ch = params.chassis
        self.params = params
        self.dt = dt
        self.steer_step = ch.steering_rate * dt
        self.t_max, self.w0 = ch.drive_torque_max, ch.drive_no_load_speed
        self.kp, self.ki = ch.wheel_speed_kp, ch.wheel_speed_ki
        self.rw, self.jw = ch.wheel_radius, ch.wheel_inertia
        self.c_rr, self.v_eps = ch.rolling_resistance, ch.rolling_speed_eps

    def steer(self, delta, steer_cmd):
        """One step of the rate-limited bicycle steering angle delta (rad) toward steer_cmd
        (rad); returns (delta, (left, right) front wheel angles rad, (cos l, sin l, cos r,
        sin r)). Call only when delta != steer_cmd."""
        dd = steer_cmd - delta
        step = self.steer_step
        if dd > step:
            dd = step
        elif dd < -step:
            dd = -step
        delta += dd
        steer_l, steer_r = geometry.ackermann_angles(self.params, delta)
        return delta, (steer_l, steer_r), (math.cos(steer_l), math.sin(steer_l),
                                           math.cos(steer_r), math.sin(steer_r))

    def drive_torque(self, mode, w_rear, torque_cmd, wspeed_cmd, wint):
        """(total rear-axle torque N m, new integrator rad) for one step: the commanded torque
        (DRIVE_TORQUE) or kp e + ki int(e) on the rear wheel speed error e = wspeed_cmd - w_rear
        (rad/s, DRIVE_WHEEL_SPEED), limited by the motor curve (full torque at standstill, zero
        at the no-load speed when driving); the integrator runs only while unsaturated."""
        if mode == DRIVE_WHEEL_SPEED:
            err = wspeed_cmd - w_rear
            t_req = self.kp * err + self.ki * wint
        else:
            err = 0.0
            t_req = torque_cmd
        t_max = self.t_max
        if t_req * w_rear > 0.0:
            avail = t_max * (1.0 - abs(w_rear) / self.w0)
            if avail < 0.0:
                avail = 0.0
        else:
            avail = t_max
        if t_req > avail:
            return avail, wint
        if t_req < -avail:
            return -avail, wint
        if mode == DRIVE_WHEEL_SPEED:
            wint += err * self.dt    # integrate only while unsaturated (anti-windup)
        return t_req, wint

    def spin(self, wheel, fx, fn, contact, t_drive, t_brake):
        """Advance the four wheel spins (wheel (4,) rad/s, in place) by one step: the tire's
        longitudinal force fx (4,) N at the wheel radius, half the rear-axle drive torque t_drive
        N m on each rear wheel, rolling resistance c_rr F_N r tanh(omega r / v_eps) on the wheels
        in contact (fn (4,) N, contact (4,) bool), and the brake torque t_brake N m per wheel as
        stiction (a wheel that the brake can stop within the step is held at 0)."""
        dt, rw, jw, c_rr, v_eps = self.dt, self.rw, self.jw, self.c_rr, self.v_eps
        t_half = 0.5 * t_drive
        for i in range(4):
            t_w = -fx[i] * rw
            if i >= 2:
                t_w += t_half
            w_old = wheel[i]
            if c_rr > 0.0 and contact[i]:
                t_w -= c_rr * fn[i] * rw * math.tanh(w_old * rw / v_eps)
            w_free = w_old + t_w * dt / jw
            if t_brake > 0.0:
                hold = t_brake * dt / jw
                if abs(w_free) <= hold:
                    w_free = 0.0
                elif w_free > 0.0:
                    w_free -= hold
                else:
                    w_free += hold
            wheel[i] = w_free
