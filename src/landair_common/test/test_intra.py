"""landair_common.intra: the container's in-process delivery, with real rclpy nodes.

Checked against the middleware itself: a local topic creates no reader (the graph counts the
subscriptions), an outside node still receives every publication, nodes that share an outside
topic make one reader and each gets the message taken once, a latched topic reaches a late local
subscriber, and deliveries run breadth first in subscription order, never nested.
"""
import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Int32, String

from landair_common import qos
from landair_common.intra import IntraProcess, LocalPublisher, LocalSubscription
from landair_common.stack_node import StackNode
from landair_common.testing import spin_until


@pytest.fixture
def graph(ros_domain):
    """(context, executor, make(name, intra=None) -> node added to the executor)."""
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_domain.domain_id)
    executor = SingleThreadedExecutor(context=context)
    nodes = []

    def make(name, intra=None, plain=False):
        node = (Node(name, context=context) if plain
                else StackNode(name, context=context, intra=intra))
        executor.add_node(node)
        nodes.append(node)
        return node
    try:
        yield context, executor, make
    finally:
        executor.shutdown()
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown(context=context)


def _two(make, prefix):
    """A bus and two container nodes on it, named prefix_a and prefix_b."""
    bus = IntraProcess()
    return bus, make(f'{prefix}_a', bus), make(f'{prefix}_b', bus)


def test_a_local_topic_is_handed_over_as_the_object_and_still_published(graph):
    _, executor, make = graph
    bus, a, b = _two(make, 'intra')
    outside = make('intra_outside', plain=True)
    pub = a.create_publisher(String, 'landair/intra_local', qos.COMMAND)
    assert isinstance(pub, LocalPublisher)
    got, seen_outside = [], []
    sub = b.create_subscription(String, 'landair/intra_local', got.append, qos.COMMAND)
    assert isinstance(sub, LocalSubscription)
    outside.create_subscription(String, '/landair/intra_local', seen_outside.append, qos.COMMAND)
    # the outside node's reader is the only one: b made none for a topic of the container
    spin_until(executor, lambda: pub.get_subscription_count() == 1, 30.0, 'the outside reader')
    assert outside.count_subscribers('/landair/intra_local') == 1
    msg = String(data='k=1')
    pub.publish(msg)
    assert got == [msg] and got[0] is msg       # delivered within publish, the same object
    spin_until(executor, lambda: seen_outside, 30.0, 'the middleware copy')
    assert seen_outside[0].data == 'k=1' and seen_outside[0] is not msg
    assert bus.local_deliveries == 1


def test_nodes_sharing_an_outside_topic_make_one_reader_and_each_gets_the_take(graph):
    _, executor, make = graph
    bus, a, b = _two(make, 'share')
    source = make('share_source', plain=True)
    pub = source.create_publisher(Int32, '/landair/intra_shared', qos.COMMAND)
    got_a, got_b = [], []
    a.create_subscription(Int32, 'landair/intra_shared', got_a.append, qos.COMMAND)
    handle = b.create_subscription(Int32, 'landair/intra_shared', got_b.append, qos.COMMAND)
    assert isinstance(handle, LocalSubscription)
    spin_until(executor, lambda: pub.get_subscription_count() >= 1, 30.0, 'the shared reader')
    assert source.count_subscribers('/landair/intra_shared') == 1
    for k in range(3):
        pub.publish(Int32(data=k))
    spin_until(executor, lambda: len(got_a) == 3 and len(got_b) == 3, 30.0, 'three messages')
    assert [m.data for m in got_a] == [0, 1, 2]
    assert all(x is y for x, y in zip(got_a, got_b))   # one take, one object for both
    assert bus.shared_deliveries == 3
    # b leaves: a still gets the topic, b no more
    assert b.destroy_subscription(handle)
    pub.publish(Int32(data=3))
    spin_until(executor, lambda: len(got_a) == 4, 30.0, 'the fourth message')
    assert len(got_b) == 3


def test_other_qos_gets_a_reader_of_its_own(graph):
    _, executor, make = graph
    bus, a, b = _two(make, 'qos')
    a.create_subscription(Int32, 'landair/intra_qos', lambda m: None, qos.COMMAND)
    b.create_subscription(Int32, 'landair/intra_qos', lambda m: None, qos.LATCHED)
    assert a.count_subscribers('/landair/intra_qos') == 2


def test_a_latched_local_topic_reaches_a_late_subscriber(graph):
    _, _, make = graph
    bus, a, b = _two(make, 'latch')
    pub = a.create_publisher(String, 'landair/intra_latched', qos.LATCHED)
    first, second = String(data='one'), String(data='two')
    pub.publish(first)
    pub.publish(second)
    got = []
    b.create_subscription(String, 'landair/intra_latched', got.append, qos.LATCHED)
    assert qos.LATCHED.depth >= 2
    assert len(got) == 2 and got[0] is first and got[1] is second


def test_deliveries_run_breadth_first_in_subscription_order_never_nested(graph):
    _, executor, make = graph
    bus = IntraProcess()
    up = make('order_up', bus)
    mid = make('order_mid', bus)
    down = make('order_down', bus)
    source = make('order_source', plain=True)
    out = mid.create_publisher(String, 'landair/intra_mid', qos.COMMAND)
    log, depth = [], [0]

    def entered(name, action=None):
        def cb(msg):
            depth[0] += 1
            log.append((name, msg.data, depth[0]))
            if action is not None:
                action(msg)
            depth[0] -= 1
        return cb
    up.create_subscription(String, 'landair/intra_in', entered('up'), qos.COMMAND)
    mid.create_subscription(String, 'landair/intra_in', entered(
        'mid', lambda m: out.publish(String(data=m.data + '>mid'))), qos.COMMAND)
    down.create_subscription(String, 'landair/intra_mid', entered('down'), qos.COMMAND)
    down.create_subscription(String, 'landair/intra_in', entered('down_in'), qos.COMMAND)
    pub = source.create_publisher(String, '/landair/intra_in', qos.COMMAND)
    spin_until(executor, lambda: pub.get_subscription_count() >= 1, 30.0, 'the reader')
    pub.publish(String(data='s'))
    spin_until(executor, lambda: len(log) == 4, 30.0, 'four deliveries')
    # the shared take reaches up, mid, down_in in creation order; what mid published comes after
    assert log == [('up', 's', 1), ('mid', 's', 1), ('down_in', 's', 1), ('down', 's>mid', 1)]
