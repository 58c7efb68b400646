"""Two robots in one ROS domain (issue 15): ``run.py --namespaces /fusion /pid`` starts both
controllers' stacks at the same time in one domain, each moved into its namespace
(landair_common.topics.namespace_args), and both complete a short mission.

Checked from the outside: one domain id for both runs; each bag holds exactly its own robot's
topics (every channel under its namespace, /clock and /tf included) and only its own plant's
states (one run_id per bag, two different ones), read with the independent mcap-ros2-support
decoder; every lockstep step of each robot is in its bag (no message of the other robot was
taken for its own: a foreign state would have been counted and ignored, and a shared /clock
would have broken the strictly increasing clock); every process is gone afterwards. A Ctrl-C
to run.py while both robots step ends both runs as interrupted, with a result, a finished bag
and no process left.
"""
import json
import os
import signal
import sys
import time

import pytest
import yaml
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from landair_bringup.metrics import drop_report, read_bag
from landair_bringup.orchestra import pid_alive
from landair_common import topics
from landair_common.process import ManagedProcess
from landair_common.process import run as run_child

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
NAMESPACES = ('/fusion', '/pid')
TARGET_X = 2.0


def _scenario(tmp_path, target_x=TARGET_X, max_sim_s=30.0):
    with open(os.path.join(ROOT, 'config', 'scenarios', 'full_mission.yaml'),
              encoding='utf-8') as f:
        data = yaml.safe_load(f)
    data.update(name='two_robots', kind='driving', controllers=['fusion', 'pid'])
    data['mission'] = [{'goal': 'DRIVE_TO', 'target': [target_x, 0.0], 'speed': 1.0}]
    data['limits'] = {'max_sim_time_s': max_sim_s, 'stall_timeout_s': 60.0, 'tail_s': 0.5}
    path = tmp_path / 'two_robots.yaml'
    path.write_text(yaml.safe_dump(data))
    return path


@pytest.fixture(scope='module')
def together(tmp_path_factory):
    tmp = tmp_path_factory.mktemp('two_robots')
    out = tmp / 'runs'
    proc = run_child([sys.executable, '-m', 'landair_bringup.run', '--scenario',
                      str(_scenario(tmp)), '--out', str(out), '--no-viz', '--namespaces',
                      *NAMESPACES], capture_output=True, text=True, timeout=1200)
    results = {}
    for path in out.glob('*/*/run_result.json'):
        with open(path, encoding='utf-8') as f:
            result = json.load(f)
        results[result['run_id'].split('-')[1]] = result
    return proc, results


def test_both_robots_complete_their_mission_in_one_domain(together):
    proc, results = together
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert sorted(results) == ['fusion', 'pid']
    assert all(r['outcome'] == 'succeeded' for r in results.values()), results
    assert len({r['domain_id'] for r in results.values()}) == 1
    for name, result in results.items():
        data = read_bag(result['bag'])
        x = data.position[-1][0]
        assert abs(x - TARGET_X) < 0.3, f'{name} ended at x = {x:.2f} m'
        report = drop_report(data)
        assert report['missing'] == {} and report['recorder'] == {}, (name, report)
        alive = [n for n, pid in result['pids'].items() if pid_alive(pid)]
        assert alive == [], f'{name}: processes left behind: {alive}'


def test_each_bag_holds_only_its_own_robot(together):
    _, results = together
    run_ids = {}
    for name, result in results.items():
        namespace = '/' + name
        with open(result['bag'], 'rb') as f:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            channels = [ch.topic for ch in reader.get_summary().channels.values()]
            outside = [t for t in channels if topics.default_name(t, namespace) is None]
            assert outside == [], f'{name}: topics of no robot or of the other: {outside}'
            for wanted in (topics.CLOCK, topics.TF, topics.PLANT_STATE, topics.MODE,
                           topics.ACTUATOR_COMMAND, topics.ROBOT_DESCRIPTION):
                assert topics.in_namespace(wanted, namespace) in channels, (name, wanted)
            ids, clock = set(), []
            for _, channel, _, msg in reader.iter_decoded_messages(
                    topics=[topics.in_namespace(topics.PLANT_STATE, namespace),
                            topics.in_namespace(topics.CLOCK, namespace)]):
                if channel.topic.endswith('/clock'):
                    clock.append(msg.clock.sec * 10 ** 9 + msg.clock.nanosec)
                else:
                    ids.add(msg.run_id)
        assert len(ids) == 1, f'{name}: states of several plants: {ids}'
        assert all(b > a for a, b in zip(clock, clock[1:])), f'{name}: /clock not increasing'
        run_ids[name] = ids.pop()
    assert run_ids['fusion'] != run_ids['pid']


def _both_stepping(text):
    """Each robot steps (a progress line with its real-time factor) and its recorder has every
    lockstep topic from step 0 (so the run is past any restart a missed recording start
    causes, and a Ctrl-C now finds a bag to finish)."""
    lines = text.splitlines()
    return all(any(ln.startswith(f'[{ns} ') and 'RTF' in ln for ln in lines)
               and any(ln.startswith(f'[{ns} ') and 'recording every lockstep topic' in ln
                       for ln in lines)
               for ns in NAMESPACES)


def test_ctrl_c_stops_both_robots_with_their_results_and_bags(tmp_path):
    out = tmp_path / 'runs'
    log = tmp_path / 'run.log'
    argv = [sys.executable, '-m', 'landair_bringup.run', '--scenario',
            str(_scenario(tmp_path, target_x=500.0, max_sim_s=900.0)), '--out', str(out),
            '--no-viz',
            '--namespaces', *NAMESPACES]
    with ManagedProcess('run', argv, log_path=str(log)) as proc:
        deadline = time.monotonic() + 600.0
        while not _both_stepping(log.read_text()):
            assert proc.running(), log.read_text()[-3000:]
            assert time.monotonic() < deadline, 'the robots did not start stepping'
            time.sleep(0.5)
        proc.signal(signal.SIGINT)
        status = proc.stop(sigint_timeout=120.0)
    text = log.read_text()
    assert status == 130, text[-3000:]
    results = [json.loads(p.read_text()) for p in out.glob('*/*/run_result.json')]
    assert len(results) == 2, text[-3000:]
    for result in results:
        assert result['outcome'] == 'interrupted', result
        assert [n for n, pid in result['pids'].items() if pid_alive(pid)] == []
        assert result['bag'] and read_bag(result['bag']).t[-1] > 0.0
