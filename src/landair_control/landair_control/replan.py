"""When the landing planner (re)plans, and from which state: one decision shared by the planner
node (planner_node.PlannerNode) and the pure-core loop (landair_bringup.pure_loop),
so both make the same plans at the same steps. Pure: no rclpy.

``LandingReplanner(planner, config).step(step, mode, setpoint, state) -> ReplanDecision``, once
per lockstep step k, with Mode k and PlantState k:

- outside TRAJECTORY_PLANNING / LANDING: nothing in force, the goal forgotten;
- TRAJECTORY_PLANNING with a goal id not planned for yet: a landing plan from the measured
  position and velocity (start acceleration zero: the robot hovers) to the Mode's touchdown point
  on the Mode's slope, the flat ground under the robot as the floor;
- receding horizon (``period_steps`` > 0, off by default): in TRAJECTORY_PLANNING or LANDING,
  a check every ``period_steps`` control steps while more than ``min_remaining`` s of the plan
  in force are left; when the measured state is farther than ``position_error`` /
  ``velocity_error`` from the plan's reference, a new plan from the measured position and
  velocity and the *planned* acceleration at that instant (the attitude reference stays
  continuous; a measured acceleration is not part of the state), with the time left of the
  plan in force as the preferred duration (JltPlanner.plan_landing) and only the first plan's
  candidate family (touchdown mode, approach speed, settle time, limit scalings), so the
  terminal state and the touchdown time stay where the first plan put them. The last
  ``min_remaining`` s (the settle segment and the LQR handover) are flown as planned. The
  replan instants are step counts, never wall time: deterministic in lockstep.

  Off by default (``period_steps`` 0): what replanning did to the disturbed landings is in the
  control README ("Issue 18: landing faster than the PID").

A first plan is in force when feasible (revision + 1, published even when infeasible, with its
reason). A replan replaces the plan in force only when it is feasible; an infeasible replan is
dropped (the plan in force stays; no new revision). Bad planning input (non-finite state)
raises nothing here: the decision says so and nothing is in force.
"""
from dataclasses import dataclass
import math

from landair_control.planner import JltPlanner, KinematicState, PlanningInputError
from landair_control.segments import sample_floats
from landair_model.checks import fields_in_ranges
from landair_model.modes import Mode

PLANNING_MODES = (Mode.TRAJECTORY_PLANNING, Mode.LANDING)


class ReplanConfigError(ValueError):
    """A replanning parameter is outside its allowed range (the message names it)."""


@dataclass(frozen=True)
class ReplanConfig:
    """period_steps: control steps between receding-horizon replan checks (0 = plan once per
    goal); min_remaining: s, no replan once less than this is left of the plan in force;
    position_error m and velocity_error m/s: a check replans only when the measured state is
    farther than either from the plan's reference at that instant."""

    period_steps: int = 0
    min_remaining: float = 0.8
    position_error: float = 0.3
    velocity_error: float = 0.6

    def __post_init__(self):
        if isinstance(self.period_steps, bool) or not isinstance(self.period_steps, int) or not (
                0 <= self.period_steps <= 100000):
            raise ReplanConfigError(f'period_steps must be an integer in [0, 100000], got '
                                    f'{self.period_steps!r}')
        fields_in_ranges(self, (('min_remaining', 0.0, 60.0, 's'),
                                ('position_error', 0.0, 1e3, ''),
                                ('velocity_error', 0.0, 1e3, '')), ReplanConfigError)


@dataclass(frozen=True)
class ReplanDecision:
    """What one step decided: plan (a Plan to publish with ``revision``, or None: nothing new),
    revision of that plan, in_force (revision in force, 0 = none), reason (text), replan (True
    for a receding-horizon replan, False for the first plan of a goal)."""

    plan: object
    revision: int
    in_force: int
    reason: str
    replan: bool = False


def _distance(a, b):
    """Euclidean distance of two 3-vectors (floats)."""
    dx, dy, dz = float(a[0]) - b[0], float(a[1]) - b[1], float(a[2]) - b[2]
    return math.sqrt(dx * dx + dy * dy + dz * dz)


