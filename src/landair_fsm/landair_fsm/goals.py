"""Mission goals (the fields of landair_msgs/action/Mission.action) and their validation. Pure.

``validate_goal`` checks what a goal says on its own (numbers finite, inside the configured box,
altitude, speed, slope and hover-time limits) and raises ``GoalRefused`` naming the field and the
allowed range. Whether a goal makes sense in the current state is the machine's decision
(``landair_fsm.machine``), taken when the goal starts.

Geometry of the goal fields (odom frame, z up):
- DRIVE_TO: drive to (target.x, target.y); target.z is not used.
- TAKEOFF: climb at the current x, y to ``altitude`` above the ground under the robot; target is
  not used.
- FLY_TO: fly to (target.x, target.y, target.z + altitude): target.z is the ground height at the
  target (0 on flat ground), altitude the height above it.
- HOVER: altitude == 0 holds the current position; altitude > 0 holds
  (target.x, target.y, target.z + altitude), flying there first. hover_time 0 = until replaced.
- LAND: target is the touchdown point on the terrain, with the slope's angle and heading.
"""
import dataclasses
import enum
import math


from landair_fsm.errors import GoalRefused
from landair_model.checks import finite_number


class GoalType(enum.IntEnum):
    """Values of Mission.action's goal type constants."""
    DRIVE_TO = 0
    TAKEOFF = 1
    FLY_TO = 2
    HOVER = 3
    LAND = 4


class GoalOutcome(enum.IntEnum):
    """Values of Mission.action's result outcome constants."""
    SUCCEEDED = 0
    REFUSED = 1
    FAILED = 2
    ABORTED = 3


class GoalStatus(enum.IntEnum):
    """Where the machine's goal slot stands (not a message constant)."""
    NONE = 0        # no goal
    PENDING = 1     # accepted for validation, waiting for its start_time
    ACTIVE = 2      # running
    FINISHED = 3    # the last goal ended (see the last GoalEvent)


@dataclasses.dataclass(frozen=True)
class Goal:
    """One mission goal, the fields of Mission.action's goal, SI units.

    type GoalType (or its int); target (3,) m in odom; yaw rad; speed m/s (0 = default);
    altitude m above ground; slope_angle rad; slope_heading rad; hover_time s; start_time s of
    simulation time (0 = as soon as possible). Not validated here: see ``validate_goal``.
    """
    type: int
    target: tuple = (0.0, 0.0, 0.0)
    yaw: float = 0.0
    speed: float = 0.0
    altitude: float = 0.0
    slope_angle: float = 0.0
    slope_heading: float = 0.0
    hover_time: float = 0.0
    start_time: float = 0.0

    @property
    def goal_type(self):
        return GoalType(self.type)


def _number(field, value):
    return finite_number(field, value, GoalRefused)


def _in_range(field, value, lo, hi, unit):
    value = _number(field, value)
    if value < lo or value > hi:
        raise GoalRefused(field, f'{value:g} {unit} is out of range [{lo:g}, {hi:g}] {unit}')
    return value


def validate_goal(goal, limits):
    """Check a Goal against GoalLimits on its own; return it normalised or raise GoalRefused.

    The returned Goal has type as GoalType, target as a tuple of 3 floats, all fields floats.
    """
    try:
        gtype = GoalType(int(goal.type))
    except (TypeError, ValueError):
        raise GoalRefused('type', f'{goal.type!r} is not a goal type (0 DRIVE_TO, 1 TAKEOFF, '
                          '2 FLY_TO, 3 HOVER, 4 LAND)') from None
    try:
        target = tuple(goal.target)
    except TypeError:
        raise GoalRefused('target', f'not a point ({goal.target!r})') from None
    if len(target) != 3:
        raise GoalRefused('target', f'needs 3 coordinates, got {len(target)}')
    target = tuple(_number(f'target.{a}', v) for a, v in zip('xyz', target))
    yaw = _in_range('yaw', goal.yaw, -math.pi, math.pi, 'rad')
    slope_heading = _in_range('slope_heading', goal.slope_heading, -math.pi, math.pi, 'rad')
    slope_angle = _in_range('slope_angle', goal.slope_angle, 0.0, limits.max_slope_angle, 'rad')
    hover_time = _in_range('hover_time', goal.hover_time, 0.0, limits.max_hover_time, 's')
    start_time = _in_range('start_time', goal.start_time, 0.0, math.inf, 's')
    max_speed = limits.max_drive_speed if gtype == GoalType.DRIVE_TO else limits.max_flight_speed
    speed = _in_range('speed', goal.speed, 0.0, max_speed, 'm/s')
    altitude = _number('altitude', goal.altitude)

    hover_at_target = gtype == GoalType.HOVER and altitude != 0.0
    if gtype in (GoalType.TAKEOFF, GoalType.FLY_TO) or hover_at_target:
        altitude = _in_range('altitude', altitude, limits.min_altitude, limits.max_altitude, 'm')
    elif gtype == GoalType.HOVER:
        pass  # altitude 0: hold the current position
    elif altitude != 0.0:
        raise GoalRefused('altitude', f'{altitude:g} m is not used by {gtype.name} goals; '
                          'send 0')
    if gtype != GoalType.LAND and slope_angle != 0.0:
        raise GoalRefused('slope_angle', f'{slope_angle:g} rad is only used by LAND goals; send 0')

    uses_target = gtype in (GoalType.DRIVE_TO, GoalType.FLY_TO, GoalType.LAND) or (
        gtype == GoalType.HOVER and altitude != 0.0)
    if uses_target:
        point = list(target)
        if gtype in (GoalType.FLY_TO, GoalType.HOVER):
            point[2] = target[2] + altitude  # the setpoint itself must be inside the box
        for i, axis in enumerate('xyz'):
            if gtype == GoalType.DRIVE_TO and axis == 'z':
                continue
            lo, hi = limits.workspace_min[i], limits.workspace_max[i]
            if not lo <= point[i] <= hi:
                what = ('target.z + altitude' if axis == 'z' and gtype in (
                    GoalType.FLY_TO, GoalType.HOVER) else f'target.{axis}')
                raise GoalRefused(what, f'{point[i]:g} m is outside the workspace '
                                  f'[{lo:g}, {hi:g}] m')
    return Goal(type=gtype, target=target, yaw=yaw, speed=speed, altitude=altitude,
                slope_angle=slope_angle, slope_heading=slope_heading, hover_time=hover_time,
                start_time=start_time)
