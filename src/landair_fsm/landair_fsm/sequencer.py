"""Arm transform sequencer: unlock -> fold or unfold -> lock, pair by pair, feedback-confirmed.

Pure and tick-driven: ``update(now, sample, ...)`` is called once per control step with the
simulation time and the latest servo feedback and returns the servo command for that step.

Order (SPEC section 1), in pairs so the robot stays left-right symmetric and at most two pins are
ever out at once:

- flight -> drive (FOLD):   wait for standstill, unlock RL+RR, fold RL+RR, lock RL+RR,
                            unlock FL+FR, fold FL+FR, lock FL+FR.
- drive -> flight (UNFOLD): wait for standstill, unlock FL+FR, unfold FL+FR, lock FL+FR,
                            unlock RL+RR, unfold RL+RR, lock RL+RR.

The first step waits, pins in, until the robot stands still on all four wheels with the land
detector at LANDED (``standstill_timeout``). Each later step has its own confirmation and
timeout: unlock until both pins report retracted
(``unlock_timeout``); fold/unfold until both arms are within ``fold_angle_tolerance`` of the
target with |rate| below ``fold_rate_tolerance`` continuously for ``settle_time``
(``move_timeout``); lock until both pins report engaged (``lock_timeout``). The fold target of an
arm changes only in the step after its pin was seen retracted, and its pin is driven in only after
the arm settled: both are visible in the commands. A pair already at its target and locked when
its turn comes is skipped (this is how a transform resumes after an aborted one).

Any failure (timeout, feedback older than ``servo_feedback_timeout``, contradictory feedback, a
pin that should stay engaged reporting otherwise, the robot leaving the ground) aborts: every pin
is commanded in, each unlocked arm is held where it was measured, and the report names the step
and the arm. The sequencer never reads a clock.
"""
import dataclasses
import enum
import math

import numpy as np

from landair_fsm.config import TIME_EPS
from landair_fsm.errors import InputError, SequencerError

ARM_NAMES = ('FL', 'FR', 'RL', 'RR')
FRONT = (0, 1)
REAR = (2, 3)


class Direction(enum.Enum):
    FOLD = 'fold'        # flight -> drive configuration
    UNFOLD = 'unfold'    # drive -> flight configuration


# SPEC section 1: fold the rear arms first; unfold the front arms first.
ORDER = {Direction.FOLD: (REAR, FRONT), Direction.UNFOLD: (FRONT, REAR)}


class StepKind(enum.Enum):
    STANDSTILL = 'standstill'
    UNLOCK = 'unlock'
    MOVE = 'move'
    LOCK = 'lock'


def arm_names(arms):
    return '+'.join(ARM_NAMES[i] for i in arms)


@dataclasses.dataclass(frozen=True)
class Step:
    kind: StepKind
    arms: tuple
    direction: Direction

    @property
    def text(self):
        if self.kind == StepKind.STANDSTILL:
            return 'wait for standstill'
        verb = self.direction.value if self.kind == StepKind.MOVE else self.kind.value
        return f'{verb} {arm_names(self.arms)}'


def plan_steps(direction):
    """The full step list of a transform in ``direction``, in execution order."""
    steps = [Step(StepKind.STANDSTILL, (), direction)]
    for arms in ORDER[direction]:
        steps += [Step(StepKind.UNLOCK, arms, direction), Step(StepKind.MOVE, arms, direction),
                  Step(StepKind.LOCK, arms, direction)]
    return tuple(steps)


def _all_finite(arr):
    """np.all(np.isfinite(arr)) for a float array, without numpy's per-call overhead (samples
    and tick inputs are checked every control step; ~10x cheaper on 3-4 elements, tested)."""
    return all(map(math.isfinite, arr.tolist()))


def _frozen_array(name, value, dtype, n=4, order=' (FL, FR, RL, RR)'):
    """A read-only copy of value as an (n,) array of dtype, finite if float; InputError naming
    the field (and the element order, if given) otherwise."""
    arr = np.array(value, dtype=dtype)
    if arr.shape != (n,):
        raise InputError(f'{name} must have shape ({n},){order}, got {arr.shape}')
    if dtype is float and not _all_finite(arr):
        raise InputError(f'{name} must be finite, got {arr.tolist()}')
    arr.setflags(write=False)
    return arr


