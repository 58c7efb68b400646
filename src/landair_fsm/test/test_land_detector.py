"""Staged land detector: dwell times and hysteresis against synthetic touchdown profiles.

Expected stage-change times are computed from the profile and the configured dwell times, not
read from the detector: a touchdown whose vertical speed decays linearly reaches MAYBE_LANDED
land_maybe_time after the speed first drops below the threshold, LANDED land_confirm_time later;
a bounce shorter than land_release_time changes nothing; a real liftoff walks the stages back
down after the release dwells. Thrust is not an input at all.
"""
import inspect

import numpy as np
import pytest

from landair_fsm.config import FsmConfig, LandDetectorConfig
from landair_fsm.errors import InputError
from landair_fsm.land_detector import Hysteresis, LandDetector, LandStage

DT = 0.001
CFG = FsmConfig.make().land


def run(profile, t_end, cfg=CFG):
    """profile(t) -> (contact (4,), stroke (4,), vz, height); returns [(t, LandReport)]."""
    det = LandDetector(cfg)
    out = []
    for k in range(int(round(t_end / DT)) + 1):
        t = k * DT
        contact, stroke, vz, h = profile(t)
        out.append((t, det.update(t, contact, stroke, vz, h)))
    return out


def first_time(reports, stage):
    for t, r in reports:
        if r.stage == stage:
            return t
    return None


def touchdown(t_touch=1.0, v0=0.6, decay=0.2):
    """Falls at v0 until t_touch, then |vz| decays linearly to 0 over ``decay`` s on 4 wheels."""
    def profile(t):
        if t < t_touch:
            return [False] * 4, [0.0] * 4, -v0, 0.5 - v0 * (t - t_touch)
        vz = -v0 * max(0.0, 1.0 - (t - t_touch) / decay)
        return [True] * 4, [0.01] * 4, vz, 0.35
    return profile


def test_hysteresis_dwells():
    h = Hysteresis(False, set_time=0.05, clear_time=0.1)
    times = [k * 0.01 for k in range(40)]
    states = [h.update(t, 0.1 <= t < 0.3 or 0.32 <= t) for t in times]
    on = times[states.index(True)]
    assert on == pytest.approx(0.15)           # true from 0.10, held 0.05 s
    # The 0.02 s gap at 0.30 is shorter than clear_time: no flip back.
    assert all(states[times.index(on):])
    h2 = Hysteresis(True, set_time=0.0, clear_time=0.1)
    assert h2.update(0.0, False) is True and h2.update(0.099, False) is True
    assert h2.update(0.1, False) is False


def test_touchdown_stages_follow_the_dwell_times():
    v0, decay, t_touch = 0.6, 0.2, 1.0
    reports = run(touchdown(t_touch, v0, decay), 3.0)
    assert reports[0][1].stage == LandStage.AIRBORNE
    # |vz| <= threshold from t_slow on (linear decay).
    t_slow = t_touch + decay * (1.0 - CFG.land_max_vertical_speed / v0)
    t_contact = first_time(reports, LandStage.GROUND_CONTACT)
    t_maybe = first_time(reports, LandStage.MAYBE_LANDED)
    t_landed = first_time(reports, LandStage.LANDED)
    assert t_contact == pytest.approx(t_touch + CFG.land_contact_time, abs=1.5 * DT)
    assert t_maybe == pytest.approx(t_slow + CFG.land_maybe_time, abs=1.5 * DT)
    assert t_landed == pytest.approx(t_maybe + CFG.land_confirm_time, abs=1.5 * DT)
    stages = [r.stage for _, r in reports]
    assert stages == sorted(stages), 'stages only move towards LANDED during a touchdown'


def test_short_bounce_keeps_landed_and_liftoff_releases():
    def profile(bounce_start, bounce_len):
        def p(t):
            off = bounce_start <= t < bounce_start + bounce_len
            return [not off] * 4, [0.0 if off else 0.01] * 4, 0.0, 0.45 if off else 0.35
        return p
    short = 0.8 * CFG.land_release_time
    reports = run(profile(1.0, short), 2.0)
    assert all(r.landed for _, r in reports)
    # A liftoff for good: maybe-landed clears after one release dwell, landed after a second.
    reports = run(profile(1.0, 10.0), 3.0)
    t_not_landed = next(t for t, r in reports if not r.landed)
    assert t_not_landed == pytest.approx(1.0 + 2 * CFG.land_release_time, abs=1.5 * DT)
    t_air = first_time(reports, LandStage.AIRBORNE)
    assert t_air == pytest.approx(t_not_landed, abs=1.5 * DT)
    assert not reports[-1][1].ground_contact


