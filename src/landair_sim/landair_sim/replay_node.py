"""``replay``: plays a landair MCAP recording back onto ROS topics (ROS adapter of bag_reader.py).

    replay BAG [--rate R] [--loop] [--topics T ...] [--start-offset S] [--no-clock]
               [--wait-for-subscribers N] [--wait-timeout S] [--queue-depth N]

Messages are published as the recorded CDR bytes, in log-time order (ties in file order), each
at ``(log_time - first) / rate`` after the start, so relative timing is kept. /clock is
published from the log times (before the first message of every new log time), unless
``--no-clock``; the recorded /clock channel is then not replayed separately. Each topic gets the
recorded publishers' reliability and durability (``offered_qos_profiles`` channel metadata), so
latched topics such as /landair/mode are republished transient-local (depth 1) and reach late
subscribers. With ``--start-offset`` the last sample of every latched topic before the offset
is published first. ``--loop`` plays again from the start (the clock jumps back, as rosbag2's).

A damaged, truncated or unfinished file gives an error naming it and the ``recover`` command,
exit status 2, never a traceback; so does a selected topic that is not in the file.
"""
import argparse
import signal
import sys
import threading
import time

import rclpy
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.utilities import remove_ros_args
from rosgraph_msgs.msg import Clock

from landair_common import loopback
from landair_common import topics as stack_topics
from landair_sim.bag_reader import BagError, BagReader, ReplaySchedule
from landair_sim.msgdefs import DefinitionError, import_type
from landair_sim.recorder import clock_cdr
from landair_sim.tool_signals import ToolSignals

NODE_NAME = 'replay'
ACK_TIMEOUT = 5.0


class ReplayError(Exception):
    """Bad replay request (parameter out of range, nothing playable)."""


def publisher_qos(channel, depth):
    """QoS to republish ``channel`` (ChannelInfo): the recorded reliability and durability.

    Latched (all recorded publishers transient local): depth 1, so a late subscriber gets the
    last sample as from the original publisher. Otherwise keep-last ``depth``.
    """
    offered = channel.offered_qos
    reliable = not offered or all(q['reliability'] == 'reliable' for q in offered)
    latched = channel.latched
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST, depth=1 if latched else depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


