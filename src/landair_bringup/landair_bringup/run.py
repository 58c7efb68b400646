"""``make run``: the full land-air mission once with each controller, recorded, with a report.

    ros2 run landair_bringup run [--scenario NAME|PATH] [--controllers fusion pid] [--seeds N ...]
                          [--out runs] [--backend container|processes|compose|pure]
                          [--no-viz] [--kill NODE@SIM_SECONDS] [--namespaces NS ...]

Default: config/scenarios/full_mission.yaml with the fusion controller and the cascade PID, the
nodes in four processes: record, plant, viz and the control container (fsm, planner and controller
in one process, landair_bringup.control_container; the fastest layout, bench/README.md), each run
in its own ROS domain with loopback-only discovery. ``--backend processes`` runs every node as a
process of its own (plant, fsm, planner, controller, viz, record); the results are the same bit for
bit (tests/test_pure_loop.py checks both against the pure loop). Writes
runs/<timestamp>-<scenario>/ with one folder per run (MCAP bag, params.yaml, node logs,
run_result.json) and summary.json, report.md and PNG plots; prints progress (mode changes,
simulation time, real-time factor) and a results table.

--namespaces /a /b runs the runs at the same time in one ROS domain, run i's robot in namespace
i (its topics /a/landair/..., its /clock, /tf, /tf_static, /robot_description and /diagnostics
moved to /a/...; landair_common.topics.namespace_args), each with its own recorder and bag.

--kill NODE@T is fault injection: SIGKILL the node's process by its PID at simulated time T (with
the container: plant, control, viz or record), or as soon after T as the recorder is confirmed
recording every lockstep topic from step 0 (an attempt that missed it is started again first,
without a kill); the run then ends with an error naming it and a
non-zero exit status, the other nodes are stopped in order and the bag is finished (recovered if
its recorder was the victim).

Exit status: 0 when every run ran to its mission result (the table says which missions
succeeded; with --strict only when all of them did); 1 when a run failed as a run: a node exited
or stalled, or a start-up deadline passed (or, with --strict, a mission failed); 2 the scenario
or the options were refused (nothing was started); 130 interrupted.
"""
import argparse
import datetime
import math
import os
import signal
import sys

from landair_bringup.scenario import ScenarioError, find_scenario


def parse_args(argv):
    p = argparse.ArgumentParser(prog='run', description=__doc__.split('\n\n')[0])
    p.add_argument('--scenario', default='full_mission',
                   help='scenario name in config/scenarios or a YAML path (default %(default)s)')
    p.add_argument('--controllers', nargs='+', choices=('fusion', 'pid'),
                   help='controllers to run (default: the scenario\'s)')
    p.add_argument('--seeds', nargs='+', type=int, help='seeds (default: the scenario\'s)')
    p.add_argument('--out', default='runs', help='output root (default %(default)s)')
    p.add_argument('--backend', default='container',
                   choices=('container', 'processes', 'compose', 'pure'),
                   help='processes with fsm, planner and controller in one control container '
                        '(default, the fastest), every node a process of its own, every node '
                        'in one process, or the pure-core loop')
    p.add_argument('--no-viz', action='store_true', help='do not start the viz node')
    p.add_argument('--kill', metavar='NODE@T',
                   help='fault injection: SIGKILL NODE at simulated time T (s)')
    p.add_argument('--strict', action='store_true',
                   help='exit 1 unless every mission succeeded')
    p.add_argument('--namespaces', nargs='+', metavar='NS',
                   help='run every run at the same time in one ROS domain, run i\'s robot in '
                        'namespace NS i (one per run, e.g. /fusion /pid; processes backend)')
    return p.parse_args(argv)


# The processes --kill can name, per process backend (with the container, its process).
KILLABLE = {'processes': ('plant', 'fsm', 'planner', 'controller', 'viz', 'record'),
            'container': ('plant', 'control', 'viz', 'record')}


def _kill_arg(text, with_viz=True, backend='processes'):
    """(node, simulated s) of --kill NODE@T; ScenarioError naming what is wrong."""
    if text is None:
        return None
    name, sep, at = text.partition('@')
    usage = f'{text!r} must be NODE@SIM_SECONDS, e.g. planner@12.5'
    try:
        t = float(at)
    except ValueError:
        raise ScenarioError('--kill', usage) from None
    if backend not in KILLABLE:
        raise ScenarioError('--kill', f'needs --backend {" or ".join(KILLABLE)} (got {backend})')
    nodes = [n for n in KILLABLE[backend] if with_viz or n != 'viz']
    if not sep or name not in nodes:
        raise ScenarioError('--kill', f'{usage}; NODE is one of {", ".join(nodes)} '
                            f'(backend {backend})')
    if not math.isfinite(t) or t < 0.0:
        raise ScenarioError('--kill', f'{usage}; SIM_SECONDS must be finite and >= 0, got {at}')
    return name, t


