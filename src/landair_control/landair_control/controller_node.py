"""The `controller` executable: the fusion / cascade-PID controller as a ROS 2 node in the
lockstep.

Wiring only: parameters -> one frozen ControllerConfig -> the core Controller -> publishers and
subscriptions. Control laws live in landair_control.controller (and lqr, pid, mixer, drive).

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
import math

from landair_msgs.msg import ActuatorCommand, PlannerStatus, PlantState, Trajectory
from landair_msgs.msg import Mode as ModeMsg
from rclpy.parameter import Parameter

from landair_control import conversions
from landair_control.controller import (Controller, ControllerConfig, ControllerConfigError,
                                        ControllerInputError)
from landair_control.lqr import LqrConfig, LqrConfigError
from landair_control.pid import CascadeConfig, PidConfigError, PidGains
from landair_control.segments import SegmentError
from landair_model.modes import Mode
from landair_common.node_main import run_node
from landair_common import qos, topics
from landair_common.lockstep import StepJoin
from landair_model.params import ParameterError, load_plant_params
from landair_common.params_ros import ConfigError, Param, declare
from landair_common.stack_node import StackNode

BASE_PARAMS = (
    Param('mode', 'fusion', 'controller kind', choices=('fusion', 'pid')),
    Param('plant_config', '', 'plant parameter YAML (mixer geometry, mass); "" = built-in'),
    Param('control_rate_hz', 250.0, 'control rate of the lockstep (dt = 1 / rate), Hz', 10.0,
          2000.0),
)
SKIP = {'kind', 'cascade', 'lqr', 'drive', 'ride_height', 'heights'}


def _scalar_params(cls, prefix):
    """Param entries for every scalar field of a config dataclass (its defaults, a wide range;
    the dataclass itself validates and names the field)."""
    out = []
    defaults = cls()
    for f in dataclasses.fields(cls):
        if f.name in SKIP:
            continue
        value = getattr(defaults, f.name)
        name = prefix + f.name
        if isinstance(value, PidGains):
            for g in dataclasses.fields(PidGains):
                v = float(getattr(value, g.name))
                if math.isinf(v):
                    v = 1e9  # 'no limit'
                out.append(Param(f'{name}.{g.name}', v, f'{name} PID {g.name}', 0.0, 1e9))
        elif isinstance(value, bool):
            out.append(Param(name, value, name))
        elif isinstance(value, (int, float)):
            out.append(Param(name, float(value), name, 0.0, 1e9))
    return tuple(out)


CONTROLLER_PARAMS = _scalar_params(ControllerConfig, '')
CASCADE_PARAMS = _scalar_params(CascadeConfig, 'cascade.')
LQR_PARAMS = _scalar_params(LqrConfig, 'lqr.')


def _section(values, cls, prefix):
    kwargs = {}
    for f in dataclasses.fields(cls):
        name = prefix + f.name
        if f.name in SKIP:
            continue
        default = getattr(cls(), f.name)
        if isinstance(default, PidGains):
            g = {k.name: values[f'{name}.{k.name}'] for k in dataclasses.fields(PidGains)}
            g = {k: (math.inf if v >= 1e9 else v) for k, v in g.items()}
            kwargs[f.name] = PidGains(**g)
        elif name in values:
            kwargs[f.name] = values[name]
    return kwargs


def controller_config_from(values, heights):
    """ControllerConfig from the declared parameter values (raises the cores' typed errors)."""
    cascade = CascadeConfig(**_section(values, CascadeConfig, 'cascade.'))
    lqr = LqrConfig(heights=heights, **_section(values, LqrConfig, 'lqr.'))
    return ControllerConfig(kind=values['mode'], cascade=cascade, lqr=lqr,
                            **_section(values, ControllerConfig, ''))


@dataclasses.dataclass(frozen=True)
class ControllerNodeConfig:
    plant_config: str
    control_rate_hz: float
    controller: ControllerConfig


class ControllerNode(StackNode):

    def __init__(self, **kwargs):
        super().__init__('controller', **kwargs)
        if 'use_sim_time' not in self._parameter_overrides:
            self.set_parameters([Parameter('use_sim_time', Parameter.Type.BOOL, True)])
        values = declare(self, BASE_PARAMS + CONTROLLER_PARAMS + CASCADE_PARAMS + LQR_PARAMS,
                         also=('lqr.heights',))
        heights = self.declare_parameter('lqr.heights', list(LqrConfig().heights)).value
        try:
            params = load_plant_params(values['plant_config'] or None)
        except (ParameterError, OSError) as exc:
            raise ConfigError(f"plant_config '{values['plant_config']}': {exc}") from exc
        try:
            core = controller_config_from(values, tuple(float(h) for h in heights))
            self.controller = Controller(core, params)
        except (ControllerConfigError, LqrConfigError, PidConfigError, ValueError) as exc:
            raise ConfigError(str(exc)) from exc
        self.cfg = ControllerNodeConfig(values['plant_config'], values['control_rate_hz'], core)
        self.dt = 1.0 / self.cfg.control_rate_hz
        self.join = StepJoin(('state', 'mode', 'status'))
        self.trajectories = {}       # revision -> Trajectory message (latched, kept a few)
        self.trajectory_refs = conversions.TrajectoryRefCache()
        self.pending = None          # inputs of a step waiting for its trajectory
        self.last_step = -1
        self.cache = None            # ActuatorCommand of the last answered step
        self.refused = 0
        self.pub_cmd = self.create_publisher(ActuatorCommand, topics.ACTUATOR_COMMAND,
                                             qos.COMMAND)
        self.create_subscription(PlantState, topics.PLANT_STATE, self.on_state, qos.STATE)
        self.create_subscription(ModeMsg, topics.MODE, self.on_mode, qos.LATCHED)
        self.create_subscription(PlannerStatus, topics.PLANNER_STATUS, self.on_status,
                                 qos.COMMAND)
        self.create_subscription(Trajectory, topics.TRAJECTORY, self.on_trajectory, qos.LATCHED)
        self.get_logger().info(f'controller up: {core.kind}, {self.cfg.control_rate_hz:g} Hz')

    # -- inputs -------------------------------------------------------------------------------
    def on_state(self, msg):
        step = int(msg.step)
        if step == self.last_step and self.cache is not None:
            self.pub_cmd.publish(self.cache)   # the plant re-sent state k: answer again
            return
        if step < self.last_step:
            self.get_logger().error(f'stale PlantState step {step} (answered {self.last_step})',
                                    throttle_duration_sec=1.0)
            return
        self.offer('state', step, msg)

    def on_mode(self, msg):
        if int(msg.step) > self.last_step:
            self.offer('mode', int(msg.step), msg)

    def on_status(self, msg):
        if int(msg.step) > self.last_step:
            self.offer('status', int(msg.step), msg)

    def on_trajectory(self, msg):
        self.trajectories[int(msg.revision)] = msg
        for old in sorted(self.trajectories)[:-4]:
            del self.trajectories[old]
        if self.pending is not None and int(msg.revision) == int(
                self.pending[2].revision):
            step, inputs, _ = self.pending
            self.pending = None
            self.on_step(step, inputs)

    def offer(self, name, step, msg):
        inputs = self.join.offer(name, step, msg)
        if inputs is None:
            return
        revision = int(inputs['status'].revision)
        if revision and revision not in self.trajectories:
            self.pending = (step, inputs, inputs['status'])  # its Trajectory is on the way
            return
        self.on_step(step, inputs)

    # -- one lockstep step --------------------------------------------------------------------
    def on_step(self, step, inputs):
        state_msg, mode_msg, status = inputs['state'], inputs['mode'], inputs['status']
        stamp = state_msg.header.stamp
        try:
            state = conversions.state_from_msg(state_msg)
            mode = Mode(mode_msg.mode)
            setpoint = conversions.setpoint_from_mode(mode_msg)
            trajectory = None
            if status.revision:
                trajectory = self.trajectory_refs.get(
                    self.trajectories[int(status.revision)], setpoint.yaw)
            command = self.controller.step(state.t, self.dt, state, mode, setpoint, trajectory)
        except (ControllerInputError, SegmentError, ValueError) as exc:
            self.refused += 1
            self.get_logger().error(f'step {step}: refused input ({exc}); safe command',
                                    throttle_duration_sec=1.0)
            command = self.controller.safe_command()
        msg = conversions.actuator_msg(command, step, stamp)
        self.pub_cmd.publish(msg)
        self.cache = msg
        self.last_step = step


def main(args=None):
    return run_node(ControllerNode, 'controller', args)


if __name__ == '__main__':
    raise SystemExit(main())
