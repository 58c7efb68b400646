"""Real-time factors of the stack without separate processes (benchmark, not a test).

- ``compose``: the nodes' own classes (PlantNode, FsmNode, PlannerNode, ControllerNode,
  RecordNode) in this process on one SingleThreadedExecutor, lockstep over intra-process DDS,
  recorder on, the same idle STATIC case as bench/stack.py; the factor is simulated time over
  wall time of a steady window (after ``--warmup`` steps), read from the plant node itself.
- ``pure``: landair_bringup's pure-core loop (no ROS while simulating) on a real landing run
  (scenario slope_landing_10, fusion, seed 0, records not kept): simulated over wall seconds of
  the whole run. Needs the built workspace (source scripts/env.sh).

    python bench/bench_modes.py compose [--seconds 10] [--json PATH]
    python bench/bench_modes.py pure [--scenario slope_landing_10] [--json PATH]
"""
import argparse
import json
import os
import sys
import tempfile
import time

from landair_common.testing import DomainLease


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


def pure(scenario='slope_landing_10', controller='fusion', seed=0):
    from landair_bringup.pure_loop import run_pure
    from landair_bringup.scenario import find_scenario
    run = find_scenario(scenario).runs(controllers=[controller], seeds=[seed])[0]
    result = run_pure(run, say=lambda _text: None, keep_records=False)
    return {'rtf': result.sim_time_s / result.wall_time_s, 'sim_seconds': result.sim_time_s,
            'wall_seconds': result.wall_time_s, 'outcome': result.outcome.value,
            'scenario': scenario, 'controller': controller, 'run_id': run.run_id}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('mode', choices=('compose', 'pure'))
    ap.add_argument('--seconds', type=float, default=10.0, help='compose: simulated seconds')
    ap.add_argument('--physics-hz', type=float, default=1000.0)
    ap.add_argument('--scenario', default='slope_landing_10', help='pure: scenario name')
    ap.add_argument('--controller', default='fusion', choices=('fusion', 'pid'))
    ap.add_argument('--json', metavar='PATH')
    opts = ap.parse_args(argv)
    if not 0.5 <= opts.seconds <= 600.0:
        ap.error('--seconds must be in [0.5, 600]')
    if opts.mode == 'compose':
        result = compose(opts.seconds, opts.physics_hz)
    else:
        result = pure(opts.scenario, opts.controller)
    print(json.dumps(result, indent=1))
    if opts.json:
        with open(opts.json, 'w', encoding='utf-8') as f:
            json.dump(result, f, indent=1)
    return 0 if result.get('rtf') else 1


if __name__ == '__main__':
    sys.exit(main())
