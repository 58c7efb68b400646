"""The controller's part of one lockstep step, without ROS: the parameter table (every field of
ControllerConfig, CascadeConfig and LqrConfig, declared from the dataclasses' own defaults), the
config built from it, and ``ControllerStep``, which the controller node, the in-process
composition and the pure loop all call, so a control change is made once. No rclpy.

Per control step k, from PlantState k, Mode k, PlannerStatus k and the Trajectory of the revision
that status names: one ``Controller.step`` at now = t_k (the state's stamp), dt = 1 /
control_rate_hz, and the landair_msgs/ActuatorCommand of step k. Non-finite or malformed inputs
are answered with the safe command (rotors idle, wheels stopped, full brake) and counted, so the
plant never waits forever on a bad input.
"""
import dataclasses
import math

from landair_common.params_ros import ConfigError, Param, check_overrides
from landair_control import conversions
from landair_control.controller import (Controller, ControllerConfig, ControllerConfigError,
                                        ControllerInputError)
from landair_control.lqr import LqrConfig, LqrConfigError
from landair_control.pid import CascadeConfig, PidConfigError, PidGains
from landair_control.segments import SegmentError
from landair_model.modes import Mode

BASE_PARAMS = (
    Param('mode', 'fusion', 'controller kind', choices=('fusion', 'pid')),
    Param('plant_config', '', 'plant parameter YAML (mixer geometry, mass); "" = built-in'),
    Param('control_rate_hz', 250.0, 'control rate of the lockstep (dt = 1 / rate), Hz', 10.0,
          2000.0),
)
SKIP = {'kind', 'cascade', 'lqr', 'drive', 'ride_height', 'heights'}


def _described(field, unit=None):
    """'<doc>, <unit>' of a config field's metadata (landair_model.params.described), the form
    whose trailing unit ``--help`` shows (landair_common.interface.unit_of)."""
    doc, unit = field.metadata['doc'], field.metadata['unit'] if unit is None else unit
    return f'{doc}, {unit}' if unit else doc


def _pid_unit(unit, loop):
    """A PidGains unit ('out/err', 'out/err/s', 'out s/err', 'out', 's') in the units of
    ``loop``, whose doc ends 'err -> out' (e.g. 'm -> m/s'). Each loop of the cascade outputs
    the rate of its input, so kp is 1/s, ki 1/s^2 and kd 1 in every one of them."""
    err, out = (u.strip() for u in loop.rsplit(', ', 1)[-1].split('->'))
    per_s = out == err + '/s' or (err.endswith('/s') and out == err[:-2] + '/s^2')
    gains = {'out/err': '1/s', 'out/err/s': '1/s^2', 'out s/err': '1'}
    if unit in gains and per_s:
        return gains[unit]
    return unit.replace('out', out).replace('err', err)


def _scalar_params(cls, prefix):
    """Param entries for every scalar field of a config dataclass (its default, its description
    and unit from the field's metadata, range [0, inf); the dataclass itself validates and names
    the field). A PID's infinite limits are declared as 1e9, read back as 'no limit'."""
    out = []
    defaults = cls()
    for f in dataclasses.fields(cls):
        if f.name in SKIP:
            continue
        value = getattr(defaults, f.name)
        name = prefix + f.name
        if isinstance(value, PidGains):
            loop = f.metadata['doc']
            for g in dataclasses.fields(PidGains):
                v = float(getattr(value, g.name))
                if math.isinf(v):
                    v = 1e9  # 'no limit'
                unit = _pid_unit(g.metadata['unit'], loop)
                out.append(Param(f'{name}.{g.name}', v, f'{loop}: ' + _described(g, unit), 0.0))
        elif isinstance(value, bool):
            out.append(Param(name, value, _described(f)))
        elif isinstance(value, (int, float)):
            out.append(Param(name, float(value), _described(f), 0.0))
    return tuple(out)


CONTROLLER_PARAMS = _scalar_params(ControllerConfig, '')
CASCADE_PARAMS = _scalar_params(CascadeConfig, 'cascade.')
LQR_PARAMS = _scalar_params(LqrConfig, 'lqr.')
ALL_PARAMS = BASE_PARAMS + CONTROLLER_PARAMS + CASCADE_PARAMS + LQR_PARAMS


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


def controller_of(given, params):
    """The controller node's Controller for parameter values ``given`` ({name: value}, every
    name optional: defaults from the tables; ``lqr.heights`` a list), and its control period dt
    s, without ROS: what the pure loop uses to run the controller exactly as the node would.
    ConfigError names an unknown or bad parameter."""
    scalars = {k: v for k, v in given.items() if k != 'lqr.heights'}
    values = check_overrides(ALL_PARAMS, scalars, 'controller', also=('lqr.heights',))
    heights = given.get('lqr.heights', LqrConfig().heights)
    return controller_from(values, heights, params), 1.0 / values['control_rate_hz']


def controller_from(values, heights, params):
    """Controller from validated scalar values, the LQR schedule heights (m) and PlantParams;
    the cores' typed errors become one ConfigError naming the field."""
    try:
        return Controller(controller_config_from(values, tuple(float(h) for h in heights)),
                          params)
    except (ControllerConfigError, LqrConfigError, PidConfigError, ValueError,
            TypeError) as exc:
        raise ConfigError(str(exc)) from exc


class ControllerStep:
    """The controller's lockstep state (the latched trajectories by revision) and its step.

    ``add_trajectory(msg)`` keeps a landair_msgs/Trajectory (the four newest revisions);
    ``has_trajectory(status)`` says whether the trajectory a PlannerStatus names is here (the
    node waits for it otherwise); ``step(state_msg, mode_msg, status)`` -> (ActuatorCommand, error
    text or None)."""

    KEEP = 4

    def __init__(self, controller, dt):
        self.controller = controller
        self.dt = dt
        self.trajectories = {}       # revision -> Trajectory message
        self.trajectory_refs = conversions.TrajectoryRefCache()
        self.refused = 0

    def add_trajectory(self, msg):
        self.trajectories[int(msg.revision)] = msg
        for old in sorted(self.trajectories)[:-self.KEEP]:
            del self.trajectories[old]

    def has_trajectory(self, status):
        revision = int(status.revision)
        return not revision or revision in self.trajectories

    def step(self, state_msg, mode_msg, status, setpoint=None, state=None):
        """(ActuatorCommand, error text or None) for the step of state_msg. setpoint, state:
        optional, the Setpoint and StateView that conversions.setpoint_from_mode /
        state_from_msg make of these same messages, when the caller has them already (the pure
        loop converts once for planner and controller); None: converted here."""
        step, stamp = int(state_msg.step), state_msg.header.stamp
        error = None
        try:
            if state is None:
                state = conversions.state_from_msg(state_msg)
            if setpoint is None:
                setpoint = conversions.setpoint_from_mode(mode_msg)
            trajectory = None
            if status.revision:
                trajectory = self.trajectory_refs.get(
                    self.trajectories[int(status.revision)], setpoint.yaw)
            command = self.controller.step(state.t, self.dt, state, Mode(mode_msg.mode),
                                           setpoint, trajectory)
        except (ControllerInputError, SegmentError, ValueError, KeyError) as exc:
            self.refused += 1
            error = f'step {step}: refused input ({exc}); safe command'
            command = self.controller.safe_command()
        return conversions.actuator_msg(command, step, stamp), error
