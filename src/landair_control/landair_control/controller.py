"""The controller core used by the controller node and by pure-Python closed loops. Pure: no rclpy.

``Controller.step(now, dt, state, mode, setpoint, trajectory) -> ActuatorInput`` for one control
period. ``state`` is PlantOutput-like (attributes of landair_sim.plant.PlantOutput), ``mode`` a
landair_model.modes.Mode, ``setpoint`` a Setpoint (the Mode message's setpoint fields), trajectory
a TrajectoryRef or None. Time and step size are arguments; nothing reads a clock.

Laws by mode (kind 'fusion' or 'pid'):

- Safety rule first: the rotors stay at idle unless the mode is airborne (landair_model.modes.
  AIRBORNE_MODES) and all arms are unfolded (|fold| <= arm_tolerance) with their pins engaged.
- STATIC, TRANSFORM: rotors idle, wheels stopped, brake on. DRIVE: pure pursuit along the straight
  path from where the goal started to its target, then brake.
- TAKEOFF, FLYING, HOVERING: cascade PID to the setpoint (both kinds; fusion adds the
  ground-effect compensation of the rotor speeds).
- TRAJECTORY_PLANNING, LANDING, fusion: the cascade's position/velocity loops track the JLT
  trajectory with its velocity and acceleration as feedforward; in LANDING below ``lqr_height``
  the LQR (lqr.py) takes over height and attitude: the horizontal loops give the thrust direction,
  the trajectory the height reference, the flat outputs the body-rate reference, the planned
  thrust divided by each rotor's ground-effect ratio the feedforward. Past the trajectory's end
  (no contact yet, e.g. a tracking lag) the reference moves on along the final velocity, the
  approach along the slope normal at the touchdown speed, for at most ``overrun_time``, and the
  final acceleration fades out over ``overrun_fade`` (kept, it would accelerate the robot down
  the slope, since with the thrust along the normal nothing balances g sin(angle) in the air).
  Without a trajectory (none received yet, or a fault landing) fusion descends like the baseline.
- TRAJECTORY_PLANNING, LANDING, pid: the cascade flies to the touchdown point (setpoint + ride
  height straight up), descending only when nearly above it, at a descent speed reduced near the
  ground (height-scheduled, no ground-effect model, level attitude: no slope alignment).
- fusion, disturbance observer (``fusion_observer_time``, ``external_force``): on every
  airborne step without wheel contact the external force is estimated from the accelerometer
  (state.specific_force) minus the thrust of the measured rotor speeds, low-passed; the
  landing laws subtract it / m from the acceleration they command. On slopes up to
  ``fusion_blend_max_slope`` the horizontal feedback fades out over the plan's last
  2 x ``fusion_attitude_blend`` s (none in the last ``fusion_attitude_blend`` s), so the
  attitude reaches the plan's touchdown attitude at touchdown.
- Contact: from the first wheel contact the integrators hold. fusion (its plan puts all four
  wheels down together with the attitude of the slope): the collective ramps in
  ``fusion_contact_ramp_time`` down to ``fusion_contact_collective`` m g; the LQR with the gain
  of the wheels in contact holds the slope's attitude (the goal's slope normal) at the heading
  the robot has now, its height and yaw errors zeroed (the ground carries the robot and the
  tires hold its heading); once all four wheels have been down together and at least three
  are, with the roll/pitch rate below ``fusion_touchdown_rate`` for ``fusion_settle_time``, the
  collective ramps to zero over ``fusion_release_time``; then touchdown, once the CoM is also
  slower than ``fusion_settle_speed`` (until then the LQR stays on at zero collective: a robot
  sliding on its tires is not yet at rest). pid (level, so on a slope the uphill axle touches
  first): the collective ramps over ``pid_contact_ramp_time``
  down to ``pid_contact_collective`` of hover, the position loops stop and the rate loop
  lowers the wheels still in the air at ``pid_lowering_rate`` about the wheels that touch
  (from the contact flags alone: no slope knowledge). On a 30 deg slope the rotors cannot hold
  that rate to the end (with the collective low enough for the front wheels not to slide, the
  gravity moment about them exceeds the differential thrust), so the downhill axle still hits
  rotating at ~1.6 rad/s. pid touchdown therefore needs all four wheels in contact *and* a
  roll/pitch rate below ``pid_touchdown_rate`` (PX4's land detector rule): until then the rate
  loop brakes the rotation (why, and what cutting the rotors earlier did: control README,
  "Landing on 30 deg"). At touchdown the rotors go to idle, latched until the goal or the mode
  changes.
- Brake: ``hold_brake`` whenever the wheels are not driven (flight, landing, touchdown,
  parked; below the lock-up of a loaded wheel on 30 deg, see ControllerConfig); the safe
  command applies the full brake.
"""
from dataclasses import dataclass, field
import math

import numpy as np

from landair_control import flatness
from landair_control.drive import DriveConfig, PurePursuit
from landair_control.lqr import LqrConfig, LqrController, LqrModelParams
from landair_control.mixer import Mixer
from landair_control.pid import Cascade, CascadeConfig
from landair_control.segments import JerkSegments, end_floats, sample_floats
from landair_model.modes import AIRBORNE_MODES, Mode
from landair_model import aero, geometry
from landair_model.checks import fields_in_ranges, positive_fields
from landair_model.commands import DRIVE_WHEEL_SPEED, ActuatorInput
from landair_model.params import described

KINDS = ('fusion', 'pid')
_ZERO3 = (0.0, 0.0, 0.0)


class ControllerConfigError(ValueError):
    """A controller parameter is outside its allowed range (the message names it)."""


class ControllerInputError(ValueError):
    """A step input (state, mode, setpoint, trajectory, dt) is malformed or non-finite."""


