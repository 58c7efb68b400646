"""The mode state machine of SPEC section 3: a declared transition table, guards, injected time.

Pure and tick-driven: ``ModeMachine.tick(now, inputs)`` takes the simulation time (s) and one
``TickInput`` and returns a ``TickOutput`` (mode, arm configuration, servo command, setpoint,
goal events and feedback). Nothing here reads a clock or imports rclpy.

Design decisions (see also the package README):

- Transforms run in their own mode: STATIC or DRIVE --goal--> TRANSFORM --done--> DRIVE or
  TAKEOFF. So DRIVE is only ever entered with every pin engaged, the wheels may drive in every
  DRIVE tick (``drive_enabled``), and TRANSFORM always means "brake, rotors idle". The
  transform's first step waits, pins in, for a standstill on all four wheels (land detector
  LANDED), which is how DRIVE --TAKEOFF--> stops first.
- At most one transition per tick, so every mode the machine passes through is in at least one
  output (the mission test sees each state). Transitions are checked against ``TRANSITIONS``; a
  transition the table does not declare raises ``TransitionError``.
- Goals: ``submit_goal`` validates a goal on its own (``GoalRefused`` at once, state unchanged);
  the goal then waits for its ``start_time`` (lockstep determinism) and is checked against the
  state when it starts. A refused goal leaves the state unchanged and ends with outcome REFUSED
  and a reason. An accepted goal replaces the active one (ABORTED, "replaced by goal N") and
  clears a latched fault.
- Safety rules, enforced from feedback every tick: pins are only ever commanded out in
  TRANSFORM while the land detector says LANDED and all four wheels touch; an airborne mode is
  entered only with all arms unfolded and locked; ``rotors_enabled`` = airborne mode and arms
  UNFOLDED (the controller's own gate), and not after an in-flight arm fault: that latches
  ``rotors_held_idle`` (published in Mode, the controller obeys it) until a new goal is accepted,
  even once the arms read locked again (issue 14); ``drive_enabled`` = DRIVE and every pin
  engaged, and DRIVE is left with a fault as soon as a pin is not; no TAKEOFF while a
  transform is unfinished.
"""
import dataclasses
import math

import numpy as np

from landair_fsm.config import TIME_EPS
from landair_fsm.errors import GoalRefused, InputError, TransitionError
from landair_fsm.goals import GoalOutcome, GoalStatus, GoalType, validate_goal
from landair_fsm.land_detector import LandDetector, LandStage, _scalar
from landair_model import rotations
from landair_model.modes import AIRBORNE_MODES, ArmConfiguration, Mode
from landair_fsm.sequencer import (ARM_NAMES, Direction, SeqStatus, ServoSample,
                                   TransformSequencer, _frozen_array)

M = Mode
# Every transition the machine may take, with the guard that allows it.
TRANSITIONS = {
    (M.STATIC, M.TRANSFORM): 'DRIVE_TO with arms not folded, or TAKEOFF with arms not unfolded '
                             '(the transform waits for standstill on the ground)',
    (M.STATIC, M.DRIVE): 'DRIVE_TO with every pin engaged (arms folded, or drive_fold_arms off)',
    (M.STATIC, M.TAKEOFF): 'TAKEOFF with arms unfolded and locked',
    (M.STATIC, M.HOVERING): 'initial_mode HOVERING at the first tick, arms unfolded and locked',
    (M.TRANSFORM, M.DRIVE): 'fold finished, every pin engaged',
    (M.TRANSFORM, M.TAKEOFF): 'unfold finished, arms unfolded and locked',
    (M.TRANSFORM, M.STATIC): 'transform failed or aborted, or finished after a cancel',
    (M.DRIVE, M.STATIC): 'drive target reached, goal canceled, a pin not engaged, or a fault',
    (M.DRIVE, M.TRANSFORM): 'TAKEOFF while driving with arms folded (stops first)',
    (M.DRIVE, M.TAKEOFF): 'TAKEOFF while driving with arms unfolded and locked',
    (M.TAKEOFF, M.FLYING): 'above takeoff_height',
    (M.TAKEOFF, M.LANDING): 'takeoff timed out, canceled or a fault',
    (M.FLYING, M.HOVERING): 'target reached, HOVER goal, cancel or a fault',
    (M.HOVERING, M.FLYING): 'FLY_TO, or HOVER at another position',
    (M.HOVERING, M.TRAJECTORY_PLANNING): 'LAND',
    (M.TRAJECTORY_PLANNING, M.LANDING): 'below landing_handover_height',
    (M.TRAJECTORY_PLANNING, M.HOVERING): 'HOVER goal, cancel or a fault',
    (M.LANDING, M.STATIC): 'touchdown (land detector LANDED)',
}
del M