class ReplayNode(Node):
    """Publishers for the selected channels of one recording, and the play loop."""

    def __init__(self, bag, topics=None, rate=1.0, loop=False, start_offset=0.0,
                 publish_clock=True, queue_depth=1000, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        if not (0.0 < rate <= 1000.0):
            raise ReplayError(f'rate {rate!r} must be in (0, 1000]')
        if not (1 <= queue_depth <= 1_000_000):
            raise ReplayError(f'queue_depth {queue_depth!r} must be in [1, 1000000]')
        duration = (bag.end_time - bag.start_time) * 1e-9
        if not (0.0 <= start_offset <= duration):
            raise ReplayError(f'start_offset {start_offset!r} s must be in [0, {duration:g}] '
                              '(the recording\'s duration)')
        self.bag = bag
        self.rate = rate
        self.loop = loop
        self.publish_clock = publish_clock
        self.start_time = bag.start_time + int(round(start_offset * 1e9))
        self.stop_requested = threading.Event()
        self.published = {}
        channels = bag.select(topics)
        if publish_clock:
            channels = [c for c in channels if c.topic != stack_topics.CLOCK]
        self.publishers_by_channel = {}
        for ch in channels:
            try:
                msg_type = import_type(ch.type)
            except DefinitionError as exc:
                self.get_logger().warning(f'not replaying {ch.topic}: {exc}')
                continue
            self.publishers_by_channel[ch.id] = self.create_publisher(
                msg_type, ch.topic, publisher_qos(ch, queue_depth))
            self.published[ch.topic] = 0
        if not self.publishers_by_channel:
            raise ReplayError(f'nothing to replay from {bag.path}: no selected topic has an '
                              'importable message type')
        self.channels = [c for c in channels if c.id in self.publishers_by_channel]
        self.clock_publisher = None
        if publish_clock:
            self.clock_publisher = self.create_publisher(Clock, stack_topics.CLOCK, QoSProfile(
                history=HistoryPolicy.KEEP_LAST, depth=queue_depth,
                reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.VOLATILE))
        self.clock_count = 0

    def wait_for_subscribers(self, count, timeout):
        """Wait (bounded by ``timeout`` s) until every topic publisher has ``count`` matched
        subscriptions. Returns True when they have."""
        if count <= 0:
            return True
        deadline = time.monotonic() + timeout
        # The clock too: a subscriber on simulation time must not miss the first ticks.
        pubs = [*self.publishers_by_channel.values(), *filter(None, [self.clock_publisher])]
        while not self.stop_requested.is_set():
            missing = [p.topic_name for p in pubs if p.get_subscription_count() < count]
            if not missing:
                return True
            if time.monotonic() >= deadline:
                self.get_logger().warning(
                    f'after {timeout:g} s, fewer than {count} subscriber(s) on: '
                    f'{", ".join(missing)}; playing anyway')
                return False
            self.stop_requested.wait(0.01)
        return False

    def _sleep_until(self, wall):
        while not self.stop_requested.is_set():
            remaining = wall - time.monotonic()
            if remaining <= 0:
                return True
            self.stop_requested.wait(min(remaining, 0.05))
        return False

    def _publish(self, channel_id, topic, data):
        self.publishers_by_channel[channel_id].publish(data)
        self.published[topic] += 1

    def _publish_clock(self, log_time):
        if self.clock_publisher is not None:
            self.clock_publisher.publish(clock_cdr(log_time))
            self.clock_count += 1

    def play_once(self):
        """Play the selection once from the start offset; returns False if stopped."""
        topics = [c.topic for c in self.channels]
        latched = [c for c in self.channels if c.latched]
        last_clock = None
        if self.start_time > self.bag.start_time and latched:
            restored = self.bag.last_before(latched, self.start_time)
            if restored:
                self._publish_clock(self.start_time)
                last_clock = self.start_time
            for cid, (_log, _pub, data) in restored.items():
                self._publish(cid, self.bag.channels[cid].topic, data)
        schedule = None
        for ch, log, _pub, data in self.bag.messages(topics, start_time=self.start_time):
            if schedule is None:
                schedule = ReplaySchedule(self.rate, log, time.monotonic())
            if not self._sleep_until(schedule.wall_time(log)):
                return False
            if last_clock is None or log > last_clock:
                self._publish_clock(log)
                last_clock = log
            self._publish(ch.id, ch.topic, data)
        return not self.stop_requested.is_set()

    def play(self):
        while self.play_once() and self.loop:
            self.get_logger().info('loop: playing again from the start')
        self.wait_acked()

    def wait_acked(self):
        """Let reliable subscribers acknowledge everything before the publishers go away."""
        timeout = Duration(seconds=ACK_TIMEOUT)
        for pub in [*self.publishers_by_channel.values(), self.clock_publisher]:
            if pub is not None:
                pub.wait_for_all_acked(timeout)


def build_parser():
    parser = argparse.ArgumentParser(
        prog='replay', description='Play a landair MCAP recording back onto its ROS topics, '
        'with /clock from the recorded log times.',
        epilog='topics: publishes every recorded topic of BAG (or those of --topics) as the '
        'recorded CDR bytes, with the recorded publishers\' reliability and durability '
        '(latched topics transient local, depth 1; others keep-last --queue-depth), and '
        '/clock (rosgraph_msgs/msg/Clock, reliable, volatile) from the log times unless '
        '--no-clock. No ROS parameters.')
    parser.add_argument('bag', help='MCAP file or rosbag2-style folder')
    parser.add_argument('--rate', type=float, default=1.0, help='speed factor (0, 1000]')
    parser.add_argument('--loop', action='store_true', help='play again and again')
    parser.add_argument('--topics', nargs='+', metavar='TOPIC', help='replay only these')
    parser.add_argument('--start-offset', type=float, default=0.0, metavar='S',
                        help='skip the first S seconds of log time')
    parser.add_argument('--no-clock', action='store_true',
                        help='do not publish /clock (replay a recorded /clock channel instead)')
    parser.add_argument('--wait-for-subscribers', type=int, default=0, metavar='N',
                        help='before playing, wait until every topic has N subscribers')
    parser.add_argument('--wait-timeout', type=float, default=30.0, metavar='S',
                        help='bound of that wait (then play anyway)')
    parser.add_argument('--queue-depth', type=int, default=1000, metavar='N',
                        help='history depth of the (volatile) publishers')
    return parser


def main(args=None):
    argv = sys.argv if args is None else ['replay', *args]
    opts = build_parser().parse_args(remove_ros_args(argv)[1:])
    try:
        bag = BagReader(opts.bag)
    except BagError as exc:
        print(f'replay: error: {exc}', file=sys.stderr)
        return 2
    loopback.apply_default()
    try:
        rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:   # noqa: B902 - rcl's RCLError: bad --ros-args
        bag.close()
        print(f"replay: error: rclpy.init refused the arguments: {' '.join(str(exc).split())}",
              file=sys.stderr)
        return 2
    node = None
    status = 0
    signals = ToolSignals((signal.SIGINT, signal.SIGTERM))
    try:
        node = ReplayNode(bag, opts.topics, opts.rate, opts.loop, opts.start_offset,
                          not opts.no_clock, opts.queue_depth)
        stop = node.stop_requested

        def on_signal(signum, _frame):
            stop.set()
        signals.catch(on_signal)
        node.get_logger().info(
            f'replaying {bag.path} at rate {opts.rate:g}: {len(node.channels)} topic(s), '
            f'{sum(c.message_count for c in node.channels)} messages')
        node.wait_for_subscribers(opts.wait_for_subscribers, opts.wait_timeout)
        node.play()
        for topic, n in sorted(node.published.items()):
            node.get_logger().info(f'{topic}: published {n}')
        if node.clock_publisher is not None:
            node.get_logger().info(f'{stack_topics.CLOCK}: published {node.clock_count}')
    except (BagError, ReplayError) as exc:
        print(f'replay: error: {exc}', file=sys.stderr)
        status = 2
    finally:
        signals.ignore()
        bag.close()
        signals.close(node)
    return status


if __name__ == '__main__':
    sys.exit(main())
