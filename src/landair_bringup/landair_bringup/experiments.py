"""``make experiments``: the paper's experiments (SPEC 5.1-5.3) in parallel workers, with reports.

    ros2 run landair_bringup experiments [--scenarios NAME ...] [--controllers fusion pid]
                                  [--seeds N | --seed-list S ...] [--workers N]
                                  [--backend pure|processes|compose | --ros] [--viz]
                                  [--out runs] [--dry-run]
                                  [--scheduler local|tcp://HOST:PORT [--shared-out] [--retries N]]

Default scenarios: slope_landing_10, slope_landing_30 (5.1), disturbance_sweep (5.2: 0, 40, 60
and 80 N on both slopes, 10 seeds per level), driving_vibration (5.3: folded vs unfolded, flat
and 28 deg). Every run is a separate worker process (``--worker``, running one run by id) with
its own leased ROS domain, loopback only; ``--workers`` of them run at a time. The default
backend is ``pure`` (alias ``--pure``): the pure-core loop in long-lived serving workers (one per
core by default), the same core objects without middleware; tests/test_pure_loop.py shows it
reproduces the lockstep ROS run bit for bit. ``--backend processes`` (alias ``--ros``) runs every
run as the ROS stack (separate node processes in lockstep, one run at a time by default),
``--backend compose`` as the nodes composed in one process.

Dask distributed (``--scheduler``): ``--scheduler local`` starts a LocalCluster on this machine
(``--workers`` worker processes, one thread each, every port on 127.0.0.1, no dashboard, the
workers in a leased ROS domain, loopback only); ``--scheduler tcp://HOST:PORT`` sends the runs
to a running Dask scheduler (its workers started from this repository's environment, see the
README). Each run is one Dask task running the same per-run function as the local pool
(``run_job`` for the pure backend; the one-run ``--worker`` process, in a domain the task
leases, for the ROS backends). Its files (bag, logs, row.json) come back in the task's result
and are written to the output folder, or, with ``--shared-out``, the workers write them
straight into ``--out``, a path every worker sees at the same place. A run lost with its
worker is run again by the scheduler, and a task that raised is retried (``--retries``, Dask's
``retries=``); Ctrl-C cancels the outstanding tasks. The reports are built as without Dask.

Progress: one line per finished run, ``[done/total] RUN_ID: ok | 0:00:12 elapsed, ETA
0:00:36`` (a tqdm bar above the same lines when stdout is a terminal).

Output: runs/<timestamp>-experiments/<scenario>/<run id>/ (bag, logs, row.json) and per
scenario summary.json, report.md and plots; at the top, summary.json with every run and the
aggregate tables (mean and standard deviation per scenario, controller, slope, disturbance level
and arm configuration) and report.md.

Exit status: 0 when every run reached its mission result (failed landings are results: see the
tables; --strict: only when every mission succeeded), 1 when a run failed as a run (a node
exited or stalled, a start-up deadline) or is missing, 2 refused options or scenarios (a bad
or unreachable --scheduler among them; nothing written), 130 interrupted (running workers are
stopped by PID, each finishing its bag; outstanding Dask tasks are cancelled).
"""
import argparse
import concurrent.futures
import datetime
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
import urllib.parse
import uuid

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
                   help='parallel runs (default: 1 for ROS backends, CPU count for pure); '
                   'with --scheduler local: the LocalCluster\'s worker processes')
    p.add_argument('--backend', default='pure',
                   choices=('pure', 'processes', 'container', 'compose'),
                   help='pure (default): the pure-core loop; processes: the ROS stack, one '
                   'process per node; container: the ROS stack with fsm, planner and '
                   'controller in one control container; compose: the ROS nodes in one process')
    p.add_argument('--pure', action='store_const', const='pure', dest='backend',
                   help='same as --backend pure (the default)')
    p.add_argument('--ros', action='store_const', const='processes', dest='backend',
                   help='same as --backend processes')
    p.add_argument('--viz', action='store_true', help='also start the viz node in every run')
    p.add_argument('--out', default='runs')
    p.add_argument('--dry-run', action='store_true', help='list the runs and exit')
    p.add_argument('--strict', action='store_true', help='exit 1 unless every mission succeeded')
    p.add_argument('--scheduler', metavar='local|tcp://HOST:PORT',
                   help='run every run as a Dask task: "local" starts a LocalCluster on '
                   '127.0.0.1 (--workers processes), tcp://HOST:PORT uses a running scheduler')
    p.add_argument('--shared-out', action='store_true',
                   help='with --scheduler tcp://...: --out is a shared path every worker sees '
                   'at the same place; the workers write the run folders there themselves')
    p.add_argument('--retries', type=int, default=2, metavar='N',
                   help='with --scheduler: tries after the first of a run whose task raised '
                   '(Dask retries=) or, on a LocalCluster, whose worker died (default 2)')
    p.add_argument('--connect-timeout', type=float, default=30.0, metavar='S',
                   help='with --scheduler tcp://...: seconds to wait for the scheduler')
    p.add_argument('--worker', nargs=3, metavar=('SCENARIO', 'RUN_ID', 'DIR'),
                   help=argparse.SUPPRESS)
    p.add_argument('--serve', action='store_true', help=argparse.SUPPRESS)
    return p.parse_args(argv)