class TransitionTable:
    """A declared set of (source, target) mode pairs; ``check`` raises for any other pair."""

    def __init__(self, declared):
        self.declared = dict(declared)

    def allowed(self, source, target):
        return (source, target) in self.declared

    def targets(self, source):
        return frozenset(t for s, t in self.declared if s == source)

    def check(self, source, target):
        if not self.allowed(source, target):
            raise TransitionError(source, target, self.targets(source))


TABLE = TransitionTable(TRANSITIONS)


def _norm(vec):
    """float(np.linalg.norm(vec)) of a 1-D float64 array, bit for bit: for a vector numpy's
    norm is sqrt(vec.dot(vec)), and sqrt is correctly rounded in both (tested)."""
    return math.sqrt(vec.dot(vec))


def _array(name, value, n, dtype=float):
    return _frozen_array(name, value, dtype, n, order='')


@dataclasses.dataclass(frozen=True)
class TickInput:
    """What the machine needs of the plant state at one tick (odom frame, SI units).

    position (3,) m; velocity (3,) m/s in odom; orientation (4,) unit quaternion [x, y, z, w];
    height_above_ground m (centre of mass); terrain_height m (odom z under the centre of mass);
    wheel_contact (4,) bool and suspension_stroke (4,) m, FL, FR, RL, RR; servo: ServoSample or
    None (then the arms count as UNKNOWN); body_rate (3,) rad/s body p, q, r or None (the land
    detector's rotation-rate condition is then not applied).
    """
    position: np.ndarray
    velocity: np.ndarray
    orientation: np.ndarray
    height_above_ground: float
    terrain_height: float
    wheel_contact: np.ndarray
    suspension_stroke: np.ndarray
    servo: ServoSample = None
    body_rate: tuple = None

    def __post_init__(self):
        # Every tick: the arrays are copied read-only and checked finite in one pass (a sum of
        # finite floats is finite unless it overflows; any NaN or inf, or an overflow, goes to
        # the per-field checks of _array, which name the field): the same arrays and the same
        # verdicts as _array on each field, at half its cost.
        arrays = []
        for name, n in (('position', 3), ('velocity', 3), ('orientation', 4),
                        ('suspension_stroke', 4)):
            arr = np.array(getattr(self, name), dtype=float)
            if arr.shape != (n,):
                raise InputError(f'{name} must have shape ({n},), got {arr.shape}')
            arrays.append(arr)
        total = sum(arrays[0].tolist()) + sum(arrays[1].tolist()) + sum(arrays[2].tolist()) \
            + sum(arrays[3].tolist())
        if total - total != 0.0:
            for name, n in (('position', 3), ('velocity', 3), ('orientation', 4),
                            ('suspension_stroke', 4)):
                _array(name, getattr(self, name), n)
        for name, arr in zip(('position', 'velocity', 'orientation', 'suspension_stroke'),
                             arrays):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)
        object.__setattr__(self, 'wheel_contact',
                           _array('wheel_contact', self.wheel_contact, 4, bool))
        norm = _norm(self.orientation)
        if abs(norm - 1.0) > 1e-3:
            raise InputError(f'orientation must be a unit quaternion [x, y, z, w], norm {norm:g}')
        for name in ('height_above_ground', 'terrain_height'):
            object.__setattr__(self, name, _scalar(name, getattr(self, name)))
        if self.servo is not None and not isinstance(self.servo, ServoSample):
            raise InputError(f'servo must be a ServoSample or None, got {type(self.servo)}')

    @property
    def yaw(self):
        return rotations.yaw(*self.orientation)


@dataclasses.dataclass(frozen=True)
class Setpoint:
    """Active setpoint for controller and planner: the Mode message's setpoint fields.

    position (3,) m odom as a tuple; yaw rad; speed m/s (resolved, never 0 while moving);
    slope_angle rad and slope_heading rad of the landing site (LAND only, else 0).
    """
    position: tuple
    yaw: float
    speed: float = 0.0
    slope_angle: float = 0.0
    slope_heading: float = 0.0