def test_grazing_contact_or_fast_descent_is_not_landed():
    graze = run(lambda t: ([True] * 4, [0.0] * 4, 0.0, 0.4), 2.0)
    assert {r.stage for _, r in graze[1:]} == {LandStage.GROUND_CONTACT}
    fast = run(lambda t: ([True] * 4, [0.02] * 4, -1.0, 0.35), 2.0)
    assert {r.stage for _, r in fast[1:]} == {LandStage.GROUND_CONTACT}
    one_wheel = run(lambda t: ([True, False, False, False], [0.02, 0, 0, 0], 0.0, 0.35), 2.0)
    assert all(r.stage == LandStage.GROUND_CONTACT and r.wheels_in_contact == 1
               for _, r in one_wheel[1:])


def test_rotating_body_is_not_landed_and_the_stroke_rule_is_on_the_mean():
    # PX4's LNDMC_ROT_MAX rule: four wheels down, weight on them, no vertical speed, but the
    # body still rotating (onto or over its downhill axle) is not landed.
    limit = CFG.land_max_rotation_rate
    spinning = LandDetector(CFG)
    for k in range(2000):
        rate = (0.0, 1.2 * limit, 0.0) if k < 1000 else (0.6 * limit, 0.6 * limit, 3.0)
        report = spinning.update(k * DT, [True] * 4, [0.01] * 4, 0.0, 0.35, rate)
        if k == 999:
            assert report.stage == LandStage.GROUND_CONTACT
    # hypot(0.6, 0.6) limit = 0.85 limit, yaw rate ignored: landed one maybe + confirm later.
    assert report.stage == LandStage.LANDED
    # On a slope the load transfer tops out an uphill strut while its tire carries load: the
    # weight-on-wheels rule is on the mean stroke.
    s = CFG.land_min_stroke
    slope = run(lambda t: ([True] * 4, [0.0, 0.0, 2.0 * s, 2.0 * s], 0.0, 0.35), 2.0)
    assert slope[-1][1].landed
    light = run(lambda t: ([True] * 4, [0.0, 0.0, 1.9 * s, 2.0 * s], 0.0, 0.35), 2.0)
    assert not light[-1][1].landed


def test_first_sample_initialises_without_dwell():
    parked = LandDetector(CFG).update(0.0, [True] * 4, [0.01] * 4, 0.0, 0.35)
    assert parked.stage == LandStage.LANDED
    flying = LandDetector(CFG).update(0.0, [False] * 4, [0.0] * 4, 0.0, 3.0)
    assert flying.stage == LandStage.AIRBORNE and flying.above_takeoff_height


def test_takeoff_threshold_is_configurable():
    cfg = LandDetectorConfig.make(takeoff_height=0.8)
    det = LandDetector(cfg)
    assert not det.update(0.0, [False] * 4, [0.0] * 4, 0.0, 0.8).above_takeoff_height
    assert det.update(0.01, [False] * 4, [0.0] * 4, 0.0, 0.8 + 1e-6).above_takeoff_height
    assert not LandDetector(CFG).update(0.0, [False] * 4, [0.0] * 4, 0.0,
                                        0.5).above_takeoff_height


def test_thrust_is_not_an_input():
    params = inspect.signature(LandDetector.update).parameters
    assert not any('thrust' in name or 'rotor' in name for name in params)


def test_bad_inputs_raise_typed_errors():
    det = LandDetector(CFG)
    det.update(1.0, [True] * 4, [0.01] * 4, 0.0, 0.35)
    with pytest.raises(InputError, match='time must not go backwards'):
        det.update(0.5, [True] * 4, [0.01] * 4, 0.0, 0.35)
    with pytest.raises(InputError, match='suspension_stroke must be finite'):
        det.update(2.0, [True] * 4, [0.01, np.nan, 0.0, 0.0], 0.0, 0.35)
    with pytest.raises(InputError, match=r'wheel_contact must have shape \(4,\)'):
        det.update(2.0, [True] * 3, [0.01] * 4, 0.0, 0.35)
    with pytest.raises(InputError, match='vertical_speed must be finite'):
        det.update(2.0, [True] * 4, [0.01] * 4, np.inf, 0.35)


def test_three_wheels_are_enough_by_default_two_are_not_and_four_can_be_required():
    """On 30 deg a robot that turned during its touchdown may rest with its uphill wheel
    unloaded (strut at full extension): land_min_wheels 3 counts that stance; two wheels (an
    axle, a robot on its side) never do; land_min_wheels 4 is the strict rule."""
    s = CFG.land_min_stroke
    tripod = lambda t: ([True, False, True, True], [0.02, 0.0, 0.03, 0.02], 0.0, 0.35)  # noqa
    assert run(tripod, 2.0)[-1][1].landed
    axle = lambda t: ([False, False, True, True], [0.0, 0.0, 4 * s, 4 * s], 0.0, 0.35)  # noqa
    assert not any(r.landed for _, r in run(axle, 2.0)[1:])
    strict = LandDetectorConfig(**dict(vars(CFG), land_min_wheels=4))
    assert not any(r.landed for _, r in run(tripod, 2.0, strict)[1:])
    with pytest.raises(Exception, match='land_min_wheels'):
        LandDetectorConfig(**dict(vars(CFG), land_min_wheels=2))
