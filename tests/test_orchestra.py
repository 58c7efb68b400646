"""Orchestra tests with stand-in child processes (tests/support/standin_node.py).

Readiness waits with deadlines, health (a child that exits, is killed by PID or stops
publishing fails the wait with an error naming it), lockstep blame, ordered shutdown with
SIGINT -> SIGTERM -> SIGKILL escalation, no orphan process left (grandchildren included), and
the recorder primed before any publisher exists so the first message is in the bag.
"""
import os
import signal
import sys

import pytest
from landair_msgs.msg import ActuatorCommand, Mode

from landair_bringup.orchestra import (Heartbeat, NodeExited, NodeSpec, NodeStalled,
                                       Orchestra, StackMonitor, pid_alive, ros_node)
from landair_common import qos, topics
from rosgraph_msgs.msg import Clock

STANDIN = os.path.join(os.path.dirname(__file__), 'support', 'standin_node.py')
CLOCK_BEAT = Heartbeat(topics.CLOCK, Clock, qos.CLOCK, clock=True)


def standin(name, *args, beat=None, stop_timeouts=(5.0, 5.0)):
    return NodeSpec(name, (sys.executable, STANDIN, name, *args), heartbeat=beat,
                    stop_timeouts=stop_timeouts)


@pytest.fixture
def make_orchestra(tmp_path, ros_domain):
    made = []

    def make(specs, stall_timeout=3.0, chain=(), stats_path=None):
        mon = StackMonitor(ros_domain.domain_id)
        orch = Orchestra(specs, ros_domain.env(), str(tmp_path / 'logs'), monitor=mon,
                         chain=chain, stall_timeout=stall_timeout, stats_path=stats_path)
        made.append((orch, mon))
        return orch, mon
    try:
        yield make
    finally:
        for orch, mon in made:
            mon.close()
            orch.shutdown()


def all_gone(orch, extra=()):
    pids = list(orch.pids().values()) + list(extra)
    return [p for p in pids if pid_alive(p)]


def grandchild_pid(orch, name):
    for line in orch.read_log(name).splitlines():
        if line.startswith('grandchild '):
            return int(line.split()[1])
    return None


def test_readiness_then_clean_ordered_shutdown(make_orchestra):
    orch, mon = make_orchestra([standin('plant', '--clock', beat=CLOCK_BEAT),
                                standin('fsm', '--mode')])
    orch.start(['plant', 'fsm'])
    orch.spin_until(lambda: mon.mode is not None, 30.0, 'the latched mode')
    orch.spin_until(lambda: mon.sim_time is not None and mon.sim_time > 0.1, 30.0,
                    'the clock to advance')
    assert mon.mode.name == 'STATIC'
    status = orch.shutdown()
    assert status == {'plant': 0, 'fsm': 0}, status
    assert all_gone(orch) == [] and orch.orphans() == []


def test_a_child_that_exits_fails_the_wait_naming_it(make_orchestra):
    orch, _ = make_orchestra([standin('planner', '--clock', '--exit-at', '20', '--status', '3')])
    orch.start(['planner'])
    with pytest.raises(NodeExited) as err:
        orch.spin_until(lambda: False, 60.0, 'something that never comes')
    msg = str(err.value)
    assert err.value.node == 'planner'
    assert "node 'planner'" in msg and 'exited with status 3' in msg, msg
    assert f'pid {orch.pids()["planner"]}' in msg
    assert 'planner: exiting with status 3' in msg, 'log tail missing from the error'


def test_killed_by_pid_mid_run_named_and_no_orphan_left(make_orchestra):
    orch, mon = make_orchestra([standin('plant', '--clock', beat=CLOCK_BEAT),
                                standin('controller', '--clock', '--spawn-child')])
    orch.start(['plant', 'controller'])
    orch.spin_until(lambda: grandchild_pid(orch, 'controller'), 30.0, 'the grandchild')
    orch.spin_until(lambda: mon.sim_time is not None and mon.sim_time > 0.05, 30.0,
                    'the clock')
    grandchild = grandchild_pid(orch, 'controller')
    assert pid_alive(grandchild)
    victim = orch.pids()['controller']
    os.kill(victim, signal.SIGKILL)
    with pytest.raises(NodeExited) as err:
        orch.spin_until(lambda: False, 30.0, 'never')
    assert err.value.node == 'controller'
    assert 'killed by signal 9 (SIGKILL)' in str(err.value)
    # The grandchild outlived its parent; shutdown must find it through the session id.
    assert pid_alive(grandchild)
    orch.shutdown()
    assert grandchild in orch.orphans_killed
    assert all_gone(orch, [grandchild]) == []
    assert orch.orphans() == []


def test_a_silent_node_is_reported_as_stalled(make_orchestra, tmp_path):
    cue = tmp_path / 'stop-viz'
    orch, _ = make_orchestra([standin('viz', '--clock', '--stop-file', str(cue), beat=CLOCK_BEAT)],
                             stall_timeout=1.0)
    orch.start(['viz'])
    orch.wait_heartbeats(['viz'], 30.0)
    cue.write_text('')
    with pytest.raises(NodeStalled) as err:
        orch.spin_until(lambda: False, 60.0, 'never')
    assert err.value.node == 'viz'
    assert "node 'viz' stopped publishing /clock" in str(err.value)
    assert orch.procs['viz'].running(), 'a stall is not an exit'


