"""The declared transition table: every declared transition is taken by some scenario through
the real guards, every undeclared one is rejected, and the machine consults the table.

Scenarios run the machine closed around the kinematic servo model and point robot
(landair_fsm.servo_model), tick by tick at 100 Hz of simulated time.
"""
import itertools

import pytest

from landair_fsm.config import FsmConfig
from landair_fsm.errors import TransitionError
from landair_fsm.goals import Goal, GoalOutcome, GoalType
from landair_fsm.machine import TABLE, TRANSITIONS, ModeMachine, TransitionTable
from landair_model.modes import Mode
from landair_fsm.servo_model import HeadlessRig, KinematicRobot, ServoModel


def make_rig(folded=False, height=None, table=TABLE, **overrides):
    machine = ModeMachine(FsmConfig.make(**overrides), table=table)
    robot = KinematicRobot()
    if height is not None:
        robot.position[2] = height
    return HeadlessRig(machine, ServoModel(folded=folded), robot)


def goal_done(rig, key, goal, max_time=60.0):
    """Submit ``goal`` and run until it ends; return its GoalEvent."""
    rig.machine.submit_goal(key, goal)
    out = rig.run_until(lambda o: any(e.key == key for e in o.events), max_time,
                        f'end of goal {key}')
    return next(e for e in out.events if e.key == key)


def run_to_mode(rig, mode, max_time=60.0):
    return rig.run_until(lambda o: o.mode == mode, max_time, f'mode {mode.name}')


def taken(rig):
    return [tr for _, out, _ in rig.history for tr in out.transitions]


def scenario_mission():
    rig = make_rig(folded=False)
    assert goal_done(rig, 1, Goal(GoalType.DRIVE_TO, (4.0, 0.0, 0.0))).outcome == 0
    assert goal_done(rig, 2, Goal(GoalType.TAKEOFF, altitude=3.0)).outcome == 0
    assert goal_done(rig, 3, Goal(GoalType.FLY_TO, (6.0, 1.0, 0.0), altitude=3.0)).outcome == 0
    assert goal_done(rig, 4, Goal(GoalType.LAND, (6.5, 1.0, 0.0))).outcome == 0
    return rig


def scenario_folded_drive_then_takeoff_while_driving():
    rig = make_rig(folded=True)
    rig.machine.submit_goal(1, Goal(GoalType.DRIVE_TO, (20.0, 0.0, 0.0)))
    run_to_mode(rig, Mode.DRIVE)
    rig.run_until(lambda o: rig.robot.velocity[0] > 0.5, 5.0, 'rolling')
    ev = goal_done(rig, 2, Goal(GoalType.TAKEOFF, altitude=2.0))
    assert ev.outcome == GoalOutcome.SUCCEEDED
    return rig


def scenario_unfolded_drive_then_direct_takeoff():
    rig = make_rig(folded=False, drive_fold_arms=False)
    rig.machine.submit_goal(1, Goal(GoalType.DRIVE_TO, (20.0, 0.0, 0.0)))
    run_to_mode(rig, Mode.DRIVE)
    rig.run_until(lambda o: True, 0.5, 'a few ticks')
    assert goal_done(rig, 2, Goal(GoalType.TAKEOFF, altitude=2.0)).outcome == 0
    return rig


def scenario_takeoff_unfolded_then_cancel():
    rig = make_rig(folded=False)
    rig.machine.submit_goal(1, Goal(GoalType.TAKEOFF, altitude=3.0))
    run_to_mode(rig, Mode.TAKEOFF)
    assert rig.machine.cancel_goal(1)
    run_to_mode(rig, Mode.LANDING, 1.0)
    run_to_mode(rig, Mode.STATIC, 10.0)
    return rig


def scenario_start_hovering_abort_landing():
    rig = make_rig(folded=False, height=6.0, initial_mode='HOVERING')
    run_to_mode(rig, Mode.HOVERING, 0.1)
    rig.machine.submit_goal(1, Goal(GoalType.LAND, (0.0, 0.0, 0.0)))
    run_to_mode(rig, Mode.TRAJECTORY_PLANNING)
    rig.run_until(lambda o: True, 0.5, 'a little descent')
    ev = goal_done(rig, 2, Goal(GoalType.HOVER, hover_time=0.5))
    assert ev.outcome == GoalOutcome.SUCCEEDED and ev.final_mode == Mode.HOVERING
    return rig


def scenario_transform_fails():
    rig = make_rig(folded=False)
    rig.servo.stalled[2] = True
    ev = goal_done(rig, 1, Goal(GoalType.DRIVE_TO, (3.0, 0.0, 0.0)))
    assert ev.outcome == GoalOutcome.FAILED
    return rig


SCENARIOS = [scenario_mission, scenario_folded_drive_then_takeoff_while_driving,
             scenario_unfolded_drive_then_direct_takeoff, scenario_takeoff_unfolded_then_cancel,
             scenario_start_hovering_abort_landing, scenario_transform_fails]


@pytest.fixture(scope='module')
def rigs():
    return {s.__name__: s() for s in SCENARIOS}


def test_every_declared_transition_is_taken_through_its_guard(rigs):
    seen = {(tr.source, tr.target) for rig in rigs.values() for tr in taken(rig)}
    assert seen == set(TRANSITIONS), (
        f'never taken: {sorted((a.name, b.name) for a, b in set(TRANSITIONS) - seen)}')


def test_one_transition_per_tick_and_each_mode_is_published(rigs):
    for name, rig in rigs.items():
        modes = [out.mode for _, out, _ in rig.history]
        for (_, out, _), prev in zip(rig.history[1:], modes):
            assert len(out.transitions) <= 1, name
            if out.transitions:
                tr = out.transitions[0]
                assert tr.source == prev and tr.target == out.mode
                assert tr.reason and out.last_transition == tr.text
                assert out.previous_mode == prev and out.last_transition_reason == tr.reason
            else:
                assert out.mode == prev


def test_table_rejects_every_undeclared_pair():
    for a, b in itertools.product(Mode, Mode):
        if (a, b) in TRANSITIONS:
            TABLE.check(a, b)
        else:
            with pytest.raises(TransitionError) as info:
                TABLE.check(a, b)
            assert f'{a.name} -> {b.name}' in str(info.value)
            assert info.value.source == a and info.value.target == b
    assert all(not TABLE.allowed(m, m) for m in Mode)


def test_safety_shape_of_the_table():
    """No airborne mode is reachable from the ground except through TAKEOFF (or the initial
    hover of a run that starts in the air); TRANSFORM never leads into the air but via
    TAKEOFF; LANDING only ends on the ground."""
    ground = {Mode.STATIC, Mode.TRANSFORM, Mode.DRIVE}
    for a, b in TRANSITIONS:
        if a in ground and b not in ground:
            assert b == Mode.TAKEOFF or (a, b) == (Mode.STATIC, Mode.HOVERING)
    assert TABLE.targets(Mode.LANDING) == {Mode.STATIC}


def test_machine_consults_the_table():
    """The same goal raises TransitionError when the table lacks the transition it needs."""
    reduced = TransitionTable({k: v for k, v in TRANSITIONS.items()
                               if k != (Mode.STATIC, Mode.DRIVE)})
    rig = make_rig(folded=True, table=reduced)
    rig.step()
    rig.machine.submit_goal(1, Goal(GoalType.DRIVE_TO, (3.0, 0.0, 0.0)))
    with pytest.raises(TransitionError, match='STATIC -> DRIVE'):
        rig.step()
