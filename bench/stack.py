"""A minimal, bounded launcher of the whole stack for benchmarks and profiling (not a test).

Separate processes in one leased, loopback-only ROS domain, started and stopped (by PID, in
order, the recorder last, no orphan left) by the stack's own orchestration
(landair_bringup.orchestra.Orchestra, without its ROS-side monitor): record (first, with a JSON
stats file), then plant (lockstep, ``duration`` bounds the simulated time), fsm, planner and
controller. The robot rests folded on
flat ground in STATIC with no goal: every node runs its full lockstep cycle each control step
(plant -> fsm -> planner -> controller -> plant, the chain this measures), the laws are the idle
ones. This process starts no rclpy: the real-time factor is read from the recorder's stats file
(``last_step`` of /landair/plant_state against the file's modification time), and the drop count
from its final stats (middleware losses + step gaps, per topic).

With ``profile_dir`` every node runs as ``python -m cProfile -o <dir>/<node>.prof -m <module>``.

    python bench/stack.py [--seconds 20] [--physics-hz 1000] [--profile DIR]
"""
import argparse
import json
import os
import sys
import tempfile
import time

from benchio import write_json
from landair_bringup.mission import LAYOUTS, plant_state_subscribers
from landair_bringup.orchestra import NodeExited, NodeSpec, Orchestra, write_params_file
from landair_common.process import executable_path
from landair_common.testing import DomainLease

# name, package, executable, module
NODES = (('record', 'landair_sim', 'record', 'landair_sim.record_node'),
         ('plant', 'landair_sim', 'plant', 'landair_sim.plant_node'),
         ('fsm', 'landair_fsm', 'fsm', 'landair_fsm.fsm_node'),
         ('planner', 'landair_control', 'planner', 'landair_control.planner_node'),
         ('controller', 'landair_control', 'controller', 'landair_control.controller_node'))
# --layout container: the fsm, planner and controller nodes in one process
CONTAINER_NODES = (NODES[0], NODES[1], ('control', 'landair_bringup', 'control_container',
                                        'landair_bringup.control_container'))
STATE_TOPIC = '/landair/plant_state'
MAX_SIM_SECONDS = 600.0
MAX_WALL_SECONDS = 900.0


def _read_stats(path):
    """(mtime, stats document) or None while the file is missing or being replaced."""
    try:
        mtime = os.stat(path).st_mtime
        with open(path, encoding='utf-8') as f:
            return mtime, json.load(f)
    except (OSError, ValueError):
        return None


def _last_step(doc):
    topic = doc.get('topics', {}).get(STATE_TOPIC)
    return None if not topic or topic.get('last_step') is None else int(topic['last_step'])


def _cpu_seconds(pid):
    """utime + stime of a live process from /proc (None when unavailable)."""
    try:
        with open(f'/proc/{pid}/stat', encoding='ascii') as f:
            fields = f.read().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, ValueError, IndexError):
        return None


