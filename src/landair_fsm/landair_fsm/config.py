"""Configuration of the FSM core: one parameter table, frozen validated dataclasses. Pure.

``SPECS`` lists every core parameter once as a ``landair_common.params_ros.Param`` (the table type
of every node), with its default, unit, range or choices; the node declares its ROS parameters
from it and the dataclasses validate against it, so a parameter's range lives in exactly one
place. Field names are the ROS parameter names, so an error message
names the parameter the user has to fix.

Use ``FsmConfig.make(**overrides)`` for the defaults with some values changed; a name that is not
a parameter raises ConfigError.
"""
import dataclasses
import math

from landair_common.params_ros import Param
from landair_fsm.errors import ConfigError

# s: dwell and timeout comparisons tolerate the float rounding of nanosecond time stamps, so a
# dwell of 0.05 s at a 0.01 s tick ends on the fifth tick, not the sixth.
TIME_EPS = 1e-9


# The plant's default folded angle (landair_model.params: pi - atan2(0.625 - 0.235, 0.625 - 0.22)
# = 2.3751 rad, arms along the body side); a test checks the two agree.
FOLDED_ANGLE = 2.375060

SEQUENCER_SPECS = (
    Param('folded_angles', (FOLDED_ANGLE,) * 4,
          'fold angle of each arm in the drive configuration FL, FR, RL, RR, rad; must equal '
          "the plant's params.folded_angles", 0.05, math.pi, length=4),
    Param('fold_angle_tolerance', 0.03,
          'arm angle within this of its target counts as there, rad (inside the plant pin '
          "chamfer's 0.05 rad)", 1e-4, 0.5),
    Param('fold_rate_tolerance', 0.05, 'arm rate below this counts as still, rad/s', 1e-4, 2.0),
    Param('settle_time', 0.2, 'arm must stay at target and still this long before locking, s',
          0.0, 10.0),
    Param('unlock_timeout', 2.0, 'time for the pins of a pair to report retracted, s', 0.01,
          120.0),
    Param('move_timeout', 8.0, 'time for a pair of arms to reach and settle at the target, s',
          0.01, 300.0),
    Param('lock_timeout', 2.0, 'time for the pins of a pair to report engaged, s', 0.01, 120.0),
    Param('standstill_speed', 0.05, 'ground speed below which the robot counts as stopped, m/s',
          1e-3, 2.0),
    Param('standstill_timeout', 15.0, 'time to come to a standstill before a transform, s', 0.01,
          600.0),
    Param('servo_feedback_timeout', 0.1,
          'servo feedback older than this (simulation time) counts as lost, s', 1e-3, 10.0),
)

LAND_SPECS = (
    Param('takeoff_height', 0.5,
          'height above ground (centre of mass) above which TAKEOFF counts as done, m', 0.05,
          10.0),
    Param('land_min_stroke', 0.002,
          'mean suspension compression of the four wheels that shows weight on the wheels, m',
          0.0, 0.5),
    Param('land_min_wheels', 3,
          'wheels in contact that a touchdown needs (3: a robot that turned on a steep slope '
          'may rest with its uphill wheel unloaded at full strut extension)', choices=(3, 4)),
    Param('land_max_vertical_speed', 0.15, 'vertical speed below which touchdown settled, m/s',
          1e-3, 5.0),
    Param('land_max_rotation_rate', 0.35,
          'roll/pitch rate below which touchdown settled (PX4 LNDMC_ROT_MAX 20 deg/s), rad/s',
          1e-3, 20.0),
    Param('land_contact_time', 0.05, 'dwell of any wheel contact before ground contact, s', 0.0,
          10.0),
    Param('land_maybe_time', 0.1,
          'dwell of all-wheels contact, compression and low speed before maybe-landed, s', 0.0,
          10.0),
    Param('land_confirm_time', 0.5, 'dwell of maybe-landed before landed, s', 0.0, 30.0),
    Param('land_release_time', 0.3,
          'a stage is left only after its condition failed this long (hysteresis), s', 0.0, 30.0),
)

