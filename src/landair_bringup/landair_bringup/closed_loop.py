"""Pure-Python closed loops of the plant core with the planner and controller cores (no ROS).

Used by the closed-loop tests, the benchmark and quick experiments. The plant integrates at its
physics rate inside each control period (landair_sim.plant.Plant.step); the controller runs once
per period with now = plant time and dt = the control period.

The FSM is not part of these loops: a minimal mode script stands in for the part of it a landing
needs, with the FSM's rules (landair_fsm.machine): HOVERING until the landing goal starts, then
TRAJECTORY_PLANNING (a new goal id; the planner plans from the measured state at that instant),
LANDING below ``handover_height`` above ground, STATIC once all four wheels have been in contact
and the robot has been still for ``rest_time``.
"""
from dataclasses import dataclass, field
import math

import numpy as np

from landair_control import flatness
from landair_control.controller import Controller, ControllerConfig, Setpoint, TrajectoryRef
from landair_control.planner import JltPlanner, KinematicState, planner_config_for  # noqa: F401
from landair_model.modes import Mode
from landair_model.params import load_plant_params
from landair_model.commands import Disturbance, ServoInput
from landair_sim.plant import Plant
from landair_model.terrain import terrain_from_values


@dataclass(frozen=True)
class LandingScenario:
    """A hover-then-land run. slope_deg deg and slope_heading rad of the terrain, whose slope
    starts at slope_start (m along the heading); start (3,) m: hover position (z above the
    terrain below it); touchdown (2,) m: touchdown point (x, y) on the terrain; yaw rad (None =
    facing up the slope); hover_time s before the goal; timeout s; disturbance (3,) N constant
    force at the CoM from the goal on; handover_height m; rest_time s."""

    kind: str = 'fusion'
    slope_deg: float = 0.0
    slope_heading: float = 0.0
    slope_start: float = 0.0
    start: tuple = (-1.0, 0.0, 3.0)
    touchdown: tuple = (2.0, 0.0)
    yaw: float = None
    hover_time: float = 1.0
    timeout: float = 30.0
    disturbance: tuple = (0.0, 0.0, 0.0)
    handover_height: float = 1.0
    rest_time: float = 1.0


@dataclass
class LandingResult:
    """Figures of one landing (SI). touchdown_time s since the goal (NaN = none); landing_time s
    from the goal to STATIC; offset m (CoM horizontal distance at touchdown to the planned CoM
    touchdown point; for pid the touchdown point + ride height straight up); pitch_at_touchdown,
    roll_at_touchdown rad; tilt_error_at_touchdown rad (angle between body z and the terrain
    normal); normal_speed_at_touchdown m/s (into the slope); peak_stroke m; all_wheels_down and
    at_rest at the end; final_speed m/s; plan: the Plan (fusion) or None; trace dict of arrays."""

    touchdown_time: float = math.nan
    landing_time: float = math.nan
    offset: float = math.nan
    pitch_at_touchdown: float = math.nan
    roll_at_touchdown: float = math.nan
    tilt_error_at_touchdown: float = math.nan
    normal_speed_at_touchdown: float = math.nan
    peak_stroke: float = math.nan
    all_wheels_down: bool = False
    at_rest: bool = False
    final_speed: float = math.nan
    plan: object = None
    trace: dict = field(default_factory=dict)


def make_plant(params, scenario):
    terrain = terrain_from_values({'slope_deg': scenario.slope_deg,
                                   'slope_heading': scenario.slope_heading,
                                   'slope_start': scenario.slope_start})
    return Plant(params, terrain, physics_rate_hz=1000.0, control_rate_hz=250.0), terrain


