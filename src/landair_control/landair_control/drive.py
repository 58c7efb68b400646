"""Ground drive control: pure pursuit on a polyline with a speed profile and a brake to stop.
Pure: no rclpy.

Steering (bicycle model, rear-axle reference point): with the look-ahead point at distance L_d
and angle alpha from the heading, delta = atan(2 l sin(alpha) / L_d), l the wheelbase and
L_d = clip(lookahead_min + lookahead_gain * |v|, lookahead_min, lookahead_max). The look-ahead
point is the first point of the polyline at distance L_d from the rear axle beyond the closest
point (the path end when closer). Speed: v_ref = min(cruise, sqrt(2 a_brake d_left)) with d_left
the remaining path length, commanded as a rear wheel speed v_ref / r_wheel (the plant's
wheel-speed loop tracks it). Within stop_tolerance of the end, or when asked to stop, the brake is
applied fully and the wheel speed command is zero.
"""
from dataclasses import dataclass
import math

import numpy as np


class DriveConfigError(ValueError):
    """A drive parameter or path is invalid (the message names it)."""


@dataclass(frozen=True)
class DriveConfig:
    """wheelbase m; rear_axle_offset m (rear axle x relative to the CoM, negative); wheel_radius
    m; max_steering rad; lookahead_min / lookahead_max m; lookahead_gain s; cruise_speed m/s;
    max_speed m/s; brake_decel m/s^2 (speed profile); stop_tolerance m."""

    wheelbase: float = 0.56
    rear_axle_offset: float = -0.29
    wheel_radius: float = 0.10
    max_steering: float = 0.5
    lookahead_min: float = 0.8
    lookahead_max: float = 4.0
    lookahead_gain: float = 0.6
    cruise_speed: float = 1.0
    max_speed: float = 15.0
    brake_decel: float = 1.0
    stop_tolerance: float = 0.15

    def __post_init__(self):
        for name in ('wheelbase', 'wheel_radius', 'max_steering', 'lookahead_min',
                     'lookahead_max', 'cruise_speed', 'max_speed', 'brake_decel',
                     'stop_tolerance'):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0.0):
                raise DriveConfigError(f'{name} must be finite and > 0, got {v!r}')
        if not (math.isfinite(self.lookahead_gain) and self.lookahead_gain >= 0.0):
            raise DriveConfigError(f'lookahead_gain must be finite and >= 0, got '
                                   f'{self.lookahead_gain!r}')
        if not math.isfinite(self.rear_axle_offset):
            raise DriveConfigError(f'rear_axle_offset must be finite, got '
                                   f'{self.rear_axle_offset!r}')
        if self.lookahead_max < self.lookahead_min:
            raise DriveConfigError('lookahead_max must be >= lookahead_min')
        if self.cruise_speed > self.max_speed:
            raise DriveConfigError(f'cruise_speed must be <= max_speed = {self.max_speed} m/s, '
                                   f'got {self.cruise_speed}')

    @classmethod
    def from_plant(cls, params, **overrides):
        """Geometry from PlantParams (wheelbase, rear axle, wheel radius, steering limit)."""
        from landair_model import geometry
        rear_x = float(geometry.wheel_positions_body(params)[2, 0])
        values = dict(wheelbase=params.wheelbase, rear_axle_offset=rear_x,
                      wheel_radius=params.chassis.wheel_radius,
                      max_steering=params.chassis.max_steering_angle)
        values.update(overrides)
        return cls(**values)


@dataclass(frozen=True)
class DriveCommand:
    """wheel_speed rad/s (rear); steering_angle rad (+ left); brake in [0, 1]; done: at the end;
    speed_ref m/s; cross_track m (+ = path to the left); remaining m."""

    wheel_speed: float
    steering_angle: float
    brake: float
    done: bool
    speed_ref: float
    cross_track: float
    remaining: float


def validate_path(path):
    """(M, 2) float array of a polyline with M >= 2 finite points; raises DriveConfigError."""
    pts = np.asarray(path, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2 or not np.all(np.isfinite(pts)):
        raise DriveConfigError(f'path must be (M >= 2, 2) finite points (m), got shape '
                               f'{pts.shape}')
    return pts


class PurePursuit:
    """Path follower for the car mode (see the module docstring)."""

    def __init__(self, config):
        if not isinstance(config, DriveConfig):
            raise DriveConfigError(f'config must be a DriveConfig, got {type(config)!r}')
        self.config = config

    def step(self, position, yaw, speed, path, cruise_speed=None, stop=False):
        """Command for the current pose. position (2,) m of the CoM (world xy), yaw rad,
        speed m/s (forward), path (M, 2) m, cruise_speed m/s (None = config)."""
        c = self.config
        pts = validate_path(path)
        cruise = c.cruise_speed if cruise_speed is None or cruise_speed <= 0.0 else min(
            cruise_speed, c.max_speed)
        heading = np.array([math.cos(yaw), math.sin(yaw)])
        rear = np.asarray(position, dtype=float)[:2] + c.rear_axle_offset * heading
        seg = pts[1:] - pts[:-1]
        seg_len = np.linalg.norm(seg, axis=1)
        seg_len = np.where(seg_len > 1e-9, seg_len, 1e-9)
        rel = rear - pts[:-1]
        s = np.clip(np.sum(rel * seg, axis=1) / seg_len ** 2, 0.0, 1.0)
        closest = pts[:-1] + s[:, None] * seg
        dist = np.linalg.norm(closest - rear, axis=1)
        k = int(np.argmin(dist))
        cross = float(seg[k, 0] * rel[k, 1] - seg[k, 1] * rel[k, 0]) / seg_len[k]
        remaining = float((1.0 - s[k]) * seg_len[k] + np.sum(seg_len[k + 1:]))
        # Remaining distance measured from the CoM to the end point along the path's last part.
        end_dist = float(np.linalg.norm(pts[-1] - np.asarray(position, dtype=float)[:2]))
        if stop or end_dist <= c.stop_tolerance or remaining <= c.stop_tolerance * 0.5:
            return DriveCommand(0.0, 0.0, 1.0, True, 0.0, -cross, remaining)
        ld = min(max(c.lookahead_min + c.lookahead_gain * abs(speed), c.lookahead_min),
                 c.lookahead_max)
        goal = pts[-1]
        start = closest[k]
        for i in range(k, len(seg)):
            a = start if i == k else pts[i]
            b = pts[i + 1]
            # First point on [a, b] at distance ld from the rear axle.
            d = b - a
            f = a - rear
            qa = float(d @ d)
            qb = 2.0 * float(f @ d)
            qc = float(f @ f) - ld * ld
            disc = qb * qb - 4.0 * qa * qc
            if qa > 1e-12 and disc >= 0.0:
                t = (-qb + math.sqrt(disc)) / (2.0 * qa)
                if 0.0 <= t <= 1.0:
                    goal = a + t * d
                    break
        to_goal = goal - rear
        alpha = math.atan2(to_goal[1], to_goal[0]) - yaw
        alpha = math.atan2(math.sin(alpha), math.cos(alpha))
        l_d = max(float(np.linalg.norm(to_goal)), 1e-6)
        delta = math.atan2(2.0 * c.wheelbase * math.sin(alpha), l_d)
        delta = min(max(delta, -c.max_steering), c.max_steering)
        room = max(end_dist - c.stop_tolerance, 0.0)
        v_ref = min(cruise, math.sqrt(2.0 * c.brake_decel * room))
        # Reverse is not planned: a goal behind the robot is reached by turning.
        return DriveCommand(v_ref / c.wheel_radius, delta, 0.0, False, v_ref, -cross, remaining)
