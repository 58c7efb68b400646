"""``make experiments``: the paper's experiments (SPEC 5.1-5.3) in parallel workers, with reports.

    ros2 run landair_bringup experiments [--scenarios NAME ...] [--controllers fusion pid]
                                  [--seeds N | --seed-list S ...] [--workers N]
                                  [--backend pure|processes|compose | --ros] [--viz]
                                  [--out runs] [--dry-run]

Default scenarios: slope_landing_10, slope_landing_30 (5.1), disturbance_sweep (5.2: 0, 40, 60
and 80 N on both slopes, 10 seeds per level), driving_vibration (5.3: folded vs unfolded, flat
and 28 deg). Every run is a separate worker process (``--worker``, running one run by id) with
its own leased ROS domain, loopback only; ``--workers`` of them run at a time. The default
backend is ``pure`` (alias ``--pure``): the pure-core loop in long-lived serving workers (one per
core by default), the same core objects without middleware; tests/test_pure_loop.py shows it
reproduces the lockstep ROS run bit for bit. ``--backend processes`` (alias ``--ros``) runs every
run as the ROS stack (separate node processes in lockstep, one run at a time by default),
``--backend compose`` as the nodes composed in one process.

Output: runs/<timestamp>-experiments/<scenario>/<run id>/ (bag, logs, row.json) and per
scenario summary.json, report.md and plots; at the top, summary.json with every run and the
aggregate tables (mean and standard deviation per scenario, controller, slope, disturbance level
and arm configuration) and report.md.

Exit status: 0 when every run reached its mission result (failed landings are results: see the
tables; --strict: only when every mission succeeded), 1 when a run failed as a run (a node
exited or stalled, a start-up deadline) or is missing, 2 refused options or scenarios, 130
interrupted (running workers are stopped by PID, each finishing its bag).
"""
import argparse
import concurrent.futures
import datetime
import json
import os
import signal
import subprocess
import sys
import threading

from landair_bringup.scenario import ScenarioError, find_scenario

DEFAULT_SCENARIOS = ('slope_landing_10', 'slope_landing_30', 'disturbance_sweep',
                     'driving_vibration')


def parse_args(argv):
    p = argparse.ArgumentParser(prog='experiments', description=__doc__.split('\n\n')[0])
    p.add_argument('--scenarios', nargs='+', default=list(DEFAULT_SCENARIOS))
    p.add_argument('--controllers', nargs='+', choices=('fusion', 'pid'))
    g = p.add_mutually_exclusive_group()
    g.add_argument('--seeds', type=int, metavar='N', help='seeds 0..N-1 for random runs')
    g.add_argument('--seed-list', type=int, nargs='+', metavar='S')
    p.add_argument('--workers', type=int, default=None,
                   help='parallel runs (default: 1 for ROS backends, CPU count for pure)')
    p.add_argument('--backend', default='pure', choices=('pure', 'processes', 'compose'),
                   help='pure (default): the pure-core loop; processes: the ROS stack, one '
                   'process per node; compose: the ROS nodes in one process')
    p.add_argument('--pure', action='store_const', const='pure', dest='backend',
                   help='same as --backend pure (the default)')
    p.add_argument('--ros', action='store_const', const='processes', dest='backend',
                   help='same as --backend processes')
    p.add_argument('--viz', action='store_true', help='also start the viz node in every run')
    p.add_argument('--out', default='runs')
    p.add_argument('--dry-run', action='store_true', help='list the runs and exit')
    p.add_argument('--strict', action='store_true', help='exit 1 unless every mission succeeded')
    p.add_argument('--worker', nargs=3, metavar=('SCENARIO', 'RUN_ID', 'DIR'),
                   help=argparse.SUPPRESS)
    p.add_argument('--serve', action='store_true', help=argparse.SUPPRESS)
    return p.parse_args(argv)


