"""The per-tick fast paths of the FSM core give exactly what the numpy versions they replaced gave.

The core reads its small arrays with plain Python (``tolist``, ``math.isfinite``,
``math.sqrt(v.dot(v))``) instead of numpy reductions, which cost microseconds per call on four
elements. The reference implementations below are the numpy code as it was; every check is exact
(bit for bit, same types), never approximate:

- ``_norm`` is ``float(np.linalg.norm(v))`` and ``_all_finite`` is ``np.all(np.isfinite(v))``;
- ``classify_arms``, ``ServoSample.contradiction``, ``TransformSequencer.hold_command`` and
  ``LandDetector.update`` agree with their references on random inputs that sit on the
  tolerance and threshold boundaries;
- a whole mission (drive, both transforms, takeoff, flight, landing) gives the same TickOutputs,
  Mode and ServoCommand messages with the production code as with every reference patched in.
"""
import math

import numpy as np
import pytest

from landair_fsm import land_detector as land_mod
from landair_fsm import machine as machine_mod
from landair_fsm import sequencer as seq_mod
from landair_fsm.config import TIME_EPS, FsmConfig
from landair_fsm.goals import Goal, GoalOutcome, GoalType
from landair_fsm.land_detector import LandDetector
from landair_fsm.machine import ModeMachine, classify_arms
from landair_model.modes import ArmConfiguration
from landair_fsm.sequencer import ARM_NAMES, ServoSample, TransformSequencer
from landair_fsm.servo_model import HeadlessRig, KinematicRobot, ServoModel

CFG = FsmConfig.make()
SEQ = CFG.sequencer


# -- the numpy references (the code the fast paths replaced) ----------------------------------
def ref_norm(v):
    return float(np.linalg.norm(v))


def ref_all_finite(arr):
    return bool(np.all(np.isfinite(arr)))


def ref_classify_arms(sample, now, folded_angles, tolerance, timeout):
    if sample is None:
        return ArmConfiguration.UNKNOWN, 'no servo feedback'
    age = now - sample.stamp
    if age > timeout + TIME_EPS:
        return ArmConfiguration.UNKNOWN, f'servo feedback {age:.3f} s old'
    bad = ref_contradiction(sample)
    if bad:
        return ArmConfiguration.UNKNOWN, f'pin {bad} reported engaged and retracted'
    loose = [ARM_NAMES[i] for i in range(4) if not sample.pin_engaged[i]]
    if loose:
        return ArmConfiguration.MOVING, f'pin {"+".join(loose)} not engaged'
    if np.all(np.abs(sample.fold_angle) <= tolerance):
        return ArmConfiguration.UNFOLDED, ''
    if np.all(np.abs(sample.fold_angle - np.asarray(folded_angles)) <= tolerance):
        return ArmConfiguration.FOLDED, ''
    return ArmConfiguration.MOVING, 'arms locked in a mixed configuration'


def ref_contradiction(sample):
    both = np.flatnonzero(sample.pin_engaged & sample.pin_retracted)
    return ARM_NAMES[both[0]] if both.size else ''


def ref_hold_command(self):
    return seq_mod.ServoCommand(fold_target=tuple(float(a) for a in self._hold),
                                lock_engage=(True,) * 4)


def ref_all_locked(self):
    servo = self._inp.servo
    return (self._arms[0] != ArmConfiguration.UNKNOWN and servo is not None
            and bool(np.all(servo.pin_engaged)))


def ref_land_update(self, now, wheel_contact, suspension_stroke, vertical_speed,
                    height_above_ground, body_rate=None):
    """LandDetector.update's conditions with numpy; the stages after them are the detector's
    own (LandDetector._staged: no fast path there)."""
    cfg = self.config
    now = land_mod._scalar('now', now)
    contact = np.asarray(wheel_contact, dtype=bool)
    stroke = np.asarray(suspension_stroke, dtype=float)
    vz = land_mod._scalar('vertical_speed', vertical_speed)
    height = land_mod._scalar('height_above_ground', height_above_ground)
    wheels = int(np.count_nonzero(contact))
    rate_ok = body_rate is None or bool(
        np.linalg.norm(np.asarray(body_rate, dtype=float)[:2]) <= cfg.land_max_rotation_rate)
    settled = (wheels >= cfg.land_min_wheels and bool(np.sum(stroke) >= 4.0 * cfg.land_min_stroke)
               and abs(vz) <= cfg.land_max_vertical_speed and rate_ok)
    return self._staged(now, bool(np.any(contact)), settled, height > cfg.takeoff_height, wheels)


def exact(value):
    """A bit-exact, type-aware key: repr of a float round-trips (and tells -0.0 from 0.0), and
    repr of a numpy scalar names its type."""
    return repr(value)


# -- the helpers ------------------------------------------------------------------------------
def random_vectors(rng, count):
    for _ in range(count):
        n = int(rng.integers(2, 5))
        scale = 10.0 ** rng.uniform(-300, 300) if rng.random() < 0.2 else 10.0 ** rng.uniform(
            -4, 4)
        yield rng.normal(size=n) * scale


