"""``make bench``: every benchmark, bounded, loopback only; writes bench/results.json and a table.

    python bench/run_all.py [--quick] [--only NAME ...] [--output bench/results.json]

Benchmarks (NAME): plant_core, plant_node, stack (full stack in lockstep, separate processes:
record, plant, fsm, planner, controller; 250 Hz control, 1 kHz physics), stack_container (the
default ``make run`` layout: record, plant and the control container hosting fsm, planner and
controller), compose (the same nodes in one process), pure (the pure-core loop), control (planner
replan and controller step latencies), recorder (recorder throughput), scaling (the stack with 1, 2
and 4 parallel runs and at 500 Hz / 1 kHz / 2 kHz physics), sweep (``make experiments`` with its
default options: SPEC 5.1-5.3 on the pure backend, one worker per core), gym (the Gymnasium
environment: one env, SyncVectorEnv and AsyncVectorEnv steps/s, bench_gym.py), sweep_workers (a
28-run pure subset with 1, 2 and 4 workers) and dask_sweep (a 16-run pure subset through
``--scheduler local`` with 1 and 2 Dask workers, and through the local pool with 1 and 2 workers in
the same invocation); the last two are not in the default set (``--only sweep_workers
dask_sweep``). The
issue-17 figures are also stored under stable top-level keys (``stable_keys``:
stack_lockstep_rtf, stack_separate_rtf, pure_loop_rtf, sweep_wall_s), and the issue-16 ones
(gym_vector_steps_per_s, dask_sweep_wall_s_1w, dask_sweep_wall_s_2w). Each benchmark runs as
its own subprocess (its own leased ROS domain, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST),
writing JSON to a temporary file, with a wall-clock bound after which it is stopped by PID.
Every figure is stored with the machine it ran on (platform, cores, load average before and
after).
"""
import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time

from landair_common.process import ManagedProcess

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)
DEFAULT = ('plant_core', 'plant_node', 'stack', 'stack_container', 'compose', 'pure', 'control',
           'recorder', 'scaling', 'sweep', 'gym')
ALL = DEFAULT + ('sweep_workers', 'dask_sweep')
# The Dask benchmark's subset: disturbance_sweep with one seed, both controllers (16 runs).
DASK_SUBSET = ['--pure', '--scenarios', 'disturbance_sweep', '--seeds', '1']


def machine():
    return {'node': platform.node(), 'platform': platform.platform(),
            'machine': platform.machine(), 'python': platform.python_version(),
            'cores': os.cpu_count(), 'load_average': list(os.getloadavg())}


def run_json(name, argv, timeout, workdir, env=None, stdout_json=False):
    """Run ``argv`` (+ --json PATH unless stdout_json) bounded by ``timeout`` wall seconds."""
    out = os.path.join(workdir, f'{name}.json')
    log = os.path.join(workdir, f'{name}.log')
    argv = list(argv) + ([] if stdout_json else ['--json', out])
    t0 = time.monotonic()
    proc = ManagedProcess(name, argv, env=env, log_path=log, cwd=ROOT).start()
    try:
        proc.proc.wait(timeout)
        status = proc.poll()
    except subprocess.TimeoutExpired:
        status = 'timeout'
    finally:
        code = proc.stop()
    wall = time.monotonic() - t0
    text = proc.read_log()
    if status == 'timeout':
        return {'error': f'timed out after {timeout:g} s (stopped, exit {code})',
                'log_tail': text[-2000:], 'wall_s': wall}
    try:
        if stdout_json:
            doc = json.loads(text[text.index('{'):])
        else:
            with open(out, encoding='utf-8') as f:
                doc = json.load(f)
    except (OSError, ValueError) as exc:
        return {'error': f'exit {status}, no JSON ({exc})', 'log_tail': text[-2000:],
                'wall_s': wall}
    doc['wall_s'] = wall
    doc['exit_status'] = status
    return doc


def py(script, *args):
    return [sys.executable, os.path.join(HERE, script), *map(str, args)]


