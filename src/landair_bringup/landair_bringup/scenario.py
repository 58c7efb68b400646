"""Scenario files: schema, validation and expansion into runs. Pure: no rclpy.

A scenario file (config/scenarios/*.yaml) describes one experiment: the terrain, the start, the
disturbance, the mission goals and optionally a sweep (slopes x disturbance levels x seeds x arm
configurations x controllers). ``load_scenario(path)`` reads and validates it completely before
anything starts: an unknown key, a missing required value, a wrong type or a value out of range
raises ``ScenarioError`` whose ``key`` is the dotted path of the culprit (``mission[2].altitude``)
and whose message names it and the allowed range. ``Scenario.runs()`` expands it into frozen
``RunSpec`` objects, one per run, with every goal resolved to numbers (goal heights and landing
slopes taken from the run's own terrain).

Schema (units in the key names; defaults in ``SCHEMA``):

    name: str                      # required, [a-z0-9_-]+
    description: str
    kind: mission | landing | driving
    controllers: [fusion, pid]     # one run per controller
    seed: int                      # base seed (plant terrain roughness and disturbance direction)
    rates:   {physics_hz, control_hz}
    terrain: {slope_deg, slope_heading_deg, slope_start_m, roughness_class, friction_flat,
              friction_slope}
    initial: {x_m, y_m, yaw_deg, arms: folded | unfolded}
    disturbance: {force_n, start_s | start_at: <goal label>, duration_s, until_touchdown,
                  before_touchdown_s}
    mission: [goal, ...]           # see GOAL_SCHEMA
    sweep:   {slope_deg: [..], disturbance_n: [..], seeds: N | [..], arms: [..]}
    limits:  {max_sim_time_s, wall_timeout_s, ready_timeout_s, stall_timeout_s, tail_s}
    metrics: {settle_window_s, pitch_band_deg, stroke_band_m, drive_skip_s}
    record:  {enabled, compression}
    node_parameters: {plant: {..}, fsm: {..}, planner: {..}, controller: {..}, viz: {..},
                      record: {..}}   # passed as ROS parameters; names checked by the orchestra

Goal timing: each goal starts ``after_s`` simulated seconds after the previous goal ended
(default 0.5 s; the client sends it with ``start_time`` = end + after_s, so acceptance latency
cannot change a lockstep run), or at the absolute simulation time ``at_s``. A disturbance can start
with a labelled goal (``start_at: <label>``) whose start is absolute (``at_s``), so its onset is a
fixed simulation time known before the run starts. ``until_touchdown: true`` ends it at the first
step with all four wheels in contact (each controller is disturbed over the same phase, from the
onset to its own touchdown); ``before_touchdown_s: L`` moves the onset to L seconds before the
touchdown of the same run undisturbed (same controller, slope and seed; found by running that
twin in the pure loop first, see execute.resolve_disturbance).

Sweeps: every listed axis replaces the base value; the runs are the product of the axes and the
controllers. Seeds only change a run when something random is in it (a disturbance or road
roughness), so runs without either use the first seed only: a lockstep run of one seed is
identical to any other.
"""
import dataclasses
import itertools
import math
import os
import re

import yaml
from landair_bringup.metrics import MetricsConfig
from landair_model.terrain import ISO_CLASSES, TerrainParams, terrain_from_values

CONTROLLERS = ('fusion', 'pid')
KINDS = ('mission', 'landing', 'driving')
ARMS = ('folded', 'unfolded')
ROUGHNESS = ('none',) + tuple(ISO_CLASSES)
GOAL_TYPES = ('DRIVE_TO', 'TAKEOFF', 'FLY_TO', 'HOVER', 'LAND')
COMPRESSIONS = ('zstd', 'lz4', 'none')
NODES = ('plant', 'fsm', 'planner', 'controller', 'viz', 'record')
MAX_SEED = 2 ** 31 - 1
_TERRAIN_FIELDS = {f.name: f for f in dataclasses.fields(TerrainParams)}
_METRICS_FIELDS = {f.name: f for f in dataclasses.fields(MetricsConfig)}
_NAME_RE = re.compile(r'^[a-z0-9][a-z0-9_-]*$')
_REQUIRED = object()


