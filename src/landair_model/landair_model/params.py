"""Typed, validated parameters of the coupled land-air plant (SPEC sections 1-2). Pure: no rclpy.

`PlantParams` is a frozen dataclass made of frozen sub-dataclasses (``body``, ``arms``,
``rotors``, ``chassis``, ``tires``, ``suspension``, ``servos``, ``aero``, ``contact``) plus
``gravity``. Every
field carries an allowed range in its metadata and is checked in ``__post_init__``; a value outside
its range raises `ParameterError` naming the dotted parameter and the range. Numbers from the
paper's Table I are marked ``# paper Table I`` in config/plant.yaml, all others ``# estimate``.

Derived quantities (properties of `PlantParams`), used by controllers and the FSM:

==========================  =====  ==============================================================
``mass``                    kg     total mass of the robot (``body.total_mass``)
``gravity``                 m/s^2  gravitational acceleration (a field)
``rotor_radius``            m      propeller radius R (``rotors.radius``)
``c_T``                     N s^2  thrust coefficient, T = c_T * Omega^2 (``rotors.c_T``)
``c_Q``                     N m s^2  drag-torque coefficient, Q = c_Q * Omega^2 (``rotors.c_Q``)
``max_rotor_speed``         rad/s  motor saturation Omega_max (``rotors.max_speed``)
``spin_direction``          (4,)   +1 = rotor spins counter-clockwise seen from above (body +z)
``hover_thrust``            N      per rotor, m g / 4, arms unfolded, out of ground effect
``hover_rotor_speed``       rad/s  sqrt(hover_thrust / c_T)
``hover_induced_velocity``  m/s    v_i = sqrt(T_hover / (2 rho A)), A = pi R^2
``thrust_to_weight``        1      4 c_T Omega_max^2 / (m g)
``sprung_mass``             kg     mass - 4 * suspension.unsprung_mass
``folded_angles``           (4,)   rad, fold angle of each arm in the folded (drive) configuration
``folded_tilts``            (4,)   rad, tilt (up) of each arm when folded: 20 deg front, 0 rear
``wheelbase``, ``track``    m      from the wheel attachment points
==========================  =====  ==============================================================

`load_plant_params(path=None, overrides=None)` reads YAML in the ROS shape
``{'plant': {'ros__parameters': {...}}}`` with nested maps or dotted keys (``rotors.c_T``). The
``terrain`` sub-tree of the same node belongs to `landair_model.terrain.TerrainParams` and is
skipped here. `flatten_params` gives the dotted-key dict the ROS node can declare parameters from.
"""
import dataclasses
import math
import operator
import os

import yaml

NODE_NAME = 'plant'
# Sub-trees of the plant node's parameters that belong to other dataclasses.
FOREIGN_SECTIONS = ('terrain',)


class ParameterError(ValueError):
    """A parameter is unknown, of the wrong type, or outside its allowed range."""


def ranged(default, lo, hi, unit='', integer=False):
    """A scalar field with its allowed closed range [lo, hi] and unit (an int when integer),
    checked by validate_ranges."""
    return dataclasses.field(default=default,
                             metadata={'range': (lo, hi), 'unit': unit, 'integer': integer})


def _v(default, lo, hi, unit=''):
    """A per-corner (4,) tuple field, each element in [lo, hi]."""
    return dataclasses.field(default=tuple(default),
                             metadata={'range': (lo, hi), 'unit': unit, 'length': 4})


def described(default, doc, unit=''):
    """A field of a controller config with its description and unit in its metadata ({'doc',
    'unit'}): what the node's ROS parameter descriptors and ``--help`` show
    (landair_control.controller_step). The config's own ``__post_init__`` checks the value."""
    return dataclasses.field(default=default, metadata={'doc': doc, 'unit': unit})