def _namespaces_arg(names, n_runs, backend='processes', kill=None):
    """The checked --namespaces (None without it); ScenarioError naming what is wrong."""
    if names is None:
        return None
    from landair_common.topics import check_namespace
    try:
        names = [check_namespace(n) for n in names]
    except ValueError as exc:
        raise ScenarioError('--namespaces', str(exc)) from None
    if len(names) != n_runs:
        raise ScenarioError('--namespaces', f'{len(names)} namespaces for {n_runs} run(s): '
                            'give one per run')
    if len(set(names)) != len(names):
        raise ScenarioError('--namespaces', f'the namespaces must differ, got {names}')
    from landair_bringup.execute import PROCESS_BACKENDS
    if backend not in PROCESS_BACKENDS:
        raise ScenarioError('--namespaces', f'needs --backend {" or ".join(PROCESS_BACKENDS)} '
                            f'(got {backend})')
    if kill is not None:
        raise ScenarioError('--namespaces', 'not with --kill')
    return names


def _interrupt(signum, _frame):
    raise KeyboardInterrupt(f'signal {signum}')


def main(argv=None):
    opts = parse_args(sys.argv[1:] if argv is None else argv)
    try:
        scenario = find_scenario(opts.scenario)
        runs = scenario.runs(controllers=opts.controllers, seeds=opts.seeds)
        kill = _kill_arg(opts.kill, not opts.no_viz, opts.backend)
        namespaces = _namespaces_arg(opts.namespaces, len(runs), opts.backend, kill)
        from landair_bringup.execute import PROCESS_BACKENDS
        if opts.backend in PROCESS_BACKENDS:
            from landair_bringup.mission import check_parameters
            check_parameters(scenario)
    except ScenarioError as exc:
        print(f'run.py: refused: {exc}', file=sys.stderr)
        return 2
    # SIGTERM stops the run like Ctrl-C: children are stopped in order, the bag is finished.
    signal.signal(signal.SIGTERM, _interrupt)
    from landair_bringup.execute import execute_run
    from landair_bringup.report import results_table, write_report
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    out_dir = os.path.abspath(os.path.join(opts.out, f'{stamp}-{scenario.name}'))
    os.makedirs(out_dir, exist_ok=True)
    print(f'run.py: {scenario.name}: {len(runs)} run(s), backend {opts.backend}, '
          f'output {out_dir}', flush=True)
    rows, bags = [], {}
    interrupted = False
    from landair_bringup.progress import RunsProgress
    bar = RunsProgress(len(runs))

    def say_for(i):
        """The progress printer of run i: its lines prefixed with its controller (and its
        namespace with --namespaces)."""
        prefix = f'[{namespaces[i]} ' if namespaces else '['
        prefix += f'{runs[i].controller}] '
        return lambda text: bar.write(prefix + text)

    def outcomes():
        """(index, row, data, result) of each run as it ends: one after the other, or with
        --namespaces all at the same time in one domain."""
        if namespaces:
            from landair_bringup.execute import execute_together
            done = execute_together(runs, [os.path.join(out_dir, r.run_id) for r in runs],
                                    namespaces, say_for, with_viz=not opts.no_viz,
                                    backend=opts.backend)
            yield from ((i, *got) for i, got in enumerate(done))
            return
        for i, run in enumerate(runs):
            say_for(i)(f'--- {run.run_id}')
            yield (i, *execute_run(run, os.path.join(out_dir, run.run_id), opts.backend,
                                   say=say_for(i), with_viz=not opts.no_viz, kill=kill))
    results = outcomes()
    while True:
        try:
            i, row, data, result = next(results)
        except StopIteration:
            break
        except KeyboardInterrupt:
            interrupted = True
            break
        run = runs[i]
        rows.append(row)
        bar.run_done(f'{run.run_id}: {row["outcome"]}')
        if data is not None:
            bags[run.run_id] = data
        if result.outcome.value == 'interrupted':
            interrupted = True
            break
        if not row['success']:
            say_for(i)(f'FAILED: {row.get("error") or "; ".join(row.get("problems") or [])}')
    bar.close()
    if rows:
        from landair_bringup.scenario import terrain_of
        terrains = {r.slope_deg: terrain_of(dict(scenario.terrain, slope_deg=r.slope_deg),
                                            r.seed).height for r in runs}
        report, plots = write_report(out_dir, f'{scenario.name}: {scenario.description}', rows,
                                     bags, terrains,
                                     command=' '.join(['ros2', 'run', 'landair_bringup', 'run']
                                                      + (argv or sys.argv[1:])))
        print('\n' + results_table(rows))
        print(f'\nreport: {report}\nsummary: {os.path.join(out_dir, "summary.json")}')
    if interrupted:
        print('run.py: interrupted', file=sys.stderr)
        return 130
    return exit_status(rows, opts.strict)


def exit_status(rows, strict=False):
    """0 when every run reached its mission result (all succeeded, with ``strict``), else 1."""
    if not rows:
        return 1
    if strict:
        return 0 if all(r['success'] for r in rows) else 1
    return 0 if all(r['outcome'] in ('succeeded', 'goal_failed') for r in rows) else 1


if __name__ == '__main__':
    sys.exit(main())
