"""The `planner` executable: the JLT landing planner as a ROS 2 node in the lockstep.

Wiring only: parameters -> one frozen PlannerConfig -> the step core (landair_control.
planner_step.PlannerStep, which the pure loop calls too) -> publishers and subscriptions.
Planning, checks and costs live in landair_control.planner.

Lockstep part: once it holds PlantState k and Mode k (same step), the node
- replans when the mode is TRAJECTORY_PLANNING with a goal id it has not planned for yet: a
  landing from the measured position and velocity to the Mode's target (the touchdown point on
  the terrain) on the Mode's slope, the flat ground under the robot as the floor; it publishes the
  new landair_msgs/Trajectory (latched, revision + 1, feasible or not, with the reason) first,
- then answers landair_msgs/PlannerStatus step k naming the revision in force (0 outside
  TRAJECTORY_PLANNING / LANDING or when the plan is infeasible).
A PlantState k seen again (the plant re-sends while it waits) gets the cached status again.
Non-finite or stale inputs (a step older than the last answered one, a Mode of another step) are
refused with a throttled error; the answer is then a status with no trajectory in force (the
controller's safe fallback).
"""
import dataclasses

from landair_common import qos, topics
from landair_common.interface import Topic, help_text, sim_time_topics
from landair_common.lockstep import StepJoin
from landair_common.node_main import run_node
from landair_common.params_ros import ConfigError, declare
from landair_common.stack_node import StackNode
from landair_control.planner import PlannerConfig
from landair_control.replan import ReplanConfig
from landair_control.planner_step import (LIST_NAMES, LIST_PARAMS, MODE_PARAMS, PARAMS,
                                          PlannerStep, list_values, planner_config_of)
from landair_model.params import ParameterError, load_plant_params
from landair_msgs.msg import Mode as ModeMsg
from landair_msgs.msg import PlannerStatus, PlantState, Trajectory

__all__ = ('PARAMS', 'LIST_PARAMS', 'MODE_PARAMS', 'PlannerNode', 'main')


@dataclasses.dataclass(frozen=True)
class PlannerNodeConfig:
    plant_config: str
    planner: PlannerConfig
    replan: ReplanConfig


class PlannerNode(StackNode):

    def __init__(self, **kwargs):
        super().__init__('planner', **kwargs)
        self.default_to_sim_time()
        values = declare(self, PARAMS, also=LIST_NAMES)
        lists = {name: self.declare_parameter(name, default).value
                 for name, default, _ in LIST_PARAMS + MODE_PARAMS}
        list_values(lists)     # a malformed list is named before the plant file is read
        try:
            params = load_plant_params(values['plant_config'] or None)
        except (ParameterError, OSError) as exc:
            raise ConfigError(f"plant_config '{values['plant_config']}': {exc}") from exc
        config, replan = planner_config_of(dict(values, **lists), params)
        self.cfg = PlannerNodeConfig(values['plant_config'], config, replan)
        self.core = PlannerStep(config, replan)
        self.join = StepJoin(('state', 'mode'))
        self.start_answering()
        self.pub_traj = self.create_publisher(Trajectory, topics.TRAJECTORY, qos.LATCHED)
        self.pub_status = self.create_publisher(PlannerStatus, topics.PLANNER_STATUS,
                                                qos.COMMAND)
        self.create_subscription(PlantState, topics.PLANT_STATE, self.on_state, qos.STATE)
        self.create_subscription(ModeMsg, topics.MODE, self.on_mode, qos.LATCHED)
        self.get_logger().info(
            f'planner up: {len(config.approach_speeds)} approach speeds, '
            f'{len(config.jerk_scales)} jerk scalings, touchdown height '
            f'{config.touchdown_height:.3f} m')

    # -- inputs -------------------------------------------------------------------------------
    def on_state(self, msg):
        if self.is_new_state(msg, self.pub_status):
            self.offer('state', int(msg.step), msg)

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
        answer = self.core.step(state_msg, mode_msg)
        if answer.trajectory is not None:
            self.pub_traj.publish(answer.trajectory)
        if answer.log is not None:
            # rclpy fixes the severity of a call site at its first call: one site per severity.
            level, text = answer.log
            if level == 'info':
                self.get_logger().info(text)
            else:
                self.get_logger().error(text, throttle_duration_sec=1.0)
        self.answer(step, answer.status, self.pub_status)


# Every endpoint of the node (tests/test_node_help.py checks the node creates exactly these).
TOPICS = (
    Topic('publishes', topics.TRAJECTORY, Trajectory, qos.LATCHED,
          'the jerk-limited plan in force (one revision per plan or replan)'),
    Topic('publishes', topics.PLANNER_STATUS, PlannerStatus, qos.COMMAND,
          'the revision in force, step k (answers the lockstep)'),
    Topic('subscribes', topics.PLANT_STATE, PlantState, qos.STATE, 'plant state k'),
    Topic('subscribes', topics.MODE, ModeMsg, qos.LATCHED, 'FSM mode k and its goal'),
    *sim_time_topics(),
)


def node_help():
    """The ``planner --help`` text, from PARAMS, the list parameters and TOPICS."""
    return help_text('planner', __doc__, PARAMS, TOPICS,
                     extra_params=LIST_PARAMS + MODE_PARAMS)


def main(args=None):
    return run_node(PlannerNode, 'planner', args, help=node_help)


if __name__ == '__main__':
    raise SystemExit(main())
