"""``replay`` (installed entry point) against a recording with known content.

The recording is written with McapRecorder: PlantState and Odometry every 10 ms, a latched Mode
at three instants, a recorded /clock channel. A subscriber in this process (raw subscriptions,
reliable, keep-all) receives what a real ``replay`` process publishes:

- at rate 1 and at rate 5, every topic delivers exactly the recorded bytes, in recorded order;
  /clock carries exactly the distinct recorded log times in increasing order (so the recorded
  /clock channel is not replayed on top of it);
- the replayed Mode publisher is transient local and reliable, PlantState volatile, as the
  recorded ``offered_qos_profiles`` say; a topic selection publishes only those topics;
- with a start offset, the latched Mode that was in force at the offset comes first;
- a truncated, unfinished or non-MCAP file, a missing file, an unknown topic and a bad rate
  give an error message (with the hint to run recover where it helps), exit status 2 and no
  traceback.
The schedule itself (when each message is due) is checked as arithmetic, not by timing.
"""
import signal

import pytest
import rclpy
from landair_common.process import run as run_child
from landair_msgs.msg import Mode, PlantState
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock

from landair_common import topics
from landair_sim.bag_reader import ReplaySchedule
from landair_sim.msgdefs import DefinitionSource
from landair_common.process import ManagedProcess, executable_path, wait_until
from landair_sim.recorder import (McapRecorder, RecorderConfig, clock_cdr, qos_yaml,
                                  resolve_output)
from landair_sim.replay_node import main as replay_main

MS = 1_000_000
N = 60
MODE_TIMES = (0, 250 * MS, 500 * MS)
VOLATILE = {'history': 'unknown', 'depth': 0, 'reliability': 'reliable',
            'durability': 'volatile', 'deadline': {'sec': 0, 'nsec': 0},
            'lifespan': {'sec': 0, 'nsec': 0}, 'liveliness': 'automatic',
            'liveliness_lease_duration': {'sec': 0, 'nsec': 0},
            'avoid_ros_namespace_conventions': False}
LATCHED = dict(VOLATILE, durability='transient_local')


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    """Path and {topic: [(log_time, bytes)]} of the reference recording (0.6 s long)."""
    defs = DefinitionSource()
    rec = McapRecorder(resolve_output(str(tmp_path_factory.mktemp('bag') / 'ref.mcap')),
                       RecorderConfig(chunk_size=8192))
    chans = {}
    for topic, name, offered in ((topics.PLANT_STATE, 'landair_msgs/msg/PlantState', VOLATILE),
                                 (topics.ODOM, 'nav_msgs/msg/Odometry', VOLATILE),
                                 (topics.MODE, 'landair_msgs/msg/Mode', LATCHED),
                                 (topics.CLOCK, 'rosgraph_msgs/msg/Clock', VOLATILE)):
        chans[topic] = rec.add_channel(topic, name, defs.full_text(name), qos_yaml([offered]))
    content = {t: [] for t in chans}

    def put(topic, t, data):
        rec.write(chans[topic].id, data, t, t)
        content[topic].append((t, data))
    for k in range(N):
        t = (k * 10 + 5) * MS
        if t - 5 * MS in MODE_TIMES:
            i = MODE_TIMES.index(t - 5 * MS)
            put(topics.MODE, t - 5 * MS, serialize_message(Mode(step=k, name=f'MODE{i}')))
        put(topics.CLOCK, t, clock_cdr(t))
        state = PlantState(step=k)
        state.pose.position.x = 0.1 * k
        put(topics.PLANT_STATE, t, serialize_message(state))
        odom = Odometry()
        odom.twist.twist.linear.x = -0.5 * k
        put(topics.ODOM, t, serialize_message(odom))
    rec.close({})
    return rec.paths.final, content


