"""The Gymnasium environments (landair_bringup.gym_env, issue 16): gymnasium's env checker passes
for every registered id; a seeded episode run twice with the same actions gives the same
observations bit for bit; the fusion controller driven through the environment with a zero
residual lands exactly as the pure loop (the experiments' pure backend) lands; the FSM's rules
hold against any action (rotors and drive gated, pins engaged in flight); bad actions and seeds
are refused by name; the sync and async vector environments step (and the async one's
subprocesses are gone after close).
"""
import functools
import math
import re
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

from landair_bringup import gym_env
from landair_bringup.gym_env import ENV_IDS, LandAirEnv
from landair_model.modes import AIRBORNE_MODES, Mode


def _episode(env, actions, seed):
    """Observations (n+1, 39) and rewards (n,) of ``actions`` after reset(seed)."""
    obs, _ = env.reset(seed=seed)
    seen, rewards = [obs], []
    for a in actions:
        obs, r, term, trunc, _ = env.step(a)
        seen.append(obs)
        rewards.append(r)
        if term or trunc:
            break
    return np.array(seen), np.array(rewards)


@pytest.mark.parametrize('env_id', ENV_IDS)
def test_the_env_checker_passes_for_every_registered_environment(env_id):
    assert env_id in gym.registry
    env = gym.make(env_id)
    try:
        with warnings.catch_warnings():
            # The checker's advice for SI-unit spaces (not normalised, unbounded positions)
            warnings.simplefilter('ignore')
            check_env(env.unwrapped, skip_render_check=True)
        obs, info = env.reset(seed=3)
        assert env.observation_space.contains(obs) and obs.dtype == np.float64
        assert obs.shape == (gym_env.OBS_SIZE,) and info['mode'] == 'STATIC'
        assert env.action_space.shape == (gym_env.ACTION_SIZE,)
    finally:
        env.close()


def test_a_seeded_episode_with_the_same_actions_gives_the_same_observations():
    env = gym.make('LandAir/SlopeLanding-v0')
    try:
        rng = np.random.default_rng(7)
        # Small random residuals (+-20 rad/s on the rotors) over 1.2 s of the take-off.
        actions = [np.concatenate((rng.uniform(-20.0, 20.0, 4), [0.0, 0.0]))
                   for _ in range(300)]
        obs_a, rew_a = _episode(env, actions, seed=11)
        obs_b, rew_b = _episode(env, actions, seed=11)
    finally:
        env.close()
    assert obs_a.shape == (301, gym_env.OBS_SIZE)
    assert np.array_equal(obs_a, obs_b) and np.array_equal(rew_a, rew_b)
    # The residuals did something: the robot left the ground, unlike a zero-residual start
    # that is no different in the first steps (takeoff spins up over time).
    assert obs_a[-1, 2] > obs_a[0, 2]


def test_the_fusion_controller_through_the_env_lands_as_in_the_pure_loop(tmp_path):
    from landair_bringup import metrics as bagmetrics
    from landair_bringup.execute import execute_run, write_bag
    env = LandAirEnv('slope_landing_10', controller='fusion', keep_records=True)
    obs, _ = env.reset(seed=0)
    zero = np.zeros(gym_env.ACTION_SIZE)
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(zero)
        total += reward
        steps += 1
        if terminated or truncated:
            break
    assert terminated and not truncated and info['outcome'] == 'succeeded', info
    # The experiments' pure backend on the same RunSpec (scenario, controller, seed 0).
    row, _, pure = execute_run(env.run, str(tmp_path / 'pure'), 'pure', say=lambda _t: None)
    assert row['success'] is True, row.get('error')
    # Bit for bit: the same number of steps, the same final state.
    assert steps == len(pure.records) - 1
    last = pure.records[-1].output
    assert np.array_equal(env.episode.last.output.position, last.position)
    assert env.episode.result.sim_time_s == pure.sim_time_s
    # The env's own touchdown figures are the metrics of the pure run's bag, exactly.
    assert info['touchdown_t_s'] == row['t_touchdown_s']
    assert info['landing_time_s'] == row['landing_time_s']
    assert info['landing_offset_horizontal_m'] == row['landing_offset_horizontal_m']
    assert info['touchdown_vz_mps'] == row['touchdown_vz_mps']
    # And the env's episode, written as a bag, has the same landing metrics as the pure run.
    bag = write_bag(env.episode.result, str(tmp_path / 'env.mcap'))
    m = bagmetrics.run_metrics(bagmetrics.read_bag(bag), env.run.kind,
                               bagmetrics.MetricsConfig.from_scenario(env.run.metrics))
    for key in ('landing_time_s', 'landing_offset_m', 'touchdown_vz_mps', 'max_pitch_osc_deg',
                'max_suspension_stroke_m'):
        assert m[key] == row[key], key
    # The reward reflects the landing: time cost, touchdown terms, +10 for success.
    dt = env.episode.stack.dt
    tilt_terms = total - (-0.1 * dt * steps - info['landing_offset_horizontal_m']
                          - 0.5 * abs(info['touchdown_vz_mps']) + 10.0)
    assert -0.5 * math.pi <= tilt_terms <= 0.0


