"""The planner's plan/replan decision shared by the planner node and the pure loop
(landair_control.replan): first plan per goal, receding-horizon replans on a tracking-error
bound at step counts, the same candidate family with the time left as preferred duration."""
from dataclasses import dataclass
import math

import numpy as np
import pytest

from landair_control.planner import planner_config_for
from landair_control.controller import Setpoint
from landair_control.planner import JltPlanner
from landair_control.replan import (LandingReplanner, ReplanConfig, ReplanConfigError)
from landair_control.segments import sample
from landair_model.modes import Mode
from landair_model.params import load_plant_params

ANGLE = math.radians(10.0)
POINT = (5.0, 0.0, 2.0 * math.tan(ANGLE))
SETPOINT = Setpoint(position=POINT, slope_angle=ANGLE, goal_id=4)


@dataclass
class State:
    t: float
    position: tuple
    velocity_world: tuple
    terrain_height: float = 0.0


@pytest.fixture(scope='module')
def planner():
    return JltPlanner(planner_config_for(load_plant_params()))


def test_first_plan_once_per_goal_and_nothing_outside_the_planning_modes(planner):
    rp = LandingReplanner(planner, ReplanConfig(period_steps=0))
    hover = State(10.0, (2.0, 0.0, 3.0), (0.0, 0.0, 0.0))
    d = rp.step(0, Mode.HOVERING, SETPOINT, hover)
    assert d.plan is None and d.in_force == 0
    d = rp.step(1, Mode.TRAJECTORY_PLANNING, SETPOINT, hover)
    assert d.plan is not None and d.plan.feasible and d.revision == 1 and d.in_force == 1
    for k in range(2, 200):   # period 0: never again for this goal, whatever the state
        moved = State(10.0 + 0.004 * k, (0.0, 0.0, 2.0), (1.0, 0.0, 0.0))
        assert rp.step(k, Mode.LANDING, SETPOINT, moved).plan is None
    assert rp.step(300, Mode.STATIC, SETPOINT, hover).in_force == 0
    assert rp.planned_goal is None


def test_replans_only_off_the_reference_at_the_period_from_the_measured_state(planner):
    cfg = ReplanConfig(period_steps=25, min_remaining=0.8, position_error=0.3,
                       velocity_error=0.6)
    rp = LandingReplanner(planner, cfg)
    t0 = 10.0
    first = rp.step(0, Mode.TRAJECTORY_PLANNING, SETPOINT,
                    State(t0, (2.0, 0.0, 3.0), (0.0, 0.0, 0.0))).plan
    segs = first.segments

    def on_reference(k):
        p, v, _, _ = sample(segs, 0.004 * k)
        return State(t0 + 0.004 * k, tuple(p), tuple(v))
    # On the reference: checked every period, never replanned.
    assert all(rp.step(k, Mode.TRAJECTORY_PLANNING, SETPOINT, on_reference(k)).plan is None
               for k in range(1, 190))
    assert rp.revision == 1
    # Pushed 0.4 m off between two checks: nothing until the next check is due (a step count:
    # the checks ran at 25, 50, ..., 175), then a replan.
    k = 190
    p, v, _, _ = sample(segs, 0.004 * k)
    pushed = State(t0 + 0.004 * k, tuple(p + (0.0, 0.4, 0.0)), tuple(v))
    assert rp.step(k, Mode.TRAJECTORY_PLANNING, SETPOINT, pushed).plan is None
    due = 200
    pushed = State(t0 + 0.004 * due, pushed.position, pushed.velocity_world)
    d = rp.step(due, Mode.TRAJECTORY_PLANNING, SETPOINT, pushed)
    assert d.plan is not None and d.plan.feasible and d.replan
    assert rp.revision == 2 and rp.in_force == 2
    # It starts at the measured state with the planned acceleration, same family, and keeps
    # the touchdown time of the plan it replaced (the time left as the preferred duration).
    new = rp._segments
    np.testing.assert_allclose(new.position[0], pushed.position, atol=1e-12)
    np.testing.assert_allclose(new.velocity[0], pushed.velocity_world, atol=1e-12)
    np.testing.assert_allclose(new.acceleration[0], sample(segs, 0.004 * due)[2], atol=1e-12)
    assert rp._family == first.family
    left = segs.end_time - 0.004 * due
    window = planner.config.duration_window
    assert left - 1e-6 <= new.end_time <= left * (1.0 + window) + 1e-6


def test_no_replan_in_the_last_min_remaining_seconds(planner):
    rp = LandingReplanner(planner, ReplanConfig(period_steps=1, min_remaining=0.8))
    first = rp.step(0, Mode.TRAJECTORY_PLANNING, SETPOINT,
                    State(10.0, (2.0, 0.0, 3.0), (0.0, 0.0, 0.0))).plan
    t = first.segments.end_time - 0.79
    d = rp.step(1, Mode.LANDING, SETPOINT, State(10.0 + t, (9.0, 9.0, 9.0), (3.0, 0.0, 0.0)))
    assert d.plan is None and d.in_force == 1


def test_bad_config_names_the_field(planner):
    with pytest.raises(ReplanConfigError, match='period_steps'):
        ReplanConfig(period_steps=-1)
    with pytest.raises(ReplanConfigError, match='min_remaining'):
        ReplanConfig(min_remaining=math.nan)
    with pytest.raises(ReplanConfigError, match='planner'):
        LandingReplanner(object())