class ScenarioError(ValueError):
    """A scenario is invalid. ``key`` is the dotted path of the bad entry, ``path`` the file."""

    def __init__(self, key, problem, path=None):
        where = f'{path}: ' if path else ''
        super().__init__(f"{where}scenario key '{key}': {problem}")
        self.key = key
        self.problem = problem
        self.path = path


@dataclasses.dataclass(frozen=True)
class F:
    """One schema field: kind ('float', 'int', 'bool', 'str', 'choice', 'floats', 'ints',
    'choices', 'point', 'map'), default (or _REQUIRED), range [lo, hi] or choices."""
    kind: str
    default: object = _REQUIRED
    lo: float = None
    hi: float = None
    choices: tuple = None
    unit: str = ''


def _ranged_field(field, convert=float, unit=None):
    """The schema field of a ranged dataclass field (TerrainParams, MetricsConfig: the only
    owner of its default and range), in the scenario's unit by ``convert`` (math.degrees for an
    angle in rad); unit: the field's own unless given."""
    lo, hi = field.metadata['range']
    return F('float', convert(field.default), convert(lo), convert(hi),
             unit=field.metadata['unit'] if unit is None else unit)


SECTIONS = {
    'rates': {
        'physics_hz': F('float', 1000.0, 50.0, 20000.0, unit='Hz'),
        'control_hz': F('float', 250.0, 10.0, 2000.0, unit='Hz'),
    },
    'terrain': {
        'slope_deg': _ranged_field(_TERRAIN_FIELDS['slope_deg']),
        'slope_heading_deg': _ranged_field(_TERRAIN_FIELDS['slope_heading'], math.degrees, 'deg'),
        'slope_start_m': _ranged_field(_TERRAIN_FIELDS['slope_start']),
        'roughness_class': F('choice', 'none', choices=ROUGHNESS),
        'friction_flat': _ranged_field(_TERRAIN_FIELDS['friction_flat'], unit=''),
        'friction_slope': _ranged_field(_TERRAIN_FIELDS['friction_slope'], unit=''),
    },
    'initial': {
        'x_m': F('float', 0.0, -1000.0, 1000.0, unit='m'),
        'y_m': F('float', 0.0, -1000.0, 1000.0, unit='m'),
        'yaw_deg': F('float', 0.0, -180.0, 180.0, unit='deg'),
        'arms': F('choice', 'folded', choices=ARMS),
    },
    'disturbance': {
        'force_n': F('float', 0.0, 0.0, 500.0, unit='N'),
        'start_s': F('float', 0.0, 0.0, 1e6, unit='s'),
        'start_at': F('str', ''),
        'duration_s': F('float', 0.0, 0.0, 1e6, unit='s (0 = until the end)'),
        'until_touchdown': F('bool', False),
        'before_touchdown_s': F('float', 0.0, 0.0, 60.0, unit='s (0 = off)'),
    },
    'sweep': {
        'slope_deg': F('floats', None, *_TERRAIN_FIELDS['slope_deg'].metadata['range'],
                       unit='deg'),
        'disturbance_n': F('floats', None, 0.0, 500.0, unit='N'),
        'seeds': F('ints', None, 0, MAX_SEED),
        'arms': F('choices', None, choices=ARMS),
    },
    'limits': {
        'max_sim_time_s': F('float', 300.0, 1.0, 1e5, unit='s'),
        'wall_timeout_s': F('float', 1800.0, 1.0, 1e6, unit='s'),
        'ready_timeout_s': F('float', 60.0, 1.0, 3600.0, unit='s'),
        'stall_timeout_s': F('float', 20.0, 0.5, 3600.0, unit='s (wall)'),
        'tail_s': F('float', 5.0, 0.0, 600.0, unit='s recorded after the last goal ended'),
    },
    'metrics': {name: _ranged_field(_METRICS_FIELDS[name]) for name in (
        'settle_window_s', 'pitch_band_deg', 'stroke_band_m', 'drive_skip_s')},
    'record': {
        'enabled': F('bool', True),
        'compression': F('choice', 'zstd', choices=COMPRESSIONS),
    },
}