@dataclass(frozen=True)
class Setpoint:
    """Active setpoint (landair_msgs/Mode fields): position (3,) m odom (for LAND the touchdown
    point on the terrain), yaw rad, speed m/s (0 = default), slope_angle rad, slope_heading rad,
    goal_id (0 = none), rotors_held_idle (the FSM holds the rotors idle after an in-flight arm
    fault, Mode.rotors_held_idle)."""

    position: tuple = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    speed: float = 0.0
    slope_angle: float = 0.0
    slope_heading: float = 0.0
    goal_id: int = 0
    rotors_held_idle: bool = False

    def __post_init__(self):
        pos = tuple(float(v) for v in self.position)
        if len(pos) != 3 or not all(math.isfinite(v) for v in pos):
            raise ControllerInputError(f'setpoint.position must be 3 finite numbers, got '
                                       f'{self.position!r}')
        object.__setattr__(self, 'position', pos)
        for name in ('yaw', 'speed', 'slope_angle', 'slope_heading'):
            v = getattr(self, name)
            if not math.isfinite(v):
                raise ControllerInputError(f'setpoint.{name} must be finite, got {v!r}')


@dataclass(frozen=True)
class StateView:
    """The part of a plant state the controller and planner read (PlantOutput-like), built by
    the nodes from landair_msgs/PlantState. Arrays as in landair_sim.plant.PlantOutput: t s,
    step, position (3,) m, quaternion (4,) xyzw, velocity_world (3,) m/s,
    angular_velocity_body (3,) rad/s, arm_fold_angle (4,) rad, lock_pin (4,), rotor_speed (4,)
    rad/s, rotor_height (4,) m, wheel_contact (4,) bool, height_above_ground m, terrain_height m,
    terrain_normal (3,); specific_force (3,) m/s^2 body (the accelerometer: every force but
    gravity, over the mass; None = not measured: fusion's disturbance observer then rests)."""

    t: float
    step: int
    position: np.ndarray
    quaternion: np.ndarray
    velocity_world: np.ndarray
    angular_velocity_body: np.ndarray
    arm_fold_angle: np.ndarray
    lock_pin: np.ndarray
    rotor_speed: np.ndarray
    rotor_height: np.ndarray
    wheel_contact: np.ndarray
    height_above_ground: float
    terrain_height: float
    terrain_normal: np.ndarray
    specific_force: np.ndarray = None


@dataclass(frozen=True)
class TrajectoryRef:
    """A trajectory in force: segments (JerkSegments), start_time s (simulation time of t = 0),
    revision, goal_id, yaw rad (heading along it)."""

    segments: JerkSegments
    start_time: float
    revision: int = 1
    goal_id: int = 0
    yaw: float = 0.0

    def __post_init__(self):
        if not isinstance(self.segments, JerkSegments):
            raise ControllerInputError('trajectory.segments must be JerkSegments')
        if not math.isfinite(self.start_time):
            raise ControllerInputError(f'trajectory.start_time must be finite, got '
                                       f'{self.start_time!r}')


