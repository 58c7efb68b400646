"""Mission goals: validation with reasons, refusal in the wrong state with the state unchanged,
start_time waiting, replacement, cancel, and the setpoints each goal produces."""
import math

import numpy as np
import pytest

from landair_fsm.config import FsmConfig
from landair_fsm.errors import GoalRefused
from landair_fsm.goals import Goal, GoalOutcome, GoalStatus, GoalType, validate_goal
from landair_fsm.machine import ModeMachine
from landair_model.modes import Mode
from landair_fsm.servo_model import HeadlessRig, KinematicRobot, ServoModel

CFG = FsmConfig.make()
LIM = CFG.limits


def make_rig(folded=True, height=None, **overrides):
    robot = KinematicRobot()
    if height is not None:
        robot.position[2] = height
    return HeadlessRig(ModeMachine(FsmConfig.make(**overrides)), ServoModel(folded=folded), robot)


@pytest.mark.parametrize('goal,field,words', [
    (Goal(GoalType.DRIVE_TO, (math.nan, 0.0, 0.0)), 'target.x', 'not finite'),
    (Goal(GoalType.FLY_TO, (0.0, 0.0, 0.0), altitude=math.inf), 'altitude', 'not finite'),
    (Goal(GoalType.DRIVE_TO, (600.0, 0.0, 0.0)), 'target.x', 'outside the workspace'),
    (Goal(GoalType.LAND, (0.0, -501.0, 0.0)), 'target.y', 'outside the workspace'),
    (Goal(GoalType.FLY_TO, (0.0, 0.0, 190.0), altitude=20.0), 'target.z + altitude',
     'outside the workspace [-50, 200]'),
    (Goal(GoalType.TAKEOFF, altitude=0.6), 'altitude', 'out of range [1, 50] m'),
    (Goal(GoalType.FLY_TO, altitude=51.0), 'altitude', 'out of range [1, 50] m'),
    (Goal(GoalType.FLY_TO, altitude=3.0, speed=8.0), 'speed', 'out of range [0, 7.47] m/s'),
    (Goal(GoalType.DRIVE_TO, speed=15.2), 'speed', 'out of range [0, 15.1] m/s'),
    (Goal(GoalType.LAND, slope_angle=math.radians(36.0)), 'slope_angle',
     'out of range [0, 0.610865] rad'),
    (Goal(GoalType.LAND, slope_angle=-0.1), 'slope_angle', 'out of range'),
    (Goal(GoalType.DRIVE_TO, slope_angle=0.1), 'slope_angle', 'only used by LAND'),
    (Goal(GoalType.DRIVE_TO, altitude=2.0), 'altitude', 'not used by DRIVE_TO'),
    (Goal(GoalType.HOVER, hover_time=-1.0), 'hover_time', 'out of range [0, 3600] s'),
    (Goal(GoalType.HOVER, yaw=4.0), 'yaw', 'out of range'),
    (Goal(GoalType.LAND, slope_heading=-3.5), 'slope_heading', 'out of range'),
    (Goal(GoalType.TAKEOFF, altitude=2.0, start_time=-1.0), 'start_time', 'out of range'),
    (Goal(7), 'type', 'not a goal type'),
    (Goal(GoalType.FLY_TO, target=(1.0, 2.0), altitude=2.0), 'target', 'needs 3 coordinates'),
])
def test_invalid_goals_are_refused_with_the_field_and_range(goal, field, words):
    with pytest.raises(GoalRefused) as info:
        validate_goal(goal, LIM)
    assert info.value.field == field
    assert words in str(info.value), str(info.value)


def test_valid_goals_pass_and_are_normalised():
    g = validate_goal(Goal(1, altitude=2, speed=1), LIM)
    assert g.type is GoalType.TAKEOFF and isinstance(g.altitude, float)
    steepest = validate_goal(Goal(GoalType.LAND, slope_angle=LIM.max_slope_angle), LIM)
    assert steepest.slope_angle == LIM.max_slope_angle
    assert validate_goal(Goal(GoalType.HOVER), LIM).altitude == 0.0


def state_of(machine):
    return (machine.mode, machine.goal_id, machine.fault, machine.last_transition,
            machine.active_key)


@pytest.mark.parametrize('folded,goal,words', [
    (True, Goal(GoalType.FLY_TO, (1.0, 0.0, 0.0), altitude=2.0),
     'FLY_TO is not allowed in STATIC: on the ground, send TAKEOFF first'),
    (True, Goal(GoalType.LAND), 'LAND is not allowed in STATIC'),
    (True, Goal(GoalType.HOVER), 'HOVER is not allowed in STATIC'),
])
def test_goals_that_make_no_sense_on_the_ground_are_refused(folded, goal, words):
    rig = make_rig(folded=folded)
    rig.step()
    before = state_of(rig.machine)
    rig.machine.submit_goal('g', goal)
    out = rig.step()
    (ev,) = out.events
    assert ev.outcome == GoalOutcome.REFUSED and words in ev.reason, ev.reason
    assert ev.goal_id == 0 and ev.final_mode == Mode.STATIC
    assert state_of(rig.machine) == before and not out.transitions