def run_landing(scenario, params=None, controller_config=None, planner_overrides=None,
                record=False):
    """Hover at ``scenario.start``, then land at ``scenario.touchdown``. Returns LandingResult."""
    params = params or load_plant_params()
    ccfg = controller_config or ControllerConfig(kind=scenario.kind)
    controller = Controller(ccfg, params)
    plant, terrain = make_plant(params, scenario)
    sx, sy, sz = scenario.start
    ground = terrain.height(sx, sy)
    state = plant.reset(position=(sx, sy, ground + sz), yaw=0.0 if scenario.yaw is None
                        else scenario.yaw, on_ground=False,
                        rotor_speed=[params.hover_rotor_speed] * 4)
    angle = math.radians(scenario.slope_deg)
    yaw = scenario.slope_heading if scenario.yaw is None else scenario.yaw
    if scenario.yaw is None:
        state = plant.reset(position=(sx, sy, ground + sz), yaw=yaw, on_ground=False,
                            rotor_speed=[params.hover_rotor_speed] * 4)
    tx, ty = scenario.touchdown
    tz = terrain.height(tx, ty)
    hover_sp = Setpoint(position=(sx, sy, ground + sz), yaw=yaw, goal_id=1)
    land_sp = Setpoint(position=(tx, ty, tz), yaw=yaw, slope_angle=angle,
                       slope_heading=scenario.slope_heading, goal_id=2)
    planner = JltPlanner(planner_config_for(params, **(planner_overrides or {})))
    dt = plant.dt_control
    servo = ServoInput()
    none = Disturbance()
    push = Disturbance(force=tuple(float(f) for f in scenario.disturbance))
    mode, setpoint, trajectory, plan = Mode.HOVERING, hover_sp, None, None
    result = LandingResult()
    t_goal = scenario.hover_time
    still_since = None
    touchdown_state = None
    peak = 0.0
    trace = {k: [] for k in ('t', 'position', 'quaternion', 'pitch', 'roll', 'mode', 'stroke',
                             'contact', 'rotor_speed', 'velocity')} if record else None
    n_steps = int(round((scenario.hover_time + scenario.timeout) / dt))
    for _ in range(n_steps):
        now = plant.time
        if mode == Mode.HOVERING and now >= t_goal - 1e-9:
            mode, setpoint = Mode.TRAJECTORY_PLANNING, land_sp
            if ccfg.kind == 'fusion':
                plan = planner.plan_landing(
                    KinematicState(state.position, state.velocity_world),
                    land_sp.position, angle, scenario.slope_heading, yaw,
                    floor_height=min(state.terrain_height, tz))
                if plan.feasible:
                    trajectory = TrajectoryRef(plan.segments, now, 1, land_sp.goal_id, yaw)
        elif mode == Mode.TRAJECTORY_PLANNING and \
                state.height_above_ground < scenario.handover_height:
            mode = Mode.LANDING
        elif mode == Mode.LANDING and touchdown_state is not None:
            speed = float(np.linalg.norm(state.velocity_world))
            if speed < 0.05 and np.all(state.wheel_contact):
                still_since = now if still_since is None else still_since
                if now - still_since >= scenario.rest_time:
                    mode = Mode.STATIC
                    result.landing_time = now - t_goal
            else:
                still_since = None
        elif mode == Mode.STATIC and now - t_goal - result.landing_time >= 0.5:
            break
        command = controller.step(now, dt, state, mode, setpoint, trajectory)
        state = plant.step(command, servo, push if now >= t_goal else none)
        if touchdown_state is None and mode in (Mode.TRAJECTORY_PLANNING, Mode.LANDING) and \
                np.all(state.wheel_contact):
            touchdown_state = state
            result.touchdown_time = state.t - t_goal
        if touchdown_state is not None:
            peak = max(peak, float(np.max(state.suspension_stroke)))
        if record:
            trace['t'].append(state.t)
            trace['position'].append(state.position)
            trace['quaternion'].append(state.quaternion)
            trace['pitch'].append(state.pitch)
            trace['roll'].append(state.roll)
            trace['mode'].append(int(mode))
            trace['stroke'].append(state.suspension_stroke)
            trace['contact'].append(state.wheel_contact)
            trace['rotor_speed'].append(state.rotor_speed)
            trace['velocity'].append(state.velocity_world)
    result.plan = plan
    if touchdown_state is not None:
        s = touchdown_state
        rot = flatness.quat_to_matrix(s.quaternion)
        n = np.asarray(s.terrain_normal)
        result.tilt_error_at_touchdown = math.acos(min(1.0, float(rot[:, 2] @ n)))
        result.pitch_at_touchdown = s.pitch
        result.roll_at_touchdown = s.roll
        result.normal_speed_at_touchdown = -float(s.velocity_world @ n)
        if plan is not None and plan.feasible:
            planned = plan.target_position
        else:
            planned = np.array([tx, ty, tz + controller.ride_height])
        result.offset = float(np.hypot(*(s.position[:2] - planned[:2])))
    result.peak_stroke = peak
    result.all_wheels_down = bool(np.all(state.wheel_contact))
    result.final_speed = float(np.linalg.norm(state.velocity_world))
    result.at_rest = result.all_wheels_down and result.final_speed < 0.05 and \
        float(np.linalg.norm(state.angular_velocity_body)) < 0.05
    if record:
        result.trace = {k: np.array(v) for k, v in trace.items()}
    return result


def run_hover(kind, target, duration, params=None, controller_config=None, start=None):
    """Fly from ``start`` (3,) (default: at the target) to ``target`` (3,) m in FLYING/HOVERING
    over flat ground for ``duration`` s. Returns (times (N,), positions (N, 3))."""
    params = params or load_plant_params()
    controller = Controller(controller_config or ControllerConfig(kind=kind), params)
    plant, _ = make_plant(params, LandingScenario())
    start = target if start is None else start
    state = plant.reset(position=tuple(start), on_ground=False,
                        rotor_speed=[params.hover_rotor_speed] * 4)
    sp = Setpoint(position=tuple(target), yaw=0.0, goal_id=1)
    servo, none = ServoInput(), Disturbance()
    times, positions = [], []
    for _ in range(int(round(duration / plant.dt_control))):
        cmd = controller.step(plant.time, plant.dt_control, state, Mode.FLYING, sp)
        state = plant.step(cmd, servo, none)
        times.append(state.t)
        positions.append(state.position)
    return np.array(times), np.array(positions)
