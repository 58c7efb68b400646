"""JLT planner: ruckig limits and targets, exact merging and sampling, the jerk cost against hand
computed profiles, exact thrust and body-rate extrema, slope-landing targets, infeasible goals."""
import math

from hypothesis import assume, given, settings, strategies as st
import numpy as np
import pytest
from ruckig import InputParameter, Ruckig, Trajectory

from landair_control import flatness
from landair_control.planner import (JltPlanner, KinematicState, PlannerConfig,
                                     PlannerConfigError, PlanningInputError, check_segments,
                                     segments_from_ruckig)
from landair_control.segments import from_phases, sample, sample_many

G = 9.81
VMAX = np.array([3.0, 3.0, 1.5])
VMIN = np.array([-3.0, -3.0, -1.5])
AMAX = np.array([5.0, 5.0, 3.0])
AMIN = np.array([-5.0, -5.0, -4.0])
JMAX = np.array([6.0, 6.0, 6.0])


def ruckig_trajectory(p0, v0, a0, pf, vf, af, vmax=VMAX, vmin=VMIN, amax=AMAX, amin=AMIN,
                      jmax=JMAX):
    inp = InputParameter(3)
    inp.current_position, inp.current_velocity, inp.current_acceleration = (
        list(p0), list(v0), list(a0))
    inp.target_position, inp.target_velocity, inp.target_acceleration = (
        list(pf), list(vf), list(af))
    inp.max_velocity, inp.min_velocity = list(vmax), list(vmin)
    inp.max_acceleration, inp.min_acceleration = list(amax), list(amin)
    inp.max_jerk = list(jmax)
    traj = Trajectory(3)
    Ruckig(3).calculate(inp, traj)
    return traj


def segment_extrema(segments):
    """Per-axis extrema of v and a over all segments, exact (a linear, v quadratic per piece)."""
    v_lo, v_hi = np.full(3, np.inf), np.full(3, -np.inf)
    a_lo, a_hi = np.full(3, np.inf), np.full(3, -np.inf)
    for i in range(len(segments)):
        d = segments.duration[i]
        v0, a0, j = segments.velocity[i], segments.acceleration[i], segments.jerk[i]
        cands_t = [np.zeros(3), np.full(3, d)]
        with np.errstate(divide='ignore', invalid='ignore'):
            tv = np.where(j != 0.0, -a0 / j, 0.0)
        cands_t.append(np.clip(tv, 0.0, d))
        for t in cands_t:
            v = v0 + a0 * t + j * t * t / 2.0
            v_lo, v_hi = np.minimum(v_lo, v), np.maximum(v_hi, v)
        for t in (0.0, d):
            a = a0 + j * t
            a_lo, a_hi = np.minimum(a_lo, a), np.maximum(a_hi, a)
    return v_lo, v_hi, a_lo, a_hi


finite = st.floats(-1.0, 1.0)


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-8.0, 8.0), min_size=3, max_size=3),
       st.lists(finite, min_size=3, max_size=3), st.lists(finite, min_size=3, max_size=3),
       st.lists(finite, min_size=3, max_size=3))
def test_ruckig_segments_respect_limits_and_reach_target(pf, v0, a0, vf):
    p0 = np.zeros(3)
    traj = ruckig_trajectory(p0, v0, a0, pf, vf, np.zeros(3))
    assume(traj.duration > 1e-6)
    segs = segments_from_ruckig(traj, KinematicState(p0, v0, a0))
    v_lo, v_hi, a_lo, a_hi = segment_extrema(segs)
    tol = 1e-6
    assert np.all(v_hi <= VMAX + tol) and np.all(v_lo >= VMIN - tol)
    assert np.all(a_hi <= AMAX + tol) and np.all(a_lo >= AMIN - tol)
    assert np.all(np.abs(segs.jerk) <= JMAX + tol)
    p, v, a = segs.final_state()
    np.testing.assert_allclose(p, pf, atol=1e-6)
    np.testing.assert_allclose(v, vf, atol=1e-6)
    np.testing.assert_allclose(a, 0.0, atol=1e-6)
    # The merged segments reproduce ruckig's own sampling everywhere (an independent reference).
    for t in np.linspace(0.0, traj.duration, 37):
        rp, rv, ra = traj.at_time(t)
        sp, sv, sa, _ = sample(segs, t)
        np.testing.assert_allclose(sp, rp, atol=1e-6)
        np.testing.assert_allclose(sv, rv, atol=1e-6)
        np.testing.assert_allclose(sa, ra, atol=1e-6)


