"""The `planner` executable: the JLT landing planner as a ROS 2 node in the lockstep.

Wiring only: parameters -> one frozen PlannerConfig -> the core JltPlanner -> publishers and
subscriptions. Planning, checks and costs live in landair_control.planner.

Lockstep part: once it holds PlantState k and Mode k (same step), the node
- asks landair_control.replan.LandingReplanner (the decision the pure loop shares) whether to
  plan: on TRAJECTORY_PLANNING with a goal id it has not planned for yet, and every
  ``replan_period_steps`` steps of TRAJECTORY_PLANNING / LANDING after that (receding horizon,
  from the measured state); a landing from the measured position and velocity to the Mode's
  target (the touchdown point on the terrain) on the Mode's slope, the flat ground under the
  robot as the floor; it publishes the new landair_msgs/Trajectory (latched, revision + 1, a
  first plan feasible or not, with the reason; an infeasible replan is dropped) first,
- then answers landair_msgs/PlannerStatus step k naming the revision in force (0 outside
  TRAJECTORY_PLANNING / LANDING or when the plan is infeasible).
A PlantState k seen again (the plant re-sends while it waits) gets the cached status again.
Non-finite or stale inputs (a step older than the last answered one, a Mode of another step) are
refused with a throttled error; the answer is then a status with no trajectory in force (the
controller's safe fallback).
"""
import dataclasses
import math

import numpy as np
from landair_msgs.msg import Mode as ModeMsg
from landair_msgs.msg import PlannerStatus, PlantState, Trajectory
from rclpy.parameter import Parameter

from landair_control import conversions
from landair_control.controller import contact_height, contact_points
from landair_control.planner import (JltPlanner, PlannerConfig, PlannerConfigError,
                                     PlanningInputError)
from landair_control.replan import LandingReplanner, ReplanConfig, ReplanConfigError
from landair_fsm.modes import Mode
from landair_sim.node_main import run_node
from landair_sim import qos, topics
from landair_sim.lockstep import StepJoin
from landair_sim.params import ParameterError, load_plant_params
from landair_sim.params_ros import ConfigError, Param, declare
from landair_sim.stack_node import StackNode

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
PLANNING_MODES = (Mode.TRAJECTORY_PLANNING, Mode.LANDING)


@dataclasses.dataclass(frozen=True)
class PlannerNodeConfig:
    plant_config: str
    planner: PlannerConfig
    replan: ReplanConfig = ReplanConfig()


def planner_config_from(values, lists, params):
    """PlannerConfig from the node's parameter values and the plant parameters."""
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
        touchdown_height=contact_height(params),
        contact_points=tuple(map(tuple, contact_points(params).tolist())),
        max_duration=values['max_duration'],
        clearance_tolerance=values['clearance_tolerance'],
        wheel_clearance=values['wheel_clearance'],
        duration_window=values['duration_window'],
        check_all_candidates=values['check_all_candidates'], **lists)


def declare_lists(node, table, kind):
    out = {}
    for name, default, text in table:
        value = node.declare_parameter(name, default).value
        try:
            out[name] = tuple(kind(v) for v in value)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"parameter '{name}' must be a list ({text}): {exc}") from exc
    return out


