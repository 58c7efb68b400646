"""The planner's part of one lockstep step, without ROS: the parameter table, the config built
from it, and ``PlannerStep``, which the planner node, the in-process composition and the pure
loop all call, so a planning change is made once. No rclpy (it builds message objects through
landair_control.conversions, never touches a middleware).

Per control step k, from PlantState k and Mode k (``PlannerStep.step``): the plan/replan
decision of landair_control.replan.LandingReplanner (the first plan of a goal in
TRAJECTORY_PLANNING, and, with ``replan_period_steps`` > 0, receding-horizon replans), a new
landair_msgs/Trajectory when it plans (revision + 1; a first plan feasible or not, with the
reason; an infeasible replan is dropped), then the landair_msgs/PlannerStatus of step k naming
the revision in force (0 outside TRAJECTORY_PLANNING / LANDING, when the plan is infeasible or
the input was refused).
"""
import dataclasses
import math

from landair_common.params_ros import ConfigError, Param, check_overrides
from landair_control import conversions
from landair_control.planner import (JltPlanner, PlannerConfig, PlannerConfigError,
                                     PlanningInputError)
from landair_control.replan import (PLANNING_MODES, LandingReplanner, ReplanConfig,
                                    ReplanConfigError)
from landair_model import geometry
from landair_model.modes import Mode

PARAMS = (
    Param('plant_config', '', 'plant parameter YAML for mass, thrust and geometry; "" = built-in'),
    Param('max_velocity_xy', 6.0, 'horizontal velocity limit per axis, m/s', 0.1, 20.0),
    Param('max_climb_speed', 1.5, 'vertical velocity limit up, m/s', 0.1, 10.0),
    Param('max_descent_speed', 1.5, 'vertical velocity limit down, m/s', 0.1, 10.0),
    Param('max_acceleration_xy', 7.0, 'horizontal acceleration limit per axis, m/s^2', 0.1, 30.0),
    Param('max_acceleration_up', 3.0, 'vertical acceleration limit up, m/s^2', 0.1, 30.0),
    Param('max_acceleration_down', 4.0, 'vertical acceleration limit down, m/s^2', 0.1, 9.0),
    Param('max_jerk_xy', 12.0, 'horizontal jerk limit per axis, m/s^3', 0.1, 200.0),
    Param('max_jerk_z', 8.0, 'vertical jerk limit, m/s^3', 0.1, 200.0),
    Param('max_body_rate', 2.0, 'body-rate bound along the trajectory, rad/s', 0.05, 20.0),
    Param('min_thrust_to_weight', 0.3, 'f_min as a fraction of the weight', 0.0, 1.0),
    Param('max_thrust_fraction', 0.8, 'f_max as a fraction of the rotors maximum thrust', 0.1,
          1.0),
    Param('max_duration', 30.0, 'longest accepted trajectory, s', 1.0, 600.0),
    Param('clearance_tolerance', 0.02, 'allowed CoM dip below the touchdown height, m', 0.0, 1.0),
    Param('wheel_clearance', 0.03, 'least wheel clearance before the settle segment, m', 0.0,
          1.0),
    Param('check_all_candidates', False, 'check every candidate, not only up to the winner'),
    Param('replan_period_steps', 0, 'control steps between receding-horizon replans (0 = plan '
          'once per goal)', 0, 100000),
    Param('replan_min_remaining', 0.8, 'no replan once less than this is left of the plan, s',
          0.0, 60.0),
    Param('duration_window', 0.15, 'jerk cost ranks feasible candidates within this fraction of '
          'the shortest feasible duration', 0.0, 10.0),
)
LIST_PARAMS = (
    ('approach_speeds', [0.2, 0.3], 'candidate touchdown speeds along the normal, m/s'),
    ('settle_times', [0.4], 'candidate durations of the final zero-jerk segment, s'),
    ('velocity_scales', [1.0, 0.6], 'candidate scalings of the velocity limits'),
    ('jerk_scales', [1.0, 0.5, 0.25], 'candidate scalings of the jerk limits'),
    ('duration_scales', [1.0, 1.5], 'candidate stretches of the time-optimal duration'),
)
MODE_PARAMS = (
    ('touchdown_modes', ['level', 'glide'], 'candidate terminal accelerations (level, glide)'),
)
LIST_NAMES = tuple(name for name, _, _ in LIST_PARAMS + MODE_PARAMS)


def list_values(given):
    """{name: tuple} of the list parameters: ``given[name]`` where present, else the default;
    floats for LIST_PARAMS, strings for MODE_PARAMS. ConfigError names a malformed list."""
    out = {}
    for table, kind in ((LIST_PARAMS, float), (MODE_PARAMS, str)):
        for name, default, text in table:
            value = given.get(name, default)
            try:
                out[name] = tuple(kind(v) for v in value)
            except (TypeError, ValueError) as exc:
                raise ConfigError(f"parameter '{name}' must be a list ({text}): {exc}") from exc
    return out