def scheduler_address(text):
    """``'local'`` or a checked ``tcp://HOST:PORT`` (returned as given); ValueError naming what
    is wrong with ``text`` otherwise."""
    if text == 'local':
        return text
    usage = f'--scheduler {text!r}: expected "local" or tcp://HOST:PORT (e.g. tcp://10.0.0.5:8786)'
    parts = urllib.parse.urlsplit(text)
    if parts.scheme != 'tcp':
        raise ValueError(f'{usage}; the scheme must be tcp, got {parts.scheme or "none"!r}')
    try:
        port = parts.port
    except ValueError:
        raise ValueError(f'{usage}; the port must be an integer in 1..65535') from None
    if not parts.hostname:
        raise ValueError(f'{usage}; the host is missing')
    if port is None or port == 0:
        raise ValueError(f'{usage}; the port is missing (a Dask scheduler listens on 8786 by '
                         'default)')
    if parts.path not in ('', '/') or parts.query or parts.fragment or parts.username:
        raise ValueError(f'{usage}; only tcp://HOST:PORT, no path, query or user')
    return text


def select_runs(opts):
    """[(scenario, [RunSpec])] for the options; ScenarioError for a bad one."""
    seeds = opts.seed_list if opts.seed_list else (opts.seeds if opts.seeds else None)
    out = []
    for name in opts.scenarios:
        scenario = find_scenario(name)
        out.append((scenario, scenario.runs(controllers=opts.controllers, seeds=seeds)))
    return out


def scenario_refs(opts, selected):
    """{scenario name: what a worker passes to find_scenario}: the name, or the file's absolute
    path for a scenario given as a path (a worker may run in another directory)."""
    refs = {}
    for arg, (scenario, _) in zip(opts.scenarios, selected):
        is_path = os.path.sep in arg or arg.endswith('.yaml')
        refs[scenario.name] = os.path.abspath(arg) if is_path else arg
    return refs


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


