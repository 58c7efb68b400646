"""A test-side ROS node in a private context, with deadline-bounded spinning.

Used by system tests to talk to the real executables: subscribe and collect, publish, and spin
until a predicate holds or a deadline passes (TimeoutError naming what was awaited).
"""

import rclpy
from rclpy.executors import SingleThreadedExecutor
from landair_common.testing import spin_for, spin_until


class Probe:
    def __init__(self, name='probe'):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.received = {}

    def collect(self, msg_type, topic, qos, callback=None):
        """Subscribe; messages are appended to self.received[topic] (and passed to callback)."""
        box = self.received.setdefault(topic, [])

        def on_msg(msg):
            box.append(msg)
            if callback is not None:
                callback(msg)
        self.node.create_subscription(msg_type, topic, on_msg, qos)
        return box

    def spin_until(self, predicate, timeout, what):
        return spin_until(self.executor, predicate, timeout, what)

    def spin_for(self, seconds):
        """Spin for a wall-time budget (where the absence of something is the check)."""
        spin_for(self.executor, seconds)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