def test_single_constant_jerk_phase_cost_and_states():
    # One phase of jerk j for T seconds from rest: J = |j|^2, p = j T^3 / 6.
    j = np.array([1.0, -2.0, 0.5])
    segs = from_phases(np.zeros(3), np.zeros(3), np.zeros(3), [2.0], [j])
    assert segs.jerk_cost() == pytest.approx(float(j @ j))
    p, v, a = segs.final_state()
    np.testing.assert_allclose(p, j * 8.0 / 6.0)
    np.testing.assert_allclose(v, j * 4.0 / 2.0)
    np.testing.assert_allclose(a, j * 2.0)


def test_rest_to_rest_cost_matches_hand_computation():
    # 1-D rest to rest over 10 m with v_max = 1, a_max = 1, j_max = 2 (other axes at rest):
    # jerk phases last a_max/j_max = 0.5 s, the constant-acceleration phase 0.5 s, so the
    # acceleration part lasts 1.5 s and covers 0.75 m; cruise 8.5 s; T = 11.5 s. The jerk is
    # +-2 during 4 * 0.5 s: J = 4 * 2 / 11.5.
    one = np.ones(3)
    traj = ruckig_trajectory(np.zeros(3), np.zeros(3), np.zeros(3), [10.0, 0.0, 0.0],
                             np.zeros(3), np.zeros(3), vmax=one, vmin=-one, amax=one, amin=-one,
                             jmax=2.0 * one)
    segs = segments_from_ruckig(traj, KinematicState(np.zeros(3)))
    assert segs.end_time == pytest.approx(11.5, abs=1e-9)
    assert segs.jerk_cost() == pytest.approx(8.0 / 11.5, rel=1e-9)
    assert len(segs) == 7


def test_sample_is_exact_inside_and_holds_outside():
    segs = from_phases([1.0, 2.0, 3.0], [0.5, 0.0, -0.2], [0.0, 0.1, 0.0], [0.4, 1.0, 0.3],
                       [[1.0, 0.0, -1.0], [0.0, 0.0, 0.0], [-2.0, 1.0, 0.5]])
    t = 0.9  # inside the second segment: integrate by hand from its start
    p0, v0, a0, j = (segs.position[1], segs.velocity[1], segs.acceleration[1], segs.jerk[1])
    tau = t - 0.4
    p, v, a, jj = sample(segs, t)
    np.testing.assert_allclose(p, p0 + v0 * tau + a0 * tau ** 2 / 2 + j * tau ** 3 / 6)
    np.testing.assert_allclose(v, v0 + a0 * tau + j * tau ** 2 / 2)
    np.testing.assert_allclose(jj, j)
    # Continuity at every boundary.
    for k in range(1, len(segs)):
        left = sample(segs, segs.t_start[k] - 1e-12)
        right = sample(segs, segs.t_start[k])
        for x, y in zip(left[:3], right[:3]):
            np.testing.assert_allclose(x, y, atol=1e-9)
    pe, ve, ae, je = sample(segs, 99.0)
    np.testing.assert_allclose(pe, segs.final_state()[0])
    assert np.all(je == 0.0)
    pb, vb, _, jb = sample(segs, -1.0)
    np.testing.assert_allclose(pb, [1.0, 2.0, 3.0])
    assert np.all(jb == 0.0)
    times = np.array([-1.0, 0.1, 0.9, 1.6, 5.0])
    pm, vm, am, jm = sample_many(segs, times)
    for i, tt in enumerate(times):
        ref = sample(segs, tt)
        for x, y in zip((pm[i], vm[i], am[i], jm[i]), ref):
            np.testing.assert_allclose(x, y, atol=1e-12)


