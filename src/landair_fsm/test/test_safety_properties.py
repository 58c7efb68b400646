"""Property-based tests: random goals, cancels, servo faults, lifts, stream faults and corrupted
feedback never break the safety rules of SPEC section 3.

Every tick is checked against the rules computed independently from the raw inputs of that tick
(not from the machine's own arm classification or land detector):
- a pin is commanded out only in TRANSFORM, with all four wheels touching and rotors off; in an
  airborne mode every pin is commanded in;
- rotors_enabled only in an airborne mode with fresh, consistent feedback showing every pin
  engaged and every arm within tolerance of 0 (unfolded and locked);
- drive_enabled only in DRIVE with fresh, consistent feedback showing every pin engaged;
- a transition from the ground into the air only with the arms unfolded and locked and no
  transform step running; DRIVE only entered with every pin engaged;
- at most one transition per tick, fold targets finite and within the servo's range.

Example counts are bounded (the whole file runs in seconds).
"""
import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from landair_fsm.config import TIME_EPS, FsmConfig
from landair_fsm.errors import GoalRefused
from landair_fsm.goals import Goal, GoalType
from landair_fsm.machine import ModeMachine, TickInput
from landair_model.modes import AIRBORNE_MODES, Mode
from landair_fsm.sequencer import ServoSample
from landair_fsm.servo_model import KinematicRobot, ServoModel

DT = 0.02   # coarser than the node's rate, so each example covers more simulated time
CFG = FsmConfig.make()
SEQ = CFG.sequencer
FOLDED = np.array(SEQ.folded_angles)
GROUND = {Mode.STATIC, Mode.TRANSFORM, Mode.DRIVE}
SETTINGS = settings(max_examples=40, deadline=None, derandomize=True,
                    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])


def check_tick(now, inp, out):
    """The safety rules, from this tick's raw inputs only."""
    s = inp.servo
    fresh = (s is not None and now - s.stamp <= SEQ.servo_feedback_timeout + TIME_EPS
             and not np.any(s.pin_engaged & s.pin_retracted))
    engaged = fresh and bool(np.all(s.pin_engaged))
    unfolded = engaged and bool(np.all(np.abs(s.fold_angle) <= SEQ.fold_angle_tolerance))
    locks = np.array(out.lock_engage)
    if not locks.all():
        assert out.mode == Mode.TRANSFORM, f'pin out in {out.mode.name}'
        assert bool(np.all(inp.wheel_contact)), 'pin out without all four wheels on the ground'
        assert not out.rotors_enabled
    if out.mode in AIRBORNE_MODES:
        assert locks.all()
    if out.rotors_enabled:
        assert out.mode in AIRBORNE_MODES and unfolded, 'rotors enabled without locked arms'
    if out.drive_enabled:
        assert out.mode == Mode.DRIVE and engaged, 'driving with an arm not locked'
    assert len(out.transitions) <= 1
    for tr in out.transitions:
        if tr.source in GROUND and tr.target in AIRBORNE_MODES:
            assert unfolded and out.transform_step == '', f'{tr.text} without locked arms'
        if tr.target == Mode.DRIVE:
            assert engaged, f'{tr.text} with a pin not engaged'
    targets = np.array(out.fold_target)
    assert np.all(np.isfinite(targets))
    assert np.all(targets >= 0.0) and np.all(targets <= FOLDED.max() + 1e-12)


finite = dict(allow_nan=False, allow_infinity=False)
goals = st.builds(
    Goal,
    type=st.sampled_from(list(GoalType)),
    target=st.tuples(st.floats(-8, 8, **finite), st.floats(-8, 8, **finite), st.just(0.0)),
    yaw=st.floats(-3.0, 3.0, **finite),
    speed=st.sampled_from([0.0, 0.5, 2.0, 9.0]),
    altitude=st.sampled_from([0.0, 0.3, 1.5, 3.0, 60.0]),
    slope_angle=st.sampled_from([0.0, 0.2, 0.7]),
    hover_time=st.sampled_from([0.0, 0.3, 1.0]),
    start_time=st.sampled_from([0.0, 0.0, 0.5, 2.0]),
)
actions = st.lists(st.one_of(
    st.tuples(st.just('goal'), goals),
    st.tuples(st.just('cancel')),
    st.tuples(st.just('stall'), st.integers(0, 3), st.booleans()),
    st.tuples(st.just('stick'), st.integers(0, 3), st.booleans()),
    st.tuples(st.just('jolt'), st.integers(0, 3), st.floats(0.0, 1.0, **finite)),
    st.tuples(st.just('freeze'), st.booleans()),
    st.tuples(st.just('lift'), st.floats(0.0, 3.0, **finite)),
    st.tuples(st.just('fault')),
    st.tuples(st.just('sensible'), st.integers(0, 2)),
    st.tuples(st.just('run'), st.integers(1, 250)),
), min_size=1, max_size=16)


