"""A small stand-in child process for the orchestra tests (test support, not part of the stack).

    standin_node.py NAME [--clock] [--steps TOPIC [--answer-clock]] [--mode] [--rate HZ]
                         [--stop-at N] [--stop-file PATH [--extra N]] [--exit-at N --status S]
                         [--spawn-child] [--ignore-sigint] [--ignore-sigterm]

--clock publishes rosgraph_msgs/Clock t = k / 250 s for k = 0, 1, ... at --rate Hz (a plant's
heartbeat); --steps TOPIC publishes landair_msgs/ActuatorCommand with step = k on TOPIC (a
lockstep participant's answers; with --answer-clock, step k once the /clock of step k came);
--mode publishes one latched landair_msgs/Mode at start. --stop-at N stops publishing after
message N but stays alive (a stall), as does --stop-file PATH once PATH exists (after --extra
more messages); --exit-at N exits with --status after message N. --spawn-child starts a
grandchild (``sleep``) that outlives this process if it is killed (the orchestra must find and
end it). --ignore-sigint / --ignore-sigterm make the stop escalate. Exits 0 on SIGINT otherwise.
Every run is on the ROS_DOMAIN_ID and loopback-only discovery it inherits.
"""
import argparse
import os
import signal
import subprocess
import sys
import time

import rclpy
from landair_msgs.msg import ActuatorCommand, Mode
from rclpy.executors import ExternalShutdownException
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from landair_common import qos, topics
from landair_common.messages import time_msg


def main(argv):
    parser = argparse.ArgumentParser()
    parser.add_argument('name')
    parser.add_argument('--clock', action='store_true')
    parser.add_argument('--steps')
    parser.add_argument('--answer-clock', action='store_true',
                        help='with --steps: publish step k when /clock for step k arrives '
                        '(a lockstep participant), instead of on a timer')
    parser.add_argument('--mode', action='store_true')
    parser.add_argument('--rate', type=float, default=50.0)
    parser.add_argument('--stop-at', type=int)
    parser.add_argument('--stop-file', help='stop publishing --extra messages after this '
                        'file appears (a stall on cue)')
    parser.add_argument('--extra', type=int, default=0)
    parser.add_argument('--exit-at', type=int)
    parser.add_argument('--status', type=int, default=3)
    parser.add_argument('--spawn-child', action='store_true')
    parser.add_argument('--ignore-sigint', action='store_true')
    parser.add_argument('--ignore-sigterm', action='store_true')
    opts = parser.parse_args(argv[1:])
    child = None
    if opts.spawn_child:
        # A grandchild in this session that does not die with its parent.
        child = subprocess.Popen(['sleep', '600'])
        print(f'grandchild {child.pid}', flush=True)
    handlers = SignalHandlerOptions.NO if (opts.ignore_sigint or opts.ignore_sigterm) else None
    rclpy.init(args=argv, signal_handler_options=handlers)
    if opts.ignore_sigint:
        signal.signal(signal.SIGINT, signal.SIG_IGN)
    if opts.ignore_sigterm:
        signal.signal(signal.SIGTERM, signal.SIG_IGN)
    # A test that stops stand-ins which ignore signals waits for this line first: a signal
    # sent before it would end the process by the default action.
    print(f'{opts.name}: signal dispositions set', flush=True)
    node = rclpy.create_node(opts.name)
    pubs = []
    if opts.clock:
        pub = node.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
        pubs.append(lambda k: pub.publish(Clock(clock=time_msg(k / 250.0))))
    if opts.steps:
        pub_s = node.create_publisher(ActuatorCommand, opts.steps, qos.COMMAND)
        if opts.answer_clock:
            def answer(msg):
                if not (opts.stop_file and os.path.exists(opts.stop_file)):
                    k = round((msg.clock.sec + msg.clock.nanosec * 1e-9) * 250.0)
                    pub_s.publish(ActuatorCommand(step=k))
            node.create_subscription(Clock, topics.CLOCK, answer, qos.CLOCK)
        else:
            pubs.append(lambda k: pub_s.publish(ActuatorCommand(step=k)))
    if opts.mode:
        pub_m = node.create_publisher(Mode, topics.MODE, qos.LATCHED)
        pub_m.publish(Mode(mode=Mode.STATIC, name='STATIC'))
    count = [0]
    stop_after = [None]

    def tick():
        k = count[0]
        if opts.exit_at is not None and k > opts.exit_at:
            print(f'{opts.name}: exiting with status {opts.status}', flush=True)
            node.destroy_node()
            rclpy.try_shutdown()
            sys.exit(opts.status)
        if opts.stop_file and stop_after[0] is None and os.path.exists(opts.stop_file):
            stop_after[0] = k + opts.extra
        if opts.stop_at is not None and k > opts.stop_at or (
                stop_after[0] is not None and k >= stop_after[0]):
            return
        for publish in pubs:
            publish(k)
        count[0] += 1
    node.create_timer(1.0 / opts.rate, tick)
    try:
        while True:
            rclpy.spin_once(node, timeout_sec=0.05)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    if child is not None:
        print(f'{opts.name}: leaving grandchild {child.pid} behind', flush=True)
    time.sleep(0)
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