TOP = {
    'name': F('str'),
    'description': F('str', ''),
    'kind': F('choice', choices=KINDS),
    'controllers': F('choices', list(CONTROLLERS), choices=CONTROLLERS),
    'seed': F('int', 0, 0, MAX_SEED),
    'mission': None,          # list of goals, checked by GOAL_SCHEMA
    'node_parameters': None,  # map node -> map of ROS parameters
}
TOP.update({name: None for name in SECTIONS})

GOAL_SCHEMA = {
    'goal': F('choice', choices=GOAL_TYPES),
    'label': F('str', ''),
    'target': F('point', None),
    'yaw_deg': F('float', 0.0, -180.0, 180.0, unit='deg'),
    'speed': F('float', 0.0, 0.0, 20.0, unit='m/s (0 = the FSM default)'),
    'altitude': F('float', 0.0, 0.0, 1000.0, unit='m above ground'),
    'hover_time': F('float', 0.0, 0.0, 1e5, unit='s (0 = until the next goal)'),
    'after_s': F('float', 0.5, 0.0, 1e5, unit='s after the previous goal ended'),
    'at_s': F('float', None, 0.0, 1e6, unit='s of simulation time'),
    'timeout_s': F('float', 120.0, 0.1, 1e5, unit='s of simulation time'),
}
# Goals that need a target, and goals whose altitude must be positive.
_NEEDS_TARGET = ('DRIVE_TO', 'FLY_TO', 'LAND')
_NEEDS_ALTITUDE = ('TAKEOFF', 'FLY_TO')


def _check(key, spec, value):
    """Validate one value against its F spec; return it normalised (float, tuple)."""
    kind = spec.kind
    rng = f' [{spec.lo:g}, {spec.hi:g}] {spec.unit}'.rstrip() if spec.lo is not None else ''
    if kind in ('float', 'int'):
        ok = isinstance(value, (int, float)) and not isinstance(value, bool)
        if kind == 'int':
            ok = isinstance(value, int) and not isinstance(value, bool)
        if not ok:
            raise ScenarioError(key, f'must be {"an integer" if kind == "int" else "a number"} '
                                f'in{rng}, got {value!r}')
        if not math.isfinite(value) or not spec.lo <= value <= spec.hi:
            raise ScenarioError(key, f'{value!r} is out of range{rng}')
        return float(value) if kind == 'float' else int(value)
    if kind == 'bool':
        if not isinstance(value, bool):
            raise ScenarioError(key, f'must be true or false, got {value!r}')
        return value
    if kind == 'str':
        if not isinstance(value, str):
            raise ScenarioError(key, f'must be a string, got {value!r}')
        return value
    if kind == 'choice':
        if value not in spec.choices:
            raise ScenarioError(key, f'{value!r} is not one of {", ".join(spec.choices)}')
        return value
    if kind in ('floats', 'ints', 'choices'):
        if kind == 'ints' and isinstance(value, int) and not isinstance(value, bool):
            if not 1 <= value <= 10000:
                raise ScenarioError(key, f'a seed count must be in [1, 10000], got {value}')
            return tuple(range(value))
        if not isinstance(value, list) or not value:
            raise ScenarioError(key, f'must be a non-empty list, got {value!r}')
        item = F({'floats': 'float', 'ints': 'int', 'choices': 'choice'}[kind], None, spec.lo,
                 spec.hi, spec.choices, spec.unit)
        out = tuple(_check(f'{key}[{i}]', item, v) for i, v in enumerate(value))
        if len(set(out)) != len(out):
            raise ScenarioError(key, f'has repeated entries: {list(value)!r}')
        return out
    if kind == 'point':
        if not isinstance(value, list) or len(value) not in (2, 3):
            raise ScenarioError(key, f'must be [x, y] or [x, y, z] in m, got {value!r}')
        item = F('float', None, -1e4, 1e4, unit='m')
        return tuple(_check(f'{key}[{i}]', item, v) for i, v in enumerate(value))
    raise AssertionError(kind)


