"""The stack's core objects in one plain loop, no ROS: Plant, ModeMachine, JltPlanner,
Controller, called in the order the lockstep protocol calls them. Pure: never imports rclpy.

Per control step k, exactly what the nodes do with the messages of step k:

1. plant: state k (landair_sim.conversions.plant_state_msg of the Plant's output);
2. fsm: ``ModeMachine.tick(t_k, TickInput)`` with the servo sample read from the state (the fsm
   node's default ``servo_feedback_source: plant_state``), Mode k and ServoCommand k;
3. planner: ``landair_control.planner_step.PlannerStep.step`` (the planner node's own step
   core, with its LandingReplanner): the first plan of a goal in TRAJECTORY_PLANNING and, with
   ``replan_period_steps`` > 0, receding-horizon replans, each a Trajectory with the next
   revision; PlannerStatus k names the revision in force;
4. controller: ``landair_control.controller_step.ControllerStep.step`` (the controller node's
   own step core) -> ActuatorCommand; planner and controller get the step's Setpoint and
   StateView converted once (``PureStack.views``, the conversions each node makes of the same
   messages);
5. plant: the commands pass the plant node's checks (landair_sim.held_inputs.HeldInputs, as in
   the node) and ``Plant.step`` integrates [t_k, t_k+1) with the scenario disturbance in force.

The messages are the same message objects the nodes exchange (built without any middleware), and
the time of every core call is the message stamp read back (``time_of``), so a lockstep ROS run of
the same RunSpec gives the same numbers; tests/test_pure_loop.py checks it. Mission goals follow
mission.run_goals's timing rules (goal i+1 after_s after goal i ended, mid-period start times, a
goal after a holding HOVER queued while it runs) through ``ModeMachine.submit_goal``.

Node parameters: the plant's scenario parameters (rates, terrain, start, disturbance), the FSM
core's parameters (landair_fsm.config.SPECS) and its two pin thresholds, and every planner and
controller parameter, validated and turned into the cores' configurations by the same functions
the nodes use (``planner_config_of``, ``controller_of``); a bad or unknown one raises
PureLoopError naming it. Plant parameters that only concern the middleware (stepping,
publishing, re-sends) or that the loop cannot honour are refused by name.
"""
import dataclasses
import gc
import math
import time

from landair_bringup.progress import mode_line
from landair_common.params_ros import ConfigError
from landair_control import conversions as ctrl_conv
from landair_control.controller_step import ControllerStep, controller_of
from landair_control.planner_step import PlannerStep, planner_config_of
from landair_fsm import config as fsm_config
from landair_fsm import conversions as fsm_conv
from landair_fsm.errors import GoalRefused
from landair_fsm.goals import Goal as FsmGoal
from landair_fsm.goals import GoalOutcome as FsmOutcome
from landair_fsm.machine import ModeMachine
from landair_model.commands import Disturbance
from landair_model.params import load_plant_params
from landair_model.terrain import terrain_from_values
from landair_sim import conversions as sconv
from landair_sim.command_check import CommandRejected
from landair_sim.held_inputs import HeldInputs
from landair_sim.plant import Plant

_ZERO3 = (0.0, 0.0, 0.0)
GOAL_TYPES = {'DRIVE_TO': 0, 'TAKEOFF': 1, 'FLY_TO': 2, 'HOVER': 3, 'LAND': 4}
PLANT_KEYS = {'physics_rate_hz', 'control_rate_hz', 'seed', 'slope_deg', 'slope_heading',
              'slope_start', 'roughness_class', 'friction_flat', 'friction_slope', 'initial_x',
              'initial_y', 'initial_yaw', 'initial_arms', 'disturbance_force',
              'disturbance_start', 'disturbance_duration', 'disturbance_until_touchdown',
              'stepping', 'plant_config', 'tf_every'}
