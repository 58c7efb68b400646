"""Closed loop with the real plant core (no ROS: a plain Python loop, 250 Hz control, 1 kHz
physics): hover hold, fly-to-point, and landings of both controllers on 0, 10 and 30 deg slopes.

The plant is landair_sim.plant.Plant; the planner and controller are the cores of this package;
closed_loop.run_landing stands in for the FSM's landing transitions (HOVERING ->
TRAJECTORY_PLANNING -> LANDING -> STATIC). Touchdown is the first instant all four wheels touch.
"""
import math

import numpy as np
import pytest

from landair_control import flatness
from landair_bringup.closed_loop import LandingScenario, make_plant, run_hover, run_landing
from landair_control.controller import ControllerConfig, contact_height, static_ride_height
from landair_model.params import load_plant_params
from landair_model.commands import ActuatorInput, Disturbance, ServoInput


@pytest.mark.parametrize('kind', ['fusion', 'pid'])
def test_hover_holds_within_2_cm(kind):
    target = (0.0, 0.0, 3.0)
    t, p = run_hover(kind, target, 4.0)
    err = np.linalg.norm(p - target, axis=1)
    assert err.max() < 0.02, f'largest hover error {err.max():.4f} m'


@pytest.mark.parametrize('kind', ['fusion', 'pid'])
def test_fly_to_point_arrives(kind):
    start, target = (0.0, 0.0, 3.0), (4.0, 2.0, 4.0)
    t, p = run_hover(kind, target, 9.0, start=start)
    err = np.linalg.norm(p - target, axis=1)
    assert err[-1] < 0.03, f'final error {err[-1]:.3f} m'
    speed = np.linalg.norm(np.diff(p[-25:], axis=0), axis=1).max() / (t[1] - t[0])
    assert speed < 0.05
    # It got there without a large overshoot (progress along the step stays below 110 %).
    step = np.subtract(target, start)
    progress = (p - start) @ step / (step @ step)
    assert progress.max() < 1.1


@pytest.mark.parametrize('kind,slope_deg', [
    ('fusion', 0.0), ('fusion', 10.0), ('fusion', 30.0), ('pid', 0.0), ('pid', 10.0),
    ('pid', 30.0)])
def test_landing_on_slope_ends_at_rest_on_four_wheels(kind, slope_deg):
    params = load_plant_params()
    scenario = LandingScenario(kind=kind, slope_deg=slope_deg)
    result = run_landing(scenario, params=params, record=True)
    assert math.isfinite(result.touchdown_time), 'all four wheels never touched'
    assert result.all_wheels_down and result.at_rest
    trace = result.trace
    # Upright on the slope, near the touchdown point (not tumbled down to the flat ground).
    q_end = trace['position'][-1]
    terrain_n = flatness.slope_normal(math.radians(slope_deg), 0.0)
    body_z = flatness.quat_to_matrix(trace['quaternion'][-1])[:, 2]
    # The suspension's static load transfer on a slope adds a few degrees of pitch.
    assert math.degrees(math.acos(min(1.0, float(body_z @ terrain_n)))) < 8.0
    tx, ty = scenario.touchdown
    # (the flat ground is 2 m down the slope: a tumble ends there; the level PID slides
    # 0.40 m on 30 deg after its uphill axle touches with the 4300 N/m struts)
    assert math.hypot(q_end[0] - tx, q_end[1] - ty) < 0.5
    # The suspension stayed (nearly) within its stroke: no slam into the end stops.
    assert result.peak_stroke < params.suspension.stroke_max + 0.005
    if kind == 'fusion':
        assert result.plan is not None and result.plan.feasible, result.plan.reason
        # Facing up the slope the body pitch at touchdown is minus the slope angle.
        assert abs(math.degrees(result.pitch_at_touchdown) + slope_deg) < 2.0
        assert math.degrees(result.tilt_error_at_touchdown) < 2.0
        # The time-first selection flies a 3 s plan instead of the 6-8 s the jerk cost alone
        # chose; its tracking lag leaves the 30 deg touchdown ~0.12 m off (0.04 m before).
        assert result.offset < (0.15 if slope_deg >= 30.0 else 0.1)


def _upright_on_slope(result, slope_deg):
    terrain_n = flatness.slope_normal(math.radians(slope_deg), 0.0)
    body_z = flatness.quat_to_matrix(result.trace['quaternion'][-1])[:, 2]
    return math.degrees(math.acos(min(1.0, float(body_z @ terrain_n)))) < 8.0


def test_pid_on_30_deg_settled_touchdown_rule_limits_the_overshoot_past_the_slope():
    # The level baseline's downhill axle hits the 30 deg slope while the body still rotates.
    # Idling the rotors at that first four-wheel contact let the body rotate on over the
    # downhill axle (12.8 deg past the slope with the former 1500 N/m struts, 8.2 deg with the
    # settled rule; the rigid tipping angle is 15.4 deg past it). With the re-derived
    # 4300 N/m, 0.65-damped struts the downhill axle is already braked below
    # pid_touchdown_rate when all four wheels touch: both variants stop 7.7 deg past the
    # slope. The rule must never make it worse, and both stay well inside the tipping margin.
    scenario = LandingScenario(kind='pid', slope_deg=30.0)
    cut = run_landing(scenario, record=True, controller_config=ControllerConfig(
        kind='pid', pid_touchdown_rate=1e6))
    settled = run_landing(scenario, record=True)
    assert settled.all_wheels_down and settled.at_rest and _upright_on_slope(settled, 30.0)

    def overshoot(result):
        return -math.degrees(float(np.min(result.trace['pitch']))) - 30.0
    assert overshoot(settled) <= overshoot(cut) + 1e-9, (overshoot(settled), overshoot(cut))
    assert overshoot(settled) < 15.4 - 5.0


def test_ride_and_contact_heights_match_the_plant():
    params = load_plant_params()
    plant, _ = make_plant(params, LandingScenario())
    rest = plant.reset(position=(0.0, 0.0, None), on_ground=True)
    assert static_ride_height(params) == pytest.approx(rest.height_above_ground, abs=1e-9)
    # Struts extended: the wheels touch when the CoM is lower than the contact height, not above.
    h = contact_height(params)
    for dz, touching in ((+0.002, False), (-0.002, True)):
        plant.reset(position=(0.0, 0.0, h + dz), on_ground=False)
        out = plant.step(ActuatorInput(), ServoInput(), Disturbance())
        assert bool(np.any(out.wheel_contact)) == touching