def validate_ranges(obj, prefix, owner='plant'):
    """Check every field of dataclass obj that carries a range (ranged, _v); raise ParameterError
    naming ``owner`` ('plant', 'terrain'), the dotted parameter (prefix + field) and the range.
    Float fields are stored as floats (YAML ints such as 2 become 2.0), without breaking
    frozenness."""
    for f in dataclasses.fields(obj):
        name = prefix + f.name
        value = getattr(obj, f.name)
        meta = f.metadata
        if 'range' not in meta:
            continue
        lo, hi = meta['range']
        if 'length' in meta:
            if (not isinstance(value, (tuple, list))) or len(value) != meta['length']:
                raise ParameterError(
                    f'{owner} parameter {name!r} = {value!r} must be a list of '
                    f'{meta["length"]} numbers, each in [{lo}, {hi}] {meta["unit"]}')
            items = value
        else:
            items = (value,)
        integer = meta.get('integer', False)
        for item in items:
            if isinstance(item, bool) or not isinstance(item, int if integer else (int, float)):
                raise ParameterError(
                    f'{owner} parameter {name!r} = {value!r} is not '
                    f'{"an integer" if integer else "a number"}; allowed range '
                    f'[{lo}, {hi}] {meta["unit"]}')
            if not (math.isfinite(item) and lo <= item <= hi):
                raise ParameterError(
                    f'{owner} parameter {name!r} = {value!r} outside allowed range '
                    f'[{lo}, {hi}] {meta["unit"]}')
        if 'length' in meta:
            object.__setattr__(obj, f.name, tuple(float(x) for x in value))
        elif isinstance(f.default, float):
            object.__setattr__(obj, f.name, float(value))


@dataclasses.dataclass(frozen=True)
class BodyParams:
    """Whole-robot mass and the central body, modelled as a cuboid for its inertia."""
    total_mass: float = ranged(20.62, 1.0, 200.0, 'kg')
    # Footprint of the body (chassis + flight module core) in body x and y; with the arms folded
    # inside it, it sets the folded span and projected area.
    length: float = ranged(0.70, 0.1, 3.0, 'm')
    width: float = ranged(0.47, 0.1, 3.0, 'm')
    height: float = ranged(0.25, 0.05, 2.0, 'm')
    # Extra mass of the flight module beyond the arms (servos, ESCs, flight controller), lumped
    # into the body cuboid; the rest of the body mass is the remainder of total_mass.
    flight_electronics_mass: float = ranged(3.0, 0.0, 50.0, 'kg')
    # Height of the body core's centre of mass (chassis + battery: total_mass less the arms,
    # the flight electronics and the unsprung masses) above the body cuboid's centre; the
    # electronics stay at the centre, both share the cuboid's inertia by their masses.
    core_com_z: float = ranged(-0.06, -1.0, 1.0, 'm')

    def __post_init__(self):
        validate_ranges(self, 'body.')


@dataclasses.dataclass(frozen=True)
class ArmParams:
    """Arm geometry in the chassis frame (origin at the centre of the body cuboid, FLU).

    Pivots sit at (+-pivot_x, +-pivot_y, pivot_z); unfolded, the rotor hubs sit at
    (+-span_unfolded/2, +-span_unfolded/2, pivot_z): a standard X with 45 deg half angle seen from
    the centre. Folding swings each arm about a vertical axis through its pivot until it lies along
    the body side (front arms pointing backwards, rear arms forwards); the dual-axis servo also
    tilts the front arms up by folded_tilt_front (staggered folding).
    """
    span_unfolded: float = ranged(1.25, 0.3, 5.0, 'm')
    pivot_x: float = ranged(0.22, 0.0, 2.0, 'm')
    pivot_y: float = ranged(0.235, 0.0, 2.0, 'm')
    pivot_z: float = ranged(0.10, -1.0, 1.0, 'm')
    folded_tilt_front_deg: float = ranged(20.0, 0.0, 60.0, 'deg')
    folded_tilt_rear_deg: float = ranged(0.0, 0.0, 60.0, 'deg')
    arm_mass: float = ranged(0.35, 0.01, 10.0, 'kg')
    tip_mass: float = ranged(0.85, 0.01, 10.0, 'kg')
    section_width: float = ranged(0.04, 0.005, 0.3, 'm')
    section_height: float = ranged(0.04, 0.005, 0.3, 'm')

    def __post_init__(self):
        validate_ranges(self, 'arms.')
        half = self.span_unfolded / 2.0
        if not (half > self.pivot_x and half > self.pivot_y):
            raise ParameterError(
                f'plant parameters arms.pivot_x = {self.pivot_x}, arms.pivot_y = {self.pivot_y} '
                f'must be smaller than arms.span_unfolded/2 = {half} m')