def run_job(name, run_id, out_dir, opts, runs=None):
    """The per-run function of the pure backend, used by the local pool's serving workers and by
    the Dask tasks: run ``run_id`` of scenario ``name`` in this process, write its bag and
    row.json in ``out_dir`` and its log lines (and the traceback of a run that raised) to
    ``out_dir``/worker.log. ``runs``: a cache {scenario name: {run id: RunSpec}} kept by a
    long-lived caller. Returns the run's exit status (0 mission result, 1 failed as a run)."""
    import traceback
    runs = {} if runs is None else runs
    with open(os.path.join(out_dir, 'worker.log'), 'a', encoding='utf-8') as log:
        def say(text):
            log.write(f'[{run_id}] {text}\n')
        try:
            if name not in runs:
                runs[name] = _runs_by_id(name, opts)
            return _execute(runs[name][run_id], out_dir, opts, say)
        except Exception:  # noqa: BLE001 - the run failed as a run; the worker goes on
            log.write(traceback.format_exc())
            return 1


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
    line per run on stdin ({"scenario", "run_id", "dir"}), runs it (``run_job``), answers one
    JSON line {"run_id", "status"} on stdout; exits at the end of stdin."""
    signal.signal(signal.SIGTERM, _interrupt)
    # Replies go to the original stdout only; anything else that writes to file descriptor 1
    # (a library's print, C-level logging) lands in stderr, this worker's log, instead of the
    # protocol.
    replies = os.fdopen(os.dup(1), 'w', buffering=1)
    os.dup2(2, 1)
    runs = {}
    for line in sys.stdin:
        job = json.loads(line)
        status = run_job(job['scenario'], job['run_id'], job['dir'], opts, runs)
        replies.write(json.dumps({'run_id': job['run_id'], 'status': status}) + '\n')
        replies.flush()
    return 0


def _option_argv(opts):
    """The options a worker needs to find and run a run (backend, selection, viz)."""
    argv = ['--backend', opts.backend, '--out', opts.out]
    if opts.controllers:
        argv += ['--controllers', *opts.controllers]
    if opts.seed_list:
        argv += ['--seed-list', *map(str, opts.seed_list)]
    elif opts.seeds:
        argv += ['--seeds', str(opts.seeds)]
    if opts.viz:
        argv.append('--viz')
    return argv


def _worker_argv(opts, scenario=None, run_id=None, run_dir=None):
    """argv of a one-run worker (scenario name, run id, folder), or of a serving worker
    (scenario None)."""
    argv = [sys.executable, '-m', 'landair_bringup.experiments']
    argv += ['--serve'] if scenario is None else ['--worker', scenario, run_id, run_dir]
    return argv + _option_argv(opts)


def _one_run_process(opts, scenario, run_id, run_dir, env=None, started=None):
    """The ROS backends' per-run function: the one-run ``--worker`` process for the run, its
    output in ``run_dir``/worker.log, waited for; ``started(proc)`` is called once it runs.
    Returns its exit status (negative: killed by that signal)."""
    from landair_common.process import ManagedProcess
    proc = ManagedProcess(run_id, _worker_argv(opts, scenario, run_id, run_dir), env=env,
                          log_path=os.path.join(run_dir, 'worker.log'))
    proc.start()
    try:
        if started is not None:
            started(proc)
        return proc.proc.wait()
    finally:
        proc.stop(sigint_timeout=90.0, sigterm_timeout=30.0)


def dask_task(job, option_argv):
    """A Dask task: one run on the worker it lands on.

    job: {"scenario", "run_id", "dir"}: dir is the run's folder when the workers share the
    output path, None to run in a temporary folder whose files come back in the result.
    option_argv: the sweep's options (``_option_argv``), parsed here as the local pool's
    workers parse them. The pure backend runs ``run_job`` in the worker process; the ROS
    backends run the one-run worker process in a ROS domain this task leases
    (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST, landair_common.testing.DomainLease).
    Returns {"run_id", "status", "host", "pid", "dir", "files"}: files None (shared output) or
    {path relative to the run folder: bytes} of every file the run wrote."""
    import socket
    opts = parse_args(option_argv)
    out_dir = job['dir'] or tempfile.mkdtemp(prefix=f'landair-{job["run_id"]}-')
    try:
        os.makedirs(out_dir, exist_ok=True)
        if opts.backend == 'pure':
            status = run_job(job['scenario'], job['run_id'], out_dir, opts)
        else:
            from landair_common.testing import DomainLease
            with DomainLease() as lease:
                status = _one_run_process(opts, job['scenario'], job['run_id'], out_dir,
                                          env=lease.env())
        files = None
        if not job['dir']:
            files = {}
            for dirpath, _, names in os.walk(out_dir):
                for n in names:
                    path = os.path.join(dirpath, n)
                    with open(path, 'rb') as f:
                        files[os.path.relpath(path, out_dir)] = f.read()
    finally:
        if not job['dir']:
            shutil.rmtree(out_dir, ignore_errors=True)
    return {'run_id': job['run_id'], 'status': status, 'host': socket.gethostname(),
            'pid': os.getpid(), 'dir': out_dir, 'files': files}


def land_files(answer, run_dir):
    """Write the files of a dask_task answer (files not None) under ``run_dir``; row.json's bag
    path, the worker's temporary folder, is rewritten to the copy in ``run_dir``."""
    for rel, data in answer['files'].items():
        path = os.path.normpath(os.path.join(run_dir, rel))
        if os.path.commonpath([path, run_dir]) != run_dir:
            raise ValueError(f'{answer["run_id"]}: file {rel!r} outside its run folder')
        os.makedirs(os.path.dirname(path), exist_ok=True)
        with open(path, 'wb') as f:
            f.write(data)
    row_path = os.path.join(run_dir, 'row.json')
    if os.path.exists(row_path):
        with open(row_path, encoding='utf-8') as f:
            row = json.load(f)
        bag = row.get('bag')
        if bag and os.path.commonpath([bag, answer['dir']]) == answer['dir']:
            row['bag'] = os.path.join(run_dir, os.path.relpath(bag, answer['dir']))
            with open(row_path, 'w', encoding='utf-8') as f:
                json.dump(row, f, indent=1)