def bench_scaling(quick, workdir):
    """The stack at 1, 2, 4 parallel runs (1 kHz) and at 500 Hz / 2 kHz physics (1 run)."""
    sim = 4.0 if quick else 10.0
    out = {'parallel': {}, 'physics_hz': {}}
    for workers in (1, 2, 4):
        procs = [ManagedProcess(f'stack{workers}-{i}',
                                py('stack.py', '--seconds', sim, '--json',
                                   os.path.join(workdir, f'par{workers}_{i}.json')),
                                log_path=os.path.join(workdir, f'par{workers}_{i}.log'),
                                cwd=ROOT).start() for i in range(workers)]
        t0 = time.monotonic()
        try:
            for p in procs:
                try:
                    p.proc.wait(max(1.0, 120.0 + 12.0 * sim - (time.monotonic() - t0)))
                except subprocess.TimeoutExpired:
                    pass
        finally:
            for p in procs:
                p.stop()
        wall = time.monotonic() - t0
        runs = []
        for i in range(workers):
            try:
                with open(os.path.join(workdir, f'par{workers}_{i}.json')) as f:
                    runs.append(json.load(f))
            except (OSError, ValueError):
                runs.append({'error': 'no result'})
        rtfs = [r.get('rtf') for r in runs if r.get('rtf')]
        out['parallel'][str(workers)] = {
            'rtf_per_run': rtfs, 'rtf_sum': sum(rtfs) if len(rtfs) == workers else None,
            'drops': [r.get('drops') for r in runs], 'wall_s': wall}
    for hz in (500, 1000, 2000):
        r = run_json(f'physics{hz}', py('stack.py', '--seconds', sim, '--physics-hz', hz),
                     120 + 12 * sim, workdir)
        out['physics_hz'][str(hz)] = {'rtf': r.get('rtf'), 'drops': r.get('drops'),
                                      'error': r.get('error')}
    return out


def run_sweep(args, workers, workdir, label):
    """landair_bringup.experiments with ``args`` (its default backend, pure) and ``workers``
    workers (None: its default, one per core); its wall time, run count and wall seconds per
    run."""
    argv = [sys.executable, '-m', 'landair_bringup.experiments', *args,
            '--out', os.path.join(ROOT, 'runs')]
    if workers is not None:
        argv += ['--workers', str(workers)]
    t0 = time.monotonic()
    proc = ManagedProcess(label, argv, env=dict(os.environ),
                          log_path=os.path.join(workdir, f'{label}.log'), cwd=ROOT).start()
    try:
        proc.proc.wait(1800)
    except subprocess.TimeoutExpired:
        pass
    finally:
        status = proc.stop()
    wall = time.monotonic() - t0
    log = proc.read_log()
    report = [line[len('report: '):] for line in log.splitlines()
              if line.startswith('report: ')]
    runs = sum(1 for line in log.splitlines() if line.startswith('[')
               and '/' in line.split(']')[0])
    return {'wall_s': wall, 'exit_status': status, 'workers': workers or os.cpu_count(),
            'runs': runs, 'wall_s_per_run': wall / runs if runs else None,
            'args': args, 'report': report[-1] if report else None, 'log_tail': log[-1500:]}


def run_one(name, quick, workdir):
    if name == 'plant_core':
        return run_json(name, py('bench_plant_core.py', '--repeats', 1 if quick else 3,
                                 '--seconds', 1 if quick else 2), 300, workdir)
    if name == 'plant_node':
        return run_json(name, py('bench_plant_node.py', '--seconds', 2 if quick else 6),
                        180, workdir)
    if name in ('stack', 'stack_container'):
        layout = 'separate' if name == 'stack' else 'container'
        return run_json(name, py('stack.py', '--seconds', 4 if quick else 20, '--layout', layout),
                        200 if quick else 400, workdir)
    if name == 'compose':
        return run_json(name, py('bench_modes.py', 'compose', '--seconds', 4 if quick else 20),
                        200 if quick else 400, workdir)
    if name == 'pure':
        return run_json(name, py('bench_modes.py', 'pure'), 300, workdir,
                        env=dict(os.environ))
    if name == 'control':
        return run_json(name, py('bench_control.py', '--json', '--repeat',
                                 50 if quick else 300), 300, workdir, stdout_json=True)
    if name == 'recorder':
        rates = ['250', '1000'] if quick else ['250', '1000', '2000', '3000']
        return run_json(name, py('bench_recorder.py', '--seconds', 2 if quick else 3,
                                 '--rates', *rates), 300, workdir)
    if name == 'scaling':
        return bench_scaling(quick, workdir)
    if name == 'sweep':
        # ``make experiments`` with its default options: SPEC 5.1-5.3 (132 runs), pure
        # backend, one worker per core
        return run_sweep(['--seeds', '1'] if quick else [], None, workdir, 'sweep')
    if name == 'gym':
        return run_json(name, py('bench_gym.py', '--steps', 500 if quick else 2000), 600,
                        workdir)
    if name == 'dask_sweep':
        # The same subset through --scheduler local (a LocalCluster on 127.0.0.1) and through
        # the local pool, 1 and 2 workers each, alternating (pool 1, dask 1, pool 2, dask 2).
        args = DASK_SUBSET if not quick else ['--pure', '--scenarios', 'slope_landing_10']
        out = {}
        for w in (1, 2):
            out[f'pool_{w}w'] = run_sweep(args, w, workdir, f'pool_w{w}')
            out[f'dask_{w}w'] = run_sweep(args + ['--scheduler', 'local'], w, workdir,
                                          f'dask_w{w}')
        return out
    if name == 'sweep_workers':
        # The same 28-run subset (disturbance_sweep, 2 seeds) with 1, 2 and 4 workers.
        args = ['--pure', '--scenarios', 'disturbance_sweep', '--seeds', '1' if quick else '2']
        return {str(w): run_sweep(args, w, workdir, f'sweep_w{w}') for w in (1, 2, 4)}
    raise ValueError(name)