def _section(key, schema, data):
    """Validate a mapping against a schema of F specs; return {name: value} with defaults."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ScenarioError(key, f'must be a mapping, got {type(data).__name__}')
    for name in data:
        if name not in schema:
            raise ScenarioError(f'{key}.{name}' if key else str(name),
                                f'unknown key (known: {", ".join(sorted(schema))})')
    out = {}
    for name, spec in schema.items():
        path = f'{key}.{name}' if key else name
        if spec is None:
            continue
        if name not in data or data[name] is None:
            if spec.default is _REQUIRED:
                raise ScenarioError(path, 'missing value (required)')
            out[name] = spec.default if not isinstance(spec.default, list) else tuple(
                spec.default)
            continue
        out[name] = _check(path, spec, data[name])
    return out


@dataclasses.dataclass(frozen=True)
class GoalSpec:
    """A mission goal as written in the scenario (target may lack z; resolved per run)."""
    goal: str
    label: str
    target: tuple
    yaw_deg: float
    speed: float
    altitude: float
    hover_time: float
    after_s: float
    at_s: float
    timeout_s: float


@dataclasses.dataclass(frozen=True)
class Goal:
    """A resolved goal: the Mission.action fields in SI units (angles rad), plus its timing.

    target (3,) m odom; for LAND the touchdown point on the terrain, slope_angle and
    slope_heading rad from the terrain at the target. at_s: absolute start (s) or None;
    after_s: start this long after the previous goal ended; timeout_s: simulated seconds the
    goal may take once started.
    """
    type: str
    label: str
    target: tuple
    yaw: float
    speed: float
    altitude: float
    slope_angle: float
    slope_heading: float
    hover_time: float
    after_s: float
    at_s: float
    timeout_s: float


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One run: a scenario with one controller, seed and sweep point, every value resolved.

    params: tuple of (node, ((name, value), ...)) ROS parameters per node (see node_params()).
    disturbance_lead_s: s, > 0: the disturbance starts this long before the touchdown of the
    same run undisturbed (execute.resolve_disturbance sets the plant's disturbance_start).
    """
    scenario: str
    kind: str
    controller: str
    seed: int
    slope_deg: float
    disturbance_n: float
    arms: str
    roughness_class: str
    goals: tuple
    params: tuple
    limits: dict
    metrics: dict
    record: dict
    source: str = ''
    disturbance_lead_s: float = 0.0

    @property
    def run_id(self):
        slope = f'{self.slope_deg:g}'.replace('.', 'p')
        parts = [self.scenario, self.controller, f'slope{slope}']
        if self.disturbance_n:
            parts.append(f'd{self.disturbance_n:g}')
        if self.kind == 'driving':
            parts.append(self.arms)
        parts.append(f's{self.seed}')
        return '-'.join(parts)

    def node_params(self, node):
        """{name: value} ROS parameters of one node for this run."""
        return dict(dict(self.params).get(node, ()))

    def with_node_params(self, node, **values):
        """The same run with these ROS parameters of ``node`` replaced or added."""
        params = dict(self.params)
        params[node] = tuple(sorted(dict(params.get(node, ()), **values).items()))
        return dataclasses.replace(self, params=tuple(params.items()))

    def __hash__(self):
        return hash(self.run_id)


