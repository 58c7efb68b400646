"""StackNode: no QoS event handlers by default (also on the TimeSource's /clock subscription),
the plant's command inputs with exactly one handler, whose incompatible-QoS warning fires when a
best-effort publisher offers to a reliable command subscription. Private Context, loopback-only
session domain."""
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from std_msgs.msg import Empty

from landair_common import qos, topics
from landair_sim.plant_node import PlantNode
from landair_common.stack_node import StackNode


@pytest.fixture
def context():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)


def test_publishers_and_subscriptions_come_without_event_handlers(context):
    node = StackNode('quiet', context=context,
                     parameter_overrides=[Parameter('use_sim_time', value=True)])
    try:
        pub = node.create_publisher(Empty, '/landair/test_quiet', qos.STATE)
        sub = node.create_subscription(Empty, '/landair/test_quiet', lambda _: None, qos.STATE)
        assert pub.event_handlers == [] and sub.event_handlers == []
        clock_subs = [s for s in node.subscriptions if s.topic_name == topics.CLOCK]
        assert len(clock_subs) == 1 and clock_subs[0].event_handlers == []
        # rclpy's own default, for comparison: two handlers on each
        plain = rclpy.node.Node.create_publisher(node, Empty, '/landair/test_plain', qos.STATE)
        assert len(plain.event_handlers) == 2
    finally:
        node.destroy_node()


def test_the_plant_command_inputs_keep_only_the_incompatible_qos_warning(context):
    node = PlantNode(context=context)
    try:
        handlers = {s.topic_name: len(s.event_handlers) for s in node.subscriptions}
        assert handlers == {topics.ACTUATOR_COMMAND: 1, topics.SERVO_COMMAND: 1,
                            topics.DISTURBANCE: 1}
        assert all(p.event_handlers == [] for p in node.publishers)
    finally:
        node.destroy_node()


def test_the_warning_names_the_topic_and_the_policy(context):
    node = StackNode('warned', context=context)
    peer = rclpy.create_node('best_effort_peer', context=context)
    warnings = []

    class Logger:
        def warning(self, text):
            warnings.append(text)

    node.get_logger = Logger
    topic = '/landair/test_command'
    node.create_subscription(Empty, topic, lambda _: None, qos.COMMAND,
                             event_callbacks=node.incompatible_qos_warning(topic))
    peer.create_publisher(Empty, topic, QoSProfile(
        depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    executor.add_node(peer)
    try:
        deadline = time.monotonic() + 10.0
        while not warnings and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.1)
    finally:
        executor.shutdown()
        peer.destroy_node()
        node.destroy_node()
    assert warnings, 'no incompatible-QoS warning within 10 s'
    assert f"topic '{topic}'" in warnings[0] and 'RELIABILITY' in warnings[0]