@dataclasses.dataclass(frozen=True)
class ServoSample:
    """Feedback of the eight arm servos at simulation time ``stamp`` (s).

    fold_angle (4,) rad (0 = unfolded), fold_rate (4,) rad/s, pin_engaged (4,) bool,
    pin_retracted (4,) bool; order FL, FR, RL, RR. Arrays are stored read-only.
    """
    stamp: float
    fold_angle: np.ndarray
    fold_rate: np.ndarray
    pin_engaged: np.ndarray
    pin_retracted: np.ndarray

    def __post_init__(self):
        try:
            stamp = float(self.stamp)
        except (TypeError, ValueError):
            raise InputError(
                f'servo feedback stamp must be a number, got {self.stamp!r}') from None
        if not math.isfinite(stamp):
            raise InputError(f'servo feedback stamp must be finite, got {stamp}')
        object.__setattr__(self, 'stamp', stamp)
        # Every control step: the two float arrays checked finite in one pass (a finite sum
        # unless a value is NaN or inf, or the sum overflows; then _frozen_array names the
        # field), the same arrays and verdicts as _frozen_array on each field.
        angle = np.array(self.fold_angle, dtype=float)
        rate = np.array(self.fold_rate, dtype=float)
        if angle.shape == (4,) and rate.shape == (4,):
            total = sum(angle.tolist()) + sum(rate.tolist())
        if angle.shape != (4,) or rate.shape != (4,) or total - total != 0.0:
            angle = _frozen_array('fold_angle', self.fold_angle, float)
            rate = _frozen_array('fold_rate', self.fold_rate, float)
        angle.setflags(write=False)
        rate.setflags(write=False)
        object.__setattr__(self, 'fold_angle', angle)
        object.__setattr__(self, 'fold_rate', rate)
        for name in ('pin_engaged', 'pin_retracted'):
            object.__setattr__(self, name, _frozen_array(name, getattr(self, name), bool))

    @classmethod
    def from_pin_travel(cls, stamp, fold_angle, fold_rate, lock_pin, engaged_threshold,
                        retracted_threshold):
        """Build a sample from normalized pin travel (1 = engaged, 0 = retracted), e.g. the
        plant state's ``lock_pin``: engaged at or above ``engaged_threshold``, retracted at or
        below ``retracted_threshold``."""
        pin = np.asarray(lock_pin, dtype=float)
        if pin.shape != (4,) or not _all_finite(pin):
            raise InputError(f'lock_pin must be 4 finite values, got {np.asarray(lock_pin)}')
        return cls(stamp=stamp, fold_angle=fold_angle, fold_rate=fold_rate,
                   pin_engaged=pin >= engaged_threshold, pin_retracted=pin <= retracted_threshold)

    def contradiction(self):
        """Name of the first arm whose pin reports engaged and retracted at once, else ''."""
        for name, engaged, retracted in zip(ARM_NAMES, self.pin_engaged.tolist(),
                                            self.pin_retracted.tolist()):
            if engaged and retracted:
                return name
        return ''


@dataclasses.dataclass(frozen=True)
class ServoCommand:
    """fold_target (4,) rad and lock_engage (4,) bool, as tuples (FL, FR, RL, RR)."""
    fold_target: tuple
    lock_engage: tuple


class SeqStatus(enum.Enum):
    IDLE = 'idle'
    RUNNING = 'running'
    DONE = 'done'        # the transform finished this update (reported once)
    FAILED = 'failed'    # the transform aborted this update (reported once)


@dataclasses.dataclass(frozen=True)
class SequencerReport:
    status: SeqStatus
    step_text: str       # '' when idle
    command: ServoCommand
    fault: str           # '' unless FAILED