def test_lockstep_stall_is_blamed_on_the_participant_behind_the_plant(make_orchestra, tmp_path):
    # The controller answers every plant step; on cue it stops, the plant publishes 5 more steps
    # and then waits (as a lockstep plant does): the controller is the one behind.
    cue = tmp_path / 'stop'
    step_beat = Heartbeat(topics.ACTUATOR_COMMAND, ActuatorCommand, qos.COMMAND, step=True)
    orch, mon = make_orchestra(
        [standin('plant', '--clock', '--stop-file', str(cue), '--extra', '5', beat=CLOCK_BEAT),
         standin('controller', '--steps', topics.ACTUATOR_COMMAND, '--answer-clock',
                 '--stop-file', str(cue), beat=step_beat)],
        stall_timeout=1.0, chain=('plant', 'controller'))
    orch.start(['plant', 'controller'])
    orch.wait_heartbeats(['plant', 'controller'], 30.0)
    cue.write_text('')
    with pytest.raises(NodeStalled) as err:
        orch.spin_until(lambda: False, 60.0, 'never')
    plant_step = mon.beats['plant']['last_step']
    ctrl_step = mon.beats['controller']['last_step']
    assert ctrl_step < plant_step
    assert err.value.node == 'controller', str(err.value)
    assert (f'the plant is at step {plant_step}, the last /landair/actuator_command answered '
            f'step {ctrl_step}') in str(err.value)


def test_stop_escalates_sigint_sigterm_sigkill(make_orchestra):
    orch, _ = make_orchestra([
        standin('polite', '--clock'),
        standin('deaf', '--clock', '--ignore-sigint', stop_timeouts=(1.0, 5.0)),
        standin('stubborn', '--clock', '--ignore-sigint', '--ignore-sigterm',
                stop_timeouts=(1.0, 1.0))])
    orch.start(['polite', 'deaf', 'stubborn'])
    # Every stand-in ignores its signals before it is stopped (the CI run of 974166d stopped
    # 'stubborn' while it was still importing rclpy: killed by the SIGINT, status -2).
    names = ('polite', 'deaf', 'stubborn')
    orch.spin_until(lambda: all('signal dispositions set' in orch.read_log(n) for n in names),
                    60.0, 'every stand-in to set its signal dispositions')
    orch.spin_until(lambda: orch.monitor.sim_time, 30.0, 'the stand-ins to publish')
    status = orch.shutdown()
    assert status == {'polite': 0, 'deaf': -signal.SIGTERM, 'stubborn': -signal.SIGKILL}
    assert all_gone(orch) == []


def test_spin_until_times_out_with_what_it_waited_for(make_orchestra):
    orch, _ = make_orchestra([])
    with pytest.raises(TimeoutError, match='waiting for the answer to everything'):
        orch.spin_until(lambda: False, 0.2, 'the answer to everything')


def test_primed_recorder_is_subscribed_before_the_publishers_exist(make_orchestra, tmp_path):
    """The recorder subscribes (with the role QoS) before any stack node starts; the announcers
    are gone afterwards. A latched message the new node published once at start-up, before DDS
    matched it with the recorder, is still recorded (transient local), and the clock stream is
    recorded without a gap from its first recorded message on."""
    bag = str(tmp_path / 'primed.mcap')
    stats = str(tmp_path / 'stats.json')
    orch, mon = make_orchestra([
        ros_node('record', 'landair_sim', 'record', stop_timeouts=(30.0, 5.0), extra_args=(
            '--output', bag, '--stats', stats, '--stats-interval', '0.1')),
        standin('plant', '--clock', '--mode', '--rate', '200', beat=CLOCK_BEAT)],
        stats_path=stats)
    primed = {topics.CLOCK: (Clock, qos.CLOCK), topics.MODE: (Mode, qos.LATCHED)}
    orch.prime_recorder(30.0, primed)
    assert mon.subscribed_by('record', list(primed)) == []
    assert mon.node.get_publishers_info_by_topic(topics.MODE) == [], 'announcers not removed'
    orch.start(['plant'])
    orch.spin_until(lambda: orch.recording_stats().get(topics.CLOCK, {}).get('received', 0)
                    > 100, 60.0, 'the recorder to receive 100 clock messages')
    status = orch.shutdown()
    assert status['record'] == 0, orch.read_log('record')
    clock, modes = _read(bag)
    assert [m.name for m in modes] == ['STATIC'], 'the latched start-up message is missing'
    steps = [round(t * 250) for t in clock]
    assert len(steps) > 100
    assert steps == list(range(steps[0], steps[0] + len(steps))), 'a clock message is missing'


def _read(bag):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    clock, modes = [], []
    with open(bag, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for _, channel, _, m in reader.iter_decoded_messages():
            if channel.topic == topics.CLOCK:
                clock.append(m.clock.sec + m.clock.nanosec * 1e-9)
            elif channel.topic == topics.MODE:
                modes.append(m)
    return clock, modes
