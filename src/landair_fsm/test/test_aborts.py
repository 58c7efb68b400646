"""Abort paths through the whole machine: what Mode.fault says, which safe state it reaches,
what happens to the goal, and that the commands stay safe from the abort tick on.

On the ground a failed transform stops, holds and re-locks (STATIC, every pin commanded in); in
the air nothing is ever unlocked and the machine hovers (or keeps landing).
"""
import pytest

from landair_fsm.config import FsmConfig
from landair_fsm.goals import Goal, GoalOutcome, GoalType
from landair_fsm.machine import ModeMachine
from landair_model.modes import AIRBORNE_MODES, ArmConfiguration, Mode
from landair_fsm.servo_model import HeadlessRig, KinematicRobot, ServoModel


def make_rig(folded=False, height=None, **overrides):
    robot = KinematicRobot()
    if height is not None:
        robot.position[2] = height
    return HeadlessRig(ModeMachine(FsmConfig.make(**overrides)), ServoModel(folded=folded), robot)


def until_event(rig, max_time=30.0):
    return rig.run_until(lambda o: bool(o.events), max_time, 'goal end')


def assert_safe_after(rig, t_abort):
    for t, out, _ in rig.history:
        if t >= t_abort:
            assert all(out.lock_engage), f'pin commanded out at t={t} after the abort'
            assert not out.drive_enabled and out.mode not in AIRBORNE_MODES


def test_stalled_servo_fails_the_fold_names_the_arm_and_relocks():
    rig = make_rig(folded=False)
    rig.servo.stalled[2] = True
    rig.machine.submit_goal(1, Goal(GoalType.DRIVE_TO, (3.0, 0.0, 0.0)))
    out = until_event(rig)
    (ev,) = out.events
    assert ev.outcome == GoalOutcome.FAILED and ev.reason.startswith('fold RL+RR: arm RL')
    assert out.fault == ev.reason and out.mode == Mode.STATIC
    assert out.last_transition == 'TRANSFORM -> STATIC'
    assert_safe_after(rig, out.now)
    later = rig.run_until(lambda o: True, 1.0, 'hold')
    assert later.arm_configuration == ArmConfiguration.MOVING and later.fault == ev.reason
    assert not any(o.drive_enabled for _, o, _ in rig.history)

    # Fixed servo, new goal: the fault clears, the fold resumes and the drive succeeds.
    rig.servo.stalled[2] = False
    rig.machine.submit_goal(2, Goal(GoalType.DRIVE_TO, (3.0, 0.0, 0.0)))
    out = rig.step()
    assert out.fault == '' and out.mode == Mode.TRANSFORM
    assert until_event(rig, 60.0).events[0].outcome == GoalOutcome.SUCCEEDED


def test_pin_that_does_not_engage_blocks_takeoff():
    rig = make_rig(folded=True)
    rig.machine.submit_goal(1, Goal(GoalType.TAKEOFF, altitude=3.0))
    rig.run_until(lambda o: o.transform_step == 'unfold FL+FR', 5.0, 'unfolding')
    rig.servo.pin_stuck[1] = True
    out = until_event(rig)
    assert out.events[0].outcome == GoalOutcome.FAILED
    assert out.fault.startswith('lock FL+FR: pin FR not engaged after')
    assert out.mode == Mode.STATIC
    assert_safe_after(rig, out.now)
    assert not any(o.rotors_enabled or o.mode == Mode.TAKEOFF for _, o, _ in rig.history)


def test_feedback_that_stops_fails_the_transform():
    rig = make_rig(folded=False)
    rig.machine.submit_goal(1, Goal(GoalType.DRIVE_TO, (3.0, 0.0, 0.0)))
    rig.run_until(lambda o: o.transform_step == 'fold RL+RR', 5.0, 'folding')
    rig.freeze_feedback = True
    t_freeze = rig.now
    out = until_event(rig, 2.0)
    timeout = rig.machine.config.sequencer.servo_feedback_timeout
    assert 'servo feedback lost' in out.fault and out.fault.startswith('fold RL+RR')
    assert out.now - t_freeze == pytest.approx(timeout, abs=0.011)
    assert out.mode == Mode.STATIC and out.arm_configuration == ArmConfiguration.UNKNOWN
    assert_safe_after(rig, out.now)


def test_pin_lost_while_driving_stops_at_once():
    rig = make_rig(folded=True)
    rig.machine.submit_goal(1, Goal(GoalType.DRIVE_TO, (30.0, 0.0, 0.0)))
    rig.run_until(lambda o: o.drive_enabled and rig.robot.velocity[0] > 0.5, 5.0, 'driving')
    rig.servo.pin[3] = 0.5
    out = until_event(rig, 1.0)
    assert out.mode == Mode.STATIC and not out.drive_enabled
    assert out.events[0].outcome == GoalOutcome.FAILED
    assert 'pin RR not engaged' in out.fault and out.fault.startswith('DRIVE')
    assert rig.history[-2][1].drive_enabled   # the tick before still had fresh, locked feedback