# The fsm node's own parameters the loop needs (mirror of landair_fsm.fsm_node.NODE_PARAMS,
# used only when that module cannot be imported; fsm_node_defaults() prefers the node's table,
# and tests/test_pure_loop.py checks the two agree).
FSM_NODE_DEFAULTS = {'pin_engaged_threshold': 1.0, 'pin_retracted_threshold': 0.0}


def fsm_node_defaults():
    """{name: default} of the fsm node's pin thresholds, from the node's table when it can be
    imported (it imports rclpy, which the loop itself never uses), else the mirror."""
    try:
        from landair_fsm.fsm_node import NODE_PARAMS
    except ImportError:
        return dict(FSM_NODE_DEFAULTS)
    table = {p.name: p.default for p in NODE_PARAMS}
    return {name: table[name] for name in FSM_NODE_DEFAULTS}


def _without_ros_own(params):
    """Node parameters less the ones rclpy itself reads (use_sim_time)."""
    return {k: v for k, v in params.items() if k != 'use_sim_time'}


class PureLoopError(ValueError):
    """The pure loop cannot run this RunSpec as the nodes would (names the parameter)."""


@dataclasses.dataclass
class StepRecord:
    """The plant output and the messages of one step k (what the nodes would publish)."""
    output: object
    state: object
    mode: object
    servo: object
    status: object
    command: object
    trajectory: object = None


@dataclasses.dataclass
class PureResult:
    """Result of a pure run, shaped like mission.RunResult for report.summary_row."""
    run_id: str
    outcome: object
    error: str = ''
    goals: list = dataclasses.field(default_factory=list)
    late_starts: list = dataclasses.field(default_factory=list)
    records: list = dataclasses.field(default_factory=list)
    sim_time_s: float = float('nan')
    wall_time_s: float = float('nan')
    bag: str = None
    out_dir: str = ''

    @property
    def succeeded(self):
        return self.outcome.value == 'succeeded'


def _fsm_goal(goal, start_time):
    return FsmGoal(type=GOAL_TYPES[goal.type], target=tuple(goal.target), yaw=goal.yaw,
                   speed=goal.speed, altitude=goal.altitude, slope_angle=goal.slope_angle,
                   slope_heading=goal.slope_heading, hover_time=goal.hover_time,
                   start_time=float(start_time))


def _start_time(index, goal, base, dt):
    """mission.goal_start_time, from the base time (end or start of the previous goal)."""
    if goal.at_s is not None:
        return (math.floor(goal.at_s / dt + 1e-6) + 0.5) * dt
    return (round(base / dt) + round(goal.after_s / dt) + 0.5) * dt


