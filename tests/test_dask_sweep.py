"""The experiments runner on Dask distributed (issue 16): a small sweep through
``--scheduler local`` gives the same metrics run for run as the local pool, a sweep on a running
cluster whose worker is killed (by its PID, from the cluster) mid-sweep still completes, and bad
or unreachable scheduler addresses are refused before anything is written.

The sweep is a short slope landing (take off to 1.5 m, hover, land on a 10 deg slope, both
controllers), written to a YAML file in the test's folder. Every process a test starts ends
with it: experiments.py runs through landair_common.process (parent-death signal), and the
cluster a test starts itself is closed in a ``finally`` (its nannies and workers are
distributed's child processes, which exit when their parent's pipe closes).
"""
import json
import os
import signal
import socket
import sys
import threading
import time

import pytest

from landair_bringup.orchestra import pid_alive
from landair_common.process import run as run_child
from landair_common.process import wait_until
from landair_common.testing import DomainLease
from support.children import reaped_child

SCRIPT = ['-m', 'landair_bringup.experiments']
# The scheduler's HTTP server (health, metrics; no dashboard) on a free loopback port.
HTTP_LOOPBACK = {'dashboard': False, 'dashboard_address': '127.0.0.1:0'}
# Fields of a row that depend on the machine or the folder, not on the run.
NOT_METRICS = ('bag', 'wall_time_s', 'real_time_factor')
SHORT = """\
name: short_landing
description: Short slope landing (tests/test_dask_sweep.py).
kind: landing
controllers: [fusion, pid]
seed: 0
terrain:
  slope_deg: 10.0
  slope_start_m: 1.0
initial:
  arms: unfolded
mission:
  - goal: TAKEOFF
    altitude: 1.5
  - goal: HOVER
    hover_time: 0.2
  - goal: LAND
    label: land
    target: [1.5, 0.0]
    after_s: 0.2
    timeout_s: 20.0
limits:
  max_sim_time_s: 30.0
  tail_s: 0.5
"""


def _scenario(tmp_path, slopes=None):
    text = SHORT + (f'sweep:\n  slope_deg: {list(slopes)}\n' if slopes else '')
    path = tmp_path / 'short_landing.yaml'
    path.write_text(text, encoding='utf-8')
    return str(path)


def _run(args, timeout):
    with DomainLease() as lease:
        return run_child([sys.executable, *SCRIPT, *args], env=lease.env(), capture_output=True,
                         text=True, timeout=timeout)


def _summary(out):
    (root,) = [os.path.join(out, d) for d in os.listdir(out)]
    with open(os.path.join(root, 'summary.json'), encoding='utf-8') as f:
        return root, {r['run_id']: r for r in json.load(f)['runs']}


def test_a_local_cluster_sweep_gives_the_local_pools_metrics_run_for_run(tmp_path):
    scenario = _scenario(tmp_path)
    pool_out, dask_out = str(tmp_path / 'pool'), str(tmp_path / 'dask')
    pool = _run(['--scenarios', scenario, '--workers', '2', '--out', pool_out], timeout=600)
    assert pool.returncode == 0, pool.stdout[-3000:] + pool.stderr[-3000:]
    dask = _run(['--scenarios', scenario, '--scheduler', 'local', '--workers', '2',
                 '--out', dask_out], timeout=600)
    assert dask.returncode == 0, dask.stdout[-3000:] + dask.stderr[-3000:]
    head = dask.stdout.splitlines()[0]
    assert 'on a LocalCluster at tcp://127.0.0.1:' in head and '2 worker(s)' in head, head
    lines = [line for line in dask.stdout.splitlines() if line.startswith('[')]
    assert len(lines) == 2 and all(' | ' in line and 'ETA' in line for line in lines), lines
    _, pool_rows = _summary(pool_out)
    root, dask_rows = _summary(dask_out)
    assert sorted(dask_rows) == sorted(pool_rows) == [
        'short_landing-fusion-slope10-s0', 'short_landing-pid-slope10-s0']
    for run_id, row in pool_rows.items():
        assert row['success'] is True, (run_id, row.get('error'))
        other = dask_rows[run_id]
        for key, value in row.items():
            if key not in NOT_METRICS:
                assert other[key] == value, (run_id, key, value, other[key])
        assert other['landing_time_s'] > 0.0
        # The bag is in the run's folder of this sweep (the workers wrote it there).
        assert os.path.dirname(other['bag']) == os.path.join(root, 'short_landing', run_id)
        assert os.path.getsize(other['bag']) > 10_000
    with open(os.path.join(root, 'report.md'), encoding='utf-8') as f:
        assert '2 of 2 runs succeeded' in f.read()
    # The cluster's worker processes (their PIDs are on the first line) are gone.
    pids = [int(p) for p in head.split('(pid ')[1].split(')')[0].split(', ')]
    assert len(pids) == 2
    wait_until(lambda: not any(pid_alive(p) for p in pids), 30.0, 'the Dask workers to exit')