@dataclasses.dataclass(frozen=True)
class RotorParams:
    radius: float = ranged(0.330, 0.02, 2.0, 'm')
    c_T: float = ranged(5.124e-4, 1e-7, 1e-1, 'N s^2')
    c_Q: float = ranged(1.95e-5, 1e-9, 1e-2, 'N m s^2')
    max_speed: float = ranged(450.0, 10.0, 5000.0, 'rad/s')
    motor_time_constant: float = ranged(0.06, 0.002, 2.0, 's')
    rotor_inertia: float = ranged(2.5e-3, 0.0, 1.0, 'kg m^2')
    spin_direction: tuple = _v((-1.0, 1.0, 1.0, -1.0), -1.0, 1.0, '1')
    ground_effect_z_min: float = ranged(0.15, 0.0, 10.0, 'm')
    motor_torque_max: float = ranged(5.0, 0.1, 100.0, 'N m')

    def __post_init__(self):
        validate_ranges(self, 'rotors.')
        if any(abs(s) != 1.0 for s in self.spin_direction):
            raise ParameterError(
                f'plant parameter {"rotors.spin_direction"!r} = {self.spin_direction!r}: each '
                'element must be -1 or +1')
        if not self.ground_effect_z_min > self.radius / 4.0:
            raise ParameterError(
                f"plant parameter 'rotors.ground_effect_z_min' = {self.ground_effect_z_min} must "
                f'exceed rotors.radius/4 = {self.radius / 4.0} m (the formula is singular there)')


@dataclasses.dataclass(frozen=True)
class ChassisParams:
    """Wheels (attachment points of the struts in the chassis frame), steering, drive, brakes."""
    wheel_x_front: float = ranged(0.28, 0.05, 3.0, 'm')
    wheel_x_rear: float = ranged(-0.28, -3.0, -0.05, 'm')
    wheel_y: float = ranged(0.20, 0.05, 2.0, 'm')
    wheel_attach_z: float = ranged(-0.05, -2.0, 1.0, 'm')
    wheel_radius: float = ranged(0.10, 0.02, 1.0, 'm')
    wheel_inertia: float = ranged(4.0e-3, 1e-5, 1.0, 'kg m^2')
    max_steering_angle: float = ranged(0.5, 0.05, 1.2, 'rad')
    steering_rate: float = ranged(6.0, 0.1, 100.0, 'rad/s')
    drive_torque_max: float = ranged(12.0, 0.1, 500.0, 'N m')
    drive_no_load_speed: float = ranged(160.0, 1.0, 2000.0, 'rad/s')
    wheel_speed_kp: float = ranged(2.0, 0.0, 1000.0, 'N m s/rad')
    wheel_speed_ki: float = ranged(8.0, 0.0, 10000.0, 'N m/rad')
    brake_torque_max: float = ranged(8.0, 0.0, 500.0, 'N m')
    rolling_resistance: float = ranged(0.015, 0.0, 0.5, '1')
    rolling_speed_eps: float = ranged(0.05, 1e-4, 10.0, 'm/s')

    def __post_init__(self):
        validate_ranges(self, 'chassis.')


@dataclasses.dataclass(frozen=True)
class TireParams:
    """Pacejka magic formula F = D sin(C atan(B x - E (B x - atan(B x)))), D = mu F_N, plus a
    first-order relaxation-length (bristle) model so that the tire is a spring at standstill."""
    B_x: float = ranged(11.0, 0.1, 100.0, '1')
    C_x: float = ranged(1.65, 0.1, 3.0, '1')
    E_x: float = ranged(0.1, -10.0, 1.0, '1')
    B_y: float = ranged(9.0, 0.1, 100.0, '1/rad')
    C_y: float = ranged(1.35, 0.1, 3.0, '1')
    E_y: float = ranged(0.2, -10.0, 1.0, '1')
    relaxation_length_x: float = ranged(0.05, 0.001, 2.0, 'm')
    relaxation_length_y: float = ranged(0.10, 0.001, 2.0, 'm')
    max_slip_ratio: float = ranged(1.0, 0.05, 10.0, '1')
    max_slip_angle: float = ranged(1.2, 0.05, 1.55, 'rad')
    low_speed_damping_x: float = ranged(200.0, 0.0, 1e5, 'N s/m')
    low_speed_damping_y: float = ranged(300.0, 0.0, 1e5, 'N s/m')
    low_speed: float = ranged(1.0, 0.01, 20.0, 'm/s')
    vertical_stiffness: float = ranged(15000.0, 100.0, 1e7, 'N/m')
    vertical_damping: float = ranged(50.0, 0.0, 1e5, 'N s/m')

    def __post_init__(self):
        validate_ranges(self, 'tires.')