@dataclasses.dataclass(frozen=True)
class Scenario:
    """A validated scenario file (see module docstring). Sections are plain dicts of values."""
    name: str
    description: str
    kind: str
    controllers: tuple
    seed: int
    rates: dict
    terrain: dict
    initial: dict
    disturbance: dict
    mission: tuple
    sweep: dict
    limits: dict
    metrics: dict
    record: dict
    node_parameters: dict
    source: str = ''

    def __hash__(self):
        return hash((self.name, self.source))

    def runs(self, controllers=None, seeds=None):
        """Expand into RunSpecs: sweep axes x controllers. controllers / seeds override the
        scenario's (validated the same way, ScenarioError naming 'controllers' / 'seeds')."""
        ctrls = self.controllers if controllers is None else _check(
            'controllers', TOP['controllers'], list(controllers))
        sweep = self.sweep
        seed_list = sweep['seeds'] if sweep['seeds'] is not None else (self.seed,)
        if seeds is not None:
            seed_list = _check('seeds', SECTIONS['sweep']['seeds'],
                               seeds if isinstance(seeds, int) else list(seeds))
        slopes = sweep['slope_deg'] or (self.terrain['slope_deg'],)
        forces = sweep['disturbance_n'] or (self.disturbance['force_n'],)
        arms_list = sweep['arms'] or (self.initial['arms'],)
        random_ground = self.terrain['roughness_class'] != 'none'
        out = []
        for slope, force, arms, ctrl in itertools.product(slopes, forces, arms_list, ctrls):
            used = seed_list if (force > 0.0 or random_ground) else seed_list[:1]
            for seed in used:
                out.append(self._run(ctrl, seed, slope, force, arms))
        return out

    def _run(self, controller, seed, slope_deg, force, arms):
        terrain = dict(self.terrain, slope_deg=slope_deg)
        goals = resolve_goals(self.mission, terrain, seed)
        labels = {g.label: g for g in goals if g.label}
        dist = self.disturbance
        start = dist['start_s']
        if dist['start_at']:
            # The plant applies the force from the first period starting at or after this
            # time: the same tick as the goal (the client sends it mid-period, see mission).
            dt = 1.0 / self.rates['control_hz']
            start = (math.floor(labels[dist['start_at']].at_s / dt + 1e-6) + 0.5) * dt
        plant = {
            'physics_rate_hz': self.rates['physics_hz'],
            'control_rate_hz': self.rates['control_hz'],
            **terrain_values(dict(terrain, slope_deg=slope_deg), seed),
            'initial_x': self.initial['x_m'],
            'initial_y': self.initial['y_m'],
            'initial_yaw': math.radians(self.initial['yaw_deg']),
            'initial_arms': arms,
            'disturbance_force': float(force),
            'disturbance_start': float(start),
            'disturbance_duration': dist['duration_s'],
            'disturbance_until_touchdown': dist['until_touchdown'],
        }
        fsm = {}
        if self.kind == 'driving':
            # Vibration runs drive in the configuration they start in (SPEC 5.3).
            fsm['drive_fold_arms'] = False
        params = {'plant': plant, 'fsm': fsm, 'planner': {}, 'controller': {}, 'viz': {},
                  'record': {}}
        for node, values in self.node_parameters.items():
            params[node] = dict(params[node], **values)
        frozen = tuple((node, tuple(sorted(values.items()))) for node, values in params.items())
        return RunSpec(scenario=self.name, kind=self.kind, controller=controller, seed=int(seed),
                       slope_deg=float(slope_deg), disturbance_n=float(force), arms=arms,
                       roughness_class=terrain['roughness_class'], goals=tuple(goals),
                       params=frozen, limits=dict(self.limits), metrics=dict(self.metrics),
                       record=dict(self.record), source=self.source,
                       disturbance_lead_s=float(dist['before_touchdown_s']))


def terrain_values(terrain, seed):
    """The plant node's terrain parameters (landair_sim.terrain_params) for a scenario terrain
    section: slope_deg deg, slope_heading rad (the section's slope_heading_deg), slope_start m,
    roughness_class, friction_flat, friction_slope, seed."""
    return {'seed': int(seed), 'slope_deg': float(terrain['slope_deg']),
            'slope_heading': math.radians(terrain['slope_heading_deg']),
            'slope_start': terrain['slope_start_m'],
            'roughness_class': terrain['roughness_class'],
            'friction_flat': terrain['friction_flat'],
            'friction_slope': terrain['friction_slope']}


def terrain_of(terrain, seed):
    """landair_model.terrain.Terrain for a scenario terrain section (slope_deg etc.): the one
    the plant node builds from terrain_values."""
    return terrain_from_values(terrain_values(terrain, seed))


def resolve_goals(mission, terrain, seed):
    """GoalSpecs -> Goals on this terrain: a 2-D target gets z = terrain height there; LAND
    gets the terrain's slope angle at the target and the slope heading."""
    ground = terrain_of(terrain, seed)
    out = []
    for spec in mission:
        target = (0.0, 0.0, 0.0)
        if spec.target is not None:
            x, y = spec.target[0], spec.target[1]
            z = spec.target[2] if len(spec.target) == 3 else ground.height(x, y)
            target = (float(x), float(y), float(z))
        slope_angle = slope_heading = 0.0
        if spec.goal == 'LAND':
            slope_angle = float(ground.slope_at(target[0], target[1]))
            if slope_angle > 0.0:
                slope_heading = math.radians(terrain['slope_heading_deg'])
        out.append(Goal(type=spec.goal, label=spec.label, target=target,
                        yaw=math.radians(spec.yaw_deg), speed=spec.speed,
                        altitude=spec.altitude, slope_angle=slope_angle,
                        slope_heading=slope_heading, hover_time=spec.hover_time,
                        after_s=spec.after_s, at_s=spec.at_s, timeout_s=spec.timeout_s))
    return out


