"""Every landair_msgs interface round-trips between two separate processes over DDS.

A separate echo process (tests/support/echo_node.py) republishes what it receives; every field
of every message is set to a distinct non-default value, so a field that is lost or mangled on the
way fails the comparison. The Mission action goes through an action server in the other process.
"""
import os
import sys
import time

import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.qos import QoSProfile, ReliabilityPolicy

from landair_common.process import ManagedProcess, wait_until
from support.fill import fill

import landair_msgs.msg as lm
from landair_msgs.action import Mission

MESSAGES = ['PlantState', 'ActuatorCommand', 'ServoCommand', 'ServoFeedback', 'Mode',
            'JerkSegment', 'Trajectory', 'PlannerStatus']
HERE = os.path.dirname(os.path.abspath(__file__))


def test_every_message_file_is_covered():
    msg_dir = os.path.join(HERE, '..', 'src', 'landair_msgs', 'msg')
    names = sorted(f[:-4] for f in os.listdir(msg_dir) if f.endswith('.msg'))
    assert names == sorted(MESSAGES)


@pytest.fixture(scope='module')
def echo(tmp_path_factory, ros_domain):
    log = tmp_path_factory.mktemp('echo') / 'echo.log'
    argv = [sys.executable, os.path.join(HERE, 'support', 'echo_node.py'), '--action']
    argv += [f'landair_msgs/msg/{m}' for m in MESSAGES]
    proc = ManagedProcess('echo', argv, env=ros_domain.env(), log_path=str(log)).start()
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('interface_test', context=context)
    executor = rclpy.executors.SingleThreadedExecutor(context=context)
    executor.add_node(node)
    try:
        yield proc, node, executor
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        status = proc.stop()
        assert status == 0, f'echo process exited with {status}:\n{proc.read_log()}'


def spin_until(executor, predicate, timeout, what):
    def step():
        executor.spin_once(timeout_sec=0.02)
        return predicate()
    return wait_until(step, timeout, what, interval=0.0)


@pytest.mark.parametrize('name', MESSAGES)
def test_message_round_trip(echo, name):
    proc, node, executor = echo
    msg_type = getattr(lm, name)
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    received = []
    sub = node.create_subscription(msg_type, f'/echo_out/{name}', received.append, qos)
    pub = node.create_publisher(msg_type, f'/echo_in/{name}', qos)
    sent = fill(msg_type(), seed=len(name))
    assert sent != msg_type(), 'the filled message must differ from the default one'
    try:
        spin_until(executor, lambda: pub.get_subscription_count() and sub.get_publisher_count(),
                   20.0, f'the echo process to connect on {name}')
        # Matched is not yet delivered-to on both sides: publish again until one comes back.
        deadline = time.monotonic() + 20.0
        while not received and time.monotonic() < deadline:
            pub.publish(sent)
            for _ in range(25):
                executor.spin_once(timeout_sec=0.02)
                if received:
                    break
        assert proc.running(), proc.read_log()
        assert received, f'no {name} came back from the echo process'
        assert received[0] == sent
    finally:
        node.destroy_subscription(sub)
        node.destroy_publisher(pub)


def test_mission_action_round_trip(echo):
    proc, node, executor = echo
    client = ActionClient(node, Mission, '/echo_mission')
    goal = fill(Mission.Goal(), seed=3)
    feedback = []
    try:
        spin_until(executor, lambda: client.server_is_ready(), 20.0, 'the echo action server')
        send = client.send_goal_async(goal, feedback_callback=lambda fb: feedback.append(fb))
        spin_until(executor, send.done, 20.0, 'goal acceptance')
        handle = send.result()
        assert handle.accepted
        result_future = handle.get_result_async()
        spin_until(executor, result_future.done, 20.0, 'the action result')
        result = result_future.result().result
        assert result.outcome == Mission.Result.SUCCEEDED
        assert result.final_mode == goal.type
        assert result.final_position == goal.target
        assert result.elapsed == goal.hover_time
        spin_until(executor, lambda: feedback, 5.0, 'action feedback')
        fb = feedback[0].feedback
        assert (fb.mode, fb.distance_to_target, fb.elapsed) == (goal.type, goal.altitude,
                                                                goal.speed)
    finally:
        client.destroy()