def _hms(seconds):
    seconds = int(round(seconds))
    return f'{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}'


class Progress:
    """Runs done / total with the elapsed time and an ETA (elapsed / done x remaining): one
    plain line per finished run, ``[done/total] RUN_ID: TEXT | H:MM:SS elapsed, ETA H:MM:SS``,
    and, when ``stream`` is a terminal, a tqdm bar below those lines."""

    def __init__(self, total, stream=None):
        self.total = total
        self.done = 0
        self.stream = sys.stdout if stream is None else stream
        self.t0 = time.monotonic()
        self.bar = None
        if self.stream.isatty():
            from tqdm import tqdm
            self.bar = tqdm(total=total, unit='run', file=self.stream, dynamic_ncols=True)

    def eta_s(self):
        """s, the estimated time to the last run (None before the first one finished)."""
        if not self.done:
            return None
        return (time.monotonic() - self.t0) / self.done * (self.total - self.done)

    def run_done(self, run_id, text):
        self.done += 1
        line = (f'[{self.done}/{self.total}] {run_id}: {text} | '
                f'{_hms(time.monotonic() - self.t0)} elapsed, ETA {_hms(self.eta_s())}')
        if self.bar is not None:
            self.bar.write(line, file=self.stream)
            self.bar.update(1)
        else:
            print(line, file=self.stream, flush=True)

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _read_row(run_dir):
    path = os.path.join(run_dir, 'row.json')
    if not os.path.exists(path):
        return None
    with open(path, encoding='utf-8') as f:
        return json.load(f)


def _outcome_text(row, status):
    if row and row.get('success'):
        return 'ok'
    return f"mission failed: {row.get('error')}" if row else f'no result (status {status})'


def _plan(opts):
    """(selected scenario runs, run count, worker count), or an exit status: 2 for refused
    scenarios or options (nothing started), 0 after a --dry-run listing."""
    def refuse(text):
        print(f'experiments.py: refused: {text}', file=sys.stderr)
        return 2
    try:
        selected = select_runs(opts)
        from landair_bringup.execute import PROCESS_BACKENDS
        if opts.backend in PROCESS_BACKENDS:
            from landair_bringup.mission import check_parameters
            for scenario, _ in selected:
                check_parameters(scenario)
    except ScenarioError as exc:
        return refuse(exc)
    if opts.scheduler is not None:
        try:
            scheduler_address(opts.scheduler)
        except ValueError as exc:
            return refuse(exc)
        if opts.scheduler != 'local' and opts.workers is not None:
            return refuse('--workers applies to the local pool and --scheduler local; a '
                          'remote scheduler\'s workers are started with "dask worker"')
        if opts.retries < 0:
            return refuse(f'--retries must be >= 0, got {opts.retries}')
        if not opts.connect_timeout > 0:
            return refuse(f'--connect-timeout must be > 0 s, got {opts.connect_timeout}')
    if opts.shared_out and (opts.scheduler is None or opts.scheduler == 'local'):
        return refuse('--shared-out needs --scheduler tcp://HOST:PORT (the local pool and '
                      '--scheduler local write into --out directly)')
    total = sum(len(r) for _, r in selected)
    workers = opts.workers if opts.workers is not None else (
        os.cpu_count() or 1 if opts.backend == 'pure' else 1)
    if workers < 1:
        return refuse('--workers must be >= 1')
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
    stamp = datetime.datetime.now().strftime('%Y%m%d-%H%M%S')
    root = os.path.abspath(os.path.join(opts.out, f'{stamp}-experiments'))
    if opts.scheduler is not None:
        try:
            return dask_sweep(opts, selected, total, workers, root)
        except KeyboardInterrupt:     # while the cluster started or the tasks were sent
            print('experiments.py: interrupted', file=sys.stderr)
            return 130
    os.makedirs(root, exist_ok=True)
    print(f'experiments.py: {total} runs in {len(selected)} scenario(s), {workers} worker(s), '
          f'backend {opts.backend}, output {root}', flush=True)
    rows_by, interrupted = local_sweep(opts, selected, total, workers, root)
    return finish(root, selected, rows_by, opts, interrupted, total)