def test_thrust_and_body_rate_extrema_are_exact():
    rng = np.random.default_rng(7)
    segs = from_phases(np.zeros(3), rng.normal(size=3), rng.normal(size=3),
                       [0.7, 0.3, 1.1], rng.normal(scale=3.0, size=(3, 3)))
    mass = 20.0
    f_lo, f_hi, rate, clear = check_segments(segs, mass, G, [(np.zeros(3), [0.0, 0.6, 0.8])])
    t = np.linspace(0.0, segs.end_time, 200001)
    _, _, a, j = sample_many(segs, t[:-1])
    f = flatness.collective_thrust(a, mass, G)
    w = flatness.body_rate_norm(a, j, G)
    assert f_lo == pytest.approx(f.min(), rel=1e-6)
    assert f_hi == pytest.approx(f.max(), rel=1e-6)
    assert rate == pytest.approx(w.max(), rel=1e-5)
    p_all, _, _, _ = sample_many(segs, t)
    assert clear == pytest.approx(float(np.min(p_all @ [0.0, 0.6, 0.8])), abs=1e-9)
    # |omega| from the analytic formula equals |dz_b/dt| by finite differences.
    _, _, a1, _ = sample_many(segs, [0.5])
    _, _, a2, _ = sample_many(segs, [0.5 + 1e-6])
    z1 = flatness.thrust_vector(a1[0], G)
    z2 = flatness.thrust_vector(a2[0], G)
    fd = np.linalg.norm(z2 / np.linalg.norm(z2) - z1 / np.linalg.norm(z1)) / 1e-6
    assert fd == pytest.approx(flatness.body_rate_norm(a1[0], sample(segs, 0.5)[3], G),
                               rel=1e-4)


@pytest.mark.parametrize('slope_deg,heading', [(0.0, 0.0), (10.0, 0.0), (30.0, 0.0),
                                               (30.0, 1.2), (20.0, -2.5)])
def test_landing_target_touches_down_on_slope_with_matching_attitude(slope_deg, heading):
    cfg = PlannerConfig()
    planner = JltPlanner(cfg)
    angle = math.radians(slope_deg)
    point = np.array([3.0, -1.0, 0.4])
    plan = planner.plan_landing(KinematicState([0.0, 0.0, 5.0]), point, angle, heading,
                                yaw=heading)
    assert plan.feasible, plan.reason
    n = flatness.slope_normal(angle, heading)
    p, v, a = plan.segments.final_state()
    np.testing.assert_allclose(p, point + cfg.touchdown_height * n, atol=1e-6)
    # Velocity along the normal, into the slope, at one of the approach speeds.
    speed = -float(v @ n)
    assert any(abs(speed - s) < 1e-6 for s in cfg.approach_speeds)
    assert np.linalg.norm(v + speed * n) < 1e-6
    # Thrust direction parallel to the slope normal: body z matches the slope.
    c = flatness.thrust_vector(a, G)
    assert np.linalg.norm(np.cross(c / np.linalg.norm(c), n)) < 1e-6
    # It is settled before touchdown: the last segment (>= settle time) has zero jerk, so the
    # body rate is zero there and the velocity runs along the constant-acceleration arc into
    # the touchdown state, v(t) = v_T - a_f (T - t): for 'glide' (a_f . n = 0) the normal
    # approach speed is constant on it, for 'level' (a_f . e_z = 0) the vertical speed.
    assert np.all(plan.segments.jerk[-1] == 0.0)
    assert plan.segments.duration[-1] >= min(cfg.settle_times) - 1e-9
    t_settle = plan.segments.t_start[-1]
    _, v_s, a_s, j_s = sample(plan.segments, t_settle + 1e-3)
    assert flatness.body_rate_norm(a_s, j_s, G) == 0.0
    np.testing.assert_allclose(v_s, v - a * (plan.segments.end_time - t_settle - 1e-3),
                               atol=1e-9)
    if plan.label.startswith('glide'):
        assert -float(v_s @ n) == pytest.approx(speed, abs=1e-9)
    else:
        assert float(v_s[2]) == pytest.approx(float(v[2]), abs=1e-9)
    # Facing up the slope, the body pitch is minus the slope angle (nose up).
    assert plan.touchdown_pitch == pytest.approx(-angle, abs=1e-6)
    # Every reported figure respects the configured bounds.
    assert cfg.min_thrust <= plan.min_thrust <= plan.max_thrust <= cfg.max_thrust
    assert plan.max_body_rate <= cfg.max_body_rate
    # Selection: the shortest feasible duration T_min is the preferred one; the winner is the
    # cheapest feasible candidate no longer than T_min (1 + duration_window).
    checked = [r for r in plan.reports if r.checked and r.feasible]
    t_min = min(r.duration for r in checked)
    limit = t_min * (1.0 + cfg.duration_window) + 1e-6
    assert t_min <= plan.duration <= limit
    assert plan.jerk_cost == pytest.approx(min(r.jerk_cost for r in checked
                                               if r.duration <= limit))
    unchecked = [r for r in plan.reports if not r.checked]
    assert all(r.duration >= t_min - 1e-6 for r in unchecked)
    assert all(r.jerk_cost >= plan.jerk_cost for r in unchecked if r.duration <= limit)
    assert plan.candidates == len(plan.reports)