@dataclass(frozen=True)
class ControllerConfig:
    """kind 'fusion' | 'pid'; idle_rotor_speed rad/s; arm_tolerance rad; pin_engaged_min 1;
    lqr_height m (fusion uses the LQR below it in LANDING); ride_height m (CoM above ground on
    the wheels; None = from the plant geometry); landing_speed m/s and landing_final_speed m/s
    (pid descent, fast and near the ground), landing_slow_height m (above the touchdown height,
    where the descent slows down), landing_align_radius m (pid descends only within it of the
    target, full speed within a fifth of it); fusion_contact_ramp_time s and pid_contact_ramp_time
    s (collective ramp-down after the first contact); pid_contact_collective (fraction of the
    hover collective the pid keeps while wheels are still in the air); pid_lowering_rate rad/s
    (rate at which it lowers them); pid_touchdown_rate rad/s (pid: all four wheels in contact
    count as touchdown only once the roll/pitch rate is below it, PX4's land detector rule);
    fusion_contact_collective (fraction of the hover weight m g the fusion collective ramps down
    to in fusion_contact_ramp_time after the first contact and keeps, with the LQR's attitude
    authority, until the robot has settled); fusion_touchdown_rate rad/s and fusion_settle_time
    s (fusion has settled once all four wheels have touched and the roll/pitch rate stays below
    the rate for the settle time); fusion_release_time s (then the collective ramps from the
    contact level to zero, the LQR still on, before rotors idle); fusion_settle_speed m/s (the
    rotors idle, touchdown, only once the CoM is also slower than this; until then the LQR
    stays on at zero collective); overrun_time s and overrun_fade s (behaviour past the
    trajectory's end); feedforward_lead s (the acceleration and jerk feedforward are taken this
    far ahead on the trajectory, for the motor and attitude lag); fusion_observer_time s (time
    constant of fusion's disturbance-force observer, see ``Controller.external_force``; 0 =
    off); hold_brake (brake command, fraction of the plant's brake_torque_max, whenever the
    wheels are not driven: in flight, at touchdown and parked; the safe command keeps the full
    brake); fusion_attitude_blend s (from 2 x this before the plan's end fusion's horizontal
    feedback fades out linearly, and over the last this long of the plan and past its end there
    is none, so the thrust direction and the attitude reach the plan's touchdown attitude at the
    touchdown instant; 0 = never; the disturbance observer's compensation stays);
    fusion_blend_max_slope rad (that fade only on slopes up to this; on steeper ones the
    horizontal loops stay on until contact); fusion_lean_release s (on those steeper slopes,
    over the plan's last this long, the observer's compensation of the cross-slope part of the
    force fades out linearly; the along-slope and vertical parts are kept; 0 = never).

    Why these rules and defaults (the settled-touchdown rule, the brake below lock-up, the
    observer's 0.3 s, the settle speed, the fade and its slope limit, the lean release) and what
    each changed in the experiments: landair_control README, "Landing on 30 deg" and the three
    "Issue 18" sections."""

    kind: str = 'fusion'
    cascade: CascadeConfig = field(default_factory=CascadeConfig)
    lqr: LqrConfig = field(default_factory=LqrConfig)
    drive: DriveConfig = None
    idle_rotor_speed: float = described(0.0, 'rotor speed commanded at idle', 'rad/s')
    arm_tolerance: float = described(
        0.02, 'an arm counts as unfolded within this fold angle of 0', 'rad')
    pin_engaged_min: float = described(0.99, 'lock-pin travel (0..1) counted as engaged')
    lqr_height: float = described(
        1.0, 'fusion: height above ground below which the LQR flies LANDING', 'm')
    ride_height: float = None
    landing_speed: float = described(0.8, 'pid: descent speed', 'm/s')
    landing_final_speed: float = described(0.3, 'pid: descent speed near the ground', 'm/s')
    landing_slow_height: float = described(
        1.0, 'pid: height above touchdown where the descent slows down', 'm')
    landing_align_radius: float = described(
        1.0, 'pid: descends only within this distance of the target', 'm')
    fusion_contact_ramp_time: float = described(
        0.05, 'fusion: collective ramp-down after the first contact', 's')
    fusion_contact_collective: float = described(
        0.2, 'fusion: collective kept after contact, fraction of m g')
    fusion_touchdown_rate: float = described(
        0.35, 'fusion: settled once all wheels touch and |roll/pitch rate| < this', 'rad/s')
    fusion_settle_time: float = described(
        0.1, 'fusion: the rate must stay below that this long (PX4 land detector)', 's')
    fusion_settle_speed: float = described(
        0.3, 'fusion: rotors idle only once the CoM is slower than this', 'm/s')
    fusion_release_time: float = described(
        0.3, 'fusion: collective ramp from the contact level to zero', 's')
    pid_contact_ramp_time: float = described(
        0.5, 'pid: collective ramp-down after the first contact', 's')
    pid_contact_collective: float = described(
        0.4, 'pid: collective kept while wheels are in the air, of hover')
    pid_lowering_rate: float = described(
        0.3, 'pid: rate at which it lowers the wheels still in the air', 'rad/s')
    pid_touchdown_rate: float = described(
        0.35, 'pid: touchdown needs |roll/pitch rate| below this', 'rad/s')
    overrun_time: float = described(
        1.0, "past the plan's end the reference moves on for at most this long", 's')
    overrun_fade: float = described(
        0.3, "past the plan's end its final acceleration fades out over this", 's')
    feedforward_lead: float = described(
        0.08, 'acceleration and jerk feedforward taken this far ahead on the plan', 's')
    fusion_observer_time: float = described(
        0.3, 'fusion: disturbance-observer time constant (0 = off)', 's')
    hold_brake: float = described(
        0.75, 'brake when the wheels are not driven, fraction of brake_torque_max')
    fusion_attitude_blend: float = described(
        0.3, "fusion: horizontal feedback fades out over the plan's last 2x this", 's')
    fusion_blend_max_slope: float = described(
        0.28, 'fusion: that fade only on slopes up to this', 'rad')
    fusion_lean_release: float = described(
        0.3, 'fusion, steeper slopes: cross-slope compensation fades over this', 's')

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ControllerConfigError(f"kind must be one of {KINDS}, got {self.kind!r}")
        fields_in_ranges(self, (('fusion_attitude_blend', 0.0, 10.0, 's'),
                                ('fusion_lean_release', 0.0, 10.0, 's'),
                                ('fusion_blend_max_slope', 0.0, math.pi / 2, 'rad'),
                                ('fusion_observer_time', 0.0, 10.0, 's')),
                         ControllerConfigError)
        positive_fields(self, ('arm_tolerance', 'pin_engaged_min', 'lqr_height',
                               'landing_speed', 'landing_final_speed', 'landing_slow_height',
                               'landing_align_radius', 'fusion_contact_ramp_time',
                               'fusion_touchdown_rate', 'fusion_settle_time',
                               'fusion_settle_speed',
                               'fusion_release_time', 'pid_contact_ramp_time',
                               'pid_lowering_rate', 'pid_touchdown_rate', 'overrun_time',
                               'overrun_fade'), ControllerConfigError)
        fields_in_ranges(self, (('pid_contact_collective', 0.0, 1.0, ''),
                                ('fusion_contact_collective', 0.0, 1.0, ''),
                                ('hold_brake', 0.0, 1.0, ''),
                                ('feedforward_lead', 0.0, 0.5, 's')), ControllerConfigError)
        if not (math.isfinite(self.idle_rotor_speed) and self.idle_rotor_speed >= 0.0):
            raise ControllerConfigError(f'idle_rotor_speed must be finite and >= 0, got '
                                        f'{self.idle_rotor_speed!r}')
        if self.ride_height is not None:
            positive_fields(self, ('ride_height',), ControllerConfigError)


@dataclass(frozen=True)
class ControllerStatus:
    """What the last step did: law ('idle', 'drive', 'cascade', 'track', 'lqr', 'lqr-contact',
    'ramp', 'touchdown'); touchdown_time / first_contact_time s (NaN before); reason text."""

    law: str
    touchdown_time: float
    first_contact_time: float
    reason: str


def static_ride_height(params):
    """m, CoM height above flat ground with the robot resting on its wheels (unfolded arms):
    landair_model.geometry.static_ride_height (the lever-rule placement Plant.reset starts from).
    """
    return geometry.static_ride_height(params)


def contact_height(params):
    """m, CoM height above flat ground at the instant the wheels touch (struts fully extended,
    tires undeflected, unfolded arms): what a landing trajectory aims at.
    landair_model.geometry.contact_height."""
    return geometry.contact_height(params)


