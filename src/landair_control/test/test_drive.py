"""Drive control: pure pursuit is exact on a circle, converges onto a straight path from an offset
with a kinematic bicycle model, and brakes to a stop at the path end."""
import math

import numpy as np
import pytest

from landair_control.drive import DriveConfig, DriveConfigError, PurePursuit


def test_pure_pursuit_steering_is_exact_on_a_circle():
    # Rear axle at the origin heading +x, circle of radius R through it with centre (0, R): the
    # look-ahead point on it gives delta = atan(l / R) for any look-ahead distance.
    cfg = DriveConfig(rear_axle_offset=0.0, lookahead_min=1.0, lookahead_gain=0.0,
                      max_steering=1.0)
    radius = 5.0
    theta = np.linspace(0.0, 1.5, 400)
    path = np.column_stack([radius * np.sin(theta), radius - radius * np.cos(theta)])
    cmd = PurePursuit(cfg).step([0.0, 0.0], 0.0, 0.0, path)
    assert cmd.steering_angle == pytest.approx(math.atan(cfg.wheelbase / radius), rel=2e-3)


def drive(cfg, path, start, yaw, seconds, dt=0.02):
    pp = PurePursuit(cfg)
    p = np.array(start, dtype=float)
    v = 0.0
    log = []
    for _ in range(int(seconds / dt)):
        cmd = pp.step(p, yaw, v, path)
        target_v = cmd.wheel_speed * cfg.wheel_radius
        if cmd.brake > 0.0:
            target_v = 0.0
        v += np.clip(target_v - v, -2.0 * dt, 1.0 * dt)  # wheel-speed loop with accel limits
        # Kinematic bicycle about the rear axle; the CoM sits -rear_axle_offset ahead of it.
        rear = p + cfg.rear_axle_offset * np.array([math.cos(yaw), math.sin(yaw)])
        rear = rear + dt * v * np.array([math.cos(yaw), math.sin(yaw)])
        yaw += dt * v * math.tan(cmd.steering_angle) / cfg.wheelbase
        p = rear - cfg.rear_axle_offset * np.array([math.cos(yaw), math.sin(yaw)])
        log.append((p.copy(), v, cmd))
    return log


def test_converges_onto_straight_path_and_stops_at_the_end():
    cfg = DriveConfig(cruise_speed=1.5)
    path = np.array([[0.0, 0.0], [20.0, 0.0]])
    log = drive(cfg, path, [0.0, 1.0], 0.3, 30.0)
    ys = np.array([p[1] for p, _, _ in log])
    xs = np.array([p[0] for p, _, _ in log])
    mid = (xs > 8.0) & (xs < 16.0)
    assert np.max(np.abs(ys[mid])) < 0.05
    p_end, v_end, cmd_end = log[-1]
    assert cmd_end.done and cmd_end.brake == 1.0 and abs(v_end) < 1e-9
    assert np.linalg.norm(p_end - path[-1]) < cfg.stop_tolerance + 0.1


def test_bad_path_or_config_raise_naming_the_field():
    with pytest.raises(DriveConfigError, match='path'):
        PurePursuit(DriveConfig()).step([0.0, 0.0], 0.0, 0.0, [[0.0, 0.0]])
    with pytest.raises(DriveConfigError, match='cruise_speed'):
        DriveConfig(cruise_speed=20.0)