def test_check_all_candidates_gives_the_same_winner():
    lazy = JltPlanner(PlannerConfig())
    full = JltPlanner(PlannerConfig(check_all_candidates=True))
    start = KinematicState([1.0, 2.0, 4.0], [0.5, 0.0, 0.0])
    a = lazy.plan_landing(start, [4.0, 2.0, 0.0], math.radians(10.0), 0.3, 0.3)
    b = full.plan_landing(start, [4.0, 2.0, 0.0], math.radians(10.0), 0.3, 0.3)
    assert a.feasible and b.feasible
    assert a.jerk_cost == b.jerk_cost and a.reason == b.reason
    assert all(r.checked for r in b.reports)
    feasible = [r for r in b.reports if r.feasible]
    t_min = min(r.duration for r in feasible)
    window = [r.jerk_cost for r in feasible
              if r.duration <= t_min * (1.0 + b_cfg_window()) + 1e-6]
    assert b.jerk_cost == min(window)


def b_cfg_window():
    return PlannerConfig().duration_window


def test_jerk_cost_alone_picks_the_slowest_candidate_the_window_a_fast_one():
    # J = (1/T) integral |j|^2 falls steeply with the duration (jerk-limited durations scale as
    # j_max^(-1/3), J as j_max^2: J ~ T^-6), so ranking by J alone (an unbounded window) picks
    # the slowest feasible candidate; window 0 picks the shortest feasible one, the default
    # window one within 15 % of it. The 30 deg case of SPEC 5.1 (hover 3 m short of the point).
    from landair_control.planner import planner_config_for
    from landair_model.params import load_plant_params
    params = load_plant_params()
    angle = math.radians(30.0)
    start = KinematicState((2.0, 0.0, 3.0))
    point = (5.0, 0.0, 2.0 * math.tan(angle))
    plans = {}
    for window in (0.0, 0.15, 10.0):
        cfg = planner_config_for(params, duration_window=window, check_all_candidates=True)
        plans[window] = JltPlanner(cfg).plan_landing(start, point, angle, 0.0, 0.0,
                                                     floor_height=0.0)
        assert plans[window].feasible, plans[window].reason
    feasible = [r for r in plans[10.0].reports if r.feasible]
    durations = [r.duration for r in feasible]
    assert plans[0.0].duration == pytest.approx(min(durations))
    assert plans[10.0].jerk_cost == pytest.approx(min(r.jerk_cost for r in feasible))
    assert plans[10.0].duration > 2.0 * plans[0.0].duration   # J alone: the slow one
    assert plans[0.15].duration <= 1.15 * plans[0.0].duration + 1e-6
    assert plans[0.15].jerk_cost <= plans[0.0].jerk_cost


def test_plan_to_point_rests_at_target():
    plan = JltPlanner(PlannerConfig()).plan_to_point(KinematicState([0.0, 0.0, 2.0]),
                                                     [5.0, 3.0, 4.0])
    assert plan.feasible, plan.reason
    p, v, a = plan.segments.final_state()
    np.testing.assert_allclose(p, [5.0, 3.0, 4.0], atol=1e-6)
    np.testing.assert_allclose(v, 0.0, atol=1e-6)
    np.testing.assert_allclose(a, 0.0, atol=1e-6)


