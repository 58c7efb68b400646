"""Benchmarks of landair_control (not tests): a full replan and one control step.

- replan: JltPlanner.plan_landing from hover to a slope touchdown point with the whole candidate
  set (ruckig per candidate, exact thrust / body-rate / clearance checks, sampled wheel
  clearance, jerk cost), as the planner node runs it; also with check_all_candidates (every
  candidate checked, not only up to the cheapest feasible one). Target <= 1 ms.
- control step: Controller.step on plant states recorded from closed-loop landings, grouped by
  the law that ran (cascade hover/flight, JLT tracking, LQR landing, idle). Target <= 100 us.

Figures are wall-clock per call (time.perf_counter), median and p99, after a warm-up. Run:

    source scripts/env.sh && python bench/bench_control.py [--repeat N] [--json]
"""
import argparse
import json
import math
import os
import platform
import sys
import time

import numpy as np

from landair_bringup.closed_loop import LandingScenario, make_plant
from landair_control.planner import planner_config_for
from landair_control.controller import Controller, ControllerConfig, Setpoint, TrajectoryRef
from landair_control.planner import JltPlanner, KinematicState
from landair_model.modes import Mode
from landair_model.params import load_plant_params
from landair_model.commands import Disturbance, ServoInput

TARGET_REPLAN_S = 1e-3
TARGET_STEP_S = 100e-6


def stats(samples):
    a = np.asarray(samples)
    return {'n': int(a.size), 'median_us': float(np.median(a) * 1e6),
            'p99_us': float(np.percentile(a, 99) * 1e6)}


def bench_replan(params, repeat):
    out = {}
    for check_all in (False, True):
        planner = JltPlanner(planner_config_for(params, check_all_candidates=check_all))
        for slope in (10.0, 30.0):
            angle = math.radians(slope)
            start = KinematicState([-1.0, 0.0, 3.0])
            point = [2.0, 0.0, 2.0 * math.tan(angle)]
            times = []
            for i in range(repeat + 5):
                t0 = time.perf_counter()
                plan = planner.plan_landing(start, point, angle, 0.0, 0.0, floor_height=0.0)
                if i >= 5:
                    times.append(time.perf_counter() - t0)
            key = f'replan_{slope:g}deg' + ('_check_all' if check_all else '')
            out[key] = dict(stats(times), candidates=plan.candidates, feasible=plan.feasible)
    return out


def recorded_inputs(params, kind, slope):
    """(now, dt, state, mode, setpoint, trajectory) of every step of a closed-loop landing."""
    from landair_bringup.closed_loop import run_landing  # noqa: F401 (same scenario logic)
    scenario = LandingScenario(kind=kind, slope_deg=slope)
    controller = Controller(ControllerConfig(kind=kind), params)
    plant, terrain = make_plant(params, scenario)
    state = plant.reset(position=(-1.0, 0.0, 3.0), yaw=0.0, on_ground=False,
                        rotor_speed=[params.hover_rotor_speed] * 4)
    tz = terrain.height(2.0, 0.0)
    hover = Setpoint(position=(-1.0, 0.0, 3.0), goal_id=1)
    land = Setpoint(position=(2.0, 0.0, tz), slope_angle=math.radians(slope), goal_id=2)
    planner = JltPlanner(planner_config_for(params))
    inputs, mode, sp, traj = [], Mode.HOVERING, hover, None
    for _ in range(int(12.0 / plant.dt_control)):
        now = plant.time
        if mode == Mode.HOVERING and now >= 1.0:
            mode, sp = Mode.TRAJECTORY_PLANNING, land
            plan = planner.plan_landing(KinematicState(state.position, state.velocity_world),
                                        land.position, land.slope_angle, 0.0, 0.0, 0.0)
            traj = TrajectoryRef(plan.segments, now, 1, 2, 0.0) if plan.feasible else None
        elif mode == Mode.TRAJECTORY_PLANNING and state.height_above_ground < 1.0:
            mode = Mode.LANDING
        inputs.append((now, plant.dt_control, state, mode, sp, traj))
        cmd = controller.step(now, plant.dt_control, state, mode, sp, traj)
        state = plant.step(cmd, ServoInput(), Disturbance())
    return inputs


def bench_step(params, repeat):
    out = {}
    for kind in ('fusion', 'pid'):
        inputs = recorded_inputs(params, kind, 10.0)
        by_law = {}
        for _ in range(max(1, repeat // 100)):
            controller = Controller(ControllerConfig(kind=kind), params)
            for args in inputs:
                t0 = time.perf_counter()
                controller.step(*args)
                dt = time.perf_counter() - t0
                by_law.setdefault(controller.status.law, []).append(dt)
        for law, times in sorted(by_law.items()):
            out[f'step_{kind}_{law}'] = stats(times)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--repeat', type=int, default=300, help='replans per case (default 300)')
    ap.add_argument('--json', action='store_true', help='print the results as JSON')
    args = ap.parse_args(argv)
    params = load_plant_params()
    results = {'python': sys.version.split()[0], 'machine': platform.machine(),
               'cpus': os.cpu_count(), 'load_1min': os.getloadavg()[0]}
    results.update(bench_replan(params, args.repeat))
    results.update(bench_step(params, args.repeat))
    if args.json:
        print(json.dumps(results, indent=2))
        return results
    print(f"landair_control benchmarks (python {results['python']}, {results['cpus']} cpus, "
          f"load {results['load_1min']:.2f})")
    for key, value in results.items():
        if not isinstance(value, dict):
            continue
        target = TARGET_REPLAN_S if key.startswith('replan') else TARGET_STEP_S
        flag = 'ok' if value['median_us'] * 1e-6 <= target else 'over target'
        extra = (f", {value['candidates']} candidates, feasible {value['feasible']}"
                 if 'candidates' in value else '')
        print(f"  {key:34s} median {value['median_us']:8.1f} us  p99 {value['p99_us']:8.1f} us"
              f"  (n={value['n']}{extra}) [{flag}, target {target * 1e6:g} us]")
    return results


if __name__ == '__main__':
    main()