def _mission(data):
    if data is None:
        raise ScenarioError('mission', 'missing value (required): a list of goals')
    if not isinstance(data, list) or not data:
        raise ScenarioError('mission', 'must be a non-empty list of goals')
    goals = []
    last_at = -1.0
    for i, item in enumerate(data):
        key = f'mission[{i}]'
        values = _section(key, GOAL_SCHEMA, item)
        if values['at_s'] is not None and item.get('after_s') is not None:
            raise ScenarioError(f'{key}.at_s', 'give either at_s or after_s, not both')
        if values['goal'] in _NEEDS_TARGET and values['target'] is None:
            raise ScenarioError(f'{key}.target', f'missing value (required for '
                                f'{values["goal"]} goals)')
        if values['goal'] in _NEEDS_ALTITUDE and values['altitude'] <= 0.0:
            raise ScenarioError(f'{key}.altitude', f'must be > 0 m for {values["goal"]} goals')
        if values['goal'] == 'HOVER' and values['altitude'] > 0.0 and values['target'] is None:
            raise ScenarioError(f'{key}.target', 'missing value (a HOVER with altitude > 0 '
                                'holds over a target)')
        if values['at_s'] is not None:
            if values['at_s'] <= last_at:
                raise ScenarioError(f'{key}.at_s', f'{values["at_s"]:g} s must be later than '
                                    f'the previous absolute start {last_at:g} s')
            last_at = values['at_s']
        goals.append(GoalSpec(**values))
    labels = [g.label for g in goals if g.label]
    if len(set(labels)) != len(labels):
        raise ScenarioError('mission', f'goal labels repeat: {labels}')
    return tuple(goals)


def _node_parameters(data):
    if data is None:
        return {}
    if not isinstance(data, dict):
        raise ScenarioError('node_parameters', 'must be a mapping of node -> parameters')
    out = {}
    for node, values in data.items():
        if node not in NODES:
            raise ScenarioError(f'node_parameters.{node}',
                                f'unknown node (known: {", ".join(NODES)})')
        values = values or {}
        if not isinstance(values, dict):
            raise ScenarioError(f'node_parameters.{node}', 'must be a mapping name -> value')
        for name, value in values.items():
            key = f'node_parameters.{node}.{name}'
            if not isinstance(name, str) or not re.fullmatch(r'[A-Za-z_][A-Za-z0-9_.]*', name):
                raise ScenarioError(key, 'is not a ROS parameter name')
            if isinstance(value, float) and not math.isfinite(value):
                raise ScenarioError(key, f'must be finite, got {value!r}')
            if not isinstance(value, (bool, int, float, str)):
                raise ScenarioError(key, f'must be a number, bool or string, got {value!r}')
        out[node] = dict(values)
    return out


