"""Real-time factors of the stack without separate processes (benchmark, not a test).

- ``compose``: the nodes' own classes (PlantNode, FsmNode, PlannerNode, ControllerNode,
  RecordNode) in this process on one SingleThreadedExecutor, lockstep over intra-process DDS,
  recorder on, the same idle STATIC case as bench/stack.py; the factor is simulated time over
  wall time of a steady window (after ``--warmup`` steps), read from the plant node itself.
- ``pure``: landair_bringup's pure-core loop (no ROS while simulating) on a real landing run
  (scenario slope_landing_10, fusion, seed 0, records not kept): simulated over wall seconds of
  the whole run (setup included), cold (the first run in the process) and warm (later runs in
  the same process, as in a sweep worker). Needs the built workspace (source scripts/env.sh).

    python bench/bench_modes.py compose [--seconds 10] [--json PATH]
    python bench/bench_modes.py pure [--scenario slope_landing_10] [--repeats 2] [--json PATH]
    python bench/bench_modes.py execute [--scenario slope_landing_30] [--repeats 2] [--json PATH]

- ``execute``: one sweep run's whole cost on the pure backend (loop, bag, read-back, metrics),
  as a long-lived experiments worker pays it.
"""
import argparse
import json
import os
import sys
import tempfile
import time

from landair_common.testing import DomainLease
from benchio import write_json


def compose(sim_seconds, physics_hz=1000.0, control_hz=250.0, warmup=100, wall_timeout=None):
    with DomainLease() as lease, tempfile.TemporaryDirectory() as tmp:
        lease.apply()   # this process starts rclpy itself
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.parameter import Parameter

        from landair_control.controller_node import ControllerNode
        from landair_control.planner_node import PlannerNode
        from landair_fsm.fsm_node import FsmNode
        from landair_sim.plant_node import PlantNode
        from landair_sim.record_node import RecordNode

        def p(**kw):
            return [Parameter(k, value=v) for k, v in kw.items()]
        context = rclpy.Context()
        rclpy.init(context=context)
        executor = SingleThreadedExecutor(context=context)
        nodes = []
        try:
            rec = RecordNode(context=context, parameter_overrides=p(
                output=os.path.join(tmp, 'c.mcap'), stats=os.path.join(tmp, 'stats.json')))
            nodes.append(rec)
            plant = PlantNode(context=context, parameter_overrides=p(
                physics_rate_hz=float(physics_hz), control_rate_hz=float(control_hz),
                duration=float(sim_seconds)))
            nodes += [plant, FsmNode(context=context), PlannerNode(context=context),
                      ControllerNode(context=context)]
            for n in nodes:
                executor.add_node(n)
            dt = 1.0 / control_hz
            deadline = time.monotonic() + (wall_timeout or 60.0 + 4.0 * sim_seconds)
            t_start = None
            while plant.plant.time < sim_seconds - 1e-9 and time.monotonic() < deadline:
                executor.spin_once(timeout_sec=0.1)
                if t_start is None and plant.plant.time >= warmup * dt:
                    t_start = (time.perf_counter(), plant.plant.time)
            t_end = (time.perf_counter(), plant.plant.time)
            for n in nodes[1:]:
                executor.remove_node(n)
                n.destroy_node()
            rec.finish()
            snap = rec.writer.snapshot()['topics']
        finally:
            executor.shutdown()
            for n in nodes:
                try:
                    n.destroy_node()
                except Exception:  # noqa: BLE001 - already destroyed
                    pass
            rclpy.try_shutdown(context=context)
    lost = sum(int(t.get('lost', 0)) for t in snap.values())
    gaps = sum(int(t.get('step_gaps', 0)) for t in snap.values())
    ok = t_start is not None and t_end[1] > t_start[1]
    return {'rtf': (t_end[1] - t_start[1]) / (t_end[0] - t_start[0]) if ok else None,
            'sim_seconds_reached': t_end[1], 'lost': lost, 'step_gaps': gaps,
            'drops': lost + gaps, 'physics_hz': physics_hz, 'control_hz': control_hz}


