"""Gymnasium environments of the land-air robot: the pure-core loop (landair_bringup.pure_loop)
one control step per ``step``, with the project's FSM, planner and controller in force.

Registered ids (``import landair_bringup.gym_env`` registers them; ``gymnasium.make(id)``):

- ``LandAir/SlopeLanding-v0``: scenario ``slope_landing_10`` (SPEC 5.1: take off, fly to a
  hover point, land on a 10 deg slope; ``scenario='slope_landing_30'`` for 30 deg).
- ``LandAir/Transform-v0``: scenario ``full_mission`` (SPEC 5.4: drive 5 m folded, unfold and
  take off, fly, land on the 30 deg slope, fold and drive on: both transforms).

``LandAirEnv(scenario, controller='fusion', residual=True, keep_records=False)``: an episode is
the scenario's RunSpec for ``controller`` and the reset seed, run as ``run_pure`` runs it (the
mission's goals sent with the same timing, the same end conditions). Every ``step`` integrates
one control period (``dt = 1 / control_rate_hz``, 4 ms at the scenarios' 250 Hz; the plant core
sub-steps its physics inside it).

Action (float64, shape (6,)): rotor speeds FL, FR, RL, RR (rad/s), rear wheel speed (rad/s),
steering angle (rad). With ``residual=True`` (default) the action is added to the base
controller's (``controller``, the project's fusion JLT+LQR or cascade PID) ActuatorCommand of
the step; bounds: rotor speeds [-w_max, w_max], wheel speed [-v_max, v_max], steering
[-d_max, d_max] (w_max = PlantParams.max_rotor_speed, v_max = chassis.drive_no_load_speed,
d_max = chassis.max_steering_angle). With ``residual=False`` the action is the command itself:
rotor speeds [0, w_max], the others as above. An action outside the space (or not finite)
raises ValueError naming the element; nothing is clamped silently: the sum of base and residual
is limited to the actuators' range (the motors and the steering saturate) and
``info['saturated']`` says when it was.

Safety (the FSM and the plant's rules stay in force): the arm servos and lock pins are
commanded by the FSM's transform sequencer only; no action element reaches them, so no action
can unlock an arm (the FSM drives pins out only in TRANSFORM while landed on four wheels). The
rotor part of an action applies only while the FSM enables the rotors (an airborne mode with the
arms unfolded and locked), the drive part only while it enables driving (DRIVE with every pin
engaged); otherwise that part of the base controller's command is sent and
``info['gated_rotors']`` / ``info['gated_drive']`` say that an action's part was held back.
The command then passes the plant node's checks (HeldInputs).

Observation (float64, shape (39,)), odom frame (ENU), SI units; bounds:

====== =================================================== ===============================
index  quantity                                            bounds
====== =================================================== ===============================
0-2    position of the centre of mass, m                   (-inf, inf)
3-5    velocity in odom, m/s                               (-inf, inf)
6-9    orientation quaternion x, y, z, w (body -> odom)    [-1, 1]
10-12  angular velocity in the body frame, rad/s           (-inf, inf)
13     height of the centre of mass above the terrain, m   (-inf, inf)
14-17  arm fold angles FL, FR, RL, RR, rad (0 = unfolded)  [-pi, pi]
18-21  lock pin travel, 1 (1 engaged, 0 retracted)         [0, 1]
22-25  actual rotor speeds, rad/s                          [0, inf)
26-29  wheel contact, 1 or 0                               [0, 1]
30     FSM mode (landair_model.modes.Mode, 0..7)           [0, 7]
31-33  FSM setpoint (target position), m                   (-inf, inf)
34-37  base controller's rotor speed command, rad/s        [0, w_max]
38     simulation time, s                                  [0, inf)
====== =================================================== ===============================

Reward (per step; reflects SPEC 5's landing metrics): ``-0.1 * dt`` (s) every step (a faster
mission scores better); once, at the touchdown (the first step with all four wheels in contact
in TRAJECTORY_PLANNING or LANDING, the touchdown of landair_bringup.execute):
``-offset_m - 0.5 * |vz| - 0.5 * tilt`` (horizontal distance m from the LAND goal's target,
vertical speed m/s, body tilt from the terrain normal rad); at the end ``+10`` if the mission
succeeded, ``-10`` if a goal failed. ``terminated`` when the run ends by the mission (success,
a failed goal, a goal timeout); ``truncated`` when it passed the scenario's max_sim_time_s.
``info``: t, mode name, saturated, gated_rotors, gated_drive, and once touched down
touchdown_t_s, landing_time_s (from the last entry into TRAJECTORY_PLANNING),
landing_offset_horizontal_m, touchdown_vz_mps (the definitions of landair_bringup.metrics, the
LAND goal's target standing for the planned touchdown point); at the end outcome and error.

``reset(seed=s)``: the run's seed is ``s`` (terrain roughness and disturbance direction of the
scenarios that have them); ``reset()`` draws it from the env's generator. The same seed and the
same actions give the same observations bit for bit. ``episode`` (a pure_loop.PureEpisode) and
``run`` (the RunSpec) stay readable; with ``keep_records=True`` the episode keeps every step's
messages (``episode.result.records``, what execute.write_bag writes).
"""
import copy
import math