def select_runs(opts):
    """[(scenario, [RunSpec])] for the options; ScenarioError for a bad one."""
    seeds = opts.seed_list if opts.seed_list else (opts.seeds if opts.seeds else None)
    out = []
    for name in opts.scenarios:
        scenario = find_scenario(name)
        out.append((scenario, scenario.runs(controllers=opts.controllers, seeds=seeds)))
    return out


def _interrupt(signum, _frame):
    raise KeyboardInterrupt(f'signal {signum}')


def _runs_by_id(name, opts):
    seeds = opts.seed_list if opts.seed_list else (opts.seeds if opts.seeds else None)
    return {r.run_id: r for r in find_scenario(name).runs(controllers=opts.controllers,
                                                          seeds=seeds)}


def _execute(run, out_dir, opts, say):
    """One run in this process; writes row.json. Returns the worker exit status of the run."""
    from landair_bringup.execute import execute_run
    row, _, result = execute_run(run, out_dir, opts.backend, say=say, with_viz=opts.viz)
    with open(os.path.join(out_dir, 'row.json'), 'w', encoding='utf-8') as f:
        json.dump(row, f, indent=1)
    if result.outcome.value == 'interrupted':
        return 130
    return 0 if result.outcome.value in ('succeeded', 'goal_failed') else 1


def worker(opts):
    """Run one run by id (in its own process and ROS domain); write row.json."""
    name, run_id, out_dir = opts.worker
    run = _runs_by_id(name, opts)[run_id]
    signal.signal(signal.SIGTERM, _interrupt)

    def say(text):
        print(f'[{run_id}] {text}', flush=True)
    return _execute(run, out_dir, opts, say)


def serve(opts):
    """Pure backend: a long-lived worker (its imports paid once, not per run). Reads one JSON
    line per run on stdin ({"scenario", "run_id", "dir"}), runs it, writes its row.json and its
    log (<dir>/worker.log), answers one JSON line {"run_id", "status"} on stdout; exits at the
    end of stdin. A run that raises is logged with its traceback and answered with status 1."""
    import traceback
    signal.signal(signal.SIGTERM, _interrupt)
    # Replies go to the original stdout only; anything else that writes to file descriptor 1
    # (a library's print, C-level logging) lands in stderr, this worker's log, instead of the
    # protocol.
    replies = os.fdopen(os.dup(1), 'w', buffering=1)
    os.dup2(2, 1)
    runs = {}
    for line in sys.stdin:
        job = json.loads(line)
        name, run_id, out_dir = job['scenario'], job['run_id'], job['dir']
        with open(os.path.join(out_dir, 'worker.log'), 'a', encoding='utf-8') as log:
            def say(text):
                log.write(f'[{run_id}] {text}\n')
            try:
                if name not in runs:
                    runs[name] = _runs_by_id(name, opts)
                status = _execute(runs[name][run_id], out_dir, opts, say)
            except Exception:  # noqa: BLE001 - the run failed as a run; the worker goes on
                log.write(traceback.format_exc())
                status = 1
        replies.write(json.dumps({'run_id': run_id, 'status': status}) + '\n')
        replies.flush()
    return 0


def _worker_argv(opts, scenario=None, run=None, run_dir=None):
    """argv of a one-run worker, or of a serving worker (scenario None)."""
    argv = [sys.executable, '-m', 'landair_bringup.experiments']
    argv += ['--serve'] if scenario is None else ['--worker', scenario.name, run.run_id, run_dir]
    argv += ['--backend', opts.backend, '--out', opts.out]
    if opts.controllers:
        argv += ['--controllers', *opts.controllers]
    if opts.seed_list:
        argv += ['--seed-list', *map(str, opts.seed_list)]
    elif opts.seeds:
        argv += ['--seeds', str(opts.seeds)]
    if opts.viz:
        argv.append('--viz')
    return argv