def sensible_goal(mode, choice):
    """A goal that the current mode accepts (so random plans get deep into missions)."""
    options = {
        Mode.STATIC: [Goal(GoalType.TAKEOFF, altitude=2.0),
                      Goal(GoalType.DRIVE_TO, (2.0, 1.0, 0.0)),
                      Goal(GoalType.TAKEOFF, altitude=1.2)],
        Mode.DRIVE: [Goal(GoalType.TAKEOFF, altitude=2.0),
                     Goal(GoalType.DRIVE_TO, (-2.0, 0.0, 0.0))],
        Mode.HOVERING: [Goal(GoalType.LAND, (0.5, 0.0, 0.0)),
                        Goal(GoalType.FLY_TO, (2.0, 2.0, 0.0), altitude=3.0),
                        Goal(GoalType.HOVER, hover_time=0.5)],
        Mode.FLYING: [Goal(GoalType.HOVER), Goal(GoalType.FLY_TO, (0.0, 0.0, 0.0), altitude=2.0)],
        Mode.TRAJECTORY_PLANNING: [Goal(GoalType.HOVER)],
    }.get(mode, [Goal(GoalType.HOVER)])
    return options[choice % len(options)]


class Loop:
    """Machine, servo model and robot closed in a loop; every tick is checked."""

    def __init__(self, folded, airborne):
        overrides = {'initial_mode': 'HOVERING'} if airborne else {}
        self.machine = ModeMachine(FsmConfig.make(**overrides))
        self.servo = ServoModel(folded=folded and not airborne)
        self.robot = KinematicRobot()
        if airborne:
            self.robot.position[2] = 4.0
        self.k = 0
        self.frozen = None
        self.keys = 0
        self.ended = []

    def tick(self, corrupt=None):
        t = self.k * DT
        sample = self.frozen if self.frozen is not None else self.servo.sample(t)
        inp = self.robot.tick_input(sample)
        if corrupt is not None:
            inp = corrupt(t, inp)
        out = self.machine.tick(t, inp)
        check_tick(t, inp, out)
        self.ended += [e.key for e in out.events]
        self.servo.command(out.fold_target, out.lock_engage)
        self.servo.step(DT)
        self.robot.step(out, DT)
        self.k += 1
        return out

    def submit(self, goal):
        self.keys += 1
        g = Goal(**{**goal.__dict__, 'start_time': goal.start_time and self.k * DT
                    + goal.start_time})
        before = (self.machine.mode, self.machine.goal_id, self.machine.active_key)
        try:
            self.machine.submit_goal(self.keys, g)
        except GoalRefused:
            assert (self.machine.mode, self.machine.goal_id, self.machine.active_key) == before


