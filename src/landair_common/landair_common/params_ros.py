"""Declare a node's ROS parameters from one table, with defaults, descriptions and ranges.

Each node lists its parameters once as ``Param`` entries; ``declare(node, params)`` declares
them all (ranges go into the ParameterDescriptor: ``ros2 param describe`` shows them, ROS refuses
out-of-range updates), reads the values back and raises ``ConfigError`` naming the parameter
and its allowed range or choices for a bad value. The node builds its frozen config from them.
``Param`` itself is a plain record (the message types of its descriptor are imported only when
one is built), so rclpy-free cores validate against the same table (landair_fsm.config).
"""
import dataclasses
import math
import numbers


class ConfigError(ValueError):
    """A node parameter is out of range or of the wrong type; the message names it."""


def interval_text(lo, hi):
    """'[lo, hi]' as --help and the error messages show a range (None: -inf / inf)."""
    def bound(value, missing):
        if value is None:
            return missing
        return str(value) if isinstance(value, int) else f'{value:g}'
    return f"[{bound(lo, '-inf')}, {bound(hi, 'inf')}]"


@dataclasses.dataclass(frozen=True)
class Param:
    """One parameter: name, default, description (with its unit), and its allowed values: a
    closed range [min, max] (None: open on that side) or choices. ``length``: an array of that
    many numbers (the default a tuple), each within [min, max]."""
    name: str
    default: object
    description: str
    min: float = None
    max: float = None
    choices: tuple = None
    length: int = None

    def check(self, value, error=ConfigError):
        """Return value normalised (a float for a float parameter, a tuple of floats for an
        array) if valid, else raise ``error`` (a core passes its own ConfigError) naming this
        parameter, and for an array element its index."""
        if self.length is not None:
            return self._check_array(value, error)
        kind = type(self.default)
        if kind is float and isinstance(value, numbers.Real) and not isinstance(value, bool):
            value = float(value)
        if not isinstance(value, kind) or (kind is not bool and isinstance(value, bool)):
            raise error(f"parameter '{self.name}' must be {kind.__name__}, got "
                        f'{type(value).__name__} {value!r}')
        if kind is float and not math.isfinite(value):
            raise error(f"parameter '{self.name}' must be finite, got {value!r}")
        if self.min is not None and value < self.min or self.max is not None and value > self.max:
            raise error(f"parameter '{self.name}' = {value!r} is out of range "
                        f'{interval_text(self.min, self.max)}')
        if self.choices is not None and value not in self.choices:
            raise error(f"parameter '{self.name}' = {value!r} is not one of "
                        f'{", ".join(map(str, self.choices))}')
        return value

    def _check_array(self, value, error):
        try:
            values = tuple(value)
        except TypeError:
            raise error(f"parameter '{self.name}' must be a list of {self.length} numbers, got "
                        f'{value!r}') from None
        if len(values) != self.length:
            raise error(f"parameter '{self.name}' must have {self.length} values, got "
                        f'{len(values)}')
        return tuple(dataclasses.replace(self, name=f'{self.name}[{i}]', length=None,
                                         default=0.0).check(v, error)
                     for i, v in enumerate(values))

    @property
    def ros_default(self):
        """The default as ROS declares it (an array as a list of floats)."""
        if self.length is not None:
            return [float(v) for v in self.default]
        return self.default

    def descriptor(self):
        """The ParameterDescriptor: the description with the choices, and the range of a
        scalar (ROS has none for arrays: ``check`` tests their elements)."""
        from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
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
            value = node.declare_parameter(p.name, p.ros_default, p.descriptor()).value
        except Exception as exc:  # rclpy raises several types for a bad override
            raise ConfigError(f"parameter '{p.name}': {exc}") from exc
        values[p.name] = p.check(value)
    return values