def _plan(opts):
    """(selected scenario runs, run count, worker count), or an exit status: 2 for refused
    scenarios or options (nothing started), 0 after a --dry-run listing."""
    try:
        selected = select_runs(opts)
        if opts.backend == 'processes':
            from landair_bringup.mission import check_parameters
            for scenario, _ in selected:
                check_parameters(scenario)
    except ScenarioError as exc:
        print(f'experiments.py: refused: {exc}', file=sys.stderr)
        return 2
    total = sum(len(r) for _, r in selected)
    workers = opts.workers if opts.workers is not None else (
        os.cpu_count() or 1 if opts.backend == 'pure' else 1)
    if workers < 1:
        print('experiments.py: refused: --workers must be >= 1', file=sys.stderr)
        return 2
    if opts.dry_run:
        for scenario, runs in selected:
            print(f'{scenario.name}: {len(runs)} runs')
            for r in runs:
                print(f'  {r.run_id}')
        return 0
    return selected, total, workers


def main(argv=None):
    opts = parse_args(sys.argv[1:] if argv is None else argv)
    if opts.worker:
        return worker(opts)
    if opts.serve:
        return serve(opts)
    plan = _plan(opts)
    if isinstance(plan, int):
        return plan
    selected, total, workers = plan
    from landair_common.process import ManagedProcess
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    root = os.path.abspath(os.path.join(opts.out, f'{stamp}-experiments'))
    os.makedirs(root, exist_ok=True)
    print(f'experiments.py: {total} runs in {len(selected)} scenario(s), {workers} worker(s), '
          f'backend {opts.backend}, output {root}', flush=True)
    lock = threading.Lock()
    live = {}
    stopping = threading.Event()
    done = [0]

    local = threading.local()
    servers = []

    def server():
        """This thread's serving worker (pure backend), started on first use or after it died."""
        srv = getattr(local, 'server', None)
        if srv is None or not srv.running():
            with lock:
                if stopping.is_set():
                    return None
                srv = ManagedProcess(f'worker-{len(servers)}', _worker_argv(opts),
                                     log_path=os.path.join(root, f'worker-{len(servers)}.log'),
                                     pipes=True)
                srv.start()
                servers.append(srv)
            local.server = srv
        return srv

    def served(run, run_dir, scenario):
        srv = server()
        if srv is None:
            return None
        with lock:
            live[run.run_id] = srv
        try:
            srv.proc.stdin.write(json.dumps({'scenario': scenario.name, 'run_id': run.run_id,
                                             'dir': run_dir}) + '\n')
            srv.proc.stdin.flush()
            reply = srv.proc.stdout.readline()
        except OSError:
            reply = ''
        finally:
            with lock:
                live.pop(run.run_id, None)
        if reply:
            try:
                answer = json.loads(reply)
                if answer['run_id'] == run.run_id:
                    return int(answer['status'])
            except (ValueError, KeyError, TypeError):
                pass
            reply = f'unexpected reply {reply.strip()[:200]!r}'
        status = srv.stop(sigint_timeout=5.0, sigterm_timeout=5.0)   # it died mid-run
        with open(os.path.join(run_dir, 'worker.log'), 'a', encoding='utf-8') as log:
            log.write(f'{srv.name} (pid {srv.pid}) stopped with status {status} during this run'
                      f'{" after an " + reply if reply else ""}; its stderr: {srv.log_path}\n')
        return status if status else 1

    def one(scenario, run):
        if stopping.is_set():
            return None
        run_dir = os.path.join(root, scenario.name, run.run_id)
        os.makedirs(run_dir, exist_ok=True)
        if opts.backend == 'pure':
            status = served(run, run_dir, scenario)
        else:
            proc = ManagedProcess(run.run_id, _worker_argv(opts, scenario, run, run_dir),
                                  log_path=os.path.join(run_dir, 'worker.log'))
            with lock:
                proc.start()
                live[run.run_id] = proc
            try:
                status = proc.proc.wait()
            finally:
                with lock:
                    live.pop(run.run_id, None)
        row = None
        path = os.path.join(run_dir, 'row.json')
        if os.path.exists(path):
            with open(path, encoding='utf-8') as f:
                row = json.load(f)
        with lock:
            done[0] += 1
            ok = 'ok' if row and row.get('success') else (
                f"mission failed: {row.get('error')}" if row else f'no result (status {status})')
            print(f'[{done[0]}/{total}] {run.run_id}: {ok}', flush=True)
        return row

    rows_by = {s.name: [] for s, _ in selected}
    interrupted = False
    pool = concurrent.futures.ThreadPoolExecutor(max_workers=workers)
    futures = {pool.submit(one, s, r): s.name for s, runs in selected for r in runs}
    try:
        for fut in concurrent.futures.as_completed(futures):
            row = fut.result()
            if row is not None:
                rows_by[futures[fut]].append(row)
    except KeyboardInterrupt:
        interrupted = True
        stopping.set()
        with lock:
            procs = list(live.values())
        for proc in procs:          # each worker stops its stack in order and finishes its bag
            proc.stop(sigint_timeout=90.0, sigterm_timeout=30.0)
    finally:
        pool.shutdown(wait=True, cancel_futures=True)
        for srv in servers:         # end of stdin: a serving worker exits by itself
            if srv.running():
                try:
                    srv.proc.stdin.close()
                    srv.proc.wait(timeout=10.0)
                except (OSError, subprocess.TimeoutExpired):
                    pass
            srv.stop(sigint_timeout=10.0, sigterm_timeout=5.0)
    write_all(root, selected, rows_by, opts)
    if interrupted:
        return 130
    rows = [r for rs in rows_by.values() for r in rs]
    if len(rows) != total:
        return 1
    if opts.strict:
        return 0 if all(r['success'] for r in rows) else 1
    return 0 if all(r['outcome'] in ('succeeded', 'goal_failed') for r in rows) else 1