def stable_keys(results):
    """The issue-17 figures under stable top-level keys (None when not measured in this run):
    stack_lockstep_rtf, the default ``make run`` layout in lockstep (record, plant and the
    control container: bench/stack.py --layout container); stack_separate_rtf, every node its
    own process (bench/stack.py); pure_loop_rtf, the
    pure-core loop on slope_landing_10 in a fresh process (pure_loop_rtf_warm: a later run in
    the same process); sweep_wall_s, ``make experiments`` with its default options. Issue 16:
    gym_vector_steps_per_s (SyncVectorEnv, one env per core; gym_async_vector_steps_per_s the
    AsyncVectorEnv), dask_sweep_wall_s_1w / _2w (the 16-run subset through --scheduler local
    with 1 / 2 workers) and pool_sweep_wall_s_1w / _2w (the same subset, local pool, same
    invocation); a wall time is null unless its sweep exited 0."""
    stack = results.get('stack', {})
    container = results.get('stack_container', {})
    pure = results.get('pure', {})
    sweep = results.get('sweep', {})
    dask = results.get('dask_sweep', {})

    def ok_wall(doc):
        return None if not doc or doc.get('exit_status') != 0 else doc.get('wall_s')
    return {'stack_lockstep_rtf': container.get('rtf'), 'stack_separate_rtf': stack.get('rtf'),
            'gym_vector_steps_per_s': results.get('gym', {}).get('gym_vector_steps_per_s'),
            'gym_async_vector_steps_per_s':
                results.get('gym', {}).get('gym_async_vector_steps_per_s'),
            'dask_sweep_wall_s_1w': ok_wall(dask.get('dask_1w')),
            'dask_sweep_wall_s_2w': ok_wall(dask.get('dask_2w')),
            'pool_sweep_wall_s_1w': ok_wall(dask.get('pool_1w')),
            'pool_sweep_wall_s_2w': ok_wall(dask.get('pool_2w')),
            'pure_loop_rtf': pure.get('rtf'), 'pure_loop_rtf_warm': pure.get('rtf_warm'),
            'sweep_wall_s': None if sweep.get('exit_status') not in (0, None) else
            sweep.get('wall_s'), 'sweep_runs': sweep.get('runs')}


def _fmt(v, spec='.2f'):
    return 'n/a' if v is None else format(v, spec)