def planner_config_from(values, lists, params):
    """PlannerConfig from the validated scalar values ({Param name: value}), the list values
    (``list_values``) and the plant parameters (landair_model.params.PlantParams): thrust bounds
    as fractions of the weight and of the rotors' maximum, the touchdown geometry of the model."""
    weight = params.mass * params.gravity
    v_xy, a_xy, j_xy = values['max_velocity_xy'], values['max_acceleration_xy'], \
        values['max_jerk_xy']
    return PlannerConfig(
        mass=params.mass, gravity=params.gravity,
        min_thrust=values['min_thrust_to_weight'] * weight,
        max_thrust=values['max_thrust_fraction'] * 4.0 * params.c_T
        * params.max_rotor_speed ** 2,
        max_velocity=(v_xy, v_xy, values['max_climb_speed']),
        min_velocity=(-v_xy, -v_xy, -values['max_descent_speed']),
        max_acceleration=(a_xy, a_xy, values['max_acceleration_up']),
        min_acceleration=(-a_xy, -a_xy, -values['max_acceleration_down']),
        max_jerk=(j_xy, j_xy, values['max_jerk_z']),
        max_body_rate=values['max_body_rate'],
        touchdown_height=geometry.contact_height(params),
        contact_points=tuple(map(tuple, geometry.wheel_contact_points(params).tolist())),
        max_duration=values['max_duration'],
        clearance_tolerance=values['clearance_tolerance'],
        wheel_clearance=values['wheel_clearance'],
        duration_window=values['duration_window'],
        check_all_candidates=values['check_all_candidates'], **lists)


def planner_config_of(given, params):
    """The planner node's (PlannerConfig, ReplanConfig) for parameter values ``given`` ({name:
    value}, every name optional, defaults from the tables), without ROS: what the node, the
    pure loop and tests use to configure a planner alike. ConfigError names an unknown or bad
    one."""
    scalars = {k: v for k, v in given.items() if k not in LIST_NAMES}
    values = check_overrides(PARAMS, scalars, 'planner')
    try:
        return (planner_config_from(values, list_values(given), params),
                ReplanConfig(values['replan_period_steps'], values['replan_min_remaining']))
    except (PlannerConfigError, ReplanConfigError) as exc:
        raise ConfigError(str(exc)) from exc


@dataclasses.dataclass(frozen=True)
class PlannerAnswer:
    """What the planner publishes for one step: status (landair_msgs/PlannerStatus), trajectory
    (landair_msgs/Trajectory, published before the status) or None, and log, a (severity,
    text) pair for the node's logger ('info' or 'error') or None."""
    status: object
    trajectory: object = None
    log: tuple = None


class PlannerStep:
    """The planner's lockstep state (the LandingReplanner: which goal was planned, the revision
    in force, the plan in force) and its step. ``PlannerStep(config, replan)`` with a
    PlannerConfig and a ReplanConfig; ``step(state_msg, mode_msg)`` -> PlannerAnswer for the step
    of state_msg."""

    def __init__(self, config, replan=None):
        self.planner = JltPlanner(config)
        self.replanner = LandingReplanner(self.planner, replan)

    @property
    def in_force(self):
        """Revision in force (0 = none)."""
        return self.replanner.in_force

    def step(self, state_msg, mode_msg, setpoint=None, state=None):
        """PlannerAnswer for the step of state_msg. setpoint, state: optional, the Setpoint and
        StateView that conversions.setpoint_from_mode / state_from_msg make of these same
        messages, when the caller has them already (the pure loop converts once for planner
        and controller); None: converted here."""
        step, stamp = int(state_msg.step), state_msg.header.stamp
        try:
            mode = Mode(mode_msg.mode)
            if setpoint is None:
                setpoint = conversions.setpoint_from_mode(mode_msg)
            p, v = state_msg.pose.position, state_msg.velocity_world
            if not all(map(math.isfinite, (p.x, p.y, p.z, v.x, v.y, v.z,
                                           state_msg.terrain_height))):
                raise PlanningInputError('plant state position/velocity/terrain_height not '
                                         'finite')
        except (ValueError, PlanningInputError) as exc:
            self.replanner.drop()
            return PlannerAnswer(self._status(step, stamp, False, f'refused input: {exc}'), None,
                                 ('error', f'step {step}: refused input ({exc}); no trajectory '
                                  'in force'))
        if mode not in PLANNING_MODES:
            decision = self.replanner.step(step, mode, None, None)   # reads neither there
            return PlannerAnswer(self._status(step, stamp, False, decision.reason))
        if state is None:
            state = conversions.state_from_msg(state_msg)
        decision = self.replanner.step(step, mode, setpoint, state)
        trajectory = log = None
        if decision.plan is not None:
            trajectory = conversions.trajectory_msg(decision.plan, decision.revision,
                                                    setpoint.goal_id, step, stamp, state.t)
            if not decision.plan.feasible:
                log = ('error', decision.reason)
            elif not decision.replan:      # a feasible replan (up to 10 per second) is not logged
                log = ('info', decision.reason)
        elif 'cannot plan' in decision.reason:
            log = ('error', decision.reason)
        in_force = self.replanner.in_force
        reason = 'trajectory in force' if in_force else 'no feasible trajectory'
        return PlannerAnswer(self._status(step, stamp, in_force > 0, reason), trajectory, log)

    def _status(self, step, stamp, planning, reason):
        return conversions.planner_status_msg(step, stamp, self.replanner.in_force, planning,
                                              reason)