class TransformSequencer:
    """Runs one transform at a time; holds and locks the arms when idle (see module docstring)."""

    def __init__(self, config):
        self.config = config
        self._folded = np.array(config.folded_angles, dtype=float)
        self._max_target = float(np.max(self._folded))
        self._hold = None           # (4,) fold targets while idle
        self._plan = ()
        self._index = 0
        self._direction = None
        self._step_start = 0.0
        self._settle_since = None
        self._watch = set()         # arms whose pins must stay engaged now

    # -- state ------------------------------------------------------------------------------
    @property
    def running(self):
        return self._index < len(self._plan)

    @property
    def step(self):
        return self._plan[self._index] if self.running else None

    @property
    def direction(self):
        return self._direction if self.running else None

    def goal_angles(self, direction):
        """(4,) rad target angles of a transform in ``direction``."""
        return self._folded.copy() if direction == Direction.FOLD else np.zeros(4)

    def at_targets(self, sample, angles, arms=(0, 1, 2, 3)):
        idx = list(arms)
        return bool(np.all(np.abs(sample.fold_angle[idx] - angles[idx])
                           <= self.config.fold_angle_tolerance))

    def initialise_hold(self, sample):
        """Set the idle fold targets from feedback: arms near 0 or near folded snap to it."""
        tol = self.config.fold_angle_tolerance
        hold = np.clip(sample.fold_angle, 0.0, self._max_target)
        hold = np.where(np.abs(sample.fold_angle) <= tol, 0.0, hold)
        hold = np.where(np.abs(sample.fold_angle - self._folded) <= tol, self._folded, hold)
        self._hold = hold

    def hold_command(self):
        if self._hold is None:
            raise SequencerError('no hold target yet: call initialise_hold with a servo sample')
        # self._hold is a float64 array: tolist() gives the same Python floats as float(a).
        return ServoCommand(fold_target=tuple(self._hold.tolist()),
                            lock_engage=(True,) * 4)

    # -- running ----------------------------------------------------------------------------
    def start(self, now, direction, sample):
        """Begin a transform in ``direction`` at time ``now`` (s) from feedback ``sample``."""
        if self.running:
            raise SequencerError(f'a transform is already running (step {self.step.text})')
        if sample is None:
            raise SequencerError('cannot start a transform without servo feedback')
        if self._hold is None:
            self.initialise_hold(sample)
        self._direction = Direction(direction)
        self._plan = plan_steps(self._direction)
        self._index = 0
        self._watch = {i for i in range(4) if sample.pin_engaged[i]}
        self._enter(now, sample)

    def update(self, now, sample, on_ground, stationary):
        """Advance at simulation time ``now`` (s) with feedback ``sample`` (ServoSample or None).

        on_ground: the land detector reports LANDED and every wheel touches; stationary: speed
        below
        ``standstill_speed``. Returns a SequencerReport with the command for this step.
        """
        if not self.running:
            return SequencerReport(SeqStatus.IDLE, '', self.hold_command(), '')
        cfg = self.config
        step = self.step
        if sample is None:
            return self._fail(now, None, f'{step.text}: no servo feedback')
        age = now - sample.stamp
        if age > cfg.servo_feedback_timeout + TIME_EPS:
            return self._fail(now, sample, f'{step.text}: servo feedback lost (last sample '
                              f'{age:.3f} s old, limit {cfg.servo_feedback_timeout:g} s)')
        bad = sample.contradiction()
        if bad:
            return self._fail(now, sample, f'{step.text}: servo feedback contradicts itself '
                              f'(pin {bad} reported engaged and retracted)')
        for i in sorted(self._watch):
            if not sample.pin_engaged[i]:
                return self._fail(now, sample, f'{step.text}: pin {ARM_NAMES[i]} lost '
                                  'engagement while its arm should stay locked')
        elapsed = now - self._step_start
        idx = list(step.arms)
        target = self.goal_angles(step.direction)
        if step.kind == StepKind.STANDSTILL:
            # Every pin is still in: waiting here for the robot to stop and settle on its wheels
            # (e.g. just after start-up or touchdown) is safe.
            if stationary and on_ground:
                return self._advance(now, sample)
            if elapsed > cfg.standstill_timeout + TIME_EPS:
                what = 'robot still moving' if on_ground else 'robot not on the ground'
                return self._fail(now, sample, f'{step.text}: {what} after {elapsed:.2f} s '
                                  f'(timeout {cfg.standstill_timeout:g} s)')
        elif not on_ground:
            return self._fail(now, sample, f'{step.text}: robot is not on the ground (land '
                              'detector); arms re-locked')
        elif step.kind == StepKind.UNLOCK:
            if np.all(sample.pin_retracted[idx]):
                return self._advance(now, sample)
            if elapsed > cfg.unlock_timeout + TIME_EPS:
                arm = next(i for i in idx if not sample.pin_retracted[i])
                return self._fail(now, sample, f'{step.text}: pin {ARM_NAMES[arm]} not retracted '
                                  f'after {elapsed:.2f} s (timeout {cfg.unlock_timeout:g} s)')
        elif step.kind == StepKind.MOVE:
            err = np.abs(sample.fold_angle[idx] - target[idx])
            rate = np.abs(sample.fold_rate[idx])
            if np.all(err <= cfg.fold_angle_tolerance) and np.all(rate <= cfg.fold_rate_tolerance):
                if self._settle_since is None:
                    self._settle_since = now
                if now - self._settle_since >= cfg.settle_time - TIME_EPS:
                    return self._advance(now, sample)
            else:
                self._settle_since = None
            if elapsed > cfg.move_timeout + TIME_EPS:
                worst = idx[int(np.argmax(err / cfg.fold_angle_tolerance
                                          + rate / cfg.fold_rate_tolerance))]
                return self._fail(
                    now, sample,
                    f'{step.text}: arm {ARM_NAMES[worst]} at {sample.fold_angle[worst]:.3f} rad, '
                    f'rate {sample.fold_rate[worst]:.3f} rad/s, target {target[worst]:.3f} rad: '
                    f'not settled after {elapsed:.2f} s (timeout {cfg.move_timeout:g} s)')
        elif step.kind == StepKind.LOCK:
            if np.all(sample.pin_engaged[idx]):
                self._hold[idx] = target[idx]
                self._watch |= set(idx)
                return self._advance(now, sample)
            if elapsed > cfg.lock_timeout + TIME_EPS:
                arm = next(i for i in idx if not sample.pin_engaged[i])
                return self._fail(now, sample, f'{step.text}: pin {ARM_NAMES[arm]} not engaged '
                                  f'after {elapsed:.2f} s (timeout {cfg.lock_timeout:g} s)')
        return self._report(SeqStatus.RUNNING, '')

    def abort(self, now, sample, reason):
        """Abort a running transform from outside (fault, shutdown): hold and re-lock."""
        if not self.running:
            return SequencerReport(SeqStatus.IDLE, '', self.hold_command(), '')
        return self._fail(now, sample, f'{self.step.text}: aborted: {reason}')

    # -- internals --------------------------------------------------------------------------
    def _enter(self, now, sample):
        """Start the step at self._index; skip pairs already at target and locked."""
        while self.running:
            step = self.step
            if step.kind == StepKind.UNLOCK:
                idx = list(step.arms)
                if (np.all(sample.pin_engaged[idx])
                        and self.at_targets(sample, self.goal_angles(step.direction), idx)):
                    self._hold[idx] = self.goal_angles(step.direction)[idx]
                    self._watch |= set(idx)
                    self._index += 3   # this pair's unlock, move and lock
                    continue
                self._watch -= set(idx)
            break
        self._step_start = now
        self._settle_since = None

    def _advance(self, now, sample):
        self._index += 1
        self._enter(now, sample)
        if not self.running:
            self._plan = ()
            self._index = 0
            return SequencerReport(SeqStatus.DONE, '', self.hold_command(), '')
        return self._report(SeqStatus.RUNNING, '')

    def _fail(self, now, sample, fault):
        if sample is not None:
            # Hold each arm that is not locked where it is now (clipped into the servo's command
            # range, or the plant would refuse the whole command); a locked arm keeps the target
            # it was locked at, so its servo does not push against the pin.
            commanded = np.array(self._command().fold_target) if self.running else self._hold
            measured = np.clip(sample.fold_angle, 0.0, self._max_target)
            self._hold = np.where(sample.pin_engaged, commanded, measured)
        self._plan = ()
        self._index = 0
        return SequencerReport(SeqStatus.FAILED, '', self.hold_command(), fault)

    def _command(self):
        step = self.step
        targets = self._hold.copy()
        locks = np.ones(4, dtype=bool)
        idx = list(step.arms)
        if step.kind in (StepKind.UNLOCK, StepKind.MOVE):
            locks[idx] = False
        if step.kind in (StepKind.MOVE, StepKind.LOCK):
            targets[idx] = self.goal_angles(step.direction)[idx]
        return ServoCommand(fold_target=tuple(float(a) for a in targets),
                            lock_engage=tuple(bool(b) for b in locks))

    def _report(self, status, fault):
        return SequencerReport(status, self.step.text, self._command(), fault)