def check_node_parameters(scenario, known):
    """Check node_parameters names against the nodes' declared tables.

    known: {node: {parameter name: default value}} (the orchestra builds it from the nodes'
    parameter tables). Raises ScenarioError naming the unknown parameter or a type mismatch.
    """
    for node, values in scenario.node_parameters.items():
        table = known.get(node)
        if table is None:
            continue
        for name, value in values.items():
            key = f'node_parameters.{node}.{name}'
            if name not in table:
                raise ScenarioError(key, f'{node} has no such parameter (known: '
                                    f'{", ".join(sorted(table))})', scenario.source)
            default = table[name]
            if isinstance(default, bool) != isinstance(value, bool) or (
                    isinstance(default, str) != isinstance(value, str)):
                raise ScenarioError(key, f'must be {type(default).__name__} like the default '
                                    f'{default!r}, got {value!r}', scenario.source)


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses a key given twice in one mapping (YAML would keep the last)."""


def _construct_mapping(loader, node, deep=False):
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            raise ScenarioError(str(key), f'given twice (line {key_node.start_mark.line + 1})')
        seen.add(key)
    return yaml.SafeLoader.construct_mapping(loader, node, deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
                                 _construct_mapping)


def parse_scenario(data, source=''):
    """Validate a scenario mapping (as loaded from YAML); return a Scenario."""
    try:
        return _parse(data, source)
    except ScenarioError as exc:
        if exc.path or not source:
            raise
        raise ScenarioError(exc.key, exc.problem, source) from None


def _parse(data, source):
    if not isinstance(data, dict):
        raise ScenarioError('<top>', 'a scenario must be a mapping of keys')
    for key in data:
        if key not in TOP:
            raise ScenarioError(str(key), f'unknown key (known: {", ".join(sorted(TOP))})')
    top = _section('', {k: v for k, v in TOP.items() if v is not None}, {
        k: v for k, v in data.items() if TOP.get(k) is not None})
    if not _NAME_RE.match(top['name']):
        raise ScenarioError('name', f'{top["name"]!r} must match [a-z0-9][a-z0-9_-]*')
    sections = {name: _section(name, schema, data.get(name))
                for name, schema in SECTIONS.items()}
    mission = _mission(data.get('mission'))
    dist = sections['disturbance']
    if dist['start_at']:
        if 'start_s' in (data.get('disturbance') or {}):
            raise ScenarioError('disturbance.start_at', 'give either start_s or start_at')
        target = [g for g in mission if g.label == dist['start_at']]
        if not target:
            raise ScenarioError('disturbance.start_at', f'no goal is labelled '
                                f'{dist["start_at"]!r}')
        if target[0].at_s is None:
            raise ScenarioError('disturbance.start_at', f'goal {dist["start_at"]!r} needs an '
                                'absolute start (at_s) so the onset is known before the run')
    kind = top['kind']
    if kind in ('mission', 'landing') and not any(g.goal == 'LAND' for g in mission):
        raise ScenarioError('mission', f'a {kind} scenario needs a LAND goal')
    if kind == 'driving' and not any(g.goal == 'DRIVE_TO' for g in mission):
        raise ScenarioError('mission', 'a driving scenario needs a DRIVE_TO goal')
    return Scenario(name=top['name'], description=top['description'], kind=kind,
                    controllers=top['controllers'], seed=top['seed'], mission=mission,
                    node_parameters=_node_parameters(data.get('node_parameters')),
                    source=source, **sections)


def load_scenario(path):
    """Read and validate a scenario YAML file; ScenarioError names the bad key and the file."""
    try:
        with open(path, encoding='utf-8') as f:
            data = yaml.load(f, Loader=_UniqueKeyLoader)
    except OSError as exc:
        raise ScenarioError('<file>', f'cannot read: {exc.strerror}', str(path)) from None
    except UnicodeDecodeError as exc:
        raise ScenarioError('<file>', f'not UTF-8 text (byte {exc.start}): not a scenario YAML',
                            str(path)) from None
    except ScenarioError as exc:
        raise ScenarioError(exc.key, exc.problem, str(path)) from None
    except yaml.YAMLError as exc:
        raise ScenarioError('<file>', f'not valid YAML: {exc}', str(path)) from None
    return parse_scenario(data, str(path))


def scenario_dir():
    """The scenario folder: $LANDAIR_SCENARIOS if set, else config/scenarios of the checkout this
    module is built from (colcon --symlink-install links back to it), else ./config/scenarios."""
    if os.environ.get('LANDAIR_SCENARIOS'):
        return os.environ['LANDAIR_SCENARIOS']
    here = os.path.dirname(os.path.realpath(__file__))
    checkout = os.path.normpath(os.path.join(here, '..', '..', '..', 'config', 'scenarios'))
    if os.path.isdir(checkout):
        return checkout
    return os.path.abspath(os.path.join('config', 'scenarios'))


def find_scenario(name_or_path):
    """A scenario by file path or by name in config/scenarios (``full_mission``)."""
    if os.path.sep in name_or_path or name_or_path.endswith('.yaml'):
        return load_scenario(name_or_path)
    path = os.path.join(scenario_dir(), f'{name_or_path}.yaml')
    if not os.path.exists(path):
        names = sorted(f[:-5] for f in os.listdir(scenario_dir()) if f.endswith('.yaml'))
        raise ScenarioError('<name>', f'no scenario {name_or_path!r} in {scenario_dir()} '
                            f'(have: {", ".join(names)})')
    return load_scenario(path)
