"""write_report with a plot_pool (make experiments: the plots drawn by one spawned process per
core, each bag read where its plots are drawn) writes the same files as without one, and a plot
worker ends with the process that started it."""
import os
import signal
import subprocess
import sys
import textwrap

from landair_bringup.orchestra import pid_alive
from landair_common.process import wait_until
from landair_common.lifeline import child_popen_kwargs
from support.synthbag import LandingTruth, landing_bag


def _rows_and_bags(folder):
    rows, bags = [], {}
    for controller, slope in (('fusion', 10.0), ('pid', 10.0), ('fusion', 30.0)):
        run_id = f'synthetic-{controller}-slope{slope:g}-s0'
        bags[run_id] = landing_bag(str(folder / f'{run_id}.mcap'), LandingTruth())
        rows.append({'run_id': run_id, 'controller': controller, 'seed': 0,
                     'scenario': 'synthetic', 'slope_deg': slope, 'disturbance_n': 0.0,
                     'arms': 'unfolded', 'success': True, 'outcome': 'succeeded',
                     'landing_time_s': 3.0})
    return rows, bags


def _files(folder):
    """{name: bytes} of a report folder, report.md without its 'Generated <time>' line."""
    out = {}
    for name in sorted(os.listdir(folder)):
        data = (folder / name).read_bytes()
        if name == 'report.md':
            data = b'\n'.join(ln for ln in data.split(b'\n') if not ln.startswith(b'Generated'))
        out[name] = data
    return out


def test_a_pool_writes_the_files_of_one_process(tmp_path):
    from landair_bringup import metrics, report
    rows, bags = _rows_and_bags(tmp_path)
    serial, pooled = tmp_path / 'serial', tmp_path / 'pooled'
    # in this process from BagData, in the pool from the bag paths
    report.write_report(str(serial), 'synthetic', rows,
                        {k: metrics.read_bag(v) for k, v in bags.items()})
    with report.plot_pool(2) as pool:
        _, plots = report.write_report(str(pooled), 'synthetic', rows, bags, pool=pool)
    assert any(p.endswith('-trajectory.png') for p in plots)
    assert sum(p.endswith('-modes.png') for p in plots) == 3
    a, b = _files(serial), _files(pooled)
    assert sorted(a) == sorted(b) and len(a) > 8
    assert a == b


WORKER = textwrap.dedent('''
    import os, sys, time
    from landair_bringup import report

    def busy(path):
        with open(path, 'w') as f:
            f.write(str(os.getpid()))
        time.sleep(120)       # still drawing when its parent dies

    if __name__ == '__main__':
        with report.plot_pool(1) as pool:
            pool.submit(busy, sys.argv[1])
            time.sleep(120)
''')


def test_a_plot_worker_dies_with_its_parent(tmp_path):
    script = tmp_path / 'parent.py'
    script.write_text(WORKER)
    pid_file = tmp_path / 'worker.pid'
    parent = subprocess.Popen([sys.executable, str(script), str(pid_file)],
                              **child_popen_kwargs())
    worker = None
    try:
        wait_until(lambda: pid_file.exists() and pid_file.read_text(), 60.0,
                   'the plot worker to start its task')
        worker = int(pid_file.read_text())
        assert pid_alive(worker)
        parent.kill()
        parent.wait(timeout=30)
        wait_until(lambda: not pid_alive(worker), 30.0, f'plot worker {worker} to end')
    finally:
        if parent.poll() is None:
            parent.kill()
            parent.wait()
        if worker is not None and pid_alive(worker):     # the failure this test is about
            os.kill(worker, signal.SIGKILL)