@pytest.fixture
def ros(ros_domain):
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('replay_probe', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def subscribe(node, names):
    got = {t: [] for t in names}
    for topic in names:
        cls = {topics.PLANT_STATE: PlantState, topics.ODOM: Odometry, topics.MODE: Mode,
               topics.CLOCK: Clock}[topic]
        profile = QoSProfile(
            history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
            durability=(DurabilityPolicy.TRANSIENT_LOCAL if topic == topics.MODE
                        else DurabilityPolicy.VOLATILE))
        node.create_subscription(cls, topic, got[topic].append, profile, raw=True)
    return got


def start_replay(tmp_path, env, *args):
    return ManagedProcess('replay', [executable_path('landair_sim', 'replay'), *args], env=env,
                          cwd=str(tmp_path), log_path=str(tmp_path / 'replay.log')).start()


def spin_until_exit(executor, proc, done, timeout=60.0):
    wait_until(lambda: executor.spin_once(timeout_sec=0.01) or (
        proc.poll() is not None and done()), timeout, 'replay to finish and deliver', 0)
    assert proc.poll() == 0, proc.read_log()


def test_schedule_is_relative_log_time_over_rate():
    s = ReplaySchedule(1.0, 5 * MS, 100.0)
    assert s.wall_time(5 * MS) == 100.0
    assert s.wall_time(1005 * MS) == pytest.approx(101.0, abs=1e-12)
    fast = ReplaySchedule(4.0, 0, 0.0)
    assert fast.wall_time(2_000 * MS) == pytest.approx(0.5, abs=1e-12)
    for bad in (0.0, -1.0, 1e4):
        with pytest.raises(ValueError, match='rate'):
            ReplaySchedule(bad, 0, 0.0)


@pytest.mark.parametrize('rate', [1.0, 5.0])
def test_replay_delivers_the_recording(bag, ros, tmp_path, ros_domain, rate):
    path, content = bag
    node, executor = ros
    proc = start_replay(tmp_path, ros_domain.env(), path, '--rate', str(rate),
                        '--wait-for-subscribers', '1', '--wait-timeout', '60')
    try:
        # While replay waits for its subscribers, its publishers show the recorded QoS.
        wait_until(lambda: node.get_publishers_info_by_topic(topics.MODE)
                   and node.get_publishers_info_by_topic(topics.ODOM) or not proc.running(),
                   60.0, 'the replay publishers')
        assert proc.running(), proc.read_log()
        mode_qos = node.get_publishers_info_by_topic(topics.MODE)[0].qos_profile
        state_qos = node.get_publishers_info_by_topic(topics.ODOM)[0].qos_profile
        assert mode_qos.durability == DurabilityPolicy.TRANSIENT_LOCAL
        assert mode_qos.reliability == ReliabilityPolicy.RELIABLE
        assert state_qos.durability == DurabilityPolicy.VOLATILE
        got = subscribe(node, [topics.PLANT_STATE, topics.ODOM, topics.MODE, topics.CLOCK])
        expected = {t: [d for _, d in content[t]] for t in (topics.PLANT_STATE, topics.ODOM,
                                                            topics.MODE)}
        log_times = sorted({t for topic in expected for t, _ in content[topic]})
        expected[topics.CLOCK] = [clock_cdr(t) for t in log_times]
        spin_until_exit(executor, proc, lambda: all(
            len(got[t]) >= len(expected[t]) for t in expected))
    finally:
        proc.stop()
    for topic, data in expected.items():
        assert got[topic] == data, topic


def test_selection_and_start_offset(bag, ros, tmp_path, ros_domain):
    path, content = bag
    node, executor = ros
    proc = start_replay(tmp_path, ros_domain.env(), path, '--topics', topics.MODE,
                        topics.PLANT_STATE, '--start-offset', '0.3', '--rate', '3',
                        '--wait-for-subscribers', '1', '--wait-timeout', '60')
    try:
        wait_until(lambda: node.get_publishers_info_by_topic(topics.PLANT_STATE)
                   or not proc.running(), 60.0, 'the replay publishers')
        assert proc.running(), proc.read_log()
        got = subscribe(node, [topics.PLANT_STATE, topics.MODE, topics.CLOCK, topics.ODOM])
        start = min(t for c in content.values() for t, _ in c) + 300 * MS
        states = [d for t, d in content[topics.PLANT_STATE] if t >= start]
        # The Mode in force at the offset (logged at 0.25 s) first, then the one at 0.5 s.
        modes = [content[topics.MODE][1][1], content[topics.MODE][2][1]]
        spin_until_exit(executor, proc, lambda: len(got[topics.PLANT_STATE]) >= len(states)
                        and len(got[topics.MODE]) >= 2)
    finally:
        proc.stop()
    assert got[topics.PLANT_STATE] == states
    assert got[topics.MODE] == modes
    # Not selected: replay has no publisher for it (it would have waited for this subscriber
    # and had every message acknowledged before exiting).
    assert got[topics.ODOM] == [] and '2 topic(s)' in proc.read_log()


def test_loop_repeats_until_sigint(bag, ros, tmp_path, ros_domain):
    path, content = bag
    node, executor = ros
    proc = start_replay(tmp_path, ros_domain.env(), path, '--loop', '--rate', '5', '--topics',
                        topics.PLANT_STATE, '--wait-for-subscribers', '1', '--wait-timeout', '60')
    states = [d for _, d in content[topics.PLANT_STATE]]
    try:
        got = subscribe(node, [topics.PLANT_STATE, topics.CLOCK])
        wait_until(lambda: executor.spin_once(timeout_sec=0.01) or len(
            got[topics.PLANT_STATE]) >= 2 * len(states) or not proc.running(), 60.0,
            'two passes of the recording', 0)
        assert proc.running(), proc.read_log()
        proc.signal(signal.SIGINT)
        wait_until(lambda: proc.poll() is not None, 20.0, 'replay to exit on SIGINT')
        assert proc.poll() == 0, proc.read_log()
    finally:
        proc.stop()
    n = len(got[topics.PLANT_STATE])
    assert got[topics.PLANT_STATE] == (states * (n // len(states) + 1))[:n]


def test_truncated_file_gives_a_clear_error_and_exit_2(bag, tmp_path, ros_domain):
    path, _ = bag
    data = open(path, 'rb').read()
    cut = tmp_path / 'cut.mcap'
    cut.write_bytes(data[:len(data) // 2])
    done = run_child([executable_path('landair_sim', 'replay'), str(cut)],
                     capture_output=True, text=True, timeout=60, env=ros_domain.env())
    assert done.returncode == 2
    assert f'recover {cut}' in done.stderr and 'Traceback' not in done.stderr + done.stdout


@pytest.mark.parametrize('case,needle', [
    ('part', 'unfinished recording'), ('text', 'not an MCAP file'), ('missing', 'cannot read'),
    ('topic', '/landair/nope'), ('rate', 'rate'), ('offset', 'start_offset')])
def test_bad_input_is_reported(bag, tmp_path, capsys, case, needle):
    path, _ = bag
    args = [path]
    if case == 'part':
        part = tmp_path / 'x.mcap.part'
        part.write_bytes(open(path, 'rb').read())
        args = [str(part)]
    elif case == 'text':
        (tmp_path / 'x.mcap').write_text('hello')
        args = [str(tmp_path / 'x.mcap')]
    elif case == 'missing':
        args = [str(tmp_path / 'missing.mcap')]
    elif case == 'topic':
        args = [path, '--topics', '/landair/nope']
    elif case == 'rate':
        args = [path, '--rate', '0']
    elif case == 'offset':
        args = [path, '--start-offset', '99']
    assert replay_main(args) == 2
    err = capsys.readouterr().err
    assert needle in err and 'Traceback' not in err
