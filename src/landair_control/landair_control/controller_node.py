"""The `controller` executable: the fusion / cascade-PID controller as a ROS 2 node in the
lockstep.

Wiring only: parameters -> one frozen ControllerConfig -> the step core (landair_control.
controller_step.ControllerStep, which the pure loop calls too) -> publishers and subscriptions.
Control laws live in landair_control.controller (and lqr, pid, mixer, drive).

Lockstep part: once it holds PlantState k, Mode k and PlannerStatus k, and the Trajectory of the
revision that status names (latched; it may arrive after the status), the node runs one
controller step at now = t_k (the state's stamp), dt = 1 / control_rate_hz, and publishes
landair_msgs/ActuatorCommand step k. A PlantState k seen again (the plant re-sends while it
waits) gets the cached command again. Non-finite or stale inputs are refused with a throttled
error and answered with the safe command (rotors idle, wheels stopped, full brake), so the plant
never waits forever on a bad input.

Parameters: ``mode`` (fusion | pid), ``plant_config`` and ``control_rate_hz``, then every scalar
of ControllerConfig, ``cascade.*`` (CascadeConfig, with ``cascade.<loop>.kp/ki/kd/i_limit/
out_limit/d_tau`` for its PID loops) and ``lqr.*`` (LqrConfig, ``lqr.heights`` a list), each
declared with its built-in default and a range; the core validates the combination and names the
bad field.
"""
import dataclasses

from landair_common import qos, topics
from landair_common.interface import Topic, help_text, sim_time_topics
from landair_common.lockstep import StepJoin
from landair_common.node_main import run_node
from landair_common.params_ros import ConfigError, declare
from landair_common.stack_node import StackNode
from landair_control.controller import ControllerConfig
from landair_control.controller_step import (ALL_PARAMS, BASE_PARAMS, CASCADE_PARAMS,
                                             CONTROLLER_PARAMS, LQR_PARAMS, ControllerStep,
                                             controller_from)
from landair_control.lqr import LqrConfig
from landair_model.params import ParameterError, load_plant_params
from landair_msgs.msg import ActuatorCommand, PlannerStatus, PlantState, Trajectory
from landair_msgs.msg import Mode as ModeMsg

__all__ = ('BASE_PARAMS', 'CONTROLLER_PARAMS', 'CASCADE_PARAMS', 'LQR_PARAMS',
           'ControllerNode', 'main')


@dataclasses.dataclass(frozen=True)
class ControllerNodeConfig:
    plant_config: str
    control_rate_hz: float
    controller: ControllerConfig


class ControllerNode(StackNode):

    def __init__(self, **kwargs):
        super().__init__('controller', **kwargs)
        self.default_to_sim_time()
        values = declare(self, ALL_PARAMS, also=('lqr.heights',))
        heights = self.declare_parameter('lqr.heights', list(LqrConfig().heights)).value
        try:
            params = load_plant_params(values['plant_config'] or None)
        except (ParameterError, OSError) as exc:
            raise ConfigError(f"plant_config '{values['plant_config']}': {exc}") from exc
        self.controller = controller_from(values, heights, params)
        core = self.controller.config
        self.cfg = ControllerNodeConfig(values['plant_config'], values['control_rate_hz'], core)
        self.dt = 1.0 / self.cfg.control_rate_hz
        self.core = ControllerStep(self.controller, self.dt)
        self.join = StepJoin(('state', 'mode', 'status'))
        self.pending = None          # inputs of a step waiting for its trajectory
        self.start_answering()
        self.pub_cmd = self.create_publisher(ActuatorCommand, topics.ACTUATOR_COMMAND,
                                             qos.COMMAND)
        self.create_subscription(PlantState, topics.PLANT_STATE, self.on_state, qos.STATE)
        self.create_subscription(ModeMsg, topics.MODE, self.on_mode, qos.LATCHED)
        self.create_subscription(PlannerStatus, topics.PLANNER_STATUS, self.on_status,
                                 qos.COMMAND)
        self.create_subscription(Trajectory, topics.TRAJECTORY, self.on_trajectory, qos.LATCHED)
        self.get_logger().info(f'controller up: {core.kind}, {self.cfg.control_rate_hz:g} Hz')

    @property
    def refused(self):
        return self.core.refused

    @property
    def trajectories(self):
        return self.core.trajectories

    # -- inputs -------------------------------------------------------------------------------
    def on_state(self, msg):
        if self.is_new_state(msg, self.pub_cmd):
            self.offer('state', int(msg.step), msg)

    def on_mode(self, msg):
        if int(msg.step) > self.last_step:
            self.offer('mode', int(msg.step), msg)

    def on_status(self, msg):
        if int(msg.step) > self.last_step:
            self.offer('status', int(msg.step), msg)

    def on_trajectory(self, msg):
        self.core.add_trajectory(msg)
        if self.pending is not None and self.core.has_trajectory(self.pending[1]['status']):
            step, inputs = self.pending
            self.pending = None
            self.on_step(step, inputs)

    def offer(self, name, step, msg):
        inputs = self.join.offer(name, step, msg)
        if inputs is None:
            return
        if not self.core.has_trajectory(inputs['status']):
            self.pending = (step, inputs)  # its Trajectory is on the way
            return
        self.on_step(step, inputs)

    # -- one lockstep step --------------------------------------------------------------------
    def on_step(self, step, inputs):
        msg, error = self.core.step(inputs['state'], inputs['mode'], inputs['status'])
        if error is not None:
            self.get_logger().error(error, throttle_duration_sec=1.0)
        self.answer(step, msg, self.pub_cmd)


# Every endpoint of the node (tests/test_node_help.py checks the node creates exactly these).
TOPICS = (
    Topic('publishes', topics.ACTUATOR_COMMAND, ActuatorCommand, qos.COMMAND,
          'rotor speeds, drive, steering, brake, step k (answers the lockstep)'),
    Topic('subscribes', topics.PLANT_STATE, PlantState, qos.STATE, 'plant state k'),
    Topic('subscribes', topics.MODE, ModeMsg, qos.LATCHED, 'FSM mode k'),
    Topic('subscribes', topics.PLANNER_STATUS, PlannerStatus, qos.COMMAND,
          'planner revision in force at step k'),
    Topic('subscribes', topics.TRAJECTORY, Trajectory, qos.LATCHED, 'the plans'),
    *sim_time_topics(),
)


def node_help():
    """The ``controller --help`` text, from ALL_PARAMS, lqr.heights and TOPICS."""
    return help_text('controller', __doc__, ALL_PARAMS, TOPICS, extra_params=(
        ('lqr.heights', list(LqrConfig().heights),
         'CoM heights above ground of the LQR gain schedule, m'),))


def main(args=None):
    return run_node(ControllerNode, 'controller', args, help=node_help)


if __name__ == '__main__':
    raise SystemExit(main())