@pytest.fixture
def cluster(tmp_path):
    """A LocalCluster of this test process (2 worker processes, 1 thread each, 127.0.0.1 only,
    no dashboard, a leased ROS domain, its workers' temporary folders in tmp_path), closed at
    the end of the test whatever happens."""
    import logging

    from distributed import Client, LocalCluster
    lease = DomainLease()
    tmp = tmp_path / 'worker-tmp'
    tmp.mkdir()
    env = {'ROS_DOMAIN_ID': str(lease.domain_id), 'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST',
           'TMPDIR': str(tmp)}
    cl = client = None
    try:
        cl = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host='127.0.0.1',
                          dashboard_address=None, worker_dashboard_address=None,
                          silence_logs=logging.ERROR, env=env, scheduler_kwargs=HTTP_LOOPBACK)
        client = Client(cl)
        yield cl, client, lease
    finally:
        if client is not None:
            client.close()
        if cl is not None:
            cl.close()
        lease.release()


def test_a_sweep_survives_a_worker_killed_mid_run(tmp_path, cluster):
    cl, client, lease = cluster
    scenario = _scenario(tmp_path, slopes=(8.0, 10.0))
    out = str(tmp_path / 'killed')
    with reaped_child([sys.executable, *SCRIPT, '--scenarios', scenario, '--scheduler',
                       cl.scheduler_address, '--out', out], lease.env()) as proc:
        def busy_worker():
            for addr, keys in client.processing().items():
                if any(str(k).startswith('landair-') for k in keys):
                    return addr
            return None
        addr = wait_until(busy_worker, 180.0, 'a worker running a run of the sweep', 0.05)
        pid = client.run(os.getpid, workers=[addr])[addr]
        time.sleep(0.5)                    # inside its run (a run takes seconds)
        os.kill(pid, signal.SIGKILL)
        stdout, _ = proc.communicate(timeout=600)
    assert proc.returncode == 0, stdout[-3000:]
    assert not pid_alive(pid)
    lines = [line for line in stdout.splitlines() if line.startswith('[')]
    assert len(lines) == 4, stdout[-3000:]
    assert all(line.split(' | ')[0].endswith(': ok') for line in lines), lines
    root, rows = _summary(out)
    assert len(rows) == 4 and all(r['success'] for r in rows.values())
    for run_id, row in rows.items():
        # The files came back in the task results and were written to this sweep's folder.
        assert os.path.dirname(row['bag']) == os.path.join(root, 'short_landing', run_id)
        assert os.path.getsize(row['bag']) > 10_000
    # The nanny replaced the killed worker: the cluster has 2 workers again.
    wait_until(lambda: len(client.scheduler_info()['workers']) == 2, 60.0,
               'the killed worker to be replaced')


def _free_port():
    with socket.socket() as s:
        s.bind(('127.0.0.1', 0))
        return s.getsockname()[1]