import gymnasium
import numpy as np
from gymnasium import spaces

from landair_model.modes import Mode
from landair_bringup.scenario import MAX_SEED

OBS_SIZE = 39
ACTION_SIZE = 6
TOUCHDOWN_MODES = (int(Mode.TRAJECTORY_PLANNING), int(Mode.LANDING))
ENV_IDS = ('LandAir/SlopeLanding-v0', 'LandAir/Transform-v0')


def _land_target(run):
    """(x, y) m of the run's LAND goal's target (the last LAND goal), or None."""
    lands = [g for g in run.goals if g.type == 'LAND']
    return None if not lands else (float(lands[-1].target[0]), float(lands[-1].target[1]))


class LandAirEnv(gymnasium.Env):
    """The land-air robot in one scenario, one control step per ``step`` (module docstring)."""

    metadata = {'render_modes': []}

    def __init__(self, scenario='slope_landing_10', controller='fusion', residual=True,
                 keep_records=False):
        from landair_bringup.scenario import find_scenario
        from landair_model.params import load_plant_params
        if controller not in ('fusion', 'pid'):
            raise ValueError(f'controller must be fusion or pid, got {controller!r}')
        self.scenario = find_scenario(scenario)
        self.controller = controller
        self.residual = bool(residual)
        self.keep_records = bool(keep_records)
        plant_p = self.scenario.runs(controllers=[controller])[0].node_params('plant')
        params = load_plant_params(plant_p.get('plant_config') or None)
        self.w_max = float(params.max_rotor_speed)
        self.v_max = float(params.chassis.drive_no_load_speed)
        self.d_max = float(params.chassis.max_steering_angle)
        lo_rotor = -self.w_max if self.residual else 0.0
        self.action_space = spaces.Box(
            low=np.array([lo_rotor] * 4 + [-self.v_max, -self.d_max]),
            high=np.array([self.w_max] * 4 + [self.v_max, self.d_max]), dtype=np.float64)
        inf = np.inf
        low = np.array([-inf] * 6 + [-1.0] * 4 + [-inf] * 4 + [-math.pi] * 4 + [0.0] * 12
                       + [0.0] + [-inf] * 3 + [0.0] * 4 + [0.0])
        high = np.array([inf] * 6 + [1.0] * 4 + [inf] * 4 + [math.pi] * 4 + [1.0] * 4
                        + [inf] * 4 + [1.0] * 4 + [7.0] + [inf] * 3 + [self.w_max] * 4
                        + [inf])
        self.observation_space = spaces.Box(low=low, high=high, dtype=np.float64)
        self.run = None
        self.episode = None
        self._touchdown = None

    # -- gymnasium API ---------------------------------------------------------------------
    def reset(self, *, seed=None, options=None):
        """Start the scenario's run with run seed ``seed`` (None: drawn from the env's
        generator). Returns (observation (39,), info)."""
        from landair_bringup.execute import resolve_disturbance
        from landair_bringup.pure_loop import PureEpisode
        if seed is not None and not (isinstance(seed, (int, np.integer))
                                     and 0 <= seed <= MAX_SEED):
            raise ValueError(f'seed must be an integer in 0..{MAX_SEED} (the run\'s seed), '
                             f'got {seed!r}')
        if options:
            raise ValueError(f'reset options are not supported, got {sorted(options)}')
        super().reset(seed=None if seed is None else int(seed))
        run_seed = int(seed) if seed is not None else int(self.np_random.integers(0, MAX_SEED))
        (run,) = self.scenario.runs(controllers=[self.controller], seeds=[run_seed])[:1]
        self.run = resolve_disturbance(run, say=lambda _text: None)
        self._target = _land_target(self.run)
        self._touchdown = None
        self._t_plan = None
        self.episode = PureEpisode(self.run, say=lambda _text: None,
                                   keep_records=self.keep_records)
        if self.episode.pending is None:
            raise RuntimeError(f'{self.run.run_id}: the run ended before its first step '
                               f'({self.episode.result.error})')
        return self._observation(self.episode.pending), self._info(self.episode.pending)

    def step(self, action):
        """Apply ``action`` (shape (6,), inside action_space) for one control period.
        Returns (observation, reward, terminated, truncated, info)."""
        if self.episode is None or self.episode.pending is None:
            raise RuntimeError('step() needs reset() first (the episode has ended)')
        action = self._checked(action)
        step = self.episode.pending
        command, saturated, gated_rotors, gated_drive = self._command(step, action)
        dt = self.episode.stack.dt
        nxt = self.episode.advance(command)
        reward = -0.1 * dt
        last = self.episode.last
        info = self._info(last)
        info.update(saturated=saturated, gated_rotors=gated_rotors, gated_drive=gated_drive)
        reward += self._touchdown_reward(last)
        if self._touchdown is not None:
            info.update(self._touchdown)
        terminated = truncated = False
        if nxt is None:
            result = self.episode.result
            info.update(outcome=result.outcome.value, error=result.error)
            max_sim = self.run.limits['max_sim_time_s']
            truncated = not result.succeeded and last.t > max_sim
            terminated = not truncated
            reward += 10.0 if result.succeeded else -10.0
        return self._observation(last), float(reward), terminated, truncated, info

    # -- helpers ---------------------------------------------------------------------------
    def _checked(self, action):
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (ACTION_SIZE,):
            raise ValueError(f'action must have shape ({ACTION_SIZE},), got {a.shape}')
        names = ('rotor_speed[0]', 'rotor_speed[1]', 'rotor_speed[2]', 'rotor_speed[3]',
                 'wheel_speed', 'steering_angle')
        low, high = self.action_space.low, self.action_space.high
        for i, name in enumerate(names):
            if not (math.isfinite(a[i]) and low[i] <= a[i] <= high[i]):
                raise ValueError(f'action[{i}] ({name}) = {float(a[i])!r} is outside the '
                                 f'action space [{low[i]:g}, {high[i]:g}]')
        return a

    def _command(self, step, action):
        """(ActuatorCommand to apply, None for the base one; saturated; rotors gated; drive
        gated): the action applied as the module docstring says."""
        if self.residual and not action.any():
            return None, False, False, False
        base = step.command
        speeds = np.array(base.rotor_speed, dtype=float)
        wheel, steer = float(base.wheel_speed), float(base.steering_angle)
        asks_rotors = not self.residual or bool(action[:4].any())
        asks_drive = not self.residual or bool(action[4:].any())
        rotors_on, drive_on = step.fsm.rotors_enabled, step.fsm.drive_enabled
        if rotors_on:
            speeds = speeds + action[:4] if self.residual else action[:4].copy()
        if drive_on:
            wheel = wheel + action[4] if self.residual else float(action[4])
            steer = steer + action[5] if self.residual else float(action[5])
        lim_speeds = np.clip(speeds, 0.0, self.w_max)
        lim_wheel = min(max(wheel, -self.v_max), self.v_max)
        lim_steer = min(max(steer, -self.d_max), self.d_max)
        saturated = bool((lim_speeds != speeds).any() or lim_wheel != wheel
                         or lim_steer != steer)
        cmd = copy.deepcopy(base)
        cmd.rotor_speed = [float(s) for s in lim_speeds]
        cmd.wheel_speed = float(lim_wheel)
        cmd.steering_angle = float(lim_steer)
        return cmd, saturated, asks_rotors and not rotors_on, asks_drive and not drive_on

    def _touchdown_reward(self, step):
        if any(tr.target == Mode.TRAJECTORY_PLANNING for tr in step.fsm.transitions):
            self._t_plan = float(step.t)         # the last entry, as the landing metrics
        if self._touchdown is not None or step.mode.mode not in TOUCHDOWN_MODES:
            return 0.0
        out = step.output
        if not all(out.wheel_contact):
            return 0.0
        offset = 0.0 if self._target is None else float(
            np.linalg.norm(np.asarray(out.position[:2]) - np.asarray(self._target)))
        vz = float(out.velocity_world[2])
        t = float(step.t)                        # the stamp's time, as in the bag
        self._touchdown = {'touchdown_t_s': t, 'landing_offset_horizontal_m': offset,
                           'touchdown_vz_mps': vz, 'landing_time_s': t - (self._t_plan or 0.0)}
        return -offset - 0.5 * abs(vz) - 0.5 * float(out.tilt)

    def _observation(self, step):
        out, mode = step.output, step.mode
        p = mode.target_position
        obs = np.concatenate((
            out.position, out.velocity_world, out.quaternion, out.angular_velocity_body,
            (out.height_above_ground,), out.arm_fold_angle, out.lock_pin, out.rotor_speed,
            np.asarray(out.wheel_contact, dtype=float), (float(mode.mode),), (p.x, p.y, p.z),
            np.asarray(step.command.rotor_speed, dtype=float), (out.t,))).astype(np.float64)
        return obs

    @staticmethod
    def _info(step):
        return {'t': float(step.t), 'mode': Mode(step.mode.mode).name}


def register_envs():
    """Register ENV_IDS with gymnasium (idempotent)."""
    entry = 'landair_bringup.gym_env:LandAirEnv'
    for env_id, scenario in zip(ENV_IDS, ('slope_landing_10', 'full_mission')):
        if env_id not in gymnasium.registry:
            gymnasium.register(id=env_id, entry_point=entry, kwargs={'scenario': scenario},
                               disable_env_checker=False)


register_envs()
