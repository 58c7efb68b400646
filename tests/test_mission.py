"""System tests of the whole stack: the real executables as separate processes, orchestrated
without launch, each run in its own private domain, read back from the bag with an independent
reader (mcap + landair_bringup.cdr, definitions from the file).

- The short full mission (tests/support/mission_runs.py: drive, unfold, take off, fly, hover,
  plan, land on a 10 deg slope, fold, drive on) completes with both controllers, and the bag
  shows: the FSM visits DRIVE, TRANSFORM, TAKEOFF, FLYING, HOVERING, TRAJECTORY_PLANNING,
  LANDING in that order; the SPEC section 1 fold order in /landair/joint_states (unfold front
  pair first, fold rear pair first); every lock pin at 1.0 whenever the mode is FLYING, HOVERING
  or TRAJECTORY_PLANNING; the final pitch on the slope within 2 deg of the slope angle; zero
  dropped messages (every lockstep topic has every step, and the recorder's own counts agree).
- Killing one node by its PID mid-run ends the run with an error naming it and a non-zero exit
  status, leaves no process behind (every PID checked) and a readable bag (recovered when the
  recorder itself was killed).
"""
import json
import math
import os
import sys

import pytest
import yaml

from landair_common.process import run as run_child
from landair_bringup.metrics import (MODE_NAMES, drop_report, fold_events,
                                     fold_order_violations, lock_violations, read_bag,
                                     run_metrics)
from landair_bringup.mission import plant_state_subscribers
from landair_bringup.orchestra import RunOutcome, pid_alive
from support.mission_runs import SLOPE_DEG, drive_scenario_file, mission_run

SPEC_ORDER = ['DRIVE', 'TRANSFORM', 'TAKEOFF', 'FLYING', 'HOVERING', 'TRAJECTORY_PLANNING',
              'LANDING']


@pytest.fixture(scope='module', params=['fusion', 'pid'])
def mission(request, tmp_path_factory):
    root = str(tmp_path_factory.getbasetemp() / 'missions')
    run, result = mission_run(request.param, root)
    assert result.bag and os.path.exists(result.bag), f'no bag: {result.error}'
    return run, result, read_bag(result.bag)


def is_subsequence(wanted, seq):
    it = iter(seq)
    return all(any(x == w for x in it) for w in wanted)


def test_mission_completes_and_every_process_is_gone(mission):
    run, result, _ = mission
    assert result.outcome == RunOutcome.SUCCEEDED, result.error
    assert [g.outcome.name for g in result.goals] == ['SUCCEEDED'] * len(run.goals)
    assert result.late_starts == []
    assert set(result.exit_status) == {'record', 'plant', 'fsm', 'planner', 'viz',
                                       'controller'}
    assert all(s == 0 for s in result.exit_status.values()), result.exit_status
    assert result.orphans == []
    assert [n for n, pid in result.pids.items() if pid_alive(pid)] == []
    assert_the_plant_started_in_sequence(result.out_dir, 'separate')


def assert_the_plant_started_in_sequence(out_dir, layout):
    """The plant's state 0 went out when exactly the stack's subscriptions had matched (a
    count too high would have waited start_wait and warned; one too low shows as one more), and
    step 0 waited for the orchestra's ~/start (called once the first goal was accepted)."""
    n = plant_state_subscribers(layout, with_viz=True, recording=True)
    with open(os.path.join(out_dir, 'logs', 'plant.log'), encoding='utf-8') as f:
        log = f.read()
    assert f'state 0 published, {n} subscriptions to /landair/plant_state' in log, log
    assert 'starting anyway' not in log, log
    assert 'paused until ~/start' in log and '~/start: started' in log, log


def test_the_fsm_visits_the_spec_modes_in_order(mission):
    _, _, data = mission
    seq = [MODE_NAMES[m[2]] for m in data.modes]
    assert is_subsequence(SPEC_ORDER, seq), f'modes visited: {sorted(set(seq))}'
    # The mission ends folded on the wheels after driving on.
    assert seq[-1] in ('DRIVE', 'STATIC')
    assert 'DRIVE' in seq[seq.index('LANDING'):], 'it did not drive on after landing'


def test_arms_move_in_the_spec_fold_order(mission):
    _, _, data = mission
    events = fold_events(data)
    assert {e['direction'] for e in events} == {'fold', 'unfold'}, events
    for direction in ('fold', 'unfold'):
        arms = {e['arm'] for e in events if e['direction'] == direction}
        assert arms == {'fl', 'fr', 'rl', 'rr'}, f'{direction}: only {arms} moved'
    assert fold_order_violations(data) == []
    # Unfold before takeoff: the front pair starts first; fold after landing: the rear pair.
    unfold = sorted((e for e in events if e['direction'] == 'unfold'), key=lambda e: e['start'])
    fold = sorted((e for e in events if e['direction'] == 'fold'), key=lambda e: e['start'])
    assert unfold[0]['arm'] in ('fl', 'fr') and fold[0]['arm'] in ('rl', 'rr')


def test_pins_are_engaged_whenever_flying_hovering_or_planning(mission):
    _, _, data = mission
    checked, bad = lock_violations(data)
    assert checked > 250, 'too few joint states in the flight modes'
    assert bad == [], f'{len(bad)} samples with a pin below 1.0, first: {bad[:3]}'


def test_final_pitch_matches_the_slope(mission):
    run, _, data = mission
    m = run_metrics(data, run.kind)
    assert m['landing_found'], m['problems']
    # Facing up the slope the body pitch is minus the slope angle (REP 103, nose up < 0).
    assert abs(-m['final_pitch_deg'] - SLOPE_DEG) < 2.0, m['final_pitch_deg']
    assert m['landing_offset_m'] < 0.3
    assert math.isfinite(m['landing_time_s']) and m['landing_time_s'] > 0