@pytest.mark.parametrize('args,named', [
    (['--scheduler', 'tcp://127.0.0.1'], 'the port is missing'),
    (['--scheduler', 'http://127.0.0.1:8786'], "the scheme must be tcp, got 'http'"),
    (['--scheduler', 'tcp://127.0.0.1:99999'], 'the port must be an integer in 1..65535'),
    (['--scheduler', 'tcp://:8786'], 'the host is missing'),
    (['--scheduler', 'tcp://127.0.0.1:8786', '--workers', '2'], '--workers applies to'),
    (['--scheduler', 'local', '--shared-out'], '--shared-out needs --scheduler tcp://'),
    (['--scheduler', 'local', '--retries', '-1'], '--retries must be >= 0'),
])
def test_bad_scheduler_options_are_refused_before_anything_is_written(tmp_path, args, named):
    out = str(tmp_path / 'never')
    proc = _run(['--scenarios', 'slope_landing_10', *args, '--out', out], timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert named in proc.stderr and 'Traceback' not in proc.stderr, proc.stderr
    assert not os.path.exists(out)


def test_an_unreachable_scheduler_is_refused_before_anything_is_written(tmp_path):
    out = str(tmp_path / 'never')
    address = f'tcp://127.0.0.1:{_free_port()}'      # nothing listens there
    proc = _run(['--scenarios', 'slope_landing_10', '--scheduler', address,
                 '--connect-timeout', '2', '--out', out], timeout=120)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert f'--scheduler {address}: cannot reach the scheduler within 2 s' in proc.stderr
    assert 'Traceback' not in proc.stderr, proc.stderr
    assert not os.path.exists(out)


def test_ctrl_c_cancels_the_outstanding_tasks_and_ends_the_local_cluster(tmp_path):
    # One worker, six runs: SIGINT (by the PID of experiments.py) once the first run is
    # reported; the sweep stops with 130, reports the runs done, and its cluster is gone.
    scenario = _scenario(tmp_path, slopes=(6.0, 8.0, 10.0))
    out = tmp_path / 'interrupted'
    with DomainLease() as lease:
        with reaped_child([sys.executable, *SCRIPT, '--scenarios', scenario, '--scheduler',
                           'local', '--workers', '1', '--out', str(out)], lease.env()) as proc:
            seen = []
            reader = threading.Thread(target=lambda: seen.extend(proc.stdout), daemon=True)
            reader.start()
            wait_until(lambda: any(line.startswith('[1/6]') for line in seen), 300.0,
                       'the first run of the sweep reported', 0.1)
            os.kill(proc.pid, signal.SIGINT)
            proc.wait(timeout=180)
            reader.join(timeout=30.0)
        stdout = ''.join(seen)
    assert proc.returncode == 130, stdout[-3000:]
    lines = [line for line in stdout.splitlines() if line.startswith('[')]
    assert 1 <= len(lines) < 6, stdout[-3000:]
    _, rows = _summary(str(out))
    assert 1 <= len(rows) < 6
    head = stdout.splitlines()[0]
    pids = [int(p) for p in head.split('(pid ')[1].split(')')[0].split(', ')]
    wait_until(lambda: not any(pid_alive(p) for p in pids), 30.0, 'the Dask worker to exit')


def test_a_scheduler_without_workers_is_refused_before_anything_is_written(tmp_path):
    import logging

    from distributed import LocalCluster
    out = str(tmp_path / 'never')
    cl = LocalCluster(n_workers=0, host='127.0.0.1', dashboard_address=None,
                      silence_logs=logging.ERROR, scheduler_kwargs=HTTP_LOOPBACK)
    try:
        proc = _run(['--scenarios', 'slope_landing_10', '--scheduler', cl.scheduler_address,
                     '--connect-timeout', '2', '--out', out], timeout=120)
    finally:
        cl.close()
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert 'the scheduler has no worker' in proc.stderr, proc.stderr
    assert not os.path.exists(out)


def test_progress_is_plain_lines_in_a_log_and_a_tqdm_bar_on_a_terminal():
    import fcntl
    import io
    import pty
    import select
    import struct
    import termios

    from landair_bringup.experiments import Progress
    log = io.StringIO()
    p = Progress(2, stream=log)
    assert p.eta_s() is None
    p.run_done('a', 'ok')
    eta = p.eta_s()
    p.run_done('b', 'mission failed: x')
    p.close()
    lines = log.getvalue().splitlines()
    assert len(lines) == 2 and eta is not None and eta >= 0.0
    assert lines[0].startswith('[1/2] a: ok | 0:00:0') and ', ETA 0:00:0' in lines[0]
    assert lines[1].startswith('[2/2] b: mission failed: x | ')
    assert lines[1].endswith('ETA 0:00:00')
    master, slave = pty.openpty()
    try:
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack('HHHH', 30, 100, 0, 0))
        with os.fdopen(os.dup(slave), 'w', buffering=1) as tty:
            p = Progress(2, stream=tty)
            p.run_done('a', 'ok')
            p.run_done('b', 'ok')
            p.close()
        # Everything was written before this read, but a pty hands it over in pieces: read
        # until nothing more comes.
        chunks = []
        while select.select([master], [], [], 0.5)[0]:
            chunk = os.read(master, 65536)
            if not chunk:
                break
            chunks.append(chunk)
        text = b''.join(chunks).decode()
    finally:
        os.close(master)
        os.close(slave)
    assert '[1/2] a: ok | ' in text and '[2/2] b: ok | ' in text
    assert '2/2 [' in text and 'run/s]' in text          # tqdm's bar