def contact_points(params):
    """(4, 3) m, the wheel bottoms relative to the CoM, body axes, struts fully extended:
    landair_model.geometry.wheel_contact_points."""
    return geometry.wheel_contact_points(params)


def _slope_normal(setpoint):
    """Unit (3,) normal of the landing slope of a setpoint (slope_angle rad, uphill heading
    slope_heading rad): the slope rises along the heading, so its normal leans against it."""
    a, psi = setpoint.slope_angle, setpoint.slope_heading
    s = math.sin(a)
    return (-s * math.cos(psi), -s * math.sin(psi), math.cos(a))


class Controller:
    """Flight, landing and drive control in one object (see the module docstring)."""

    def __init__(self, config, params):
        if not isinstance(config, ControllerConfig):
            raise ControllerConfigError(f'config must be a ControllerConfig, got '
                                        f'{type(config)!r}')
        self.config = config
        self.params = params
        zero = np.zeros(4)
        self.mixer = Mixer.from_plant(params, zero)
        self.inertia = geometry.inertia_tensor(params, zero)
        self.cascade = Cascade(config.cascade, params.mass, params.gravity, self.inertia)
        self.lqr = None
        if config.kind == 'fusion':
            self.lqr = LqrController(config.lqr, LqrModelParams.from_plant(params, zero))
        drive_cfg = config.drive if config.drive is not None else DriveConfig.from_plant(params)
        self.drive = PurePursuit(drive_cfg)
        self.ride_height = (config.ride_height if config.ride_height is not None
                            else static_ride_height(params))
        self._wheels = geometry.wheel_positions_body(params, zero)
        # Per wheel (-y, x): the body-rate direction that lowers it about the others.
        self._lever = tuple((-float(y), float(x)) for x, y in self._wheels[:, :2].tolist())
        self._fusion = config.kind == 'fusion'
        self.max_rotor_speed = params.max_rotor_speed
        self._ge_args = (params.rotor_radius, params.hover_induced_velocity,
                         params.rotors.ground_effect_z_min)
        self._mass = params.mass
        self._g = params.gravity
        self._c_t = params.c_T
        self._law, self._reason = 'idle', 'not started'
        self._f_ext = _ZERO3
        self._reset_episode()
        self._last_mode = None
        self._last_goal = None
        self._drive_path = None

    # ------------------------------------------------------------------ bookkeeping
    def _reset_episode(self):
        self._touchdown = math.nan
        self._first_contact = math.nan
        self._contact_time = 0.0
        self._lqr_active = False
        self._ramp_start = None
        self._settled_for = 0.0
        self._release_for = None
        self._all_down = False

    def safe_command(self):
        """The safe command: rotors idle, wheels stopped, full brake."""
        return self._idle(brake=1.0)

    def _idle(self, brake=None):
        """Rotors idle, wheels stopped, ``brake`` (None = hold_brake)."""
        w = self.config.idle_rotor_speed
        if brake is None:
            brake = self.config.hold_brake
        return ActuatorInput(rotor_speed=(w, w, w, w), drive_mode=DRIVE_WHEEL_SPEED,
                             wheel_speed=0.0, steering_angle=0.0, brake=brake)

    def _set_status(self, law, reason):
        # Kept as plain fields; the ControllerStatus is built when someone asks (per tick it
        # would cost more than some control laws). ``reason`` is a str, or a callable giving it
        # (a text with formatted numbers is only formatted when asked for).
        self._law = law
        self._reason = reason

    @property
    def status(self):
        """ControllerStatus of the last step."""
        reason = self._reason
        if callable(reason):
            reason = self._reason = reason()
        return ControllerStatus(self._law, self._touchdown, self._first_contact, reason)

    @staticmethod
    def _read_state(state):
        """The state's fields, checked: (p, pl, ql, v, vl, w, wl, arms, pins, rotor, rotor_h,
        contact, h). p, v, w: the arrays (numpy matrix products use them as they are); pl, vl,
        wl: their floats; ql: the normalised quaternion; arms, pins, rotor, rotor_h: lists of
        floats; contact: list of bools; h float."""
        try:
            p = np.asarray(state.position, dtype=float)
            q = np.asarray(state.quaternion, dtype=float)
            v = np.asarray(state.velocity_world, dtype=float)
            w = np.asarray(state.angular_velocity_body, dtype=float)
            arms = np.asarray(state.arm_fold_angle, dtype=float)
            pins = np.asarray(state.lock_pin, dtype=float)
            rotor = np.asarray(state.rotor_speed, dtype=float)
            rotor_h = np.asarray(state.rotor_height, dtype=float)
            contact = np.asarray(state.wheel_contact, dtype=bool)
            h = float(state.height_above_ground)
        except (AttributeError, TypeError, ValueError) as exc:
            raise ControllerInputError(f'state is not PlantOutput-like: {exc}') from exc
        fields = (('position', p, 3), ('quaternion', q, 4), ('velocity_world', v, 3),
                  ('angular_velocity_body', w, 3), ('arm_fold_angle', arms, 4),
                  ('lock_pin', pins, 4), ('rotor_speed', rotor, 4), ('rotor_height', rotor_h, 4))
        shapes_ok = (contact.shape == (4,) and p.shape == (3,) and q.shape == (4,)
                     and v.shape == (3,) and w.shape == (3,) and arms.shape == (4,)
                     and pins.shape == (4,) and rotor.shape == (4,) and rotor_h.shape == (4,))
        if shapes_ok:
            pl, ql, vl, wl = p.tolist(), q.tolist(), v.tolist(), w.tolist()
            al, pinl, rl, rhl = arms.tolist(), pins.tolist(), rotor.tolist(), rotor_h.tolist()
            # One finiteness test for everything (the common case): the sum is finite if every
            # value is (a finite sum that overflows only sends us to the detailed check).
            total = (h + sum(pl) + sum(ql) + sum(vl) + sum(wl) + sum(al) + sum(pinl) + sum(rl)
                     + sum(rhl))
        if not shapes_ok or not (total - total == 0.0):
            # Name the culprit.
            if contact.shape != (4,):
                raise ControllerInputError(f'state.wheel_contact must have shape (4,), got '
                                           f'{contact.shape}')
            for name, arr, n in fields:
                if arr.shape != (n,):
                    raise ControllerInputError(f'state.{name} must have shape ({n},), got '
                                               f'{arr.shape}')
                if not np.all(np.isfinite(arr)):
                    raise ControllerInputError(f'state.{name} must be finite, got '
                                               f'{arr.tolist()}')
            if not math.isfinite(h):
                raise ControllerInputError(f'state.height_above_ground must be finite, got {h}')
        norm = math.sqrt(float(q @ q))
        if not 0.9 < norm < 1.1:
            raise ControllerInputError(f'state.quaternion must be a unit quaternion, |q| = '
                                       f'{norm:.3f}')
        ql = [x / norm for x in ql]
        return p, pl, ql, v, vl, w, wl, al, pinl, rl, rhl, contact.tolist(), h

    # ------------------------------------------------------------------ the step
    def step(self, now, dt, state, mode, setpoint, trajectory=None):
        """ActuatorInput for the control period [now, now + dt) (s). See the module docstring."""
        if not (isinstance(dt, (int, float)) and math.isfinite(dt) and dt > 0.0):
            raise ControllerInputError(f'dt must be finite and > 0 s, got {dt!r}')
        if not math.isfinite(now):
            raise ControllerInputError(f'now must be finite, got {now!r}')
        if type(mode) is not Mode:
            try:
                mode = Mode(mode)
            except ValueError as exc:
                raise ControllerInputError(f'mode {mode!r} is not a landair_fsm Mode') from exc
        if not isinstance(setpoint, Setpoint):
            raise ControllerInputError('setpoint must be a Setpoint')
        if trajectory is not None and not isinstance(trajectory, TrajectoryRef):
            raise ControllerInputError('trajectory must be a TrajectoryRef or None')
        (p, pl, ql, v, vl, w, wl, arms, pins, rotor, rotor_h, contact,
         h) = self._read_state(state)
        if mode != self._last_mode or setpoint.goal_id != self._last_goal:
            airborne_before = self._last_mode in AIRBORNE_MODES
            if not (airborne_before and mode in AIRBORNE_MODES):
                self.cascade.reset()
            if setpoint.goal_id != self._last_goal or mode not in (Mode.TRAJECTORY_PLANNING,
                                                                   Mode.LANDING):
                self._reset_episode()
            if mode == Mode.DRIVE:
                self._drive_path = np.array([p[:2], setpoint.position[:2]])
            self._last_mode, self._last_goal = mode, setpoint.goal_id
        if mode == Mode.DRIVE:
            return self._drive_step(p, ql, v, setpoint)
        cfg = self.config
        arms_ok = (max(abs(a) for a in arms) <= cfg.arm_tolerance
                   and min(pins) >= cfg.pin_engaged_min)
        if mode not in AIRBORNE_MODES:
            self._f_ext = _ZERO3
            self._set_status('idle', f'{mode.name}: rotors idle, brake on')
            return self._idle()
        if not arms_ok:
            self._f_ext = _ZERO3
            self._set_status('idle', f'{mode.name}: arms not unfolded and locked: rotors idle')
            return self._idle()
        if setpoint.rotors_held_idle:
            self._f_ext = _ZERO3
            self._set_status('idle', f'{mode.name}: the FSM holds the rotors idle after an arm '
                             'fault (until a new goal)')
            return self._idle()
        rot = flatness.quat_to_matrix(ql)
        if self._fusion and cfg.fusion_observer_time > 0.0 and True not in contact:
            self._observe(dt, state, rot, rotor, rotor_h, vl)
        if mode == Mode.TRAJECTORY_PLANNING or mode == Mode.LANDING:
            return self._landing_step(now, dt, pl, rot, vl, w, wl, rotor, rotor_h, contact, h,
                                      mode, setpoint, trajectory)
        cascade = self.cascade
        v_cmd = cascade.velocity_floats(dt, pl, setpoint.position)
        a_cmd = cascade.acceleration_floats(dt, vl, v_cmd)
        collective, torque, _ = cascade.attitude_floats(dt, rot, w, a_cmd, setpoint.yaw)
        self._set_status('cascade', lambda: f'{mode.name}: cascade to the setpoint')
        return self._rotors_from_wrench(collective, torque, rotor_h, vl)

    # ------------------------------------------------------------------ helpers
    @property
    def external_force(self):
        """(3,) N, world: fusion's estimate of the external force on the robot besides gravity
        and rotor thrust (a disturbance, drag), the accelerometer's force minus the thrust the
        measured rotor speeds give (c_T Omega^2 times each rotor's ground-effect ratio, along
        body z), low-pass filtered with fusion_observer_time. Updated on every airborne step
        without wheel contact (held from the first contact on: the ground's forces are not a
        disturbance to compensate); zero on the ground. The landing laws subtract it / m from
        the acceleration they command (a disturbance observer)."""
        return self._f_ext

    def _observe(self, dt, state, rot, rotor, rotor_h, v):
        f_sp = state.specific_force
        if f_sp is None:
            return
        fx, fy, fz = (float(a) for a in f_sp)
        if not (math.isfinite(fx) and math.isfinite(fy) and math.isfinite(fz)):
            raise ControllerInputError(f'state.specific_force must be 3 finite numbers, got '
                                       f'{[fx, fy, fz]}')
        c_t, m = self._c_t, self._mass
        thrust = sum(c_t * w * w * k for w, k in zip(rotor, self._ground_effect(rotor_h, v)))
        bx, by, bz = m * fx, m * fy, m * fz - thrust
        r = rot.tolist()
        alpha = min(1.0, dt / self.config.fusion_observer_time)
        self._f_ext = tuple(e + alpha * (row[0] * bx + row[1] * by + row[2] * bz - e)
                            for e, row in zip(self._f_ext, r))

    def _ground_effect(self, rotor_h, v):
        """Ground-effect ratio of each rotor, list of 4 floats (rotor_h: hub heights)."""
        speed = math.hypot(v[0], v[1])
        ratio = aero.ground_effect_ratio
        args = self._ge_args
        return [ratio(float(z), speed, *args) for z in rotor_h]

    def _command(self, thrust_oge):
        c_t, w_max = self._c_t, self.max_rotor_speed
        speeds = tuple(min(math.sqrt(t / c_t), w_max) if t > 0.0 else 0.0
                       for t in thrust_oge)
        return ActuatorInput(rotor_speed=speeds, drive_mode=DRIVE_WHEEL_SPEED, wheel_speed=0.0,
                             steering_angle=0.0, brake=self.config.hold_brake)

    def _rotors_from_wrench(self, collective, torque, rotor_h, v, scale=1.0):
        thrust = self.mixer.allocate_floats(collective * scale, torque)
        if self._fusion:
            thrust = [t / k for t, k in zip(thrust, self._ground_effect(rotor_h, v))]
        return self._command(thrust)

    def _drive_step(self, p, q, v, setpoint):
        rot = flatness.quat_to_matrix(q)
        yaw = math.atan2(rot[1, 0], rot[0, 0])
        speed = float(v @ rot[:, 0])
        cmd = self.drive.step(p[:2], yaw, speed, self._drive_path, setpoint.speed)
        done = ' (arrived, brake)' if cmd.done else ''
        self._set_status('drive', 'DRIVE: pure pursuit' + done)
        w = self.config.idle_rotor_speed
        return ActuatorInput(rotor_speed=(w, w, w, w), drive_mode=DRIVE_WHEEL_SPEED,
                             wheel_speed=float(cmd.wheel_speed),
                             steering_angle=float(cmd.steering_angle), brake=float(cmd.brake))

    def _reference(self, now, trajectory):
        """(p, v, a, j) of the trajectory at ``now``, tuples of 3 floats; past its end (see the
        module docstring) the approach goes on along the final velocity (the normal into the
        slope) for at most overrun_time while the final acceleration fades out over
        overrun_fade."""
        segs = trajectory.segments
        t = now - trajectory.start_time
        end, (p, v, a) = end_floats(segs)
        if t <= end:
            return sample_floats(segs, t)
        cfg = self.config
        tau = min(t - end, cfg.overrun_time)
        v_ref = v if tau < cfg.overrun_time else _ZERO3
        fade = max(0.0, 1.0 - (t - end) / cfg.overrun_fade)
        return ((p[0] + v[0] * tau, p[1] + v[1] * tau, p[2] + v[2] * tau), v_ref,
                (a[0] * fade, a[1] * fade, a[2] * fade), _ZERO3)

    # ------------------------------------------------------------------ landing
    def _landing_step(self, now, dt, p, rot, v, w, wl, rotor, rotor_h, contact, h, mode,
                      setpoint, trajectory):
        cfg = self.config
        if math.isfinite(self._touchdown):
            self._set_status('touchdown', 'touchdown: rotors idle, brake on')
            return self._idle()
        in_contact = True in contact
        if in_contact and not math.isfinite(self._first_contact):
            self._first_contact = now
        use_traj = (self._fusion and trajectory is not None
                    and (setpoint.goal_id == 0 or trajectory.goal_id in (0, setpoint.goal_id)))
        rate = math.hypot(wl[0], wl[1])
        if not use_traj and False not in contact and rate < cfg.pid_touchdown_rate:
            self._touchdown = now
            self._set_status('touchdown', 'touchdown (all four wheels, body rate settled): '
                             'rotors idle, brake on')
            return self._idle()
        ramp = 1.0
        if in_contact:
            self._contact_time += dt
        if math.isfinite(self._first_contact):
            # The ground starts to carry the robot: integrators hold, the collective ramps down
            # with the time spent in contact (a bounce does not advance it).
            duration = cfg.fusion_contact_ramp_time if use_traj else cfg.pid_contact_ramp_time
            ramp = max(0.0, 1.0 - self._contact_time / duration)
            if use_traj:
                # fusion keeps the LQR's authority at a reduced collective until all four
                # wheels are down and the body rate has stayed small, then releases the
                # collective to zero (the LQR still on) before the rotors idle.
                if self._release_for is None:
                    # Settled: all four wheels have been down together, at least three are
                    # down now (the uphill wheels of a robot on 30 deg carry ~20 N each and
                    # flicker off the ground while the rotors still lift), and the roll/pitch
                    # rate is small, for the settle time.
                    self._all_down = self._all_down or False not in contact
                    settled = (self._all_down and contact.count(True) >= 3
                               and rate < cfg.fusion_touchdown_rate)
                    self._settled_for = self._settled_for + dt if settled else 0.0
                    if self._settled_for >= cfg.fusion_settle_time - 1e-9:
                        self._release_for = 0.0
                else:
                    self._release_for += dt
                    # Released, but the rotors idle only once the robot has stopped: while
                    # it still slides on its tires the LQR keeps its differential thrust
                    # against the roll the tires' lateral forces give (at zero collective,
                    # so the tires carry the whole weight and stop the slide soonest).
                    still = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
                             < cfg.fusion_settle_speed * cfg.fusion_settle_speed)
                    if still and self._release_for >= cfg.fusion_release_time - 1e-9:
                        self._touchdown = now
                        self._set_status('touchdown', 'touchdown (all four wheels, body rate '
                                         'settled, collective released): rotors idle, brake on')
                        return self._idle()
        # pid keeps its body-rate integrators: it lowers the wheels still in the air against the
        # gravity moment about the wheels on the ground.
        self.cascade.hold_integrators(math.isfinite(self._first_contact), rates=use_traj)
        if not use_traj:
            return self._baseline_landing(dt, p, rot, v, w, wl, rotor_h, contact, in_contact,
                                          setpoint, ramp)
        p_ref, v_ref, _, _ = self._reference(now, trajectory)
        # Acceleration and jerk feedforward a little ahead: the motors and the attitude loop
        # realise a commanded tilt only after a lag.
        _, _, a_ref, j_ref = self._reference(now + cfg.feedforward_lead, trajectory)
        yaw = trajectory.yaw
        cascade = self.cascade
        v_cmd = cascade.velocity_floats(dt, p, p_ref, v_ref)
        # The disturbance observer's force, taken out of the acceleration commanded.
        fx, fy, fz = self._compensated_force(now, setpoint, trajectory)
        m = self._mass
        a_ff = (a_ref[0] - fx / m, a_ref[1] - fy / m, a_ref[2] - fz / m)
        a_cmd = cascade.acceleration_floats(dt, v, v_cmd, a_ff)
        blend = cfg.fusion_attitude_blend
        if blend > 0.0 and abs(setpoint.slope_angle) <= cfg.fusion_blend_max_slope:
            to_go = trajectory.start_time + end_floats(trajectory.segments)[0] - now
            if to_go < 2.0 * blend:
                # The touchdown attitude first: the horizontal feedback fades out.
                fade = max(0.0, to_go / blend - 1.0)
                a_cmd = (a_ff[0] + fade * (a_cmd[0] - a_ff[0]),
                         a_ff[1] + fade * (a_cmd[1] - a_ff[1]), a_cmd[2])
        if not (mode == Mode.LANDING and h < cfg.lqr_height):
            self._lqr_active = False
            w_ff = (rot.T @ np.array(flatness.body_rate_floats(a_ref, j_ref, self._g))).tolist()
            collective, torque, _ = cascade.attitude_floats(dt, rot, w, a_cmd, yaw, w_ff)
            self._set_status('track', lambda: f'{mode.name}: tracking the JLT trajectory')
            return self._rotors_from_wrench(collective, torque, rotor_h, v, ramp)
        return self._lqr_step(dt, p, rot, v, wl, rotor, rotor_h, h, p_ref, v_ref, a_ref, j_ref,
                              a_cmd, yaw, ramp, in_contact, contact, trajectory, setpoint)

    def _compensated_force(self, now, setpoint, trajectory):
        """(3,) N, world: the part of the observer's force (``external_force``) the landing
        laws compensate at ``now`` (s) on ``trajectory``: all of it, except on slopes steeper
        than fusion_blend_max_slope over the plan's last fusion_lean_release s, where the
        component across the slope (horizontal, perpendicular to setpoint.slope_heading)
        fades out linearly to none at the plan's end and after it."""
        fx, fy, fz = self._f_ext
        cfg = self.config
        lean = cfg.fusion_lean_release
        if lean > 0.0 and abs(setpoint.slope_angle) > cfg.fusion_blend_max_slope:
            to_go = trajectory.start_time + end_floats(trajectory.segments)[0] - now
            if to_go < lean:
                # Let go of the lean into a cross-slope force before touchdown: the roll
                # reaches the slope's and all four wheels land together (the force then
                # pushes the robot sideways for this long, which the tires take up); the
                # along-slope part stays, or the robot would arrive sliding down the slope.
                ux, uy = -math.sin(setpoint.slope_heading), math.cos(setpoint.slope_heading)
                across = (1.0 - max(0.0, to_go) / lean) * (fx * ux + fy * uy)
                fx, fy = fx - across * ux, fy - across * uy
        return fx, fy, fz

    def _contact_collective(self, planned, ramp):
        """N, fusion's collective after the first contact: from the planned one (``planned``,
        N) to fusion_contact_collective m g as ``ramp`` goes 1 -> 0, times the release
        fraction once the robot has settled."""
        cfg = self.config
        level = cfg.fusion_contact_collective * self._mass * self._g
        collective = planned * ramp + level * (1.0 - ramp)
        if self._release_for is not None:
            collective *= max(0.0, 1.0 - self._release_for / cfg.fusion_release_time)
        return collective

    def _lqr_step(self, dt, p, rot, v, w, rotor, rotor_h, h, p_ref, v_ref, a_ref, j_ref,
                  a_cmd, yaw, ramp, in_contact, contact, trajectory=None, setpoint=None):
        c_t = self._c_t
        thrust_state = [c_t * r * r for r in rotor]
        if not self._lqr_active:
            # Bumpless entry: the rate limiter starts from the present rotor thrusts.
            self.lqr.reset(thrust_state)
            self._lqr_active = True
        # Thrust direction from the horizontal loops, vertical acceleration from the plan. Once
        # a wheel touches, the plan alone gives the attitude (the slope normal at touchdown): the
        # horizontal loops would tilt the body to push on towards a touchdown point the robot
        # missed, nose into the slope, resting on one axle with the rotors running.
        g = self._g
        if in_contact:
            # The plan's final acceleration, not faded past the end of the plan: its thrust
            # direction is the slope normal at the touchdown point (a faded one would turn the
            # attitude reference level while the wheels stand on the slope).
            a_end = end_floats(trajectory.segments)[1][2] if trajectory is not None else a_ref
            cx, cy, cz = a_end[0], a_end[1], a_end[2] + g
        else:
            cx, cy, cz = a_cmd[0], a_cmd[1], a_ref[2] - self._f_ext[2] / self._mass + g
        c = np.array((cx, cy, cz))
        c_norm = math.sqrt(float(c.dot(c)))  # np.linalg.norm, without its overhead
        if in_contact and setpoint is not None:
            # On the ground the attitude to hold is the slope's under the heading the robot
            # has now (the tires, not the rotors, hold the heading): the plan's attitude at
            # its own heading would, once the body has turned a little on its wheels, ask
            # for a roll that lifts a wheel off the slope.
            r_ref = flatness.rotation_from_thrust(_slope_normal(setpoint),
                                                  math.atan2(rot[1, 0], rot[0, 0]))
        else:
            r_ref = flatness.rotation_from_thrust((cx / c_norm, cy / c_norm, cz / c_norm), yaw)
        e1 = (r_ref.T @ rot).tolist()
        e2 = (rot.T @ r_ref).tolist()
        e_r = (0.5 * (e1[2][1] - e2[2][1]), 0.5 * (e1[0][2] - e2[0][2]),
               0.5 * (e1[1][0] - e2[1][0]))
        w_ref = (_ZERO3 if in_contact else
                 (r_ref.T @ np.array(flatness.body_rate_floats(a_ref, j_ref, g))).tolist())
        error = [p[2] - p_ref[2], v[2] - v_ref[2], e_r[0], e_r[1], e_r[2],
                 w[0] - w_ref[0], w[1] - w_ref[1], w[2] - w_ref[2]]
        if in_contact:
            # The ground, not the rotors, sets the height now: the contact LQR holds the
            # attitude of the slope at the collective of _contact_collective.
            error[0] = error[1] = 0.0
            # The tires hold the heading now; a yaw error (the body turned while a wheel
            # slid) asks for the diagonal rotor pairs' drag torque, a large thrust asymmetry
            # that cannot turn a body standing on its tires and takes the roll/pitch
            # authority away (two rotors at zero thrust for the whole contact phase).
            error[4] = error[7] = 0.0
        kappa = self._ground_effect(rotor_h, v)
        # Planned collective (along the present body z), allocated, per-rotor ground effect out.
        collective = self._mass * float(c @ rot[:, 2])
        collective = (self._contact_collective(collective, ramp)
                      if math.isfinite(self._first_contact) else collective * ramp)
        thrust_ff = [t / k for t, k in zip(self.mixer.allocate_floats(collective, _ZERO3),
                                           kappa)]
        out = self.lqr.step_floats(dt, h, error, thrust_state, thrust_ff, float(v_ref[2]),
                                   tuple(contact) if in_contact else None)
        law = 'lqr-contact' if in_contact else 'lqr'
        active = out.active_constraints
        self._set_status(law, lambda: (
            f'LANDING: LQR at {h:.2f} m'
            + (' after first contact, thrust ramp-down' if in_contact else '')
            + (f' (soft limits: {", ".join(active)})' if active else '')))
        return self._command(out.thrust.tolist())

    def _baseline_landing(self, dt, p, rot, v, w, wl, rotor_h, contact, in_contact, setpoint,
                          ramp):
        cfg = self.config
        tx, ty, tz = setpoint.position
        tz += self.ride_height
        e_xy = math.hypot(tx - p[0], ty - p[1])
        # Descend only when nearly above the target; slow down near the ground.
        align = min(1.0, max(0.0, (cfg.landing_align_radius - e_xy)
                             / (0.8 * cfg.landing_align_radius)))
        above = max(0.0, p[2] - tz)
        slow = min(1.0, above / cfg.landing_slow_height)
        descent = cfg.landing_final_speed + (cfg.landing_speed - cfg.landing_final_speed) * slow
        descent = max(descent * align, 0.05)
        z_ref = tz
        if align <= 0.0:
            z_ref = max(p[2], tz)  # hold altitude until nearly above the target
        # Aim below the touchdown height so that the descent does not stall short of contact.
        z_ref -= 0.2
        cascade = self.cascade
        if in_contact:
            # Ground contact: lower the wheels still in the air at a limited body rate about the
            # wheels that touch, the collective reduced so the ground takes the weight.
            w_ref = (0.0, 0.0, 0.0)
            if False in contact:
                # lever[airborne].sum(axis=0) - lever[touching].sum(axis=0), summed in order
                up = down = None
                for (lx, ly), touching in zip(self._lever, contact):
                    if touching:
                        down = (lx, ly) if down is None else (down[0] + lx, down[1] + ly)
                    else:
                        up = (lx, ly) if up is None else (up[0] + lx, up[1] + ly)
                direction = np.array((up[0] - down[0], up[1] - down[1]))
                norm = math.sqrt(float(direction.dot(direction)))  # np.linalg.norm
                if norm > 1e-9:
                    rate = cfg.pid_lowering_rate
                    w_ref = (rate * float(direction[0]) / norm,
                             rate * float(direction[1]) / norm, 0.0)
                text = 'landing: ground contact, lowering the wheels in the air'
            else:
                # All four down but still rotating (the downhill axle hit while the body turned):
                # the rate loop brakes the rotation before the rotors go to idle.
                text = 'landing: all four wheels down, braking the body rotation'
            collective, torque = cascade.yield_floats(dt, rot, w, w_ref)
            level = cfg.pid_contact_collective + (1.0 - cfg.pid_contact_collective) * ramp
            self._set_status('ramp', text)
            return self._rotors_from_wrench(collective, torque, rotor_h, v, level)
        vx, vy, vz = cascade.velocity_floats(dt, p, (tx, ty, z_ref))
        vz = max(vz, -descent)
        a_cmd = cascade.acceleration_floats(dt, v, (vx, vy, vz))
        collective, torque, _ = cascade.attitude_floats(dt, rot, w, a_cmd, setpoint.yaw)
        self._set_status('cascade', 'landing: cascade descent to the touchdown point')
        return self._rotors_from_wrench(collective, torque, rotor_h, v)