def finish(root, selected, rows_by, opts, interrupted, total):
    """Reports of the rows there are (write_all), then the exit status (module docstring)."""
    write_all(root, selected, rows_by, opts)
    if interrupted:
        return 130
    rows = [r for rs in rows_by.values() for r in rs]
    if len(rows) != total:
        return 1
    if opts.strict:
        return 0 if all(r['success'] for r in rows) else 1
    return 0 if all(r['outcome'] in ('succeeded', 'goal_failed') for r in rows) else 1


def local_sweep(opts, selected, total, workers, root):
    """The local pool: ``workers`` threads, each feeding a serving worker (pure) or starting
    one-run workers (ROS backends). Returns ({scenario name: [row]}, interrupted)."""
    from landair_common.process import ManagedProcess
    refs = scenario_refs(opts, selected)
    lock = threading.Lock()
    live = {}
    stopping = threading.Event()
    progress = Progress(total)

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
            srv.proc.stdin.write(json.dumps({'scenario': refs[scenario.name],
                                             'run_id': run.run_id, 'dir': run_dir}) + '\n')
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

    def started(proc):
        with lock:
            live[proc.name] = proc

    def one(scenario, run):
        if stopping.is_set():
            return None
        run_dir = os.path.join(root, scenario.name, run.run_id)
        os.makedirs(run_dir, exist_ok=True)
        if opts.backend == 'pure':
            status = served(run, run_dir, scenario)
        else:
            try:
                status = _one_run_process(opts, refs[scenario.name], run.run_id, run_dir,
                                          started=started)
            finally:
                with lock:
                    live.pop(run.run_id, None)
        row = _read_row(run_dir)
        with lock:
            progress.run_done(run.run_id, _outcome_text(row, status))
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
        progress.close()
    return rows_by, interrupted


def _local_cluster(workers, retries):
    """(LocalCluster, DomainLease): ``workers`` worker processes with one thread each, the
    scheduler (its HTTP server too), nannies and workers listening on 127.0.0.1 only, no
    dashboard, every worker in
    the leased ROS domain with loopback-only discovery; a worker lost mid-run costs the run
    one of ``retries`` (the scheduler's allowed-failures). The processes end with this one
    (distributed's child processes exit when their parent's pipe closes)."""
    import logging

    import dask
    from distributed import LocalCluster
    from landair_common.testing import DomainLease
    lease = DomainLease()
    env = {k: v for k, v in lease.env().items()
           if k in ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')}
    try:
        with dask.config.set({'distributed.scheduler.allowed-failures': retries}):
            # The scheduler's HTTP server (health and metrics routes; no dashboard) on a free
            # loopback port: 8787 may be another cluster's.
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True,
                                   host='127.0.0.1', dashboard_address=None,
                                   worker_dashboard_address=None, silence_logs=logging.ERROR,
                                   env=env, scheduler_kwargs={'dashboard': False,
                                                              'dashboard_address': '127.0.0.1:0'})
    except BaseException:
        lease.release()
        raise
    return cluster, lease