def test_the_local_cluster_listens_on_loopback_only_and_its_processes_end_with_it():
    import ipaddress

    import psutil
    from distributed import Client

    from landair_bringup.experiments import _local_cluster
    cl, lease = _local_cluster(2, 1)
    try:
        with Client(cl) as client:
            workers = sorted(client.run(os.getpid).values())
            env = client.run(lambda: {k: os.environ.get(k) for k in
                                      ('ROS_DOMAIN_ID', 'ROS_AUTOMATIC_DISCOVERY_RANGE')})
        me = psutil.Process()
        procs = [me] + me.children(recursive=True)
        assert set(workers) <= {p.pid for p in procs}
        listening = [(p.pid, c.laddr) for p in procs for c in p.net_connections(kind='inet')
                     if c.status == psutil.CONN_LISTEN]
        # scheduler (and its HTTP server), 2 nannies, 2 workers; nothing on another interface
        assert len(listening) >= 5, listening
        assert all(ipaddress.ip_address(a.ip).is_loopback for _, a in listening), listening
        # The scheduler's HTTP server (health and metrics, no dashboard) is on loopback too.
        assert cl.scheduler.http_server is None or cl.dashboard_link.startswith(
            'http://127.0.0.1:')
        assert not any(a.port == 8787 for _, a in listening), listening
        for value in env.values():
            assert value == {'ROS_DOMAIN_ID': str(lease.domain_id),
                             'ROS_AUTOMATIC_DISCOVERY_RANGE': 'LOCALHOST'}
        # The worker processes, children of this one (the nannies are objects in this process;
        # multiprocessing's resource tracker, another child, lives as long as this process).
        cluster_procs = [psutil.Process(w) for w in workers]
        assert all(p.ppid() == me.pid for p in cluster_procs)
    finally:
        cl.close()
        lease.release()
    gone, alive = psutil.wait_procs(cluster_procs, timeout=30.0)
    assert not alive, alive


def test_a_ros_stack_run_on_a_dask_worker_gives_the_pure_runs_metrics(tmp_path):
    # --ros on --scheduler local: the task leases a ROS domain (loopback only) and runs the
    # one-run worker process, which runs the stack in lockstep; a lockstep run reproduces the
    # pure loop bit for bit (tests/test_pure_loop.py), so its metrics are the pure run's.
    scenario = _scenario(tmp_path)
    pure_out, ros_out = str(tmp_path / 'pure'), str(tmp_path / 'ros')
    pure = _run(['--scenarios', scenario, '--controllers', 'fusion', '--workers', '1',
                 '--out', pure_out], timeout=600)
    assert pure.returncode == 0, pure.stdout[-3000:] + pure.stderr[-3000:]
    ros = _run(['--scenarios', scenario, '--controllers', 'fusion', '--ros', '--scheduler',
                'local', '--workers', '1', '--out', ros_out], timeout=900)
    assert ros.returncode == 0, ros.stdout[-3000:] + ros.stderr[-3000:]
    _, pure_rows = _summary(pure_out)
    root, ros_rows = _summary(ros_out)
    (run_id,) = pure_rows
    assert sorted(ros_rows) == [run_id]
    for key in ('success', 'landing_time_s', 'landing_offset_m', 'touchdown_vz_mps',
                'max_pitch_osc_deg', 'max_suspension_stroke_m', 'mode_sequence'):
        assert ros_rows[run_id][key] == pure_rows[run_id][key], key
    run_dir = os.path.join(root, 'short_landing', run_id)
    # The one-run worker's log and the stack's node logs; a run whose recorder missed the
    # first steps is restarted by run_stack, which moves the earlier attempt's files (the
    # worker's log among them) into attempt<N>/.
    logs = [os.path.join(dp, 'worker.log') for dp, _, names in os.walk(run_dir)
            if 'worker.log' in names]
    assert logs, os.listdir(run_dir)
    for path in logs:
        with open(path, encoding='utf-8') as f:
            assert 'Traceback' not in f.read(), path
    assert os.path.isdir(os.path.join(run_dir, 'logs'))
