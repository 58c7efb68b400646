"""Transform sequencer, tick by tick against a kinematic servo model.

The checks read the commands and the feedback the sequencer saw, not its step text:
- SPEC section 1 order: folding moves the rear pair first, unfolding the front pair first; a pair
  only starts once the previous pair is back at its lock position with both pins engaged;
- unlock before move: an arm's fold target changes only in a tick whose feedback shows its pin
  retracted, and only while its pin is commanded out;
- lock after move: a pin is commanded in only after its arm was at the target and still for
  the settle time (every feedback sample of that window checked);
- never more than one pair of pins out at once;
- every abort path (pin that does not retract, servo that stalls, pin that does not engage,
  feedback that stops, contradictory feedback, robot leaving the ground) ends the transform at
  the first tick past its timeout, commands every pin in, and names the step and the arm.
"""
import numpy as np
import pytest

from landair_fsm.config import FsmConfig
from landair_fsm.errors import SequencerError
from landair_fsm.sequencer import (ARM_NAMES, FRONT, REAR, Direction, SeqStatus, ServoSample,
                                   StepKind, TransformSequencer, plan_steps)
from landair_fsm.servo_model import ServoModel

DT = 0.01
CFG = FsmConfig.make().sequencer
FOLDED = np.array(CFG.folded_angles)


def run_transform(direction, servo, on_ground=lambda t: True, fault_at=None, max_time=30.0,
                  freeze_at=None):
    """Run one transform; return the per-tick records (t, report, sample) and the final one."""
    seq = TransformSequencer(CFG)
    t = 0.0
    sample = servo.sample(t)
    seq.initialise_hold(sample)
    seq.start(t, direction, sample)
    records = []
    k = 0
    while k * DT <= max_time:
        t = k * DT
        if fault_at is not None and t >= fault_at[0]:
            fault_at[1](servo)
        if freeze_at is None or t < freeze_at:
            sample = servo.sample(t)
        report = seq.update(t, sample, on_ground=on_ground(t), stationary=True)
        records.append((t, report, sample))
        if report.status in (SeqStatus.DONE, SeqStatus.FAILED):
            return records, seq
        servo.command(report.command.fold_target, report.command.lock_engage)
        servo.step(DT)
        k += 1
    raise AssertionError(f'transform {direction} neither finished nor failed in {max_time} s')


def first_tick(records, predicate):
    for i, rec in enumerate(records):
        if predicate(rec):
            return i
    return None


def locks(rec):
    return np.array(rec[1].command.lock_engage)


def targets(rec):
    return np.array(rec[1].command.fold_target)


@pytest.mark.parametrize('direction,first,second,start_folded', [
    (Direction.FOLD, REAR, FRONT, False),
    (Direction.UNFOLD, FRONT, REAR, True),
])
def test_transform_order_and_unlock_move_lock_rule(direction, first, second, start_folded):
    servo = ServoModel(folded=start_folded)
    start = servo.angle.copy()
    goal = FOLDED if direction == Direction.FOLD else np.zeros(4)
    records, seq = run_transform(direction, servo)
    assert records[-1][1].status == SeqStatus.DONE

    # Order: the first pair's pins go out first; the second pair's only after the first pair is
    # at its goal with both pins engaged again (from the feedback of that tick).
    i_first = first_tick(records, lambda r: not locks(r)[list(first)].all())
    i_second = first_tick(records, lambda r: not locks(r)[list(second)].all())
    assert i_first is not None and i_second is not None and i_first < i_second
    assert not (~locks(records[i_first])[list(second)]).any()
    s = records[i_second][2]
    assert s.pin_engaged[list(first)].all()
    assert np.all(np.abs(s.fold_angle[list(first)] - goal[list(first)])
                  <= CFG.fold_angle_tolerance)
    for rec in records:
        out = np.flatnonzero(~locks(rec))
        assert len(out) in (0, 2) and (set(out) <= set(first) or set(out) <= set(second))

    for arm in range(4):
        # Unlock before move: the target leaves the start angle only with the pin seen retracted
        # and commanded out.
        i_move = first_tick(records, lambda r: abs(targets(r)[arm] - start[arm]) > 1e-12)
        assert i_move is not None, f'arm {ARM_NAMES[arm]} was never commanded'
        assert records[i_move][2].pin_retracted[arm]
        assert not locks(records[i_move])[arm]
        for rec in records[:i_move]:
            assert abs(targets(rec)[arm] - start[arm]) < 1e-12
        # Lock after move: the first tick the pin is commanded back in, the arm was at the goal
        # and still for the whole settle window.
        i_lock = first_tick(records[i_move:], lambda r: locks(r)[arm]) + i_move
        t_lock = records[i_lock][0]
        window = [r[2] for r in records if t_lock - CFG.settle_time - 1e-9 <= r[0] <= t_lock]
        assert len(window) >= round(CFG.settle_time / DT)
        for smp in window:
            assert abs(smp.fold_angle[arm] - goal[arm]) <= CFG.fold_angle_tolerance
            assert abs(smp.fold_rate[arm]) <= CFG.fold_rate_tolerance
        assert all(abs(targets(r)[arm] - goal[arm]) < 1e-12 for r in records[i_move:])

    # Physical end state of the model: every arm at its goal, every pin fully in.
    np.testing.assert_allclose(servo.angle, goal, atol=CFG.fold_angle_tolerance)
    assert np.all(servo.pin >= 0.98)
    assert not seq.running
    np.testing.assert_allclose(seq.hold_command().fold_target, goal)