def test_goals_refused_in_the_air_and_during_a_transform():
    rig = make_rig(folded=False, height=5.0, initial_mode='HOVERING')
    rig.step()
    for goal, words in ((Goal(GoalType.DRIVE_TO), 'airborne; land first'),
                        (Goal(GoalType.TAKEOFF, altitude=2.0), 'airborne; already flying')):
        before = state_of(rig.machine)
        rig.machine.submit_goal('g', goal)
        (ev,) = rig.step().events
        assert ev.outcome == GoalOutcome.REFUSED and words in ev.reason
        assert state_of(rig.machine) == before

    rig = make_rig(folded=True)
    rig.machine.submit_goal(1, Goal(GoalType.TAKEOFF, altitude=2.0))
    rig.run_until(lambda o: o.transform_step.startswith('unfold'), 5.0, 'unfolding')
    before = state_of(rig.machine)
    rig.machine.submit_goal(2, Goal(GoalType.DRIVE_TO, (1.0, 0.0, 0.0)))
    (ev,) = rig.step().events
    assert ev.outcome == GoalOutcome.REFUSED
    assert 'a transform is in progress (unfold FL+FR)' in ev.reason
    assert state_of(rig.machine) == before and rig.machine.active_key == 1


def test_goal_waits_for_its_start_time():
    rig = make_rig(folded=True)
    rig.step()
    rig.machine.submit_goal(1, Goal(GoalType.DRIVE_TO, (2.0, 0.0, 0.0), start_time=0.5))
    with pytest.raises(GoalRefused, match='still waiting for its start_time'):
        rig.machine.submit_goal(2, Goal(GoalType.DRIVE_TO, (3.0, 0.0, 0.0)))
    out = rig.run_until(lambda o: o.mode != Mode.STATIC, 2.0, 'goal start')
    assert out.now == pytest.approx(0.5)
    assert all(o.goal_status == GoalStatus.PENDING for t, o, _ in rig.history if 0 < t < 0.5)
    assert out.mode == Mode.DRIVE and out.goal_id == 1


def test_new_goal_replaces_the_active_one_and_cancel_stops():
    rig = make_rig(folded=True)
    rig.machine.submit_goal(1, Goal(GoalType.DRIVE_TO, (20.0, 0.0, 0.0)))
    rig.run_until(lambda o: o.mode == Mode.DRIVE, 1.0, 'DRIVE')
    rig.machine.submit_goal(2, Goal(GoalType.DRIVE_TO, (0.0, 20.0, 0.0), speed=2.0))
    out = rig.step()
    (ev,) = out.events
    assert ev.key == 1 and ev.outcome == GoalOutcome.ABORTED and 'replaced by goal 2' in ev.reason
    assert out.goal_id == 2 and out.setpoint.position[:2] == (0.0, 20.0)
    assert out.setpoint.speed == 2.0 and out.mode == Mode.DRIVE
    assert rig.machine.cancel_goal(2) and not rig.machine.cancel_goal(99)
    out = rig.step()
    assert out.mode == Mode.STATIC and out.events[0].outcome == GoalOutcome.ABORTED
    assert 'canceled' in out.events[0].reason and not out.drive_enabled


def test_setpoints_and_default_speeds():
    rig = make_rig(folded=False)
    rig.robot.position[:2] = (1.0, -2.0)
    rig.machine.submit_goal(1, Goal(GoalType.TAKEOFF, altitude=3.0))
    out = rig.step()
    assert out.mode == Mode.TAKEOFF
    np.testing.assert_allclose(out.setpoint.position, (1.0, -2.0, 3.0))   # terrain 0 + 3 m
    assert out.setpoint.speed == CFG.mission.default_climb_speed
    rig.run_until(lambda o: o.mode == Mode.HOVERING, 10.0, 'HOVERING')
    rig.machine.submit_goal(2, Goal(GoalType.FLY_TO, (4.0, 5.0, 1.0), yaw=0.5, altitude=2.0))
    out = rig.step()
    assert out.mode == Mode.FLYING and out.setpoint.position == (4.0, 5.0, 3.0)
    assert out.setpoint.yaw == 0.5 and out.setpoint.speed == CFG.mission.default_flight_speed
    rig.run_until(lambda o: o.mode == Mode.HOVERING, 20.0, 'HOVERING')
    rig.machine.submit_goal(3, Goal(GoalType.LAND, (4.0, 6.0, 0.2), slope_angle=0.3,
                                    slope_heading=1.0, speed=1.5))
    out = rig.step()
    assert out.mode == Mode.TRAJECTORY_PLANNING
    sp = out.setpoint
    assert sp.position == (4.0, 6.0, 0.2) and sp.speed == 1.5
    assert (sp.slope_angle, sp.slope_heading) == (0.3, 1.0)
    assert out.feedback.distance_to_target == pytest.approx(
        np.linalg.norm(rig.robot.position - np.array((4.0, 6.0, 0.2))), abs=0.05)


def test_hover_goal_holds_for_hover_time():
    rig = make_rig(folded=False, height=4.0, initial_mode='HOVERING')
    rig.step()
    rig.machine.submit_goal(1, Goal(GoalType.HOVER, (3.0, 0.0, 0.0), altitude=4.0,
                                    hover_time=1.0))
    out = rig.step()
    assert out.mode == Mode.FLYING
    arrived = rig.run_until(lambda o: o.mode == Mode.HOVERING, 10.0, 'arrival')
    done = rig.run_until(lambda o: bool(o.events), 5.0, 'hover done')
    assert done.events[0].outcome == GoalOutcome.SUCCEEDED
    assert done.now - arrived.now == pytest.approx(1.0, abs=1e-6)
