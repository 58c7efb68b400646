"""The experiments entry point end to end on the pure backend: parallel serving workers, one row
per run in summary.json with the metrics read back from each run's bag, the aggregate tables, no
worker left behind; refusals before anything starts.

The pure backend starts no ROS middleware (its bags are written with rclpy's serializer only),
so these tests need no domain; the experiments process is given one anyway (the rules: every
process that could start rclpy runs loopback-only in an explicit domain).
"""
import json
import os
import sys

import pytest

from landair_common.process import proc_texts
from landair_common.process import run as run_child
from landair_common.testing import DomainLease
from support.children import reaped_child

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SCRIPT = ['-m', 'landair_bringup.experiments']
SUMMARY_KEYS = ('scenario', 'controller', 'slope_deg', 'disturbance_n', 'seed', 'success',
                'landing_time_s', 'landing_offset_m', 'max_pitch_osc_deg', 'pitch_settle_s',
                'max_suspension_stroke_m', 'suspension_settle_s', 'touchdown_vz_mps', 'bag')


def _run(args, timeout):
    with DomainLease() as lease:
        env = lease.env()
        return run_child([sys.executable, *SCRIPT, *args], env=env, capture_output=True,
                         text=True, timeout=timeout)


def _processes_mentioning(text, *more):
    """PIDs of live processes whose command line contains ``text`` (and every one of ``more``)."""
    return [pid for pid, cmdline in proc_texts('cmdline')
            if text in cmdline and all(m in cmdline for m in more)]


def test_pure_sweep_in_two_workers_writes_rows_from_the_bags_and_leaves_no_worker(tmp_path):
    out = str(tmp_path / 'exp')
    proc = _run(['--scenarios', 'slope_landing_10', '--pure', '--workers', '2', '--out', out],
                timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert '[2/2]' in proc.stdout
    assert not _processes_mentioning(out), 'a serving worker outlived experiments.py'
    (root,) = [os.path.join(out, d) for d in os.listdir(out)]
    with open(os.path.join(root, 'summary.json'), encoding='utf-8') as f:
        doc = json.load(f)
    rows = {r['controller']: r for r in doc['runs']}
    assert sorted(rows) == ['fusion', 'pid']
    for kind, row in rows.items():
        for key in SUMMARY_KEYS:
            assert key in row, (kind, key)
        assert row['scenario'] == 'slope_landing_10' and row['slope_deg'] == 10.0
        assert row['success'] is True, (kind, row.get('error'))
        assert os.path.getsize(row['bag']) > 100_000
        # Landing figures are physical: touchdown well inside a 10 s window, offset below 0.2 m.
        assert 0.0 < row['landing_time_s'] < 15.0 and 0.0 <= row['landing_offset_m'] < 0.2
        assert row['touchdown_vz_mps'] < 0.0
    assert {(a['controller'], a['slope_deg']) for a in doc['aggregate']} == {
        ('fusion', 10.0), ('pid', 10.0)}
    with open(os.path.join(root, 'report.md'), encoding='utf-8') as f:
        report = f.read()
    assert 'slope_landing_10' in report and '2 of 2 runs succeeded' in report
    # The two runs were served by long-lived workers, each with its own log.
    logs = [n for n in os.listdir(root) if n.startswith('worker-') and n.endswith('.log')]
    assert 1 <= len(logs) <= 2


def test_bad_selection_is_refused_before_anything_starts(tmp_path):
    out = str(tmp_path / 'never')
    proc = _run(['--scenarios', 'no_such_scenario', '--pure', '--out', out], timeout=120)
    assert proc.returncode == 2
    assert 'no_such_scenario' in proc.stderr
    assert not os.path.exists(out)
    proc = _run(['--scenarios', 'slope_landing_10', '--pure', '--workers', '0', '--out', out],
                timeout=120)
    assert proc.returncode == 2 and '--workers must be >= 1' in proc.stderr
    assert not os.path.exists(out)


@pytest.mark.parametrize('args,expected', [
    (['--scenarios', 'disturbance_sweep'], 124),
    (['--scenarios', 'disturbance_sweep', '--seeds', '2', '--controllers', 'pid'], 14),
    (['--scenarios', 'slope_landing_10', 'slope_landing_30'], 4),
])
def test_dry_run_lists_the_sweep(args, expected):
    proc = _run([*args, '--dry-run'], timeout=120)
    assert proc.returncode == 0, proc.stderr
    listed = [line for line in proc.stdout.splitlines() if line.startswith('  ')]
    assert len(listed) == expected


def test_a_serving_worker_killed_mid_run_fails_that_run_only(tmp_path):
    # One worker, four runs; the worker is killed (by its PID) during its first run: that run
    # is reported without a result, a new worker takes the other three, the exit status is 1.
    import signal
    import time
    out = str(tmp_path / 'killed')
    with DomainLease() as lease:
        with reaped_child(
                [sys.executable, *SCRIPT, '--scenarios', 'slope_landing_10', 'slope_landing_30',
                 '--controllers', 'fusion', 'pid', '--pure', '--workers', '1', '--out', out],
                lease.env()) as proc:
            deadline = time.monotonic() + 120.0
            workers = []
            while not workers and time.monotonic() < deadline and proc.poll() is None:
                workers = _processes_mentioning(out, '--serve')
                time.sleep(0.2)
            assert workers, 'no serving worker appeared'
            time.sleep(1.0)                     # it is inside its first run now
            os.kill(workers[0], signal.SIGKILL)
            stdout, _ = proc.communicate(timeout=600)
    assert proc.returncode == 1, stdout[-3000:]
    lines = [line for line in stdout.splitlines() if line.startswith('[')]
    assert len(lines) == 4
    assert sum('no result (status -9)' in line for line in lines) == 1, lines
    assert sum(line.split(' | ')[0].endswith(': ok') for line in lines) == 3, lines
    assert not _processes_mentioning(out)
    (root,) = [os.path.join(out, d) for d in os.listdir(out)]
    killed = [line.split(']')[1].split(':')[0].strip() for line in lines if 'no result' in line]
    (run_dir,) = [os.path.join(dp, killed[0]) for dp, dn, _ in os.walk(root) if killed[0] in dn]
    with open(os.path.join(run_dir, 'worker.log'), encoding='utf-8') as f:
        assert 'stopped with status -9 during this run' in f.read()
