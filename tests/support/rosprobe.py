"""A test-side ROS node in a private context, with deadline-bounded spinning.

Used by system tests to talk to the real executables: subscribe and collect, publish, and spin
until a predicate holds or a deadline passes (TimeoutError naming what was awaited).
"""
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor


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
        deadline = time.monotonic() + timeout
        while True:
            value = predicate()
            if value:
                return value
            if time.monotonic() >= deadline:
                raise TimeoutError(f'timed out after {timeout:g} s waiting for {what}')
            self.executor.spin_once(timeout_sec=0.01)

    def spin_for(self, seconds):
        """Spin for a wall-time budget (used where the absence of something is the check)."""
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self.executor.spin_once(timeout_sec=0.01)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