def dask_sweep(opts, selected, total, workers, root):
    """Every run a Dask task (``dask_task``) on a LocalCluster or the scheduler of
    ``--scheduler``; files landed in ``root``; reports and exit status as ``finish``. A
    scheduler that cannot be reached is refused (exit 2) before anything is written."""
    from distributed import Client, as_completed
    cluster = lease = client = None
    try:
        if opts.scheduler == 'local':
            cluster, lease = _local_cluster(workers, opts.retries)
            client = Client(cluster)
        else:
            try:
                client = Client(opts.scheduler, timeout=opts.connect_timeout)
            except (OSError, TimeoutError) as exc:
                print(f'experiments.py: refused: --scheduler {opts.scheduler}: cannot reach the '
                      f'scheduler within {opts.connect_timeout:g} s ({exc})', file=sys.stderr)
                return 2
        try:
            client.wait_for_workers(1, timeout=opts.connect_timeout)
        except TimeoutError:
            print(f'experiments.py: refused: --scheduler {opts.scheduler}: the scheduler has no '
                  f'worker (none joined within {opts.connect_timeout:g} s; start them with '
                  '"dask worker ADDRESS")', file=sys.stderr)
            return 2
        pids = client.run(os.getpid)
        os.makedirs(root, exist_ok=True)
        where = ('a LocalCluster' if cluster is not None else 'the Dask scheduler') + \
            f' at {client.scheduler.address}'
        print(f'experiments.py: {total} runs in {len(selected)} scenario(s) on {where}, '
              f'{len(pids)} worker(s) (pid {", ".join(map(str, sorted(pids.values())))}), '
              f'backend {opts.backend}, output {root}', flush=True)
        shared = cluster is not None or opts.shared_out
        refs = scenario_refs(opts, selected)
        option_argv = _option_argv(opts)
        token = uuid.uuid4().hex[:8]      # a sweep's task keys never meet an earlier sweep's
        futures = {}
        for scenario, runs in selected:
            for run in runs:
                run_dir = os.path.join(root, scenario.name, run.run_id)
                os.makedirs(run_dir, exist_ok=True)
                job = {'scenario': refs[scenario.name], 'run_id': run.run_id,
                       'dir': run_dir if shared else None}
                fut = client.submit(dask_task, job, option_argv, retries=opts.retries,
                                    key=f'landair-{run.run_id}-{token}', pure=False)
                futures[fut] = (scenario.name, run.run_id, run_dir)
        rows_by = {s.name: [] for s, _ in selected}
        interrupted = False
        progress = Progress(total)
        try:
            for fut in as_completed(list(futures)):
                name, run_id, run_dir = futures[fut]
                status = None
                try:
                    answer = fut.result()
                    status = answer['status']
                    if answer['files'] is not None:
                        land_files(answer, run_dir)
                except Exception as exc:  # noqa: BLE001 - the run failed as a run
                    status = f'{type(exc).__name__}: {exc}'
                    with open(os.path.join(run_dir, 'worker.log'), 'a', encoding='utf-8') as f:
                        f.write(f'[{run_id}] Dask task failed after its retries: {status}\n')
                row = _read_row(run_dir)
                if row is not None:
                    rows_by[name].append(row)
                progress.run_done(run_id, _outcome_text(row, status))
        except KeyboardInterrupt:
            interrupted = True
            client.cancel([f for f in futures if not f.done()], force=True)
        finally:
            progress.close()
        return finish(root, selected, rows_by, opts, interrupted, total)
    finally:
        if client is not None:
            client.close()
        if cluster is not None:
            cluster.close()
        if lease is not None:
            lease.release()


def write_all(root, selected, rows_by, opts):
    """Per-scenario reports and the top-level summary.json / report.md; the plots are drawn by
    one spawned process per core (report.plot_pool: the runs are over)."""
    from landair_bringup.report import (aggregate, aggregate_table, plot_pool, write_report,
                                        write_summary)
    from landair_bringup.scenario import terrain_of
    command = 'ros2 run landair_bringup experiments ' + ' '.join(sys.argv[1:])
    sections = []
    with plot_pool(os.cpu_count() or 1) as pool:
        for scenario, runs in selected:
            rows = sorted(rows_by[scenario.name], key=lambda r: r['run_id'])
            if not rows:
                continue
            # Time series for the first seed of each group (reading every bag of a sweep is
            # slow): their bags are read where their plots are drawn.
            bags, seen = {}, set()
            for r in rows:
                key = (r['controller'], r['slope_deg'], r['disturbance_n'], r['arms'])
                if key in seen or not r.get('bag') or not os.path.exists(r['bag']):
                    continue
                seen.add(key)
                bags[r['run_id']] = r['bag']
            terrains = {run.slope_deg: terrain_of(dict(scenario.terrain,
                                                       slope_deg=run.slope_deg),
                                                  run.seed).height for run in runs}
            out = os.path.join(root, scenario.name)
            report, _ = write_report(out, f'{scenario.name}: {scenario.description}', rows,
                                     bags, terrains, command=command, pool=pool)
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