@pytest.mark.filterwarnings('ignore:overflow encountered:RuntimeWarning')   # in both, for 1e300
def test_norm_is_numpys_norm_bit_for_bit():
    rng = np.random.default_rng(0)
    for v in random_vectors(rng, 5000):
        assert exact(machine_mod._norm(v)) == exact(ref_norm(v)), v
        assert type(machine_mod._norm(v)) is float
        d = v - rng.normal(size=v.size)
        assert exact(machine_mod._norm(d[:2])) == exact(ref_norm(d[:2])), d   # a slice view


def test_all_finite_is_numpys_isfinite_all():
    rng = np.random.default_rng(1)
    for _ in range(2000):
        a = rng.normal(size=4)
        for i in np.flatnonzero(rng.random(4) < 0.2):
            a[i] = rng.choice([np.nan, np.inf, -np.inf, 1e308, -0.0, 5e-324])
        assert seq_mod._all_finite(a) is ref_all_finite(a), a


def boundary_samples(rng, count):
    """Servo samples with arms at 0, at the folded angles and exactly at +-tolerance of them."""
    folded = np.array(SEQ.folded_angles)
    tol = SEQ.fold_angle_tolerance
    for _ in range(count):
        base = np.where(rng.random(4) < 0.5, 0.0, folded)
        offset = rng.choice([0.0, tol, -tol, np.nextafter(tol, 1.0), -np.nextafter(tol, 1.0),
                             rng.uniform(-2 * tol, 2 * tol)], size=4)
        engaged = rng.random(4) < 0.85
        retracted = rng.random(4) < 0.1
        yield ServoSample(float(rng.uniform(0.0, 1.0)), base + offset, rng.normal(size=4) * 0.01,
                          engaged, retracted)


def test_classify_arms_and_contradiction_match_the_numpy_versions():
    rng = np.random.default_rng(2)
    for sample in boundary_samples(rng, 5000):
        now = sample.stamp + rng.choice([0.0, SEQ.servo_feedback_timeout, 1.0])
        args = (sample, now, SEQ.folded_angles, SEQ.fold_angle_tolerance,
                SEQ.servo_feedback_timeout)
        assert classify_arms(*args) == ref_classify_arms(*args)
        assert sample.contradiction() == ref_contradiction(sample)


def test_hold_command_is_the_same_tuple_of_floats():
    rng = np.random.default_rng(3)
    seq = TransformSequencer(SEQ)
    for sample in boundary_samples(rng, 500):
        seq.initialise_hold(sample)
        fast, ref = seq.hold_command(), ref_hold_command(seq)
        assert fast == ref and [type(a) for a in fast.fold_target] == [float] * 4


def test_land_detector_matches_the_numpy_version():
    rng = np.random.default_rng(4)
    land = CFG.land
    fast, ref = LandDetector(land), LandDetector(land)
    for k in range(20000):
        contact = rng.random(4) < rng.choice([0.1, 0.9, 1.0])
        stroke = rng.choice([0.0, land.land_min_stroke, np.nextafter(land.land_min_stroke, 0.0),
                             0.01], size=4)
        vz = float(rng.choice([0.0, land.land_max_vertical_speed, -land.land_max_vertical_speed,
                               1.0]))
        height = float(rng.choice([0.1, land.takeoff_height, 2.0]))
        rate = land.land_max_rotation_rate * float(rng.choice([0.0, 0.5, 1.5]))
        body_rate = None if k % 3 == 0 else (rate * 0.6, -rate * 0.8, 1.0)
        args = (k * 0.004, list(contact), stroke, vz, height, body_rate)
        assert fast.update(*args) == ref_land_update(ref, *args)


def test_bad_inputs_still_name_the_field():
    good = dict(position=(0.0, 0.0, 1.0), velocity=(0.0, 0.0, 0.0),
                orientation=(0.0, 0.0, 0.0, 1.0), height_above_ground=1.0, terrain_height=0.0,
                wheel_contact=[True] * 4, suspension_stroke=[0.01] * 4)
    for name, bad, words in (('position', (0.0, math.nan, 1.0), 'position must be finite'),
                             ('velocity', (0.0, 0.0), 'velocity must have shape (3,)'),
                             ('suspension_stroke', [0.0, 0.0, math.inf, 0.0],
                              'suspension_stroke must be finite'),
                             ('orientation', (0.0, 0.0, 0.0, 2.0), 'unit quaternion')):
        with pytest.raises(machine_mod.InputError, match=words.replace('(', r'\(').replace(
                ')', r'\)')):
            machine_mod.TickInput(**dict(good, **{name: bad}))
    with pytest.raises(machine_mod.InputError, match='fold_rate must be finite'):
        ServoSample(0.0, np.zeros(4), [0.0, math.nan, 0.0, 0.0], [True] * 4, [False] * 4)
    with pytest.raises(machine_mod.InputError, match='lock_pin must be 4 finite values'):
        ServoSample.from_pin_travel(0.0, np.zeros(4), np.zeros(4), [1.0, 1.0, math.nan, 1.0],
                                    1.0, 0.0)
    with pytest.raises(machine_mod.InputError, match='stamp must be finite'):
        ServoSample(math.inf, np.zeros(4), np.zeros(4), [True] * 4, [False] * 4)