class PlannerNode(StackNode):

    def __init__(self, **kwargs):
        super().__init__('planner', **kwargs)
        if 'use_sim_time' not in self._parameter_overrides:
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        values = declare(self, PARAMS, also=[n for n, _, _ in LIST_PARAMS + MODE_PARAMS])
        lists = declare_lists(self, LIST_PARAMS, float)
        lists.update(declare_lists(self, MODE_PARAMS, str))
        try:
            params = load_plant_params(values['plant_config'] or None)
        except (ParameterError, OSError) as exc:
            raise ConfigError(f"plant_config '{values['plant_config']}': {exc}") from exc
        try:
            planner_cfg = planner_config_from(values, lists, params)
            replan_cfg = ReplanConfig(values['replan_period_steps'],
                                      values['replan_min_remaining'])
        except (PlannerConfigError, ReplanConfigError) as exc:
            raise ConfigError(str(exc)) from exc
        self.cfg = PlannerNodeConfig(values['plant_config'], planner_cfg, replan_cfg)
        self.planner = JltPlanner(self.cfg.planner)
        self.replanner = LandingReplanner(self.planner, self.cfg.replan)
        self.join = StepJoin(('state', 'mode'))
        self.last_step = -1
        self.cache = None            # PlannerStatus of the last answered step
        self.pub_traj = self.create_publisher(Trajectory, topics.TRAJECTORY, qos.LATCHED)
        self.pub_status = self.create_publisher(PlannerStatus, topics.PLANNER_STATUS,
                                                qos.COMMAND)
        self.create_subscription(PlantState, topics.PLANT_STATE, self.on_state, qos.STATE)
        self.create_subscription(ModeMsg, topics.MODE, self.on_mode, qos.LATCHED)
        self.get_logger().info(
            f'planner up: {len(self.cfg.planner.approach_speeds)} approach speeds, '
            f'{len(self.cfg.planner.jerk_scales)} jerk scalings, touchdown height '
            f'{self.cfg.planner.touchdown_height:.3f} m')

    # -- inputs -------------------------------------------------------------------------------
    def on_state(self, msg):
        step = int(msg.step)
        if step == self.last_step and self.cache is not None:
            self.pub_status.publish(self.cache)   # the plant re-sent state k: answer again
            return
        if step < self.last_step:
            self.get_logger().error(f'stale PlantState step {step} (answered {self.last_step})',
                                    throttle_duration_sec=1.0)
            return
        self.offer('state', step, msg)

    def on_mode(self, msg):
        step = int(msg.step)
        if step < self.last_step:
            return  # a latched Mode of an older step (late joiner): nothing to do
        self.offer('mode', step, msg)

    def offer(self, name, step, msg):
        inputs = self.join.offer(name, step, msg)
        if inputs is not None:
            self.on_step(step, inputs['state'], inputs['mode'])

    # -- one lockstep step --------------------------------------------------------------------
    def on_step(self, step, state_msg, mode_msg):
        stamp = state_msg.header.stamp
        try:
            state = conversions.state_from_msg(state_msg)
            mode = Mode(mode_msg.mode)
            setpoint = conversions.setpoint_from_mode(mode_msg)
            if not (np.all(np.isfinite(state.position)) and np.all(np.isfinite(
                    state.velocity_world)) and math.isfinite(state.terrain_height)):
                raise PlanningInputError('plant state position/velocity/terrain_height not '
                                         'finite')
        except (ValueError, PlanningInputError) as exc:
            self.get_logger().error(f'step {step}: refused input ({exc}); no trajectory in '
                                    'force', throttle_duration_sec=1.0)
            self.replanner.drop()
            self.answer(step, stamp, False, f'refused input: {exc}')
            return
        decision = self.replanner.step(step, mode, setpoint, state)
        if mode not in PLANNING_MODES:
            self.answer(step, stamp, False, decision.reason)
            return
        if decision.plan is not None:
            self.pub_traj.publish(conversions.trajectory_msg(
                decision.plan, decision.revision, setpoint.goal_id, step, stamp, state.t))
        # rclpy fixes the severity of a call site at its first call: one site per severity.
        # A feasible replan (10 per second) or a dropped one is not logged.
        if decision.plan is not None and decision.plan.feasible:
            if not decision.replan:
                self.get_logger().info(decision.reason)
        elif decision.plan is not None or 'cannot plan' in decision.reason:
            self.get_logger().error(decision.reason)
        self.answer(step, stamp, decision.in_force > 0,
                    'trajectory in force' if decision.in_force else 'no feasible trajectory')

    @property
    def in_force(self):
        """Revision in force (0 = none)."""
        return self.replanner.in_force

    def answer(self, step, stamp, planning, reason):
        msg = conversions.planner_status_msg(step, stamp, self.replanner.in_force, planning,
                                             reason)
        self.pub_status.publish(msg)
        self.cache = msg
        self.last_step = step


def main(args=None):
    return run_node(PlannerNode, 'planner', args)


if __name__ == '__main__':
    raise SystemExit(main())