def test_zero_dropped_messages(mission):
    _, _, data = mission
    rep = drop_report(data)
    assert rep['recorder_stats'], 'the recorder stats document is missing from the bag'
    assert rep['missing'] == {}, rep['missing']
    assert rep['recorder'] == {}, rep['recorder']
    steps = data.steps
    n = steps['/landair/plant_state'][-1]
    for topic in ('/landair/mode', '/landair/servo_command', '/landair/planner_status',
                  '/landair/actuator_command'):
        have = set(steps[topic])
        assert have.issuperset(range(0, n)), f'{topic} lacks steps'
    assert n > 5000, f'only {n} steps recorded'


def test_the_bag_does_not_depend_on_load(mission):
    """Issue 14.8 on the whole stack: every count in the bag is a function of the steps run,
    not of the wall time they took. One message per step on every lockstep topic (no re-sent
    PlantState or /clock: a make run bag held ~240 of each), /clock strictly increasing, and
    the FSM's /diagnostics once per simulated second (a wall-time timer made their number
    follow the load)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    _, result, data = mission
    steps = data.steps['/landair/plant_state']
    n = len(steps)
    assert steps == list(range(n)), 'a PlantState step repeated or is missing'
    assert data.counts['/clock'] == n, (data.counts['/clock'], n)
    # Sent once per step: the plant's outputs of step 0 may go out before the recorder matched
    # them (PlantState and /clock are re-sent until answered), the last state may go unanswered.
    for topic in ('/landair/odom', '/landair/imu', '/landair/joint_states',
                  '/landair/servo_feedback', '/landair/mode', '/landair/servo_command',
                  '/landair/planner_status', '/landair/actuator_command'):
        assert n - 1 <= data.counts[topic] <= n, (topic, data.counts[topic], n)
    clock, fsm = [], []
    with open(result.bag, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, msg in reader.iter_decoded_messages(topics=['/clock',
                                                                       '/diagnostics']):
            if channel.topic == '/clock':
                clock.append(msg.clock.sec * 1_000_000_000 + msg.clock.nanosec)
            elif any(st.name == 'landair fsm' for st in msg.status):
                fsm.append(msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9)
    assert all(b > a for a, b in zip(clock, clock[1:])), 'the bag /clock went back or repeated'
    assert fsm == [float(k) for k in range(len(fsm))], fsm
    assert len(fsm) >= int(clock[-1] * 1e-9), (len(fsm), clock[-1])


# (victim, backend, processes of the run): the separate layout's planner, the default
# layout's (control container) recorder and container process
@pytest.mark.parametrize('victim, backend, n_procs', [('planner', 'processes', 6),
                                                      ('record', 'container', 4),
                                                      ('control', 'container', 4)])
def test_killing_a_node_mid_run_fails_naming_it_and_leaves_no_process(tmp_path, victim,
                                                                      backend, n_procs):
    out = tmp_path / 'runs'
    scenario = drive_scenario_file(tmp_path / 'kill.yaml', 'kill_test', 6.0)
    if victim == 'record':
        # Chunks closed every 0.1 s of wall time: the bag keeps the plant's messages before the
        # kill however fast the stack runs (with the default 1 s, a stack at more than 1.5x real
        # time is killed before its first chunk of plant messages closes).
        data = yaml.safe_load(scenario.read_text())
        data['node_parameters'] = {'record': {'max_chunk_interval': 0.1}}
        scenario.write_text(yaml.safe_dump(data))
    proc = run_child(
        [sys.executable, '-m', 'landair_bringup.run', '--scenario',
         str(scenario), '--out', str(out), '--kill', f'{victim}@1.5', '--backend', backend],
        capture_output=True, text=True, timeout=600)
    text = proc.stdout + proc.stderr
    assert proc.returncode == 1, text
    assert f"node '{victim}'" in text and 'killed by signal 9 (SIGKILL)' in text, text
    (run_dir,) = [p for p in out.glob('*/*') if p.is_dir()]
    with open(run_dir / 'run_result.json', encoding='utf-8') as f:
        result = json.load(f)
    assert result['outcome'] == 'node_failed' and result['failed_node'] == victim
    assert len(result['pids']) == n_procs, result['pids']
    alive = [n for n, pid in result['pids'].items() if pid_alive(pid)]
    assert alive == [], f'processes left behind: {alive}'
    assert result['exit_status'][victim] == -9
    assert_the_plant_started_in_sequence(
        result['out_dir'], 'container' if backend == 'container' else 'separate')
    # The others were stopped in order by SIGINT and exited cleanly.
    assert all(s == 0 for n, s in result['exit_status'].items() if n != victim), result
    data = read_bag(result['bag'])
    if victim == 'record':
        # Rebuilt from the .part file: every closed chunk survives, the open one (at most the
        # recorder's max_chunk_interval, 0.1 s of wall time) is lost with the process. The kill
        # comes after the recorder is confirmed recording the plant's topics from step 0.
        assert 'recovered' in text
        assert data.t[0] == 0.0 and data.t[-1] > 0.2, (data.t[0], data.t[-1])
    else:
        # The kill comes when the monitor sees /clock pass 1.5 s, which the plant publishes
        # just before that step's state: the bag may end one control step (4 ms) earlier.
        assert data.t[-1] >= 1.5 - 0.004 - 1e-9, 'the bag does not reach the kill time'
        assert drop_report(data)['missing'] == {}
    with open(out.glob('*/summary.json').__next__(), encoding='utf-8') as f:
        summary = json.load(f)
    assert summary['runs'][0]['success'] is False
