"""LQR core: closed-form gains, stable closed loop across the height schedule, the ground-effect
thrust gain against its analytic derivative, input saturation and rate limits, soft state limits
and anti-windup, and synthetic-truth convergence of the linear model."""
import math

from hypothesis import given, settings, strategies as st
import numpy as np
import pytest
import scipy.linalg

from landair_control.lqr import (IINT, IPITCH, ITHRUST, IVZ, IZ, LqrConfig, LqrConfigError,
                                 LqrController, LqrModelParams, ground_effect_and_slope,
                                 linear_model, lqr_gain)
from landair_model.params import load_plant_params


@pytest.fixture(scope='module')
def params():
    return load_plant_params()


@pytest.fixture(scope='module')
def model(params):
    return LqrModelParams.from_plant(params)


@pytest.fixture(scope='module')
def controller(model):
    return LqrController(LqrConfig(), model)


@pytest.mark.parametrize('q1,q2,r', [(1.0, 1.0, 1.0), (4.0, 0.5, 0.25), (100.0, 3.0, 2.0)])
def test_double_integrator_gain_is_closed_form(q1, q2, r):
    # x'' = u, J = int q1 x^2 + q2 v^2 + r u^2: K = [sqrt(q1/r), sqrt(q2/r + 2 sqrt(q1/r))].
    a = np.array([[0.0, 1.0], [0.0, 0.0]])
    b = np.array([[0.0], [1.0]])
    k = lqr_gain(a, b, np.diag([q1, q2]), np.array([[r]]))
    expected = [math.sqrt(q1 / r), math.sqrt(q2 / r + 2.0 * math.sqrt(q1 / r))]
    np.testing.assert_allclose(k.ravel(), expected, rtol=1e-9)


@pytest.mark.parametrize('a,b,q,r', [(0.0, 1.0, 1.0, 1.0), (2.0, 0.5, 3.0, 0.1),
                                     (-1.0, 2.0, 5.0, 4.0)])
def test_scalar_riccati_solution(a, b, q, r):
    # 2 a P - b^2 P^2 / r + q = 0, P > 0: P = (a r + sqrt(a^2 r^2 + b^2 q r)) / b^2, K = b P / r.
    p = (a * r + math.sqrt(a * a * r * r + b * b * q * r)) / (b * b)
    k = lqr_gain(np.array([[a]]), np.array([[b]]), np.array([[q]]), np.array([[r]]))
    assert k[0, 0] == pytest.approx(b * p / r, rel=1e-9)


def test_closed_loop_stable_across_schedule_and_between_grid_points(controller, model):
    hs = controller.heights
    probe = np.concatenate([hs, 0.5 * (hs[:-1] + hs[1:])])
    for h in probe:
        a, b, _ = linear_model(model, h)
        eig = np.linalg.eigvals(a - b @ controller.gain(h))
        assert np.max(eig.real) < -0.05, f'unstable at h = {h} m: {eig}'
    a, b, _ = linear_model(model, controller.config.contact_height, contact=True)
    eig = np.linalg.eigvals(a - b @ controller.contact_gain)
    assert np.max(eig.real) < 0.0
    # The gain in force is the interpolation of the grid gains.
    h = 0.5 * (hs[2] + hs[3])
    np.testing.assert_allclose(controller.gain(h), 0.5 * (controller.gains[2]
                                                          + controller.gains[3]))


def test_ground_effect_gain_matches_analytic_derivative_and_grows_near_ground(model, params):
    # kappa = 1 / (1 - u), u = (R / 4 z)^2 at hover: dkappa/dz = -2 u kappa^2 / z.
    r = params.rotor_radius
    for z in (0.3, 0.45, 0.8, 1.5):
        k, dk = ground_effect_and_slope(model, z)
        u = (r / (4.0 * z)) ** 2
        assert k == pytest.approx(1.0 / (1.0 - u), rel=1e-12)
        assert dk == pytest.approx(-2.0 * u * k * k / z, rel=1e-6)
    # The height stiffness dF/dz / m = sum T0 kappa' / m is negative and grows towards the ground.
    stiff = [linear_model(model, h)[0][IVZ, IZ] for h in (0.3, 0.5, 1.0, 2.0, 3.0)]
    assert all(s < 0.0 for s in stiff)
    assert all(abs(a) > abs(b) for a, b in zip(stiff, stiff[1:]))
    # Rotor heights move with pitch: nose down lowers the front rotors, which then gain thrust;
    # the resulting pitching moment is restoring (negative d(q')/d(pitch) from ground effect).
    a_low, _, _ = linear_model(model, 0.3)
    a_high, _, _ = linear_model(model, 3.0)
    assert a_low[6, IPITCH] < a_high[6, IPITCH] <= 0.0


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(-2.0, 2.0), min_size=8, max_size=8),
       st.lists(st.floats(0.0, 110.0), min_size=4, max_size=4),
       st.floats(0.25, 3.5))