def test_no_action_spins_folded_rotors_or_unlocks_an_arm_in_flight():
    # Transform-v0 drives folded first: a full-speed rotor residual is gated (the FSM does not
    # enable the rotors), so the drive is exactly the zero-residual drive.
    env = gym.make('LandAir/Transform-v0')
    try:
        full = np.array([env.unwrapped.w_max] * 4 + [0.0, 0.0])
        env.reset(seed=1)
        zero_obs, gated = [], []
        for _ in range(400):
            zero_obs.append(env.step(np.zeros(6))[0])
        env.reset(seed=1)
        full_obs = []
        for _ in range(400):
            obs, _, _, _, info = env.step(full)
            full_obs.append(obs)
            gated.append(info['gated_rotors'])
        assert all(gated)
        assert np.array_equal(np.array(zero_obs), np.array(full_obs))
        assert Mode(int(full_obs[-1][30])) == Mode.DRIVE
        assert np.all(np.array(full_obs)[:, 22:26] == 0.0)     # rotors never spun
    finally:
        env.close()
    # In flight (SlopeLanding-v0), random full-range actions: the FSM keeps every pin commanded
    # engaged in every airborne step and the pins stay in, whatever the robot does.
    env = LandAirEnv('slope_landing_10')
    rng = np.random.default_rng(3)
    env.reset(seed=0)
    env.action_space.seed(5)
    airborne = 0
    for _ in range(600):
        obs, _, term, trunc, _ = env.step(env.action_space.sample() * rng.uniform(0.0, 0.3))
        step = env.episode.last
        if step.fsm.mode in AIRBORNE_MODES:
            airborne += 1
            assert all(step.servo.lock_engage), step.t
            assert np.all(obs[18:22] == 1.0), (step.t, obs[18:22])
        if term or trunc:
            break
    assert airborne > 100


@pytest.mark.parametrize('action,named', [
    (np.zeros(5), 'shape (6,)'),
    (np.array([0.0, 0.0, 0.0, 1e6, 0.0, 0.0]), 'action[3] (rotor_speed[3])'),
    (np.array([0.0, 0.0, 0.0, 0.0, 0.0, math.nan]), 'action[5] (steering_angle)'),
    (np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0]), 'outside the action space'),
])
def test_an_action_outside_the_space_is_refused_by_name(action, named):
    env = LandAirEnv('slope_landing_10')
    env.reset(seed=0)
    t0 = env.episode.stack.plant.time
    with pytest.raises(ValueError, match=re.escape(named)):
        env.step(action)
    assert env.episode.stack.plant.time == t0             # nothing was stepped


def test_absolute_actions_and_bad_construction_or_seed_are_refused():
    env = LandAirEnv('slope_landing_10', residual=False)
    assert env.action_space.low[0] == 0.0                  # absolute rotor speeds >= 0
    with pytest.raises(ValueError, match='action\\[0\\]'):
        env.reset(seed=0)
        env.step(np.array([-1.0, 0.0, 0.0, 0.0, 0.0, 0.0]))
    with pytest.raises(ValueError, match='controller must be fusion or pid'):
        LandAirEnv('slope_landing_10', controller='lqr')
    with pytest.raises(ValueError, match='seed must be an integer in'):
        LandAirEnv('slope_landing_10').reset(seed=-1)
    with pytest.raises(RuntimeError, match='reset'):
        LandAirEnv('slope_landing_10').step(np.zeros(6))


def _make(env_id):
    return gym.make(f'landair_bringup.gym_env:{env_id}')


def test_sync_and_async_vector_envs_step_alike_and_close_their_workers():
    fns = [functools.partial(_make, 'LandAir/SlopeLanding-v0')] * 2
    actions = np.zeros((2, gym_env.ACTION_SIZE))
    actions[1, :4] = 5.0
    sync = gym.vector.SyncVectorEnv(fns)
    try:
        obs_s, _ = sync.reset(seed=[0, 1])
        for _ in range(200):                  # the take-off starts after 0.5 s (125 steps)
            obs_s, rew_s, _, _, _ = sync.step(actions)
    finally:
        sync.close()
    venv = gym.vector.AsyncVectorEnv(fns, context='spawn')
    procs = list(venv.processes)
    try:
        obs_a, _ = venv.reset(seed=[0, 1])
        for _ in range(200):
            obs_a, rew_a, _, _, _ = venv.step(actions)
    finally:
        venv.close()
    assert obs_s.shape == (2, gym_env.OBS_SIZE)
    assert np.array_equal(obs_s, obs_a) and np.array_equal(rew_s, rew_a)
    assert not np.array_equal(obs_s[0], obs_s[1])       # the residual of env 1 acted
    for p in procs:
        p.join(timeout=30.0)
        assert not p.is_alive()