# -- a whole mission, production code against every reference --------------------------------
def mission_history():
    rig = HeadlessRig(ModeMachine(FsmConfig.make()), ServoModel(folded=True), KinematicRobot())
    goals = [Goal(GoalType.DRIVE_TO, (3.0, 0.0, 0.0)), Goal(GoalType.TAKEOFF, altitude=3.0),
             Goal(GoalType.FLY_TO, (5.0, 2.0, 0.0), altitude=4.0),
             Goal(GoalType.HOVER, altitude=0.0, hover_time=0.5),
             Goal(GoalType.LAND, (6.0, 2.0, 0.0)), Goal(GoalType.DRIVE_TO, (8.0, 2.0, 0.0))]
    for key, goal in enumerate(goals):
        rig.machine.submit_goal(key, goal)
        out = rig.run_until(lambda o: bool(o.events), 60.0, f'goal {key}')
        assert [e.outcome for e in out.events] == [GoalOutcome.SUCCEEDED], out.events
    return [out for _, out, _ in rig.history]


def with_references(monkeypatch):
    monkeypatch.setattr(machine_mod, '_norm', ref_norm)
    monkeypatch.setattr(seq_mod, '_all_finite', ref_all_finite)   # machine's arrays use it too
    monkeypatch.setattr(machine_mod, 'classify_arms', ref_classify_arms)
    monkeypatch.setattr(ServoSample, 'contradiction', ref_contradiction)
    monkeypatch.setattr(TransformSequencer, 'hold_command', ref_hold_command)
    monkeypatch.setattr(ModeMachine, '_all_locked', ref_all_locked)
    monkeypatch.setattr(LandDetector, 'update', ref_land_update)


@pytest.fixture(scope='module')
def production():
    return mission_history()


def test_a_whole_mission_ticks_exactly_as_with_the_numpy_versions(production, monkeypatch):
    with monkeypatch.context() as m:
        with_references(m)
        reference = mission_history()
    modes = {o.mode.name for o in production}
    assert {'DRIVE', 'TRANSFORM', 'TAKEOFF', 'FLYING', 'HOVERING', 'TRAJECTORY_PLANNING',
            'LANDING', 'STATIC'} <= modes
    assert len(production) == len(reference)
    for fast, ref in zip(production, reference):
        assert exact(fast) == exact(ref)


def ref_mode_msg(out, step, stamp):
    """landair_fsm.conversions.mode_msg as it was: constructor and setters."""
    from geometry_msgs.msg import Point
    from landair_msgs.msg import Mode as ModeMsg
    msg = ModeMsg()
    msg.header.stamp = stamp
    msg.header.frame_id = 'odom'
    msg.step = step
    msg.mode = int(out.mode)
    msg.name = out.mode.name
    msg.arm_configuration = int(out.arm_configuration)
    msg.transform_step = out.transform_step
    msg.previous_mode = int(out.previous_mode)
    msg.last_transition = out.last_transition
    msg.last_transition_reason = out.last_transition_reason
    msg.fault = out.fault
    msg.goal_id = out.goal_id
    sp = out.setpoint
    msg.target_position = Point(x=sp.position[0], y=sp.position[1], z=sp.position[2])
    msg.target_yaw = sp.yaw
    msg.target_speed = sp.speed
    msg.slope_angle = sp.slope_angle
    msg.slope_heading = sp.slope_heading
    return msg


def ref_servo_msg(out, step, stamp):
    """landair_fsm.conversions.servo_msg as it was: constructor and setters."""
    from landair_msgs.msg import ServoCommand
    msg = ServoCommand()
    msg.header.stamp = stamp
    msg.step = step
    msg.fold_target = [float(a) for a in out.fold_target]
    msg.lock_engage = [bool(b) for b in out.lock_engage]
    return msg


def test_message_classes_have_the_slot_layout_the_fast_builders_assume():
    conversions = pytest.importorskip('landair_fsm.conversions')
    from geometry_msgs.msg import Point
    from std_msgs.msg import Header
    for cls in (conversions.ModeMsg, conversions.ServoCommand, Point, Header):
        fields = {'_' + f for f in cls.get_fields_and_field_types()}
        assert set(cls.__slots__) == fields | {'_check_fields'}, cls


def test_mode_and_servo_messages_of_a_whole_mission_are_unchanged(production):
    conversions = pytest.importorskip('landair_fsm.conversions')
    from builtin_interfaces.msg import Time

    from landair_common.testing import assert_same_message
    for k, out in enumerate(production):
        stamp = Time(sec=k // 100, nanosec=(k % 100) * 10_000_000)
        for fast_fn, ref_fn in ((conversions.mode_msg, ref_mode_msg),
                                (conversions.servo_msg, ref_servo_msg)):
            assert_same_message(fast_fn(out, k, stamp), ref_fn(out, k, stamp),
                                serialize=k % 97 == 0)