@dataclasses.dataclass(frozen=True)
class SuspensionParams:
    """Quarter car per corner: strut along body z from the attachment point to the wheel centre."""
    # A landing strut (config/plant.yaml has the derivation): 10 mm static sag per corner of the
    # 4.4 kg sprung corner mass, 5.0 Hz sprung mode, 0.65 of critical damping.
    stiffness: float = ranged(4300.0, 10.0, 1e7, 'N/m')
    damping: float = ranged(180.0, 0.0, 1e6, 'N s/m')
    stroke_max: float = ranged(0.08, 0.005, 1.0, 'm')
    strut_length: float = ranged(0.20, 0.01, 2.0, 'm')
    unsprung_mass: float = ranged(0.75, 0.01, 50.0, 'kg')
    stop_stiffness: float = ranged(5.0e4, 100.0, 1e8, 'N/m')
    stop_damping: float = ranged(200.0, 0.0, 1e6, 'N s/m')

    def __post_init__(self):
        validate_ranges(self, 'suspension.')
        if self.stroke_max >= self.strut_length:
            raise ParameterError(
                f"plant parameter 'suspension.stroke_max' = {self.stroke_max} must be below "
                f'suspension.strut_length = {self.strut_length} m')


@dataclasses.dataclass(frozen=True)
class ServoParams:
    """Dual-axis fold servo (fold about the vertical pivot axis, tilt about the horizontal axis
    across the arm) with a velocity loop inside torque and rate limits, and the lock pin."""
    torque_max: float = ranged(8.0, 0.1, 200.0, 'N m')
    rate_max: float = ranged(1.5, 0.05, 50.0, 'rad/s')
    position_gain: float = ranged(10.0, 0.1, 1000.0, '1/s')
    velocity_gain: float = ranged(20.0, 0.01, 1000.0, 'N m s/rad')
    joint_damping: float = ranged(0.05, 0.0, 100.0, 'N m s/rad')
    stop_stiffness: float = ranged(2000.0, 10.0, 1e6, 'N m/rad')
    stop_damping: float = ranged(20.0, 0.0, 1e4, 'N m s/rad')
    tilt_min: float = ranged(-0.05, -1.0, 0.0, 'rad')
    tilt_max: float = ranged(0.60, 0.0, 1.5, 'rad')
    lock_tolerance: float = ranged(0.05, 0.001, 0.5, 'rad')
    pin_stroke_time: float = ranged(0.30, 0.01, 10.0, 's')
    pin_block_travel: float = ranged(0.20, 0.01, 0.9, '1')

    def __post_init__(self):
        validate_ranges(self, 'servos.')


@dataclasses.dataclass(frozen=True)
class AeroParams:
    air_density: float = ranged(1.225, 0.5, 1.5, 'kg/m^3')
    linear_drag_xy: float = ranged(1.0, 0.0, 1000.0, 'N s/m')
    linear_drag_z: float = ranged(2.0, 0.0, 1000.0, 'N s/m')
    rotational_damping: float = ranged(0.5, 0.0, 1000.0, 'N m s/rad')
    drag_coefficient: float = ranged(0.9, 0.0, 5.0, '1')
    frontal_area: float = ranged(0.26, 0.0, 10.0, 'm^2')

    def __post_init__(self):
        validate_ranges(self, 'aero.')


@dataclasses.dataclass(frozen=True)
class ContactParams:
    """Rigid-body contact of the body box corners and the rotor hubs with the terrain: a
    penalty spring-damper along the terrain normal per point, regularized Coulomb friction."""
    stiffness: float = ranged(1.0e5, 1e3, 1e7, 'N/m')
    damping: float = ranged(1000.0, 0.0, 1e5, 'N s/m')
    friction_factor: float = ranged(0.8, 0.0, 2.0, '1')
    friction_speed: float = ranged(0.01, 1e-4, 1.0, 'm/s')

    def __post_init__(self):
        validate_ranges(self, 'contact.')


