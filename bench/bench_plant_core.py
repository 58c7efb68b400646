"""Benchmark of the plant core: physics steps per second on one core (target >= 20 000).

Cases: hovering (arms unfolded and locked, four rotors at hover speed, 20 m up, ground effect
evaluated every step), driving (arms folded and locked, wheel-speed mode at ~5 m/s on flat
ground), driving on ISO class C rough ground, driving up a 30 deg slope (~2 m/s), an arm
transform (pins retracted, arms folding, geometry refreshed every control period), and the
robot resting upside down on its roof (body contact points evaluated every step). Each case
runs `--seconds` of simulated time, `--repeats` times; the median rate counts physics steps
including the per-control-step input checks and output building, by wall clock and by this
process's CPU time (the target is judged on CPU time, which other processes on a shared machine
do not inflate). Prints a table; writes JSON only with --json PATH.

    python bench/bench_plant_core.py [--repeats 5] [--seconds 2] [--json out.json]
"""
import argparse
import os
import platform
import statistics
import time

from landair_model import geometry
from landair_model.params import PlantParams
from landair_sim.plant import (DRIVE_WHEEL_SPEED, ActuatorInput, Disturbance, Plant,
                               ServoInput)
from landair_model.terrain import Terrain, TerrainParams
from benchio import write_json


def case_setup(name, params):
    folded = params.folded_angles
    if name == 'hover':
        plant = Plant(params, Terrain())
        w = params.hover_rotor_speed
        plant.reset(position=(0.0, 0.0, 20.0), on_ground=False, rotor_speed=[w] * 4)
        return plant, ActuatorInput(rotor_speed=(w,) * 4), ServoInput.hold([0.0] * 4)
    if name in ('drive', 'drive_rough'):
        terrain = Terrain(TerrainParams(roughness_class='C', seed=1)) if name == 'drive_rough' \
            else Terrain()
        plant = Plant(params, terrain)
        plant.reset(arms='folded')
        act = ActuatorInput(drive_mode=DRIVE_WHEEL_SPEED, wheel_speed=50.0)
        return plant, act, ServoInput.hold(folded)
    if name == 'transform':
        plant = Plant(params, Terrain())
        plant.reset()
        return plant, ActuatorInput.idle(), ServoInput(folded, (False,) * 4)
    if name == 'drive_slope':
        plant = Plant(params, Terrain(TerrainParams(slope_deg=30.0, slope_start=-50.0)))
        plant.reset(arms='folded')
        act = ActuatorInput(drive_mode=DRIVE_WHEEL_SPEED, wheel_speed=20.0)
        return plant, act, ServoInput.hold(folded)
    if name == 'upside_down':
        # resting on its roof: the body contact points are checked one by one every step
        plant = Plant(params, Terrain())
        com_z = geometry.com_chassis(params, [0.0] * 4)[2]
        plant.reset(position=(0.0, 0.0, params.body.height / 2.0 - com_z), on_ground=False)
        plant._q = [1.0, 0.0, 0.0, 0.0]
        return plant, ActuatorInput.idle(), ServoInput.hold([0.0] * 4)
    raise ValueError(name)


def run_case(name, params, seconds):
    plant, act, servo = case_setup(name, params)
    dist = Disturbance.none()
    n_control = int(round(seconds * plant.control_rate_hz))
    t0, c0 = time.perf_counter(), time.process_time()
    for _ in range(n_control):
        plant.step(act, servo, dist)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    n = n_control * plant.substeps
    return n / wall, n / cpu


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--repeats', type=int, default=5)
    ap.add_argument('--seconds', type=float, default=2.0, help='simulated seconds per repeat')
    ap.add_argument('--cases',
                    default='hover,drive,drive_rough,drive_slope,transform,upside_down')
    ap.add_argument('--json', default=None, help='write the results to this path')
    args = ap.parse_args(argv)
    params = PlantParams()
    results = {}
    print(f'plant core benchmark, python {platform.python_version()}, {args.repeats} repeats '
          f'x {args.seconds:g} s simulated, physics 1000 Hz / control 250 Hz')
    load = os.getloadavg()[0] if hasattr(os, 'getloadavg') else float('nan')
    print(f'  load average {load:.2f} on {os.cpu_count()} cores (other load slows the wall '
          'clock; CPU time counts only this process)')
    for name in args.cases.split(','):
        runs = [run_case(name, params, args.seconds) for _ in range(args.repeats)]
        wall = [r[0] for r in runs]
        cpu = [r[1] for r in runs]
        med, med_cpu = statistics.median(wall), statistics.median(cpu)
        results[name] = {'median_steps_per_s_wall': med, 'median_steps_per_s_cpu': med_cpu,
                         'min_wall': min(wall), 'max_wall': max(wall),
                         'us_per_step_cpu': 1e6 / med_cpu, 'meets_20k_cpu': med_cpu >= 2e4}
        print(f'  {name:12s} median {med:8.0f} steps/s wall, {med_cpu:8.0f} steps/s CPU '
              f'({1e6 / med_cpu:5.1f} us/step CPU; wall min {min(wall):.0f} max '
              f'{max(wall):.0f})  target 20000: {"met" if med_cpu >= 2e4 else "MISSED"}')
    write_json(args.json, {'repeats': args.repeats, 'seconds': args.seconds,
                           'load_average': load, 'results': results}, indent=2)
    return 0


if __name__ == '__main__':
    raise SystemExit(main())