class LandingReplanner:
    """The planner node's state and decisions (module docstring). ``planner``: JltPlanner."""

    def __init__(self, planner, config=None):
        if not isinstance(planner, JltPlanner):
            raise ReplanConfigError(f'planner must be a JltPlanner, got {type(planner)!r}')
        self.planner = planner
        self.config = config if config is not None else ReplanConfig()
        if not isinstance(self.config, ReplanConfig):
            raise ReplanConfigError(f'config must be a ReplanConfig, got {type(config)!r}')
        self.revision = 0
        self.planned_goal = None    # goal id of the trajectory in force
        self.in_force = 0           # revision in force (0 = none)
        self._segments = None       # JerkSegments in force
        self._start_time = 0.0      # s, its t = 0
        self._planned_step = None   # step of the last plan
        self._family = None         # candidate family of the plan in force

    def drop(self):
        """Nothing in force (refused input): the next valid step plans afresh for its goal."""
        self.in_force = 0
        self._segments = None

    def step(self, step, mode, setpoint, state):
        """ReplanDecision for lockstep step ``step`` (int), ``mode`` (Mode), ``setpoint``
        (controller.Setpoint: position = touchdown point m, slope_angle / slope_heading / yaw
        rad, goal_id) and ``state`` (StateView-like: t s, position (3,) m, velocity_world (3,)
        m/s, terrain_height m)."""
        if mode not in PLANNING_MODES:
            self.in_force, self.planned_goal, self._segments = 0, None, None
            return ReplanDecision(None, 0, 0, f'not planning in {mode.name}')
        if mode == Mode.TRAJECTORY_PLANNING and setpoint.goal_id != self.planned_goal:
            return self._plan(step, setpoint, state, None)
        cfg = self.config
        if (cfg.period_steps and self.in_force and self._segments is not None
                and setpoint.goal_id == self.planned_goal
                and step - self._planned_step >= cfg.period_steps):
            t = float(state.t) - self._start_time
            remaining = self._segments.end_time - t
            if remaining > cfg.min_remaining:
                p_ref, v_ref, a_ref, _ = sample_floats(self._segments, t)
                if (_distance(state.position, p_ref) > cfg.position_error
                        or _distance(state.velocity_world, v_ref) > cfg.velocity_error):
                    return self._plan(step, setpoint, state, a_ref, remaining)
                self._planned_step = step   # checked: the next check one period later
        return ReplanDecision(None, 0, self.in_force, 'trajectory in force' if self.in_force
                              else 'no feasible trajectory')

    def _plan(self, step, setpoint, state, acceleration, remaining=None):
        replan = acceleration is not None
        try:
            start = KinematicState(state.position, state.velocity_world,
                                   acceleration if replan else (0.0, 0.0, 0.0))
            plan = self.planner.plan_landing(
                start, setpoint.position, setpoint.slope_angle, setpoint.slope_heading,
                setpoint.yaw, floor_height=min(state.terrain_height, setpoint.position[2]),
                preferred_duration=remaining, family=self._family if replan else None)
        except PlanningInputError as exc:
            self.planned_goal = setpoint.goal_id
            self.drop()
            return ReplanDecision(None, 0, 0, f'goal {setpoint.goal_id}: cannot plan: {exc}',
                                  replan)
        self._planned_step = step
        if replan and not plan.feasible:
            return ReplanDecision(None, 0, self.in_force, f'goal {setpoint.goal_id}: replan '
                                  f'dropped, revision {self.in_force} stays: {plan.reason}',
                                  True)
        self.revision += 1
        self.planned_goal = setpoint.goal_id
        self.in_force = self.revision if plan.feasible else 0
        self._segments = plan.segments if plan.feasible else None
        if not replan:
            self._family = plan.family
        self._start_time = float(state.t)
        return ReplanDecision(plan, self.revision, self.in_force,
                              f'goal {setpoint.goal_id}: revision {self.revision}'
                              f'{" (replan)" if replan else ""}: {plan.reason}', replan)