_SECTIONS = (('body', BodyParams), ('arms', ArmParams), ('rotors', RotorParams),
             ('chassis', ChassisParams), ('tires', TireParams),
             ('suspension', SuspensionParams), ('servos', ServoParams), ('aero', AeroParams),
             ('contact', ContactParams))


@dataclasses.dataclass(frozen=True)
class PlantParams:
    """All plant parameters; see the module docstring for the derived properties."""
    body: BodyParams = dataclasses.field(default_factory=BodyParams)
    arms: ArmParams = dataclasses.field(default_factory=ArmParams)
    rotors: RotorParams = dataclasses.field(default_factory=RotorParams)
    chassis: ChassisParams = dataclasses.field(default_factory=ChassisParams)
    tires: TireParams = dataclasses.field(default_factory=TireParams)
    suspension: SuspensionParams = dataclasses.field(default_factory=SuspensionParams)
    servos: ServoParams = dataclasses.field(default_factory=ServoParams)
    aero: AeroParams = dataclasses.field(default_factory=AeroParams)
    contact: ContactParams = dataclasses.field(default_factory=ContactParams)
    gravity: float = ranged(9.81, 0.01, 30.0, 'm/s^2')

    def __post_init__(self):
        for name, cls in _SECTIONS:
            if not isinstance(getattr(self, name), cls):
                raise ParameterError(f'plant parameter section {name!r} must be a {cls.__name__}')
        validate_ranges(self, '')
        core = self.body_core_mass
        if core <= 0.1:
            raise ParameterError(
                f"plant parameter 'body.total_mass' = {self.body.total_mass} kg is too small for "
                f'the arms, electronics and unsprung masses (body core mass would be {core} kg)')
        if self.gravity > 0.0 and self.thrust_to_weight < 1.05:
            raise ParameterError(
                f"plant parameter 'rotors.max_speed' = {self.rotors.max_speed} rad/s gives "
                f'thrust-to-weight {self.thrust_to_weight:.3f}; allowed range >= 1.05')

    # --- derived quantities (documented in the module docstring) ---
    # Short names of section fields.
    mass = property(operator.attrgetter('body.total_mass'))
    rotor_radius = property(operator.attrgetter('rotors.radius'))
    c_T = property(operator.attrgetter('rotors.c_T'))
    c_Q = property(operator.attrgetter('rotors.c_Q'))
    max_rotor_speed = property(operator.attrgetter('rotors.max_speed'))
    spin_direction = property(operator.attrgetter('rotors.spin_direction'))

    @property
    def rotor_disc_area(self):
        return math.pi * self.rotors.radius ** 2

    @property
    def hover_thrust(self):
        return self.mass * self.gravity / 4.0

    @property
    def hover_rotor_speed(self):
        return math.sqrt(self.hover_thrust / self.rotors.c_T)

    @property
    def hover_induced_velocity(self):
        return math.sqrt(self.hover_thrust / (2.0 * self.aero.air_density * self.rotor_disc_area))

    @property
    def thrust_to_weight(self):
        return 4.0 * self.rotors.c_T * self.rotors.max_speed ** 2 / (self.mass * self.gravity)

    @property
    def sprung_mass(self):
        return self.mass - 4.0 * self.suspension.unsprung_mass

    @property
    def body_core_mass(self):
        """kg, body cuboid mass: total minus arms, tips, flight electronics and unsprung masses."""
        return (self.body.total_mass - 4.0 * (self.arms.arm_mass + self.arms.tip_mass)
                - self.body.flight_electronics_mass - 4.0 * self.suspension.unsprung_mass)

    @property
    def folded_angles(self):
        """(4,) rad: fold angle at which each arm lies along the body side (FL, FR, RL, RR)."""
        half = self.arms.span_unfolded / 2.0
        dx = half - self.arms.pivot_x
        dy = half - self.arms.pivot_y
        angle = math.pi - math.atan2(dy, dx)
        return (angle, angle, angle, angle)

    @property
    def folded_tilts(self):
        front = math.radians(self.arms.folded_tilt_front_deg)
        rear = math.radians(self.arms.folded_tilt_rear_deg)
        return (front, front, rear, rear)

    @property
    def wheelbase(self):
        return self.chassis.wheel_x_front - self.chassis.wheel_x_rear

    @property
    def track(self):
        return 2.0 * self.chassis.wheel_y