def test_inputs_saturated_and_rate_limited(model, error, thrust_state, height):
    ctrl = LqrController(LqrConfig(), model)
    dt = 0.004
    ff = np.full(4, model.mass * model.gravity / 4.0)
    previous = None
    for k in range(5):
        out = ctrl.step(dt, height, np.asarray(error) * (1.0 + k), thrust_state, ff)
        assert np.all(out.thrust >= 0.0) and np.all(out.thrust <= model.max_rotor_thrust)
        if previous is not None:
            assert np.all(np.abs(out.thrust - previous) <= ctrl.config.max_thrust_rate * dt
                          + 1e-9)
        previous = out.thrust


def test_soft_descent_limit_raises_collective(model):
    cfg = LqrConfig(descent_speed_limit=0.2, slack_weight=1e6)
    ctrl = LqrController(cfg, model)
    ff = np.full(4, model.mass * model.gravity / 4.0)
    # Falling at 0.5 m/s behind a reference that descends at 0.2 m/s: error vz = -0.3.
    error = np.zeros(8)
    error[1] = -0.3
    ctrl.reset()
    soft = ctrl.step(0.004, 1.0, error, ff, ff, vz_ref=-0.2)
    assert 'descent' in soft.active_constraints and not soft.clipped
    assert np.sum(soft.thrust) > np.sum(soft.thrust_lqr)
    # Predicted vertical speed after the horizon, with and without the correction.
    a, b, _ = linear_model(model, 1.0)
    n = a.shape[0]
    big = np.zeros((n + 4, n + 4))
    big[:n, :n], big[:n, n:] = a, b
    e = scipy.linalg.expm(big * cfg.horizon)
    x = np.zeros(n)
    x[:8] = error

    def vz_after(u):
        return -0.2 + (e[:n, :n] @ x + e[:n, n:] @ (u - ff))[IVZ]

    assert vz_after(soft.thrust) > vz_after(soft.thrust_lqr)
    assert vz_after(soft.thrust) >= -cfg.descent_speed_limit - 0.02


def test_anti_windup_holds_integrator_while_saturated(model):
    cfg = LqrConfig()
    ctrl = LqrController(cfg, model)
    ff = np.full(4, model.max_rotor_thrust)  # already at the upper bound
    error = np.zeros(8)
    error[0] = -0.5                          # below the reference: wants more thrust
    for _ in range(200):
        out = ctrl.step(0.004, 1.0, error, ff, ff)
    assert out.clipped
    assert ctrl.integral == 0.0
    # Unsaturated, it integrates, and never beyond its clamp.
    ctrl.reset()
    ff = np.full(4, model.mass * model.gravity / 4.0)
    thrust = ff
    for _ in range(5000):
        thrust = ctrl.step(0.004, 1.0, error * 0.01, thrust, ff).thrust
    assert 0.0 > ctrl.integral >= -cfg.integrator_limit


@pytest.mark.parametrize('height', [0.35, 0.8, 2.5])
def test_linear_model_converges_under_lqr_with_limits(model, height):
    # Synthetic truth: integrate the linear model with the LQR in the loop (limits active).
    ctrl = LqrController(LqrConfig(), model)
    a, b, _ = linear_model(model, height)
    dt = 0.004
    ad = scipy.linalg.expm(a * dt)
    bd = _discrete_b(a, b, dt)
    x = np.zeros(a.shape[0])
    x[IZ], x[IPITCH], x[IVZ] = 0.2, 0.05, -0.1
    ff = np.full(4, model.mass * model.gravity / 4.0)
    for _ in range(1500):
        out = ctrl.step(dt, height, x[:8], ff + x[ITHRUST], ff)
        x[IINT] = ctrl.integral
        x = ad @ x + bd @ (out.thrust - ff)
    assert abs(x[IZ]) < 2e-3 and abs(x[IPITCH]) < 1e-3 and abs(x[IVZ]) < 2e-3


def _discrete_b(a, b, dt):
    n, m = b.shape
    big = np.zeros((n + m, n + m))
    big[:n, :n], big[:n, n:] = a, b
    return scipy.linalg.expm(big * dt)[:n, n:]


def test_bad_config_raises_naming_the_field():
    with pytest.raises(LqrConfigError, match='heights'):
        LqrConfig(heights=(1.0, 0.5))
    with pytest.raises(LqrConfigError, match='dev_z'):
        LqrConfig(dev_z=0.0)
    with pytest.raises(LqrConfigError, match='max_thrust_rate'):
        LqrConfig(max_thrust_rate=math.inf)