@dataclasses.dataclass(frozen=True)
class Transition:
    source: Mode
    target: Mode
    reason: str
    time: float

    @property
    def text(self):
        return f'{self.source.name} -> {self.target.name}'


@dataclasses.dataclass(frozen=True)
class GoalEvent:
    """A goal ended. key: the caller's handle; goal_id 0 for a refused goal."""
    key: object
    goal_id: int
    goal_type: GoalType
    outcome: GoalOutcome
    reason: str
    final_mode: Mode
    final_position: tuple
    elapsed: float


@dataclasses.dataclass(frozen=True)
class GoalFeedback:
    key: object
    goal_id: int
    distance_to_target: float   # m (horizontal for DRIVE_TO)
    elapsed: float              # s since the goal started


@dataclasses.dataclass(frozen=True)
class TickOutput:
    """Everything the node publishes for one tick (see the Mode message for the meaning)."""
    now: float
    mode: Mode
    previous_mode: Mode
    arm_configuration: ArmConfiguration
    arm_detail: str
    transform_step: str
    last_transition: str
    last_transition_reason: str
    fault: str
    goal_id: int
    setpoint: Setpoint
    fold_target: tuple          # (4,) rad
    lock_engage: tuple          # (4,) bool
    rotors_enabled: bool
    drive_enabled: bool
    land_stage: LandStage
    goal_status: GoalStatus
    transitions: tuple          # Transition objects of this tick
    events: tuple               # GoalEvent objects of this tick
    feedback: GoalFeedback = None
    rotors_held_idle: bool = False   # Mode.rotors_held_idle

    @property
    def name(self):
        return self.mode.name


def classify_arms(sample, now, folded_angles, tolerance, timeout):
    """(ArmConfiguration, detail) from servo feedback at time ``now`` (s).

    UNKNOWN without feedback, with feedback older than ``timeout`` s or contradicting itself;
    MOVING when a pin is not engaged or the arms are locked in a mixed configuration; UNFOLDED or
    FOLDED when every pin is engaged and every arm is within ``tolerance`` rad of 0 or of its
    folded angle.
    """
    if sample is None:
        return ArmConfiguration.UNKNOWN, 'no servo feedback'
    age = now - sample.stamp
    if age > timeout + TIME_EPS:
        return ArmConfiguration.UNKNOWN, f'servo feedback {age:.3f} s old'
    bad = sample.contradiction()
    if bad:
        return ArmConfiguration.UNKNOWN, f'pin {bad} reported engaged and retracted'
    # Plain floats and bools (tolist) instead of numpy reductions: the same comparisons, but
    # this runs every tick and numpy's per-call overhead dominates on four elements.
    engaged = sample.pin_engaged.tolist()
    loose = [ARM_NAMES[i] for i in range(4) if not engaged[i]]
    if loose:
        return ArmConfiguration.MOVING, f'pin {"+".join(loose)} not engaged'
    angles = sample.fold_angle.tolist()
    if all(abs(a) <= tolerance for a in angles):
        return ArmConfiguration.UNFOLDED, ''
    if all(abs(a - f) <= tolerance for a, f in zip(angles, folded_angles, strict=True)):
        return ArmConfiguration.FOLDED, ''
    return ArmConfiguration.MOVING, 'arms locked in a mixed configuration'


@dataclasses.dataclass
class _Active:
    """The running goal (internal, mutable)."""
    key: object
    goal_id: int
    goal: object
    started: float
    setpoint: Setpoint
    horizontal: bool = False      # distance measured in the horizontal plane (DRIVE_TO)
    hover_since: float = None     # HOVER: time the hold position was reached