class PureStack:
    """The four cores with the nodes' conversions around them (see module docstring)."""

    def __init__(self, run):
        plant_p = run.node_params('plant')
        extra = sorted(set(plant_p) - PLANT_KEYS)
        if extra:
            raise PureLoopError(f'plant parameter(s) {", ".join(extra)} are not supported by '
                                'the pure loop')
        self.params = load_plant_params(plant_p.get('plant_config') or None)
        terrain = terrain_from_values(plant_p)
        self.plant = Plant(self.params, terrain,
                           physics_rate_hz=plant_p.get('physics_rate_hz', 1000.0),
                           control_rate_hz=plant_p.get('control_rate_hz', 250.0))
        self.plant.reset(position=(plant_p.get('initial_x', 0.0), plant_p.get('initial_y', 0.0),
                                   None), yaw=plant_p.get('initial_yaw', 0.0),
                         arms=plant_p.get('initial_arms', 'folded'), on_ground=True)
        out = self.output = self.plant.output()   # the plant's state now (PlantOutput)
        self.inputs = HeldInputs(self.params, out.arm_fold_angle, plant_p.get('seed', 0),
                                 plant_p.get('disturbance_force', 0.0),
                                 plant_p.get('disturbance_start', 0.0),
                                 plant_p.get('disturbance_duration', 0.0),
                                 plant_p.get('disturbance_until_touchdown', False))
        fsm_p = run.node_params('fsm')
        core = {k: v for k, v in fsm_p.items() if k in fsm_config.SPECS}
        self.fsm_node = dict(fsm_node_defaults(), **{k: v for k, v in fsm_p.items()
                                                     if k in FSM_NODE_DEFAULTS})
        other = sorted(set(fsm_p) - set(core) - set(self.fsm_node) - {'use_sim_time'})
        if other:
            raise PureLoopError(f'fsm parameter(s) {", ".join(other)} are not supported by the '
                                'pure loop')
        self.machine = ModeMachine(fsm_config.FsmConfig.make(**core))
        planner_p = _without_ros_own(run.node_params('planner'))
        ctrl_p = dict(_without_ros_own(run.node_params('controller')))
        ctrl_p.setdefault('mode', run.controller)
        ctrl_p.setdefault('control_rate_hz', plant_p.get('control_rate_hz', 250.0))
        try:
            self.planner = PlannerStep(*planner_config_of(planner_p, self.params))
            controller, dt = controller_of(ctrl_p, self.params)
        except ConfigError as exc:
            raise PureLoopError(str(exc)) from None
        self.controller = ControllerStep(controller, dt)
        self.dt = 1.0 / plant_p.get('control_rate_hz', 250.0)
        if dt != self.dt:
            raise PureLoopError(f'controller control_rate_hz {1.0 / dt:g} differs from the '
                                f'plant\'s {1.0 / self.dt:g}: the lockstep needs one rate')
        self.rejected = 0

    # -- the nodes, one step each ---------------------------------------------------------------
    def fsm_step(self, state_msg):
        now = sconv.time_of(state_msg.header.stamp)
        sample = fsm_conv.sample_from_plant_state(state_msg,
                                                  self.fsm_node['pin_engaged_threshold'],
                                                  self.fsm_node['pin_retracted_threshold'])
        out = self.machine.tick(now, fsm_conv.tick_input(state_msg, sample))
        stamp = state_msg.header.stamp
        k = int(state_msg.step)
        return out, fsm_conv.mode_msg(out, k, stamp), fsm_conv.servo_msg(out, k, stamp)

    @staticmethod
    def views(state_msg, mode_msg):
        """(Setpoint or None, StateView) of the step's messages, converted once for planner
        and controller (landair_control.conversions, what each step would convert itself); a
        Mode the conversion refuses gives None, so each step refuses it as its node would."""
        try:
            setpoint = ctrl_conv.setpoint_from_mode(mode_msg)
        except ValueError:
            setpoint = None
        return setpoint, ctrl_conv.state_from_msg(state_msg)

    def planner_step(self, state_msg, mode_msg, views=(None, None)):
        """The planner node's step: returns (PlannerStatus, Trajectory or None). views: the
        step's (setpoint, state) conversions (``views``) or (None, None)."""
        answer = self.planner.step(state_msg, mode_msg, *views)
        if answer.trajectory is not None:
            self.controller.add_trajectory(answer.trajectory)
        return answer.status, answer.trajectory

    def controller_step(self, state_msg, mode_msg, status, views=(None, None)):
        """The controller node's step: returns the ActuatorCommand. views as planner_step."""
        return self.controller.step(state_msg, mode_msg, status, *views)[0]

    def plant_step(self, act_msg, servo_msg):
        """plant_node.on_actuator / on_servo / advance."""
        for accept, msg in ((self.inputs.accept_actuator, act_msg),
                            (self.inputs.accept_servo, servo_msg)):
            try:
                accept(msg)
            except CommandRejected:
                self.rejected += 1
        force = self.inputs.scenario_force(self.plant.time, self.output.wheel_contact)
        # the same floats as the node's arrays, as tuples: the plant's input check takes
        # tuples of plain floats without converting them
        self.output = self.plant.step(self.inputs.actuator, self.inputs.servo,
                                      Disturbance(force=tuple(force.tolist()), torque=_ZERO3))
        return self.output


