"""PID block and cascade: step responses settle, no derivative kick, anti-windup, and the cascade
flies an ideal rigid body (perfect actuators, exact rotation kinematics) to a position step."""
import math

import numpy as np
import pytest
import scipy.linalg

from landair_control import flatness
from landair_control.pid import (Cascade, CascadeConfig, Pid, PidConfigError, PidGains,
                                 attitude_error)


def test_pid_step_response_settles_on_first_order_plant_with_disturbance():
    # x' = -x + u + d with a constant disturbance d: the integrator removes the offset.
    pid = Pid(PidGains(kp=3.0, ki=2.0, kd=0.0))
    x, d, dt = 0.0, -0.5, 0.01
    history = []
    for _ in range(2000):
        u = pid.update(1.0, x, dt)
        x += dt * (-x + u + d)
        history.append(x)
    history = np.array(history)
    assert abs(history[-1] - 1.0) < 1e-3
    assert history.max() < 1.15          # modest overshoot
    settled = np.nonzero(np.abs(history - 1.0) > 0.02)[0][-1] * dt
    assert settled < 6.0


def test_pid_double_integrator_step_settles():
    # x'' = u with PID (derivative on measurement): a standard servo problem.
    pid = Pid(PidGains(kp=4.0, ki=1.0, kd=3.0))
    x = v = 0.0
    dt = 0.004
    errs = []
    for _ in range(5000):
        u = pid.update(1.0, x, dt, rate=v)
        v += dt * u
        x += dt * v
        errs.append(abs(1.0 - x))
    assert errs[-1] < 1e-3
    assert max(errs[int(15.0 / dt):]) < 0.01


def test_derivative_on_measurement_gives_no_kick_on_setpoint_step():
    pid = Pid(PidGains(kp=1.0, ki=0.0, kd=10.0))
    pid.update(0.0, 0.0, 0.01)
    out = pid.update(5.0, 0.0, 0.01)   # setpoint jumps, measurement does not move
    assert out == pytest.approx(5.0)
    out = pid.update(5.0, 0.1, 0.01)   # measurement moves: derivative acts against it
    assert out == pytest.approx(4.9 - 10.0 * 0.1 / 0.01)


def test_integrator_clamped_and_frozen_while_saturated():
    pid = Pid(PidGains(kp=1.0, ki=5.0, i_limit=0.5, out_limit=1.0))
    for _ in range(1000):
        out = pid.update(10.0, 0.0, 0.01)
    assert out == 1.0
    # Saturated in the error's direction from the first step: the integral never grew.
    assert pid.integral == 0.0
    pid = Pid(PidGains(kp=0.01, ki=5.0, i_limit=0.5, out_limit=100.0))
    for _ in range(1000):
        pid.update(1.0, 0.0, 0.01)
    assert pid.integral == pytest.approx(0.5)


def test_bad_gains_raise_naming_the_field():
    with pytest.raises(PidConfigError, match='kd'):
        PidGains(kp=1.0, kd=-1.0)
    with pytest.raises(PidConfigError, match='max_tilt'):
        CascadeConfig(max_tilt=2.0)


def test_attitude_error_small_angle_is_the_rotation_vector():
    r_ref = np.eye(3)
    r = scipy.linalg.expm(np.array([[0.0, -0.01, 0.02], [0.01, 0.0, -0.03],
                                    [-0.02, 0.03, 0.0]]))
    np.testing.assert_allclose(attitude_error(r, r_ref), [0.03, 0.02, 0.01], atol=1e-5)


def hat(w):
    return np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])


def fly_ideal(cascade, mass, inertia, start, target, yaw_ref, seconds, dt=0.004):
    """Rigid body with perfect thrust/torque: exact rotation update exp(hat(w) dt)."""
    p = np.array(start, dtype=float)
    v = np.zeros(3)
    r = np.eye(3)
    w = np.zeros(3)
    inv_j = np.linalg.inv(inertia)
    track = []
    for _ in range(int(seconds / dt)):
        wr = cascade.step(dt, p, v, r, w, np.asarray(target, dtype=float), yaw_ref)
        acc = r[:, 2] * wr.collective / mass - np.array([0.0, 0.0, 9.81])
        w_dot = inv_j @ (wr.torque - np.cross(w, inertia @ w))
        v = v + dt * acc
        p = p + dt * v
        w = w + dt * w_dot
        r = r @ scipy.linalg.expm(hat(w) * dt)
        track.append((p.copy(), flatness.euler_from_matrix(r)[2]))
    return track


def test_cascade_position_and_yaw_step_settles_on_ideal_rigid_body():
    mass, inertia = 20.62, np.diag([2.26, 2.66, 4.32])
    cascade = Cascade(CascadeConfig(), mass, 9.81, inertia)
    start, target = [0.0, 0.0, 2.0], [2.0, -1.0, 3.0]
    track = fly_ideal(cascade, mass, inertia, start, target, 0.6, 12.0)
    positions = np.array([p for p, _ in track])
    err = np.linalg.norm(positions - target, axis=1)
    assert err[-1] < 0.01
    t_settle = np.nonzero(err > 0.05)[0][-1] * 0.004
    assert t_settle < 6.0
    # Overshoot along the step direction below 10 % of the step.
    step = np.asarray(target) - start
    progress = (positions - start) @ step / (step @ step)
    assert progress.max() < 1.10
    assert track[-1][1] == pytest.approx(0.6, abs=1e-3)


def test_cascade_hover_holds_against_constant_force():
    # A 20 N side force (wind): the velocity integrators hold the position.
    mass, inertia = 20.62, np.diag([2.26, 2.66, 4.32])
    cascade = Cascade(CascadeConfig(), mass, 9.81, inertia)
    p, v, r, w = np.array([0.0, 0.0, 2.0]), np.zeros(3), np.eye(3), np.zeros(3)
    dt = 0.004
    for _ in range(int(20.0 / dt)):
        wr = cascade.step(dt, p, v, r, w, np.array([0.0, 0.0, 2.0]), 0.0)
        acc = r[:, 2] * wr.collective / mass - [0.0, 0.0, 9.81] + [20.0 / mass, 0.0, 0.0]
        v = v + dt * acc
        p = p + dt * v
        w = w + dt * np.linalg.solve(inertia, wr.torque - np.cross(w, inertia @ w))
        r = r @ scipy.linalg.expm(hat(w) * dt)
    assert np.linalg.norm(p - [0.0, 0.0, 2.0]) < 0.005
    # The tilt that balances the force: tan(tilt) = 20 / (m g).
    tilt = math.acos(r[2, 2])
    assert tilt == pytest.approx(math.atan(20.0 / (mass * 9.81)), abs=2e-3)
