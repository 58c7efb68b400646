"""Gymnasium environment throughput (issue 16): environment steps per wall second.

    python bench/bench_gym.py [--steps N] [--envs N] [--json PATH]

``LandAir/SlopeLanding-v0`` (slope_landing_10, fusion as the residual base, zero residual: the
pure loop's own commands), reset with seeds 0..n-1, then ``--steps`` vector steps timed (the
resets not included; an episode that ends autoresets inside the window, as in training):

- ``env``: one environment, ``env.step`` in this process;
- ``sync``: gymnasium.vector.SyncVectorEnv of ``--envs`` environments in this process;
- ``async``: gymnasium.vector.AsyncVectorEnv of ``--envs`` environments, one subprocess each
  (spawned, closed at the end).

Each figure is environment steps (vector steps x environments) per wall second of the window,
with the CPU seconds of this process. ``gym_vector_steps_per_s`` in bench/results.json is the
``sync`` figure (``gym_async_vector_steps_per_s`` the ``async`` one: a step of this env costs
about a millisecond, so the async env's per-step pickling and pipes cost more than its second
core gains on a loaded 2-core machine; with heavier steps or more idle cores it wins). Every
environment step is one 4 ms control period of the simulation (250 Hz), so steps/s / 250 is
the real-time factor summed over the environments. No ROS middleware is started.
"""
import argparse
import functools
import json
import os
import sys
import time

import numpy as np

ENV_ID = 'landair_bringup.gym_env:LandAir/SlopeLanding-v0'


def _make():
    import gymnasium as gym
    return gym.make(ENV_ID)


def _window(step, steps):
    w0, c0 = time.monotonic(), time.process_time()
    for _ in range(steps):
        step()
    return time.monotonic() - w0, time.process_time() - c0


def bench_single(steps):
    env = _make()
    try:
        env.reset(seed=0)
        zero = np.zeros(env.action_space.shape)

        def step():
            _, _, term, trunc, _ = env.step(zero)
            if term or trunc:
                env.reset()
        wall, cpu = _window(step, steps)
    finally:
        env.close()
    return {'envs': 1, 'vector_steps': steps, 'wall_s': wall, 'cpu_s': cpu,
            'steps_per_s': steps / wall}


def bench_vector(kind, n, steps):
    import gymnasium as gym
    fns = [functools.partial(_make)] * n
    venv = (gym.vector.SyncVectorEnv(fns) if kind == 'sync'
            else gym.vector.AsyncVectorEnv(fns, context='spawn'))
    try:
        venv.reset(seed=list(range(n)))
        zeros = np.zeros(venv.action_space.shape)
        wall, cpu = _window(lambda: venv.step(zeros), steps)
    finally:
        venv.close()
    return {'envs': n, 'vector_steps': steps, 'wall_s': wall, 'cpu_s_this_process': cpu,
            'steps_per_s': n * steps / wall}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--steps', type=int, default=2000, help='vector steps per window')
    ap.add_argument('--envs', type=int, default=os.cpu_count() or 1,
                    help='environments of the vector envs (default: one per core)')
    ap.add_argument('--json', help='write the results here')
    opts = ap.parse_args(argv)
    if opts.steps < 1 or opts.envs < 1:
        print('bench_gym.py: --steps and --envs must be >= 1', file=sys.stderr)
        return 2
    out = {'env_id': ENV_ID, 'single': bench_single(opts.steps),
           'sync': bench_vector('sync', opts.envs, opts.steps),
           'async': bench_vector('async', opts.envs, opts.steps)}
    out['gym_vector_steps_per_s'] = out['sync']['steps_per_s']
    out['gym_async_vector_steps_per_s'] = out['async']['steps_per_s']
    text = json.dumps(out, indent=1)
    if opts.json:
        with open(opts.json, 'w', encoding='utf-8') as f:
            f.write(text)
    print(text)
    return 0


if __name__ == '__main__':
    sys.exit(main())