def test_infeasible_goal_returns_reason_not_exception():
    # A body-rate bound no trajectory with these jerk limits can meet.
    planner = JltPlanner(PlannerConfig(max_body_rate=0.01))
    plan = planner.plan_landing(KinematicState([0.0, 0.0, 5.0]), [3.0, 0.0, 0.0],
                                math.radians(10.0), 0.0)
    assert not plan.feasible and plan.segments is None
    assert 'body rate' in plan.reason
    # Thrust bound: f_max below hover thrust.
    plan = JltPlanner(PlannerConfig(max_thrust=150.0, min_thrust=10.0)).plan_to_point(
        KinematicState([0.0, 0.0, 1.0]), [0.0, 0.0, 3.0])
    assert not plan.feasible and 'f_max' in plan.reason
    # A target acceleration outside the acceleration limits (45 deg slope with a_max 1).
    cfg = PlannerConfig(max_acceleration=(1.0, 1.0, 1.0), min_acceleration=(-1.0, -1.0, -1.0))
    plan = JltPlanner(cfg).plan_landing(KinematicState([0.0, 0.0, 5.0]), [3.0, 0.0, 0.0],
                                        math.radians(40.0), 0.0)
    assert not plan.feasible and 'target acceleration' in plan.reason


def test_bad_arguments_raise_typed_errors_naming_the_field():
    with pytest.raises(PlannerConfigError, match='max_jerk'):
        PlannerConfig(max_jerk=(1.0, -1.0, 1.0))
    with pytest.raises(PlannerConfigError, match='min_thrust'):
        PlannerConfig(min_thrust=500.0, max_thrust=400.0)
    with pytest.raises(PlannerConfigError, match='jerk_scales'):
        PlannerConfig(jerk_scales=())
    with pytest.raises(PlanningInputError, match='start.position'):
        KinematicState([0.0, math.nan, 1.0])
    planner = JltPlanner(PlannerConfig())
    with pytest.raises(PlanningInputError, match='slope_angle'):
        planner.plan_landing(KinematicState([0.0, 0.0, 5.0]), [1.0, 0.0, 0.0], 2.0, 0.0)
    with pytest.raises(PlanningInputError, match='touchdown_point'):
        planner.plan_landing(KinematicState([0.0, 0.0, 5.0]), [1.0, 0.0], 0.1, 0.0)


@pytest.mark.parametrize('modes', [('level', 'glide'), ('glide', 'level')])
def test_candidates_differing_only_in_target_acceleration_get_their_own_trajectory(modes):
    # With a zero settle time the pre-settle state of both touchdown modes has the same position
    # and velocity; only the target acceleration differs. Each candidate's trajectory must end
    # at its own target acceleration (a cache keyed without it handed one mode's trajectory to
    # the other).
    from landair_control.planner import planner_config_for
    from landair_control.segments import sample
    from landair_model.params import load_plant_params
    # (contact points above the CoM: the zero-length settle segment leaves no clearance margin
    # for the wheels, which this test is not about)
    cfg = planner_config_for(load_plant_params(), settle_times=(0.0,), touchdown_modes=modes,
                             check_all_candidates=True, contact_points=((0.0, 0.0, 0.5),))
    planner = JltPlanner(cfg)
    plan = planner.plan_landing(KinematicState((-6.0, 0.0, 3.0), (0.0, 0.0, 0.0)),
                                (2.0, 0.0, 1.0), math.radians(30.0), 0.0, 0.0)
    assert plan.feasible, plan.reason
    _, _, a_end = sample(plan.segments, plan.segments.end_time)[:3]
    assert np.allclose(a_end, plan.target_acceleration, atol=1e-6), (a_end,
                                                                     plan.target_acceleration)
    # The two modes' otherwise equal candidates have different trajectories, so different costs.
    costs = {}
    for r in plan.reports:
        if r.feasible:
            mode, knobs = r.label.split('/', 1)
            costs.setdefault(knobs, {})[mode] = r.jerk_cost
    pairs = [c for c in costs.values() if len(c) == 2]
    assert pairs and all(c['level'] != c['glide'] for c in pairs)