LIMIT_SPECS = (
    Param('workspace_min', (-500.0, -500.0, -50.0), 'lower corner of the goal box in odom, m',
          -1e6, 1e6, length=3),
    Param('workspace_max', (500.0, 500.0, 200.0), 'upper corner of the goal box in odom, m',
          -1e6, 1e6, length=3),
    Param('min_altitude', 1.0, 'lowest goal altitude above ground (TAKEOFF, FLY_TO, HOVER), m',
          0.05, 1000.0),
    Param('max_altitude', 50.0, 'highest goal altitude above ground, m', 0.1, 10000.0),
    Param('max_flight_speed', 7.47, 'highest accepted flight speed (SPEC section 1), m/s', 0.01,
          100.0),
    Param('max_drive_speed', 15.10, 'highest accepted driving speed (SPEC section 1), m/s', 0.01,
          100.0),
    Param('max_slope_angle', round(math.radians(35.0), 6),
          'steepest accepted landing slope (35 deg), rad', 0.0, 1.2),
    Param('max_hover_time', 3600.0, 'longest accepted HOVER duration, s', 0.0, 1e6),
)

MISSION_SPECS = (
    Param('default_flight_speed', 2.0, 'cruise speed of FLY_TO and LAND when the goal says 0, m/s',
          0.01, 100.0),
    Param('default_drive_speed', 1.0, 'cruise speed of DRIVE_TO when the goal says 0, m/s', 0.01,
          100.0),
    Param('default_climb_speed', 1.0, 'climb speed of TAKEOFF when the goal says 0, m/s', 0.01,
          100.0),
    Param('arrival_tolerance', 0.3, 'distance to a flight target that counts as arrived, m', 0.01,
          100.0),
    Param('arrival_speed', 0.3, 'speed below which an arrived flight counts as settled, m/s',
          1e-3, 100.0),
    Param('drive_arrival_tolerance', 0.5, 'horizontal distance to a drive target that counts as '
          'arrived, m', 0.01, 100.0),
    Param('drive_arrival_speed', 0.3, 'ground speed below which an arrived drive is done, m/s',
          1e-3, 100.0),
    Param('landing_handover_height', 1.0,
          'height above ground below which TRAJECTORY_PLANNING hands over to LANDING, m', 0.05,
          100.0),
    Param('takeoff_timeout', 30.0, 'time to climb above takeoff_height before giving up, s', 0.1,
          3600.0),
    Param('drive_fold_arms', True,
          'DRIVE_TO folds unfolded arms first (false: drive as they are)'),
    Param('initial_mode', 'STATIC', 'mode at start; HOVERING for runs that start in the air',
          choices=('STATIC', 'HOVERING')),
)

SPECS = {s.name: s for s in SEQUENCER_SPECS + LAND_SPECS + LIMIT_SPECS + MISSION_SPECS}


def check_value(param, value):
    """Return ``value`` normalised (floats, tuples) if valid for ``param``, else ConfigError."""
    return param.check(value, ConfigError)


class _Validated:
    """Mixin: validate every field against SPECS after construction; build from defaults."""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            # Normalising a frozen instance in __post_init__ is the documented dataclass idiom.
            object.__setattr__(self, f.name, check_value(SPECS[f.name], getattr(self, f.name)))
        self._cross_check()

    def _cross_check(self):
        pass

    @classmethod
    def make(cls, **values):
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(values) - set(names))
        if unknown:
            raise ConfigError(f'unknown parameter(s) for {cls.__name__}: {", ".join(unknown)}')
        return cls(**{n: values.get(n, SPECS[n].default) for n in names})


@dataclasses.dataclass(frozen=True)
class SequencerConfig(_Validated):
    """Servo sequencing of the unlock -> fold/unfold -> lock transform (angles rad, times s)."""
    folded_angles: tuple
    fold_angle_tolerance: float
    fold_rate_tolerance: float
    settle_time: float
    unlock_timeout: float
    move_timeout: float
    lock_timeout: float
    standstill_speed: float
    standstill_timeout: float
    servo_feedback_timeout: float

    def _cross_check(self):
        for i, a in enumerate(self.folded_angles):
            if a <= 2.0 * self.fold_angle_tolerance:
                raise ConfigError(
                    f"parameter 'folded_angles[{i}]' = {a:g} rad must exceed twice "
                    f"'fold_angle_tolerance' ({2.0 * self.fold_angle_tolerance:g} rad), or folded "
                    'and unfolded arms cannot be told apart')


