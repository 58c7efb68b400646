"""A separate process for the interface round-trip tests.

For every message type named on the command line (``pkg/msg/Name``) it subscribes to
``/echo_in/<Name>`` and republishes each message unchanged on ``/echo_out/<Name>``. With
``--action`` it also serves landair_msgs/action/Mission on ``/echo_mission``: the feedback and the
result carry the goal's fields back so the client can check them. Exits 0 on SIGINT.
"""
import importlib
import signal
import sys

import rclpy
from rclpy.action import ActionServer
from rclpy.executors import ExternalShutdownException
from rclpy.qos import QoSProfile, ReliabilityPolicy


def load_type(name):
    pkg, kind, cls = name.split('/')
    return getattr(importlib.import_module(f'{pkg}.{kind}'), cls)


def main(argv):
    rclpy.init(args=argv)
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    node = rclpy.create_node('landair_echo')
    qos = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    keep = []
    for name in [a for a in argv[1:] if '/' in a]:
        msg_type = load_type(name)
        short = name.split('/')[-1]
        pub = node.create_publisher(msg_type, f'/echo_out/{short}', qos)
        keep.append(node.create_subscription(msg_type, f'/echo_in/{short}', pub.publish, qos))
    if '--action' in argv:
        from landair_msgs.action import Mission

        def execute(handle):
            goal = handle.request
            feedback = Mission.Feedback(mode=goal.type, mode_name=f'echo {goal.type}',
                                        distance_to_target=goal.altitude, elapsed=goal.speed)
            handle.publish_feedback(feedback)
            handle.succeed()
            return Mission.Result(outcome=Mission.Result.SUCCEEDED, reason='echo',
                                  final_mode=goal.type, final_position=goal.target,
                                  elapsed=goal.hover_time)

        keep.append(ActionServer(node, Mission, '/echo_mission', execute))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == '__main__':
    sys.exit(main(sys.argv))