@SETTINGS
@given(folded=st.booleans(), airborne=st.booleans(), plan=actions)
def test_random_events_never_break_the_safety_rules(folded, airborne, plan):
    loop = Loop(folded, airborne)
    loop.tick()
    for action in plan:
        kind = action[0]
        if kind == 'goal':
            loop.submit(action[1])
        elif kind == 'cancel' and loop.machine.active_key is not None:
            loop.machine.cancel_goal(loop.machine.active_key)
        elif kind == 'stall':
            loop.servo.stalled[action[1]] = action[2]
        elif kind == 'stick':
            loop.servo.pin_stuck[action[1]] = action[2]
        elif kind == 'jolt':
            loop.servo.pin[action[1]] = action[2]
        elif kind == 'freeze':
            loop.frozen = loop.servo.sample(loop.k * DT) if action[1] else None
        elif kind == 'lift':
            loop.robot.position[2] += action[1]
        elif kind == 'fault':
            out, events = loop.machine.external_fault('stream lost (property test)')
            check_tick((loop.k - 1) * DT, loop.machine._inp, out)
            loop.ended += [e.key for e in events]
        elif kind == 'sensible':
            loop.submit(sensible_goal(loop.machine.mode, action[1]))
        elif kind == 'run':
            for _ in range(action[1]):
                loop.tick()
    for _ in range(100):
        loop.tick()
    assert len(loop.ended) == len(set(loop.ended)), 'a goal ended twice'


corruptions = st.lists(st.tuples(
    st.integers(0, 7),                       # what to corrupt
    st.integers(0, 3),                       # which corner
    st.floats(0.0, 1.0, **finite),           # how much
    st.integers(1, 40),                      # for how many ticks
), min_size=1, max_size=12)


def corrupted(kind, corner, amount):
    """A function (t, TickInput) -> TickInput that falsifies one aspect of the feedback."""
    def apply(t, inp):
        s = inp.servo
        angle, rate = s.fold_angle.copy(), s.fold_rate.copy()
        engaged, retracted = s.pin_engaged.copy(), s.pin_retracted.copy()
        stamp = s.stamp
        contact = inp.wheel_contact.copy()
        if kind == 0:
            engaged[corner] = not engaged[corner]
        elif kind == 1:
            retracted[corner] = not retracted[corner]
        elif kind == 2:
            angle[corner] += (amount - 0.5) * 0.4
        elif kind == 3:
            rate[corner] += (amount - 0.5) * 2.0
        elif kind == 4:
            stamp = t - amount * 1.0
        elif kind == 5:
            contact[corner] = False
        elif kind == 6:
            engaged[:] = True
            retracted[:] = False
        elif kind == 7:
            contact[:] = False
        return TickInput(position=inp.position, velocity=inp.velocity,
                         orientation=inp.orientation,
                         height_above_ground=inp.height_above_ground,
                         terrain_height=inp.terrain_height, wheel_contact=contact,
                         suspension_stroke=inp.suspension_stroke,
                         servo=ServoSample(stamp, angle, rate, engaged, retracted))
    return apply


MISSION = [Goal(GoalType.DRIVE_TO, (3.0, 0.0, 0.0)), Goal(GoalType.TAKEOFF, altitude=2.0),
           Goal(GoalType.FLY_TO, (4.0, 2.0, 0.0), altitude=2.5),
           Goal(GoalType.LAND, (4.0, 2.5, 0.0)), Goal(GoalType.DRIVE_TO, (6.0, 2.5, 0.0))]


@settings(SETTINGS, max_examples=20)
@given(folded=st.booleans(), extra=st.lists(goals, max_size=3), glitches=corruptions,
       spacing=st.lists(st.integers(5, 200), min_size=12, max_size=12))
def test_corrupted_feedback_never_breaks_the_safety_rules(folded, extra, glitches, spacing):
    """The mission of SPEC section 5.4 whose feedback lies now and then (flipped pin flags,
    wrong angles and rates, stale stamps, lost wheel contact), with a few random goals mixed in;
    the next mission goal is sent whenever the machine is idle."""
    loop = Loop(folded, airborne=False)
    loop.tick()
    queue = list(MISSION)
    for i, extra_goal in enumerate(extra):
        queue.insert(2 * i + 1, extra_goal)
    for (kind, corner, amount, length), gap in zip(glitches, spacing):
        for _ in range(gap):
            if queue and loop.machine.active_key is None and loop.machine.pending_key is None:
                loop.submit(queue.pop(0))
            loop.tick()
        bad = corrupted(kind, corner, amount)
        for _ in range(length):
            loop.tick(bad)
    for _ in range(1000):
        if queue and loop.machine.active_key is None and loop.machine.pending_key is None:
            loop.submit(queue.pop(0))
        loop.tick()
        if not queue and loop.machine.active_key is None:
            break