@dataclasses.dataclass(frozen=True)
class LandDetectorConfig(_Validated):
    """Staged land detector thresholds (m, m/s) and dwell times (s)."""
    takeoff_height: float
    land_min_stroke: float
    land_min_wheels: int
    land_max_vertical_speed: float
    land_max_rotation_rate: float
    land_contact_time: float
    land_maybe_time: float
    land_confirm_time: float
    land_release_time: float


@dataclasses.dataclass(frozen=True)
class GoalLimits(_Validated):
    """Bounds a mission goal must respect (m, m/s, rad, s)."""
    workspace_min: tuple
    workspace_max: tuple
    min_altitude: float
    max_altitude: float
    max_flight_speed: float
    max_drive_speed: float
    max_slope_angle: float
    max_hover_time: float

    def _cross_check(self):
        for i, axis in enumerate('xyz'):
            if self.workspace_min[i] >= self.workspace_max[i]:
                raise ConfigError(
                    f"parameter 'workspace_min[{i}]' ({axis} = {self.workspace_min[i]:g} m) must "
                    f"be below 'workspace_max[{i}]' ({self.workspace_max[i]:g} m)")
        if self.min_altitude >= self.max_altitude:
            raise ConfigError(f"parameter 'min_altitude' = {self.min_altitude:g} m must be below "
                              f"'max_altitude' = {self.max_altitude:g} m")


@dataclasses.dataclass(frozen=True)
class MissionConfig(_Validated):
    """Mission semantics: default speeds (m/s), arrival tolerances (m, m/s), heights (m)."""
    default_flight_speed: float
    default_drive_speed: float
    default_climb_speed: float
    arrival_tolerance: float
    arrival_speed: float
    drive_arrival_tolerance: float
    drive_arrival_speed: float
    landing_handover_height: float
    takeoff_timeout: float
    drive_fold_arms: bool
    initial_mode: str


_GROUPS = (('sequencer', SequencerConfig), ('land', LandDetectorConfig),
           ('limits', GoalLimits), ('mission', MissionConfig))


@dataclasses.dataclass(frozen=True)
class FsmConfig:
    """The whole core configuration, one validated sub-config per component."""
    sequencer: SequencerConfig
    land: LandDetectorConfig
    limits: GoalLimits
    mission: MissionConfig

    def __post_init__(self):
        lim, mis, land = self.limits, self.mission, self.land
        if lim.min_altitude <= land.takeoff_height:
            raise ConfigError(f"parameter 'min_altitude' = {lim.min_altitude:g} m must exceed "
                              f"'takeoff_height' = {land.takeoff_height:g} m, or a TAKEOFF goal "
                              'could end below the height at which takeoff counts as done')
        for name, limit_name in (('default_flight_speed', 'max_flight_speed'),
                                 ('default_climb_speed', 'max_flight_speed'),
                                 ('default_drive_speed', 'max_drive_speed')):
            value, limit = getattr(mis, name), getattr(lim, limit_name)
            if value > limit:
                raise ConfigError(f"parameter '{name}' = {value:g} m/s exceeds "
                                  f"'{limit_name}' = {limit:g} m/s")

    @classmethod
    def make(cls, **values):
        """Defaults of SPECS with ``values`` (flat parameter names) overriding them."""
        unknown = sorted(set(values) - set(SPECS))
        if unknown:
            raise ConfigError(f'unknown parameter(s): {", ".join(unknown)}')
        parts = {}
        for attr, sub in _GROUPS:
            names = {f.name for f in dataclasses.fields(sub)}
            parts[attr] = sub.make(**{k: v for k, v in values.items() if k in names})
        return cls(**parts)

    def flat(self):
        """{parameter name: value} of every core parameter."""
        out = {}
        for attr, _ in _GROUPS:
            out.update(dataclasses.asdict(getattr(self, attr)))
        return out