def run_pure(run, say=print, keep_records=True):
    """Run one RunSpec in the pure loop. Returns a PureResult (records: StepRecords).

    The cyclic garbage collector is paused while the loop runs (and restored after, also on an
    error): the loop makes next to no reference cycles (a collection after a 21 s run frees 3
    objects) but its growing list of records made every older-generation collection rescan it,
    8-13 % of the run's time."""
    paused = gc.isenabled()
    gc.disable()
    try:
        return _run_pure(run, say, keep_records)
    finally:
        if paused:
            gc.enable()


def _run_pure(run, say, keep_records):
    episode = PureEpisode(run, say, keep_records)
    while episode.pending is not None:
        episode.advance()
    return episode.result


@dataclasses.dataclass
class PendingStep:
    """Control step k of a PureEpisode, computed up to the plant: the state k message, the FSM's
    TickOutput and Mode k, ServoCommand k and the controller's ActuatorCommand k (the command
    the plant gets unless ``PureEpisode.advance`` is given another one)."""
    t: float
    output: object
    state: object
    fsm: object
    mode: object
    servo: object
    command: object


class PureEpisode:
    """One RunSpec in the pure loop, one control step at a time (what run_pure runs to the end).

    After construction and after every ``advance``, ``pending`` is the PendingStep the plant is
    to integrate next, or None once the run has ended (``result`` then complete but for
    wall_time_s, set at the end). ``last`` is the PendingStep of the last state computed (the
    final one once the run has ended). ``advance(command=None)`` passes ``command`` (an
    ActuatorCommand-like message; None: the controller's own ``pending.command``) through the
    plant node's checks, integrates one control period and computes the next step. The run's
    mission, goal timing and end conditions are run_pure's; with ``advance()`` only, every
    message and number is run_pure's, bit for bit."""

    def __init__(self, run, say=print, keep_records=True):
        self.wall0 = time.monotonic()
        self.stack = PureStack(run)
        self.result = PureResult(run.run_id, None)
        self.last = None
        self._steps = self._loop(run, say, keep_records)
        self.pending = next(self._steps, None)
        self._finish_if_ended()

    def advance(self, command=None):
        """Integrate one control period with ``command`` (None: the controller's); returns the
        next PendingStep, or None when the run has ended. ValueError when it already has."""
        if self.pending is None:
            raise ValueError('the pure run has ended; nothing to advance')
        try:
            self.pending = self._steps.send(command)
        except StopIteration:
            self.pending = None
        self._finish_if_ended()
        return self.pending

    def _finish_if_ended(self):
        if self.pending is None:
            self.result.sim_time_s = self.stack.plant.time
            self.result.wall_time_s = time.monotonic() - self.wall0

    def _loop(self, run, say, keep_records):
        """Generator: yields each PendingStep, receives the command to apply (None: the
        controller's), returns when the run ends (the loop of run_pure)."""
        from landair_bringup.mission import GoalOutcome, GoalResult
        from landair_bringup.orchestra import RunOutcome
        stack = self.stack
        dt = stack.dt
        result = self.result
        result.outcome = RunOutcome.SUCCEEDED
        goals = list(run.goals)
        max_sim = run.limits['max_sim_time_s']
        tail = run.limits['tail_s']
        start_times = {}               # goal index -> start_time it was sent with
        started = {}                   # goal index -> simulation time it started
        seen_ids = set()
        ended = set()
        end_at = None                  # stop time once the last goal has ended

        def submit(i, start_time):
            start_times[i] = start_time
            try:
                stack.machine.submit_goal(i, _fsm_goal(goals[i], start_time))
            except GoalRefused as exc:
                result.goals.append(GoalResult(i, goals[i].type, GoalOutcome.REFUSED, str(exc),
                                               '', (), 0.0, start_time))
                result.outcome = RunOutcome.GOAL_FAILED
                result.error = f'goal {i} {goals[i].type} REFUSED: {exc}'
                return False
            say(f'goal {i} {goals[i].type} sent, start_time {start_time:.3f} s')
            return True

        running = submit(0, _start_time(0, goals[0], 0.0, dt))
        out = stack.plant.output()
        last_mode = None
        while running:
            state_msg = sconv.plant_state_msg(out)
            t = sconv.time_of(state_msg.header.stamp)
            fsm_out, mode_msg, servo_msg = stack.fsm_step(state_msg)
            if fsm_out.mode != last_mode:
                wall = time.monotonic() - self.wall0
                say(mode_line(t, t / wall if t > 0.0 and wall > 0.0 else float('nan'),
                              fsm_out.mode.name, fsm_out.last_transition_reason))
                last_mode = fsm_out.mode
            if fsm_out.goal_id and fsm_out.goal_id not in seen_ids:
                # A new goal id: the oldest sent goal that has not started yet has started now.
                seen_ids.add(fsm_out.goal_id)
                i = min(k for k in start_times if k not in started)
                started[i] = t
                if t > start_times[i] + dt + 1e-9:
                    result.late_starts.append(i)
                if (goals[i].type == 'HOVER' and goals[i].hover_time == 0.0
                        and i + 1 < len(goals)):
                    running = submit(i + 1, _start_time(i + 1, goals[i + 1], t, dt))
            views = stack.views(state_msg, mode_msg)
            status, traj = stack.planner_step(state_msg, mode_msg, views)
            cmd = stack.controller_step(state_msg, mode_msg, status, views)
            step = self.last = PendingStep(t, out, state_msg, fsm_out, mode_msg, servo_msg, cmd)
            if keep_records:
                result.records.append(StepRecord(out, state_msg, mode_msg, servo_msg, status, cmd,
                                                 traj))
            for ev in fsm_out.events:
                i = ev.key
                ended.add(i)
                res = GoalResult(i, goals[i].type, GoalOutcome(int(ev.outcome)), ev.reason,
                                 ev.final_mode.name, tuple(ev.final_position),
                                 float(ev.elapsed), start_times.get(i, 0.0), started.get(i),
                                 ev.goal_id)
                result.goals.append(res)
                say(f'goal {i} {goals[i].type}: {res.outcome.name} ({res.reason}) after '
                    f'{res.elapsed_s:.2f} s')
                replaced = ev.outcome == FsmOutcome.ABORTED and 'replaced' in ev.reason
                if ev.outcome != FsmOutcome.SUCCEEDED and not replaced:
                    result.outcome = RunOutcome.GOAL_FAILED
                    result.error = (f'goal {i} {goals[i].type} {res.outcome.name}: '
                                    f'{res.reason}')
                    running = False
                elif replaced:
                    continue
                elif i + 1 < len(goals):
                    if i + 1 not in start_times:
                        running = submit(i + 1, _start_time(
                            i + 1, goals[i + 1], res.start_s + res.elapsed_s, dt))
                else:
                    end_at = res.start_s + res.elapsed_s + tail
                    result.end_s = end_at
            if not running:
                break
            current = [i for i in started if i not in ended]
            if current and t > started[current[0]] + goals[current[0]].timeout_s:
                i = current[0]
                result.outcome = RunOutcome.GOAL_FAILED
                result.error = (f'goal {i} {goals[i].type} took longer than its timeout '
                                f'{goals[i].timeout_s:g} s of simulation time')
                break
            if t > max_sim:
                result.outcome = RunOutcome.GOAL_FAILED
                result.error = f'simulation time passed max_sim_time_s {max_sim:g} s'
                break
            if end_at is not None and t >= end_at - 1e-9:
                break
            applied = yield step
            if applied is not None:
                cmd = applied
                if keep_records:
                    result.records[-1].command = applied
            out = stack.plant_step(cmd, servo_msg)