def pure(scenario='slope_landing_10', controller='fusion', seed=0, repeats=2):
    """The run ``repeats`` times in this process: ``rtf`` of the first (the cold figure: every
    per-process cache empty, as a fresh process sees it), ``rtf_warm`` the median of the others
    (what a sweep's long-lived worker sees from its second run on: the LQR tables of equal
    parameters are cached per process). Also CPU seconds of each run (the process's own CPU
    time, which moves less with the machine's load than wall time)."""
    from landair_bringup.pure_loop import run_pure
    from landair_bringup.scenario import find_scenario
    run = find_scenario(scenario).runs(controllers=[controller], seeds=[seed])[0]
    walls, cpus = [], []
    for _ in range(max(1, repeats)):
        c0 = time.process_time()
        result = run_pure(run, say=lambda _text: None, keep_records=False)
        cpus.append(time.process_time() - c0)
        walls.append(result.wall_time_s)
    sim = result.sim_time_s
    warm = sorted(walls[1:])
    return {'rtf': sim / walls[0], 'rtf_warm': sim / warm[len(warm) // 2] if warm else None,
            'rtf_cpu': sim / cpus[0], 'sim_seconds': sim, 'wall_seconds': walls,
            'cpu_seconds': cpus, 'outcome': result.outcome.value, 'scenario': scenario,
            'controller': controller, 'run_id': run.run_id}


def execute(scenario='slope_landing_30', controller='fusion', seed=0, repeats=2):
    """One sweep run's whole cost, as a serving worker of ``make experiments`` pays it:
    landair_bringup.execute.execute_run on the pure backend (loop, bag written, bag read back,
    metrics) ``repeats`` times in this process into a temporary folder. ``run_wall_s`` and
    ``run_cpu_s``: the median of the runs after the first (a worker's steady state; the first
    also pays the per-process caches), ``first_wall_s`` the first."""
    from landair_bringup.execute import execute_run
    from landair_bringup.scenario import find_scenario
    run = find_scenario(scenario).runs(controllers=[controller], seeds=[seed])[0]
    walls, cpus = [], []
    with tempfile.TemporaryDirectory(prefix='landair-bench-') as tmp:
        for i in range(max(2, repeats)):
            c0, w0 = time.process_time(), time.perf_counter()
            row, _, _ = execute_run(run, os.path.join(tmp, str(i)), 'pure', say=lambda _t: None)
            walls.append(time.perf_counter() - w0)
            cpus.append(time.process_time() - c0)
    rest_w, rest_c = sorted(walls[1:]), sorted(cpus[1:])
    return {'run_wall_s': rest_w[len(rest_w) // 2], 'run_cpu_s': rest_c[len(rest_c) // 2],
            'first_wall_s': walls[0], 'wall_s': walls, 'cpu_s': cpus,
            'sim_seconds': row.get('sim_time_s'), 'success': row.get('success'),
            'run_id': run.run_id, 'rtf': row.get('sim_time_s', 0.0) / rest_w[len(rest_w) // 2]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('mode', choices=('compose', 'pure', 'execute'))
    ap.add_argument('--seconds', type=float, default=10.0, help='compose: simulated seconds')
    ap.add_argument('--physics-hz', type=float, default=1000.0)
    ap.add_argument('--scenario', default=None, help='pure (default slope_landing_10), '
                    'execute (default slope_landing_30): scenario name')
    ap.add_argument('--controller', default='fusion', choices=('fusion', 'pid'))
    ap.add_argument('--repeats', type=int, default=2, help='pure: runs in this process')
    ap.add_argument('--json', metavar='PATH')
    opts = ap.parse_args(argv)
    if not 0.5 <= opts.seconds <= 600.0:
        ap.error('--seconds must be in [0.5, 600]')
    if opts.mode == 'compose':
        result = compose(opts.seconds, opts.physics_hz)
    elif opts.mode == 'execute':
        result = execute(opts.scenario or 'slope_landing_30', opts.controller,
                         repeats=opts.repeats)
    else:
        result = pure(opts.scenario or 'slope_landing_10', opts.controller, repeats=opts.repeats)
    print(json.dumps(result, indent=1))
    write_json(opts.json, result)
    return 0 if result.get('rtf') else 1


if __name__ == '__main__':
    sys.exit(main())