def test_pin_lost_in_flight_never_unlocks_and_idles_the_rotors():
    rig = make_rig(folded=False, height=5.0, initial_mode='HOVERING')
    rig.run_until(lambda o: True, 0.2, 'hover')
    rig.servo.pin[0] = 0.6
    out = rig.step()
    assert out.mode == Mode.HOVERING and not out.rotors_enabled
    assert all(out.lock_engage)
    assert out.fault.startswith('HOVERING: arms not unfolded and locked (MOVING, pin FL')


def test_rotors_stay_idle_after_an_in_flight_arm_fault_until_a_new_goal():
    """Issue 14: a pin that drops out in flight idles the rotors; when it reads engaged again
    the FSM does not enable them on its own (no goal asked for it, and the robot may be lying
    on the ground by then), publishes rotors_held_idle and says so in the fault; a new goal
    clears all three."""
    rig = make_rig(folded=False, height=5.0, initial_mode='HOVERING')
    rig.run_until(lambda o: True, 0.2, 'hover')
    t_fault = rig.now
    rig.servo.pin[0] = 0.6
    rig.step()
    rig.servo.pin[0] = 1.0
    later = rig.run_until(lambda o: True, 1.0, 'relocked')
    assert later.arm_configuration == ArmConfiguration.UNFOLDED
    assert later.mode == Mode.HOVERING and not later.rotors_enabled and later.rotors_held_idle
    assert later.fault.endswith('rotors held at idle until a new goal')
    assert not any(o.rotors_enabled for t, o, _ in rig.history if t > t_fault)
    rig.machine.submit_goal(7, Goal(GoalType.HOVER, hover_time=1.0))
    out = rig.step()
    assert out.fault == '' and out.rotors_enabled and not out.rotors_held_idle


def test_takeoff_that_never_climbs_times_out_into_landing():
    rig = make_rig(folded=False, takeoff_timeout=2.0)
    rig.robot.step = lambda out, dt: None   # rotors spin but the robot stays on the ground
    rig.machine.submit_goal(1, Goal(GoalType.TAKEOFF, altitude=3.0))
    entered = rig.run_until(lambda o: o.mode == Mode.TAKEOFF, 1.0, 'TAKEOFF')
    out = until_event(rig, 5.0)
    assert out.mode == Mode.LANDING and out.events[0].outcome == GoalOutcome.FAILED
    assert out.fault == 'TAKEOFF: not above 0.5 m after 2 s'
    assert out.now - entered.now == pytest.approx(2.01, abs=1e-6)
    assert rig.run_until(lambda o: o.mode == Mode.STATIC, 1.0, 'back to STATIC')


@pytest.mark.parametrize('mode,expected', [
    (Mode.TRANSFORM, Mode.STATIC), (Mode.DRIVE, Mode.STATIC), (Mode.TAKEOFF, Mode.LANDING),
    (Mode.FLYING, Mode.HOVERING), (Mode.TRAJECTORY_PLANNING, Mode.HOVERING),
    (Mode.LANDING, Mode.LANDING),
])
def test_external_fault_goes_to_the_safe_state_of_each_mode(mode, expected):
    airborne = mode in (Mode.FLYING, Mode.TRAJECTORY_PLANNING, Mode.LANDING)
    rig = make_rig(folded=mode in (Mode.DRIVE, Mode.TRANSFORM), height=6.0 if airborne else None,
                   initial_mode='HOVERING' if airborne else 'STATIC')
    rig.step()
    goal = {Mode.TRANSFORM: Goal(GoalType.TAKEOFF, altitude=2.0),
            Mode.DRIVE: Goal(GoalType.DRIVE_TO, (20.0, 0.0, 0.0)),
            Mode.TAKEOFF: Goal(GoalType.TAKEOFF, altitude=2.0),
            Mode.FLYING: Goal(GoalType.FLY_TO, (20.0, 0.0, 0.0), altitude=6.0),
            Mode.TRAJECTORY_PLANNING: Goal(GoalType.LAND, (0.0, 0.0, 0.0)),
            Mode.LANDING: Goal(GoalType.LAND, (0.0, 0.0, 0.0))}[mode]
    if mode == Mode.TAKEOFF:
        rig.robot.step = lambda out, dt: None
    rig.machine.submit_goal(1, goal)
    rig.run_until(lambda o: o.mode == mode and (mode != Mode.TRANSFORM
                                                or o.transform_step.startswith('unfold')),
                  30.0, mode.name)
    out, events = rig.machine.external_fault('plant state stream lost (test)')
    assert out.mode == expected and out.fault == 'plant state stream lost (test)'
    assert all(out.lock_engage)
    (ev,) = events
    assert ev.key == 1 and ev.outcome == GoalOutcome.ABORTED and 'stream lost' in ev.reason
    # The machine carries on safely from there.
    nxt = rig.step()
    assert nxt.fault == out.fault and all(nxt.lock_engage)


def test_external_fault_before_the_first_tick_aborts_a_waiting_goal():
    machine = ModeMachine(FsmConfig.make())
    machine.submit_goal('a', Goal(GoalType.TAKEOFF, altitude=2.0))
    out, events = machine.external_fault('no plant state')
    assert out is None and events[0].outcome == GoalOutcome.ABORTED
    assert machine.pending_key is None and machine.fault == 'no plant state'