def test_plan_lists_the_spec_order():
    fold = [s.text for s in plan_steps(Direction.FOLD)]
    unfold = [s.text for s in plan_steps(Direction.UNFOLD)]
    assert fold == ['wait for standstill', 'unlock RL+RR', 'fold RL+RR', 'lock RL+RR',
                    'unlock FL+FR', 'fold FL+FR', 'lock FL+FR']
    assert unfold == ['wait for standstill', 'unlock FL+FR', 'unfold FL+FR', 'lock FL+FR',
                      'unlock RL+RR', 'unfold RL+RR', 'lock RL+RR']


def step_start_time(records, text):
    i = first_tick(records, lambda r: r[1].step_text == text)
    assert i is not None, f'step {text!r} never ran'
    return records[i][0]


def assert_aborted(records, step, arm, timeout):
    t, report, _ = records[-1]
    assert report.status == SeqStatus.FAILED
    assert report.fault.startswith(step) and arm in report.fault, report.fault
    assert all(report.command.lock_engage), 'an abort must command every pin in'
    if timeout is not None:
        # A step starts in the tick whose feedback confirmed the previous one; its report
        # already carries the new step, so the timeout runs from that tick.
        started = step_start_time(records, step)
        assert timeout < t - started <= timeout + DT + 1e-9


def test_pin_that_does_not_retract_aborts_unlock():
    servo = ServoModel()
    servo.pin_stuck[2] = True
    records, _ = run_transform(Direction.FOLD, servo)
    t, report, _ = records[-1]
    assert report.fault.startswith('unlock RL+RR: pin RL not retracted')
    assert report.status == SeqStatus.FAILED and all(report.command.lock_engage)
    # The unlock step started at t = 0 (standstill confirmed at once).
    assert CFG.unlock_timeout < t <= CFG.unlock_timeout + DT + 1e-9


def test_servo_that_stalls_aborts_fold_and_holds_arms_where_they_are():
    servo = ServoModel()
    servo.stalled[3] = True
    records, seq = run_transform(Direction.FOLD, servo)
    assert_aborted(records, 'fold RL+RR', 'arm RR', CFG.move_timeout)
    hold = np.array(records[-1][1].command.fold_target)
    measured = records[-1][2].fold_angle
    # Unlocked arms are held where they were measured; the locked front arms keep 0.
    np.testing.assert_allclose(hold[list(REAR)], np.clip(measured[list(REAR)], 0, FOLDED[2]))
    np.testing.assert_allclose(hold[list(FRONT)], 0.0)
    assert abs(hold[2] - FOLDED[2]) < CFG.fold_angle_tolerance   # RL made it
    assert abs(hold[3]) < 1e-12                                  # RR never moved


def test_pin_that_does_not_engage_aborts_lock():
    servo = ServoModel()

    def jam_rr(model):
        model.pin_stuck[3] = True
    # Jam the RR pin once it is out (1.0 s: inside the fold of the rear pair).
    records, _ = run_transform(Direction.FOLD, servo, fault_at=(1.0, jam_rr))
    assert_aborted(records, 'lock RL+RR', 'pin RR not engaged', CFG.lock_timeout)