class ModeMachine:
    """The FSM core (see module docstring). One instance per robot; not thread-safe."""

    def __init__(self, config, table=TABLE):
        self.config = config
        self.table = table
        self.land_detector = LandDetector(config.land)
        self.sequencer = TransformSequencer(config.sequencer)
        self.mode = Mode.STATIC
        self.previous_mode = Mode.STATIC
        self.last_transition = ''
        self.last_transition_reason = ''
        self.fault = ''
        self.goal_id = 0
        self._active = None
        self._pending = None          # (key, Goal) waiting for its start_time
        self._cancel = []             # keys to cancel at the next tick
        self._purpose = None          # mode a running TRANSFORM leads to
        self._mode_since = 0.0
        self._setpoint = None
        self._now = None
        self._inp = None
        self._land = None
        self._arms = (ArmConfiguration.UNKNOWN, 'no tick yet')
        self._events = []
        self._transitions = []
        self._moved = False
        self._last_goal_ended = False
        self._rotor_lockout = False   # an in-flight arm fault idled the rotors: until a new goal

    # -- goals (called between ticks) ---------------------------------------------------------
    def submit_goal(self, key, goal):
        """Queue ``goal`` (a Goal) under the caller's ``key``; it starts at its start_time.

        Raises GoalRefused (state unchanged) for an invalid goal or while another goal is still
        waiting for its start time.
        """
        checked = validate_goal(goal, self.config.limits)
        if self._pending is not None:
            raise GoalRefused('start_time', f'goal {self._pending[0]!r} is still waiting for its '
                              f'start_time ({self._pending[1].start_time:g} s); one waiting goal '
                              'at a time')
        self._pending = (key, checked)
        return checked

    def cancel_goal(self, key):
        """Ask to cancel the goal ``key`` (pending or active); takes effect at the next tick.

        Returns False if no such goal is pending or active."""
        known = (self._pending is not None and self._pending[0] == key) or (
            self._active is not None and self._active.key == key)
        if known and key not in self._cancel:
            self._cancel.append(key)
        return known

    @property
    def active_key(self):
        return None if self._active is None else self._active.key

    @property
    def pending_key(self):
        return None if self._pending is None else self._pending[0]

    # -- the tick -----------------------------------------------------------------------------
    def tick(self, now, inputs):
        """Advance to simulation time ``now`` (s) with ``inputs`` (TickInput) -> TickOutput."""
        now = _scalar('now', now)
        if self._now is not None and now < self._now:
            raise InputError(f'now = {now:.9f} s is before the previous tick ({self._now:.9f} s); '
                             'time must not go backwards')
        if not isinstance(inputs, TickInput):
            raise InputError(f'inputs must be a TickInput, got {type(inputs).__name__}')
        first = self._now is None
        if first and inputs.servo is None:
            raise InputError('servo: the first tick needs servo feedback to set the arm hold '
                             'targets')
        # Run the land detector before touching any state, so a bad input changes nothing.
        land = self.land_detector.update(now, inputs.wheel_contact, inputs.suspension_stroke,
                                         inputs.velocity[2], inputs.height_above_ground,
                                         inputs.body_rate)
        self._now, self._inp, self._land = now, inputs, land
        self._events, self._transitions, self._moved = [], [], False
        seq = self.config.sequencer
        self._arms = classify_arms(inputs.servo, now, seq.folded_angles, seq.fold_angle_tolerance,
                                   seq.servo_feedback_timeout)
        if first:
            self.sequencer.initialise_hold(inputs.servo)
            self._setpoint = self._hold_here()
            self._mode_since = now
            self._initial_mode()

        report = None
        self._process_cancels()
        if not self._moved:
            report = self._activate_pending()
        if self.sequencer.running and report is None:
            report = self.sequencer.update(now, inputs.servo, on_ground=self._on_ground(),
                                           stationary=self._stationary())
        if not self._moved:
            self._step_mode(report)
        self._supervise()
        return self._output(report)

    def external_fault(self, reason):
        """A fault found outside the core (plant stream lost, bad message): latch it, abort the
        goals and go to the safe state of the current mode (ground: stop, hold, re-lock; air:
        hover, or keep landing; never unlock).

        Returns (TickOutput at the last tick's time, or None before the first tick; the
        GoalEvents of the goals it aborted)."""
        self.fault = reason
        self._events, self._transitions, self._moved = [], [], False
        if self._now is None:
            if self._pending is not None:
                key, goal = self._pending
                self._pending = None
                self._events.append(GoalEvent(key, 0, goal.goal_type, GoalOutcome.ABORTED,
                                              reason, self.mode, (math.nan,) * 3, 0.0))
            return None, tuple(self._events)
        self._drop_pending(GoalOutcome.ABORTED, reason)
        report = None
        if self.mode == Mode.TRANSFORM:
            report = self.sequencer.abort(self._now, self._inp.servo, reason)
            self._purpose = None
            self._go(Mode.STATIC, f'fault: {reason}', self._hold_here())
        elif self.mode == Mode.DRIVE:
            self._go(Mode.STATIC, f'fault: {reason}', self._hold_here())
        elif self.mode == Mode.TAKEOFF:
            self._go(Mode.LANDING, f'fault: {reason}', self._hold_here())
        elif self.mode in (Mode.FLYING, Mode.TRAJECTORY_PLANNING):
            self._go(Mode.HOVERING, f'fault: {reason}', self._hold_here())
        self._finish(GoalOutcome.ABORTED, reason)
        out = self._output(report)
        return out, out.events

    # -- internals: helpers -------------------------------------------------------------------
    def _go(self, target, reason, setpoint=None):
        self.table.check(self.mode, target)
        self._transitions.append(Transition(self.mode, target, reason, self._now))
        self.previous_mode, self.mode = self.mode, target
        self.last_transition = f'{self.previous_mode.name} -> {target.name}'
        self.last_transition_reason = reason
        self._mode_since = self._now
        self._moved = True
        if setpoint is not None:
            self._setpoint = setpoint

    def _finish(self, outcome, reason):
        a = self._active
        if a is None:
            return
        self._events.append(GoalEvent(
            key=a.key, goal_id=a.goal_id, goal_type=a.goal.goal_type, outcome=outcome,
            reason=reason, final_mode=self.mode,
            final_position=tuple(float(v) for v in self._inp.position),
            elapsed=self._now - a.started))
        self._active = None
        self._last_goal_ended = True

    def _drop_pending(self, outcome, reason):
        if self._pending is None:
            return
        key, goal = self._pending
        self._pending = None
        self._events.append(GoalEvent(key, 0, goal.goal_type, outcome, reason, self.mode,
                                      tuple(float(v) for v in self._inp.position), 0.0))

    def _set_fault(self, text):
        if not self.fault:
            self.fault = text

    def _hold_here(self):
        return Setpoint(position=tuple(float(v) for v in self._inp.position), yaw=self._inp.yaw)

    def _speed(self):
        return _norm(self._inp.velocity)

    def _on_ground(self):
        """Pins may come out: the land detector says LANDED and every wheel touches now."""
        return self._land.landed and self._land.wheels_in_contact == 4

    def _stationary(self):
        return self._speed() < self.config.sequencer.standstill_speed

    def _all_locked(self):
        """Every pin reports engaged in fresh, consistent feedback."""
        servo = self._inp.servo
        return (self._arms[0] != ArmConfiguration.UNKNOWN and servo is not None
                and all(servo.pin_engaged.tolist()))

    def _arrived(self, setpoint, horizontal):
        mis = self.config.mission
        delta = self._inp.position - np.asarray(setpoint.position)
        if horizontal:
            return (_norm(delta[:2]) <= mis.drive_arrival_tolerance
                    and self._speed() <= mis.drive_arrival_speed)
        return (_norm(delta) <= mis.arrival_tolerance
                and self._speed() <= mis.arrival_speed)

    def _goal_setpoint(self, goal):
        """The setpoint a goal aims at (see landair_fsm.goals for the geometry)."""
        mis = self.config.mission
        x, y, z = goal.target
        t = goal.goal_type
        if t == GoalType.DRIVE_TO:
            return Setpoint((x, y, z), goal.yaw, goal.speed or mis.default_drive_speed)
        if t == GoalType.TAKEOFF:
            p = self._inp.position
            return Setpoint((float(p[0]), float(p[1]), self._inp.terrain_height + goal.altitude),
                            self._inp.yaw, goal.speed or mis.default_climb_speed)
        if t == GoalType.LAND:
            return Setpoint((x, y, z), goal.yaw, goal.speed or mis.default_flight_speed,
                            goal.slope_angle, goal.slope_heading)
        if t == GoalType.HOVER and goal.altitude == 0.0:
            return self._hold_here()
        return Setpoint((x, y, z + goal.altitude), goal.yaw,
                        goal.speed or mis.default_flight_speed)

    # -- internals: the steps of a tick -------------------------------------------------------
    def _initial_mode(self):
        if self.config.mission.initial_mode != 'HOVERING':
            return
        config, detail = self._arms
        if config != ArmConfiguration.UNFOLDED:
            self._set_fault(f'initial_mode HOVERING needs arms unfolded and locked, feedback says '
                            f'{config.name} {detail}'.strip())
            return
        self._go(Mode.HOVERING, 'initial_mode HOVERING (run starts in the air)', self._hold_here())

    def _process_cancels(self):
        for key in self._cancel:
            if self._pending is not None and self._pending[0] == key:
                self._drop_pending(GoalOutcome.ABORTED, 'canceled before its start_time')
            elif self._active is not None and self._active.key == key:
                self._cancel_active()
        self._cancel = []

    def _cancel_active(self):
        reason = 'canceled by the client'
        if self.mode == Mode.DRIVE:
            self._go(Mode.STATIC, reason, self._hold_here())
        elif self.mode == Mode.TRANSFORM:
            self._purpose = Mode.STATIC   # finish the transform to a locked configuration
        elif self.mode == Mode.TAKEOFF:
            self._go(Mode.LANDING, reason, self._hold_here())
        elif self.mode in (Mode.FLYING, Mode.TRAJECTORY_PLANNING):
            self._go(Mode.HOVERING, reason, self._hold_here())
        self._finish(GoalOutcome.ABORTED, reason)

    def _activate_pending(self):
        """Start the waiting goal if its start_time has come; return a sequencer report if the
        goal started a transform."""
        if self._pending is None or self._now < self._pending[1].start_time - TIME_EPS:
            return None
        key, goal = self._pending
        self._pending = None
        refusal = self._refusal(goal)
        if refusal:
            self._events.append(GoalEvent(key, 0, goal.goal_type, GoalOutcome.REFUSED, refusal,
                                          self.mode, tuple(float(v) for v in self._inp.position),
                                          0.0))
            return None
        self.goal_id += 1
        self._finish(GoalOutcome.ABORTED, f'replaced by goal {self.goal_id}')
        self.fault = ''
        self._rotor_lockout = False
        t = goal.goal_type
        self._active = _Active(key=key, goal_id=self.goal_id, goal=goal, started=self._now,
                               setpoint=self._goal_setpoint(goal),
                               horizontal=t == GoalType.DRIVE_TO)
        return self._start(self._active)

    def _refusal(self, goal):
        """Why ``goal`` makes no sense in the current state, or '' if it may start."""
        mode, t = self.mode, goal.goal_type
        arms, detail = self._arms
        here = f'{t.name} is not allowed in {mode.name}'
        if mode == Mode.TRANSFORM:
            return (f'{here}: a transform is in progress ({self.sequencer.step.text}); wait for '
                    'it to finish')
        if t in (GoalType.DRIVE_TO, GoalType.TAKEOFF):
            if mode in AIRBORNE_MODES:
                return (f'{here}: airborne; ' + ('land first' if t == GoalType.DRIVE_TO else
                                                 'already flying'))
            if arms == ArmConfiguration.UNKNOWN:
                return f'{here} now: arm state unknown ({detail})'
            # A transform waits (pins in) for the robot to settle on the ground; see sequencer.
            if not self._needs_transform(goal) and not self._all_locked():
                return f'{here} now: {detail}; every pin must be engaged'
            return ''
        if t == GoalType.FLY_TO and mode not in (Mode.HOVERING, Mode.FLYING):
            return f'{here}: ' + self._air_hint(mode)
        if t == GoalType.HOVER and mode not in (Mode.HOVERING, Mode.FLYING,
                                                Mode.TRAJECTORY_PLANNING):
            return f'{here}: ' + self._air_hint(mode)
        if t == GoalType.LAND and mode != Mode.HOVERING:
            return f'{here}: LAND starts from HOVERING; ' + self._air_hint(mode)
        return ''

    @staticmethod
    def _air_hint(mode):
        if mode in (Mode.STATIC, Mode.DRIVE):
            return 'on the ground, send TAKEOFF first'
        if mode == Mode.TAKEOFF:
            return 'takeoff in progress, wait for it to succeed'
        if mode == Mode.FLYING:
            return 'flying to a target, wait for HOVERING'
        return 'landing in progress'

    def _needs_transform(self, goal):
        arms = self._arms[0]
        if goal.goal_type == GoalType.TAKEOFF:
            return arms != ArmConfiguration.UNFOLDED
        return self.config.mission.drive_fold_arms and arms != ArmConfiguration.FOLDED

    def _start_transform(self, direction, purpose, reason):
        self._purpose = purpose
        self._go(Mode.TRANSFORM, reason, self._hold_here())
        self.sequencer.start(self._now, direction, self._inp.servo)
        return self.sequencer.update(self._now, self._inp.servo, on_ground=self._on_ground(),
                                     stationary=self._stationary())

    def _start(self, active):
        goal, t, mode = active.goal, active.goal.goal_type, self.mode
        gid = f'goal {active.goal_id} {t.name}'
        if t == GoalType.DRIVE_TO:
            if mode == Mode.DRIVE:
                self._setpoint = active.setpoint
                return None
            if self._needs_transform(goal):
                return self._start_transform(Direction.FOLD, Mode.DRIVE,
                                             f'{gid}: fold the arms before driving')
            self._go(Mode.DRIVE, f'{gid}: every pin engaged', active.setpoint)
        elif t == GoalType.TAKEOFF:
            if self._needs_transform(goal):
                return self._start_transform(Direction.UNFOLD, Mode.TAKEOFF,
                                             f'{gid}: unfold the arms before takeoff')
            self._go(Mode.TAKEOFF, f'{gid}: arms unfolded and locked', active.setpoint)
        elif t == GoalType.FLY_TO:
            if mode == Mode.HOVERING:
                self._go(Mode.FLYING, gid, active.setpoint)
            else:
                self._setpoint = active.setpoint
        elif t == GoalType.HOVER:
            if goal.altitude == 0.0:
                active.hover_since = self._now
                if mode == Mode.HOVERING:
                    self._setpoint = active.setpoint
                else:
                    self._go(Mode.HOVERING, f'{gid}: hold the current position', active.setpoint)
            elif mode == Mode.HOVERING:
                self._go(Mode.FLYING, f'{gid}: fly to the hover position', active.setpoint)
            elif mode == Mode.FLYING:
                self._setpoint = active.setpoint
            else:
                self._go(Mode.HOVERING, f'{gid}: abort the landing, hover', active.setpoint)
        elif t == GoalType.LAND:
            self._go(Mode.TRAJECTORY_PLANNING, gid, active.setpoint)
        return None

    def _step_mode(self, report):
        """Mode logic of one tick: guards that move the machine on (one transition at most)."""
        mode, land, a = self.mode, self._land, self._active
        cfg, mis = self.config, self.config.mission
        if mode == Mode.TRANSFORM and report is not None:
            if report.status == SeqStatus.FAILED:
                self.fault = report.fault
                self._purpose = None
                self._go(Mode.STATIC, f'transform failed: {report.fault}', self._hold_here())
                self._finish(GoalOutcome.FAILED, report.fault)
            elif report.status == SeqStatus.DONE:
                self._after_transform()
        elif mode == Mode.DRIVE:
            if a is not None and self._arrived(a.setpoint, horizontal=True):
                self._go(Mode.STATIC, f'goal {a.goal_id} DRIVE_TO: target reached',
                         self._hold_here())
                self._finish(GoalOutcome.SUCCEEDED, 'target reached')
        elif mode == Mode.TAKEOFF:
            if land.above_takeoff_height:
                self._go(Mode.FLYING, f'above takeoff_height {cfg.land.takeoff_height:g} m')
            elif self._now - self._mode_since > mis.takeoff_timeout + TIME_EPS:
                text = (f'TAKEOFF: not above {cfg.land.takeoff_height:g} m after '
                        f'{mis.takeoff_timeout:g} s')
                self.fault = text
                self._go(Mode.LANDING, text, self._hold_here())
                self._finish(GoalOutcome.FAILED, text)
        elif mode == Mode.FLYING:
            if self._arrived(self._setpoint, horizontal=False):
                self._go(Mode.HOVERING, 'target reached')
                if a is not None and a.goal.goal_type == GoalType.HOVER:
                    a.hover_since = self._now
                elif a is not None:
                    self._finish(GoalOutcome.SUCCEEDED, 'target reached, hovering')
        elif mode == Mode.HOVERING:
            if a is not None and a.goal.goal_type == GoalType.HOVER:
                if a.hover_since is None and self._arrived(a.setpoint, horizontal=False):
                    a.hover_since = self._now
                if (a.hover_since is not None and a.goal.hover_time > 0.0
                        and self._now - a.hover_since >= a.goal.hover_time - TIME_EPS):
                    self._finish(GoalOutcome.SUCCEEDED, f'hovered {a.goal.hover_time:g} s')
        elif mode == Mode.TRAJECTORY_PLANNING:
            if self._inp.height_above_ground < mis.landing_handover_height:
                self._go(Mode.LANDING, f'below landing_handover_height '
                         f'{mis.landing_handover_height:g} m')
        elif mode == Mode.LANDING:
            if land.landed:
                self._go(Mode.STATIC, 'touchdown (land detector LANDED)', self._hold_here())
                if a is not None and a.goal.goal_type == GoalType.LAND:
                    self._finish(GoalOutcome.SUCCEEDED, 'landed')

    def _after_transform(self):
        arms, detail = self._arms
        purpose, self._purpose = self._purpose, None
        a = self._active
        if purpose == Mode.DRIVE and a is not None:
            if arms == ArmConfiguration.FOLDED:
                self._go(Mode.DRIVE, 'arms folded and locked', a.setpoint)
                return
            text = f'fold finished but arms are {arms.name} ({detail})'
        elif purpose == Mode.TAKEOFF and a is not None:
            if arms == ArmConfiguration.UNFOLDED:
                self._go(Mode.TAKEOFF, 'arms unfolded and locked', self._goal_setpoint(a.goal))
                a.setpoint = self._setpoint
                return
            text = f'unfold finished but arms are {arms.name} ({detail})'
        else:
            self._go(Mode.STATIC, 'transform finished (goal canceled)', self._hold_here())
            return
        self.fault = text
        self._go(Mode.STATIC, text, self._hold_here())
        self._finish(GoalOutcome.FAILED, text)

    def _supervise(self):
        """Safety rules checked from feedback every tick, whatever the mode logic did."""
        arms, detail = self._arms
        if self.mode in AIRBORNE_MODES and arms != ArmConfiguration.UNFOLDED:
            # Latched: the rotors stay idle even once the arms read locked again (the robot may
            # be lying on the ground by then); only a new goal, the user's decision, clears it.
            self._rotor_lockout = True
            self._set_fault(f'{self.mode.name}: arms not unfolded and locked ({arms.name}'
                            f'{", " + detail if detail else ""}); rotors held at idle until a '
                            'new goal')
        if self.mode == Mode.DRIVE and not self._all_locked():
            text = f'DRIVE: {detail or arms.name}; stopped, driving needs every pin engaged'
            self.fault = text
            if not self._moved:
                self._go(Mode.STATIC, text, self._hold_here())
                self._finish(GoalOutcome.FAILED, text)

    def _output(self, report):
        if report is not None and report.status in (SeqStatus.RUNNING, SeqStatus.DONE,
                                                    SeqStatus.FAILED):
            command = report.command
        else:
            command = self.sequencer.hold_command()
        step = report.step_text if report is not None else ''
        locks = tuple(map(bool, command.lock_engage))
        if not all(locks) and not (self.mode == Mode.TRANSFORM and self._on_ground()
                                   and self.sequencer.running):
            # Interlock: unreachable by design; if it is ever reached, lock and say so.
            locks = (True,) * 4
            self._set_fault(f'interlock: pins commanded out in {self.mode.name} off the ground; '
                            'forced in')
        arms, detail = self._arms
        a = self._active
        feedback = None
        if a is not None:
            delta = self._inp.position - np.asarray(a.setpoint.position)
            if a.horizontal:
                delta = delta[:2]
            feedback = GoalFeedback(a.key, a.goal_id, _norm(delta),
                                    self._now - a.started)
        if a is not None:
            status = GoalStatus.ACTIVE
        elif self._pending is not None:
            status = GoalStatus.PENDING
        else:
            status = GoalStatus.FINISHED if self._last_goal_ended else GoalStatus.NONE
        return TickOutput(
            now=self._now, mode=self.mode, previous_mode=self.previous_mode,
            arm_configuration=arms, arm_detail=detail,
            transform_step=step if self.mode == Mode.TRANSFORM else '',
            last_transition=self.last_transition,
            last_transition_reason=self.last_transition_reason, fault=self.fault,
            goal_id=self.goal_id, setpoint=self._setpoint,
            fold_target=tuple(map(float, command.fold_target)), lock_engage=locks,
            rotors_enabled=(self.mode in AIRBORNE_MODES and arms == ArmConfiguration.UNFOLDED
                            and not self._rotor_lockout),
            rotors_held_idle=self._rotor_lockout,
            drive_enabled=self.mode == Mode.DRIVE and self._all_locked(),
            land_stage=self._land.stage, goal_status=status,
            transitions=tuple(self._transitions), events=tuple(self._events), feedback=feedback)