def write_all(root, selected, rows_by, opts):
    """Per-scenario reports and the top-level summary.json / report.md."""
    from landair_bringup import metrics as bagmetrics
    from landair_bringup.report import aggregate, aggregate_table, write_report, write_summary
    from landair_bringup.scenario import terrain_of
    command = 'ros2 run landair_bringup experiments ' + ' '.join(sys.argv[1:])
    sections = []
    for scenario, runs in selected:
        rows = sorted(rows_by[scenario.name], key=lambda r: r['run_id'])
        if not rows:
            continue
        # Time series for the first seed of each group (reading every bag of a sweep is slow).
        bags, seen = {}, set()
        for r in rows:
            key = (r['controller'], r['slope_deg'], r['disturbance_n'], r['arms'])
            if key in seen or not r.get('bag') or not os.path.exists(r['bag']):
                continue
            seen.add(key)
            try:
                bags[r['run_id']] = bagmetrics.read_bag(r['bag'])
            except bagmetrics.MetricsError as exc:
                print(f'{r["run_id"]}: {exc}', file=sys.stderr)
        terrains = {run.slope_deg: terrain_of(dict(scenario.terrain, slope_deg=run.slope_deg),
                                              run.seed).height for run in runs}
        out = os.path.join(root, scenario.name)
        report, _ = write_report(out, f'{scenario.name}: {scenario.description}', rows, bags,
                                 terrains, command=command)
        sections.append((scenario.name, len(runs), rows, os.path.relpath(report, root)))
    all_rows = [r for _, _, rows, _ in sections for r in rows]
    write_summary(root, all_rows, {'command': command, 'backend': opts.backend})
    lines = ['# Experiments (SPEC 5.1-5.3)', '', f'Command: `{command}`', '']
    for name, n, rows, rel in sections:
        ok = sum(1 for r in rows if r['success'])
        lines += [f'## {name}', '', f'{ok} of {n} runs succeeded; details: [{rel}]({rel})', '',
                  aggregate_table(aggregate(rows)), '']
    with open(os.path.join(root, 'report.md'), 'w', encoding='utf-8') as f:
        f.write('\n'.join(lines))
    print(f'report: {os.path.join(root, "report.md")}')


if __name__ == '__main__':
    sys.exit(main())