def test_feedback_that_stops_aborts_within_the_feedback_timeout():
    servo = ServoModel()
    freeze = 0.8   # during 'fold RL+RR'
    records, _ = run_transform(Direction.FOLD, servo, freeze_at=freeze)
    t, report, sample = records[-1]
    assert report.status == SeqStatus.FAILED
    assert report.fault.startswith('fold RL+RR: servo feedback lost'), report.fault
    last_fresh = max(r[0] for r in records if r[0] < freeze)
    assert sample.stamp == pytest.approx(last_fresh)
    assert CFG.servo_feedback_timeout < t - last_fresh <= CFG.servo_feedback_timeout + DT + 1e-9
    assert all(report.command.lock_engage)


def test_contradictory_feedback_aborts():
    seq = TransformSequencer(CFG)
    good = ServoModel().sample(0.0)
    seq.start(0.0, Direction.FOLD, good)
    bad = ServoSample(0.01, good.fold_angle, good.fold_rate, [True] * 4,
                      [False, False, True, False])
    report = seq.update(0.01, bad, on_ground=True, stationary=True)
    assert report.status == SeqStatus.FAILED
    assert 'pin RL reported engaged and retracted' in report.fault


def test_leaving_the_ground_aborts_and_relocks():
    servo = ServoModel()
    records, _ = run_transform(Direction.FOLD, servo, on_ground=lambda t: t < 0.5)
    t, report, _ = records[-1]
    assert t == pytest.approx(0.5)
    assert 'not on the ground' in report.fault and report.fault.startswith('fold RL+RR')
    assert all(report.command.lock_engage)


def test_standstill_wait_times_out_while_moving():
    seq = TransformSequencer(CFG)
    sample = ServoModel(folded=True).sample(0.0)
    seq.start(0.0, Direction.UNFOLD, sample)
    k = 0
    while True:
        k += 1
        t = k * DT
        smp = ServoSample(t, sample.fold_angle, sample.fold_rate, sample.pin_engaged,
                          sample.pin_retracted)
        report = seq.update(t, smp, on_ground=True, stationary=False)
        if report.status != SeqStatus.RUNNING:
            break
        assert report.step_text == 'wait for standstill'
        assert all(report.command.lock_engage)
    assert report.status == SeqStatus.FAILED
    assert report.fault.startswith('wait for standstill: robot still moving')
    assert CFG.standstill_timeout < t <= CFG.standstill_timeout + DT + 1e-9


def test_a_pair_already_in_place_is_skipped():
    """Resume after an abort that left the rear pair folded: only the front pair moves."""
    servo = ServoModel()
    servo.angle[list(REAR)] = FOLDED[list(REAR)]
    records, _ = run_transform(Direction.FOLD, servo)
    assert records[-1][1].status == SeqStatus.DONE
    steps = {r[1].step_text for r in records}
    assert not any('RL' in s for s in steps)
    assert all(locks(r)[list(REAR)].all() for r in records)


def test_misuse_raises_typed_errors():
    seq = TransformSequencer(CFG)
    with pytest.raises(SequencerError, match='no hold target'):
        seq.hold_command()
    with pytest.raises(SequencerError, match='without servo feedback'):
        seq.start(0.0, Direction.FOLD, None)
    sample = ServoModel().sample(0.0)
    seq.start(0.0, Direction.FOLD, sample)
    with pytest.raises(SequencerError, match='already running'):
        seq.start(0.0, Direction.UNFOLD, sample)
    assert seq.step.kind == StepKind.STANDSTILL


def test_servo_sample_rejects_bad_shapes_and_nan():
    from landair_fsm.errors import InputError
    with pytest.raises(InputError, match='fold_angle'):
        ServoSample(0.0, [0.0] * 3, [0.0] * 4, [True] * 4, [False] * 4)
    with pytest.raises(InputError, match='fold_rate must be finite'):
        ServoSample(0.0, [0.0] * 4, [0.0, float('nan'), 0.0, 0.0], [True] * 4, [False] * 4)
    with pytest.raises(InputError, match='stamp'):
        ServoSample(float('inf'), [0.0] * 4, [0.0] * 4, [True] * 4, [False] * 4)