def flatten_params(params):
    """Dotted-key dict {'rotors.c_T': 5.1e-4, ...} of every field, lists for (4,) tuples."""
    out = {}
    for name, _ in _SECTIONS:
        section = getattr(params, name)
        for f in dataclasses.fields(section):
            value = getattr(section, f.name)
            out[f'{name}.{f.name}'] = list(value) if isinstance(value, tuple) else value
    out['gravity'] = params.gravity
    return out


def _flatten_tree(tree, prefix, out):
    for key, value in tree.items():
        if not isinstance(key, str):
            raise ParameterError(f'plant parameter key {prefix}{key!r} must be a string')
        name = prefix + key
        if isinstance(value, dict):
            _flatten_tree(value, name + '.', out)
        else:
            if name in out:
                raise ParameterError(f'plant parameter {name!r} given twice')
            out[name] = value
    return out


def params_from_flat(flat):
    """Build PlantParams from a dotted-key dict over the defaults; unknown keys raise."""
    sections = {name: {} for name, _ in _SECTIONS}
    top = {}
    known = {name: {f.name for f in dataclasses.fields(cls)} for name, cls in _SECTIONS}
    for key in sorted(flat):
        value = flat[key]
        if key.split('.', 1)[0] in FOREIGN_SECTIONS:
            continue
        if key == 'gravity':
            top['gravity'] = value
            continue
        parts = key.split('.')
        if len(parts) != 2 or parts[0] not in known or parts[1] not in known[parts[0]]:
            raise ParameterError(
                f'unknown plant parameter {key!r}; known: gravity, '
                + ', '.join(f'{s}.*' for s, _ in _SECTIONS))
        if isinstance(value, list):
            value = tuple(value)
        sections[parts[0]][parts[1]] = value
    built = {name: cls(**sections[name]) for name, cls in _SECTIONS}
    return PlantParams(**built, **top)


def read_ros_yaml(path, node_name=NODE_NAME):
    """The ros__parameters map of node_name in a ROS-shaped YAML file, as a dotted-key dict."""
    if not os.path.isfile(path):
        raise ParameterError(f'parameter file {path!r} does not exist')
    with open(path, 'r', encoding='utf-8') as stream:
        try:
            doc = yaml.safe_load(stream)
        except yaml.YAMLError as exc:
            raise ParameterError(f'parameter file {path!r} is not valid YAML: {exc}') from exc
    if doc is None:
        return {}
    if not isinstance(doc, dict) or set(doc) != {node_name}:
        raise ParameterError(
            f'parameter file {path!r} must have exactly one top-level key {node_name!r} '
            f'(ROS shape {{{node_name}: {{ros__parameters: {{...}}}}}})')
    node = doc[node_name]
    if not isinstance(node, dict) or set(node) != {'ros__parameters'}:
        raise ParameterError(f'parameter file {path!r}: {node_name!r} must hold exactly '
                             "'ros__parameters'")
    tree = node['ros__parameters'] or {}
    if not isinstance(tree, dict):
        raise ParameterError(f'parameter file {path!r}: ros__parameters must be a map')
    return _flatten_tree(tree, '', {})


def load_plant_params(path=None, overrides=None):
    """PlantParams from the built-in defaults, then the YAML file at path, then overrides.

    path: None (defaults, identical to config/plant.yaml) or a YAML file in ROS shape.
    overrides: dict with nested maps or dotted keys, applied last.
    Raises ParameterError naming any unknown, mistyped or out-of-range parameter.
    """
    flat = flatten_params(PlantParams())
    if path is not None:
        flat.update(read_ros_yaml(path))
    if overrides:
        if not isinstance(overrides, dict):
            raise ParameterError('plant parameter overrides must be a dict')
        flat.update(_flatten_tree(overrides, '', {}))
    return params_from_flat(flat)