def run_stack(lease, workdir, sim_seconds=20.0, physics_hz=1000.0, control_hz=250.0,
              controller='fusion', profile_dir=None, warmup_steps=100, wall_timeout=None,
              module_path=None, layout='separate'):
    """Run the stack once for ``sim_seconds`` of simulated time; return the figures (dict).

    layout: 'separate' (five processes) or 'container' (record, plant and the
    control_container hosting fsm, planner and controller: three processes).

    Keys: rtf (simulated s per wall s over the steady window), window_steps, window_wall_s,
    drops (lost + step gaps summed over topics), lost, step_gaps, first_state_step,
    messages, per-node exit statuses, and error (str) when the stack did not finish.
    """
    if not 0.5 <= sim_seconds <= MAX_SIM_SECONDS:
        raise ValueError(f'sim_seconds must be in [0.5, {MAX_SIM_SECONDS:g}], got {sim_seconds}')
    wall_timeout = wall_timeout or min(MAX_WALL_SECONDS, 60.0 + 4.0 * sim_seconds)
    env = lease.env()
    if module_path:
        # Run the node modules from another source tree (e.g. a copy before an optimisation).
        env['PYTHONPATH'] = os.pathsep.join(p for p in (module_path, env.get('PYTHONPATH')) if p)
    stats = os.path.join(workdir, 'stats.json')
    args = {
        'record': ['-o', os.path.join(workdir, 'bench.mcap'), '--stats', stats,
                   '--stats-interval', '0.25', '--overwrite'],
        # State 0 waits until the recorder and the participants have matched the plant, as in
        # every orchestrated run (mission.plant_state_subscribers): without it the recorder
        # matched 1-4 s late, the window began at step 1068-2273 of 2500, and the first
        # messages of the late-matched topics counted as drops.
        'plant': ['--ros-args', '-p', f'physics_rate_hz:={float(physics_hz)}',
                  '-p', f'control_rate_hz:={float(control_hz)}', '-p', 'stepping:=lockstep',
                  '-p', f'duration:={float(sim_seconds)}', '-p',
                  f'start_subscribers:={plant_state_subscribers(layout, False, True)}'],
        'fsm': [],
        'planner': [],
        'controller': ['--ros-args', '-p', f'mode:={controller}'],
    }
    if layout not in LAYOUTS:
        raise ValueError(f'layout must be one of {", ".join(LAYOUTS)}, got {layout!r}')
    nodes = NODES if layout == 'separate' else CONTAINER_NODES
    if layout == 'container':
        # one file, one key per hosted node (a -p would reach all three)
        params = os.path.join(workdir, 'control.yaml')
        write_params_file(params, {'fsm': {}, 'planner': {}, 'controller': {'mode': controller}})
        args['control'] = ['--ros-args', '--params-file', params]
    specs = []
    for name, package, exe, module in nodes:
        if profile_dir:
            argv = [sys.executable, '-m', 'cProfile', '-o',
                    os.path.join(profile_dir, f'{name}.prof'), '-m', module]
        elif module_path:
            argv = [sys.executable, '-m', module]
        else:
            argv = [executable_path(package, exe)]
        specs.append(NodeSpec(name, tuple(argv + args[name])))
    orchestra = Orchestra(specs, env, workdir)
    procs = orchestra.procs
    error = None
    samples = []
    cpu0 = cpu1 = None
    try:
        # The recorder must be discovering before any publisher exists.
        orchestra.start(['record'])
        try:
            orchestra.spin_until(lambda: _read_stats(stats) is not None, 30.0,
                                 "the recorder's stats file")
        except TimeoutError:
            pass                       # the loop below reports a recorder that never wrote
        orchestra.start([n for n, *_ in nodes if n != 'record'])
        total = int(round(sim_seconds * control_hz))
        deadline = time.monotonic() + wall_timeout
        last_change = time.monotonic()
        while True:
            dead = [n for n, p in procs.items() if not p.running()]
            if dead:
                error = f'{dead[0]} exited with {procs[dead[0]].poll()}'
                break
            got = _read_stats(stats)
            if got is not None:
                step = _last_step(got[1])
                if step is not None and (not samples or step != samples[-1][1]):
                    samples.append((got[0], step))
                    last_change = time.monotonic()
                if step is not None and step >= warmup_steps and cpu0 is None:
                    cpu0 = {n: _cpu_seconds(p.pid) for n, p in procs.items()}, step
                if step is not None and step >= total:
                    break
                if step is not None and cpu0 is not None:
                    cpu1 = {n: _cpu_seconds(p.pid) for n, p in procs.items()}, step
            if time.monotonic() > deadline:
                at = samples[-1][1] if samples else None
                error = f'wall timeout {wall_timeout:g} s at step {at}'
                break
            if samples and time.monotonic() - last_change > 15.0:
                error = f'stalled at step {samples[-1][1]}'
                break
            time.sleep(0.05)
    except NodeExited as exc:          # the recorder died before it wrote its stats
        error = f'{exc.node} exited with {procs[exc.node].poll()}'
    finally:
        status = orchestra.shutdown(order=('controller', 'planner', 'fsm', 'control', 'plant',
                                           'record'))
    result = {'sim_seconds': sim_seconds, 'physics_hz': physics_hz, 'control_hz': control_hz,
              'controller': controller, 'layout': layout, 'exit_status': status, 'error': error}
    steady = [s for s in samples if s[1] >= warmup_steps and s[1] < total]
    if cpu0 and cpu1 and cpu1[1] > cpu0[1]:
        n = cpu1[1] - cpu0[1]
        result['cpu_us_per_step'] = {
            k: (cpu1[0][k] - cpu0[0][k]) / n * 1e6 for k in cpu0[0]
            if cpu0[0][k] is not None and cpu1[0][k] is not None}
    if len(steady) >= 2:
        (w0, s0), (w1, s1) = steady[0], steady[-1]
        result.update(window_steps=s1 - s0, window_wall_s=w1 - w0,
                      rtf=(s1 - s0) / control_hz / (w1 - w0) if w1 > w0 else None)
    else:
        result['rtf'] = None
    final = _read_stats(stats)
    if final is not None:
        topics = final[1].get('topics', {})
        lost = sum(int(t.get('lost', 0)) for t in topics.values())
        gaps = sum(int(t.get('step_gaps', 0)) for t in topics.values())
        unwritten = sum(int(t.get('received', 0)) - int(t.get('written', 0))
                        for t in topics.values())
        state = topics.get(STATE_TOPIC, {})
        result.update(lost=lost, step_gaps=gaps, unwritten=unwritten,
                      drops=lost + gaps + unwritten, complete=final[1].get('complete'),
                      first_state_step=state.get('first_step'),
                      last_state_step=state.get('last_step'),
                      messages=final[1].get('message_count'))
    if error:
        result['log_tail'] = {n: orchestra.read_log(n)[-1500:] for n in procs}
    return result


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--seconds', type=float, default=20.0, help='simulated seconds')
    ap.add_argument('--physics-hz', type=float, default=1000.0)
    ap.add_argument('--control-hz', type=float, default=250.0)
    ap.add_argument('--controller', default='fusion', choices=('fusion', 'pid'))
    ap.add_argument('--profile', metavar='DIR', help='run every node under cProfile into DIR')
    ap.add_argument('--module-path', metavar='DIR',
                    help='run the node modules from this directory (python -m) instead of '
                    'the installed ones, e.g. a copy of the packages before a change')
    ap.add_argument('--layout', default='separate', choices=LAYOUTS,
                    help='five processes, or fsm/planner/controller in one control_container')
    ap.add_argument('--json', metavar='PATH')
    opts = ap.parse_args(argv)
    if opts.profile:
        os.makedirs(opts.profile, exist_ok=True)
        opts.profile = os.path.abspath(opts.profile)
    with DomainLease() as lease, tempfile.TemporaryDirectory() as tmp:
        result = run_stack(lease, tmp, opts.seconds, opts.physics_hz, opts.control_hz,
                           opts.controller, opts.profile, module_path=opts.module_path,
                           layout=opts.layout)
    result['domain_id'] = lease.domain_id
    write_json(opts.json, result)
    print(json.dumps({k: v for k, v in result.items() if k != 'log_tail'}, indent=1))
    if result.get('error'):
        print(result.get('log_tail'), file=sys.stderr)
    return 0 if result.get('rtf') else 1


if __name__ == '__main__':
    sys.exit(main())
