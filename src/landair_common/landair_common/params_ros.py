"""Declare a node's ROS parameters from one table, with defaults, descriptions and ranges.

Each node lists its parameters once as ``Param`` entries; ``declare(node, params)`` declares
them all (ranges go into the ParameterDescriptor: ``ros2 param describe`` shows them, ROS refuses
out-of-range updates), reads the values back and raises ``ConfigError`` naming the parameter
and its allowed range or choices for a bad value. The node builds its frozen config from them.
"""
import dataclasses
import math

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor


class ConfigError(ValueError):
    """A node parameter is out of range or of the wrong type; the message names it."""


@dataclasses.dataclass(frozen=True)
class Param:
    name: str
    default: object
    description: str
    min: float = None
    max: float = None
    choices: tuple = None

    def check(self, value):
        """Return value if valid, else raise ConfigError naming this parameter."""
        kind = type(self.default)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or (kind is int and isinstance(value, bool)):
            raise ConfigError(f"parameter '{self.name}' must be {kind.__name__}, got "
                              f'{type(value).__name__} {value!r}')
        if kind is float and not math.isfinite(value):
            raise ConfigError(f"parameter '{self.name}' must be finite, got {value!r}")
        if self.min is not None and value < self.min or self.max is not None and value > self.max:
            raise ConfigError(f"parameter '{self.name}' = {value!r} is out of range "
                              f'[{self.min}, {self.max}]')
        if self.choices is not None and value not in self.choices:
            raise ConfigError(f"parameter '{self.name}' = {value!r} is not one of "
                              f'{", ".join(map(str, self.choices))}')
        return value

    def descriptor(self):
        text = self.description
        if self.choices is not None:
            text += f" (one of: {', '.join(map(str, self.choices))})"
        desc = ParameterDescriptor(name=self.name, description=text)
        if isinstance(self.default, float) and self.min is not None and self.max is not None:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(self.min), to_value=float(self.max), step=0.0)]
        elif (isinstance(self.default, int) and not isinstance(self.default, bool)
              and self.min is not None and self.max is not None):
            desc.integer_range = [IntegerRange(from_value=int(self.min), to_value=int(self.max),
                                               step=1)]
        return desc


# Parameters rclpy itself declares or reads on every node.
ROS_OWN = ('use_sim_time', 'start_type_description_service')


def _refuse_unknown(known, names, node_name):
    unknown = sorted(name for name in names
                     if name not in known and name not in ROS_OWN
                     and not name.startswith('qos_overrides.'))
    if unknown:
        raise ConfigError(f"{', '.join(repr(n) for n in unknown)}: not a parameter of node "
                          f"'{node_name}' (its parameters: {', '.join(sorted(known))})")


def check_overrides(params, given, node_name, also=()):
    """{name: validated value} for every Param, ``given[name]`` where present, else the default:
    the values ``declare`` would read back, without a ROS node (the pure loop configures the
    cores exactly as the nodes do). An unknown name raises ConfigError naming it, as declare
    does; ``also``: names the caller handles itself."""
    _refuse_unknown({p.name for p in params} | set(also), given, node_name)
    return {p.name: p.check(p.check(p.default) if p.name not in given else given[p.name])
            for p in params}


def declare(node, params, also=()):
    """Declare every Param on ``node``; return {name: validated value}. A parameter given on
    the command line or in a --params-file that the node does not have (a typo, another node's
    file) raises ConfigError naming it, instead of being ignored. ``also``: names of the
    parameters the node declares itself (lists, for instance)."""
    overrides = node.given_parameters()   # a StackNode (landair_common.stack_node)
    _refuse_unknown({p.name for p in params} | set(also), overrides, node.get_name())
    values = {}
    for p in params:
        p.check(p.default)
        try:
            value = node.declare_parameter(p.name, p.default, p.descriptor()).value
        except Exception as exc:  # rclpy raises several types for a bad override
            raise ConfigError(f"parameter '{p.name}': {exc}") from exc
        values[p.name] = p.check(value)
    return values