def table(results):
    rows = []
    r = results.get('plant_core', {}).get('results', {})
    for case, v in r.items():
        rows.append((f'plant core physics steps/s ({case}, CPU)',
                     _fmt(v.get('median_steps_per_s_cpu'), '.0f')))
    r = results.get('plant_node', {})
    for k in ('plant_node_rtf_free_run', 'plant_node_rtf_lockstep'):
        if k in r:
            rows.append((f'plant node RTF ({k.rsplit("_rtf_", 1)[1]})', _fmt(r[k]) + ' x'))
    for name, label in (
            ('stack', 'full stack lockstep RTF (5 processes, recorder on)'),
            ('stack_container',
             'full stack lockstep RTF, control container (make run layout: 3 processes)'),
            ('compose', 'in-process composition RTF')):
        v = results.get(name, {})
        if v:
            rows.append((label, f"{_fmt(v.get('rtf'))} x, drops {v.get('drops')}"))
    s, k, c = (results.get(name, {}) for name in ('stack', 'stack_container', 'compose'))
    if s.get('rtf') and k.get('rtf'):
        rows.append(('ratio container / separate', _fmt(k['rtf'] / s['rtf'])))
    p = results.get('pure', {})
    if p:
        rows.append(('pure-core loop RTF (slope_landing_10 fusion), cold / warm process',
                     f"{_fmt(p.get('rtf'))} x / {_fmt(p.get('rtf_warm'))} x"))
    if s.get('rtf') and c.get('rtf'):
        rows.append(('ratio compose / stack', _fmt(c['rtf'] / s['rtf'])))
    if s.get('rtf') and p.get('rtf'):
        rows.append(('ratio pure / stack', _fmt(p['rtf'] / s['rtf'])))
    for k, v in results.get('control', {}).items():
        if isinstance(v, dict) and 'median_us' in v:
            rows.append((f'control {k} median / p99 us',
                         f"{v['median_us']:.1f} / {v['p99_us']:.1f}"))
    rec = results.get('recorder', {})
    if rec.get('throughput_messages_per_s'):
        rows.append(('recorder throughput, zero drops', f"{rec['throughput_messages_per_s']:.0f}"
                     f" msg/s, {rec['throughput_MB_per_s']:.2f} MB/s"))
    sc = results.get('scaling', {})
    for w, v in sc.get('parallel', {}).items():
        rows.append((f'stack RTF with {w} parallel runs (per run)',
                     ', '.join(_fmt(x) for x in v['rtf_per_run'])
                     + f" (sum {_fmt(v['rtf_sum'])})"))
    for hz, v in sc.get('physics_hz', {}).items():
        rows.append((f'stack RTF at {hz} Hz physics', _fmt(v['rtf'])))
    sw = results.get('sweep', {})
    if sw:
        rows.append((f"make experiments, default options ({sw.get('runs')} runs, "
                     f"{sw.get('workers')} workers), wall s / s per run",
                     f"{_fmt(sw.get('wall_s'), '.0f')} / {_fmt(sw.get('wall_s_per_run'))}"))
        if sw.get('report'):
            rows.append(('sweep report', sw['report']))
    g = results.get('gym', {})
    for kind in ('single', 'sync', 'async'):
        v = g.get(kind)
        if isinstance(v, dict):
            rows.append((f"gym SlopeLanding-v0 {kind} ({v['envs']} env), env steps/s",
                         _fmt(v.get('steps_per_s'), '.0f')))
    for k, v in results.get('dask_sweep', {}).items():
        if isinstance(v, dict) and 'wall_s' in v:
            rows.append((f"{'Dask LocalCluster' if k.startswith('dask') else 'local pool'} "
                         f"sweep ({v.get('runs')} runs), {v.get('workers')} workers, wall s",
                         _fmt(v.get('wall_s'), '.0f')))
    for w, v in results.get('sweep_workers', {}).items():
        if isinstance(v, dict) and 'wall_s' in v:
            rows.append((f"sweep subset ({v.get('runs')} runs), pure, {w} workers, wall s",
                         _fmt(v.get('wall_s'), '.0f')))
    width = max((len(a) for a, _ in rows), default=10)
    return '\n'.join(f'{a:<{width}}  {b}' for a, b in rows)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--quick', action='store_true', help='short windows (smoke run)')
    ap.add_argument('--only', nargs='+', choices=ALL, metavar='NAME',
                    help=f'run only these ({", ".join(ALL)})')
    ap.add_argument('--output', default=os.path.join(HERE, 'results.json'))
    opts = ap.parse_args(argv)
    names = opts.only or DEFAULT
    results = {'started': time.strftime('%Y-%m-%dT%H:%M:%S'), 'quick': opts.quick,
               'machine': machine()}
    with tempfile.TemporaryDirectory(prefix='landair-bench-') as workdir:
        for name in names:
            print(f'[bench] {name} ...', flush=True)
            before = os.getloadavg()
            doc = run_one(name, opts.quick, workdir)
            doc = dict(doc) if isinstance(doc, dict) else {'value': doc}
            doc['machine'] = dict(machine(), load_average_before=list(before))
            results[name] = doc
            if doc.get('error'):
                print(f'[bench] {name}: {doc["error"]}\n{doc.get("log_tail", "")}', flush=True)
    results.update(stable_keys(results))
    text = table(results)
    results['table'] = text
    with open(opts.output, 'w', encoding='utf-8') as f:
        json.dump(results, f, indent=1)
    print(f'\n{text}\n\nmachine: {results["machine"]["platform"]}, '
          f'{results["machine"]["cores"]} cores; written {opts.output}')
    return 1 if any(isinstance(v, dict) and v.get('error') for v in results.values()) else 0


if __name__ == '__main__':
    sys.exit(main())
