"""Benchmark of the `plant` node alone: real-time factor (simulated seconds per wall second).

Runs the installed executable in a private, loopback-only ROS domain, bounded in time:
- free_run: the plant steps as fast as its steady timer allows (rate_factor 1000) with no peer;
- lockstep: a minimal peer in this process answers every state k with an actuator and a servo
  command tagged k, so the figure includes one DDS round trip per control step.
Both at 1 kHz physics / 250 Hz control, arms folded on the ground. The factor is measured from
the /clock messages this process receives over a wall window after start-up (median of the
window's per-second rates is not used: the factor is total sim time over total wall time).

    python bench/bench_plant_node.py [--seconds 8] [--json out.json]
"""
import argparse
import os
import platform
import sys
import tempfile
import time

import rclpy
from landair_msgs.msg import ActuatorCommand, PlantState, ServoCommand
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock

from landair_common import qos, topics
from landair_common.messages import time_of
from landair_common.process import ManagedProcess, executable_path
from landair_common.testing import DomainLease
from benchio import write_json


def measure(mode, seconds, lease, logdir):
    argv = [executable_path('landair_sim', 'plant'), '--ros-args', '-p', f'stepping:={mode}',
            '-p', 'rate_factor:=1000.0', '-p', 'command_timeout:=0.0']
    proc = ManagedProcess('plant', argv, env=lease.env(),
                          log_path=os.path.join(logdir, f'plant-{mode}.log')).start()
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('bench_plant_node', context=context)
    executor = SingleThreadedExecutor(context=context)
    executor.add_node(node)
    clock = []
    node.create_subscription(Clock, topics.CLOCK, lambda m: clock.append(
        (time.perf_counter(), time_of(m.clock))), qos.CLOCK)
    if mode == 'lockstep':
        act = node.create_publisher(ActuatorCommand, topics.ACTUATOR_COMMAND, qos.COMMAND)
        servo = node.create_publisher(ServoCommand, topics.SERVO_COMMAND, qos.COMMAND)

        def answer(state):
            act.publish(ActuatorCommand(step=state.step, header=state.header, brake=1.0))
            servo.publish(ServoCommand(step=state.step, header=state.header,
                                       fold_target=state.arm_fold_angle,
                                       lock_engage=[True] * 4))
        node.create_subscription(PlantState, topics.PLANT_STATE, answer, qos.STATE)
    try:
        deadline = time.monotonic() + 30.0
        while len(clock) < 50 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        if len(clock) < 50:
            raise RuntimeError(f'plant ({mode}) did not start stepping:\n{proc.read_log()}')
        start = len(clock)
        end_at = time.monotonic() + seconds
        while time.monotonic() < end_at:
            executor.spin_once(timeout_sec=0.01)
        (w0, s0), (w1, s1) = clock[start], clock[-1]
        return (s1 - s0) / (w1 - w0)
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)
        proc.stop()


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--seconds', type=float, default=8.0, help='wall seconds per mode')
    parser.add_argument('--json', help='write the figures to this file')
    args = parser.parse_args(argv)
    if not 1.0 <= args.seconds <= 120.0:
        parser.error('--seconds must be in [1, 120]')
    results = {'machine': f'{platform.node()} {platform.machine()} {os.cpu_count()} cores',
               'python': platform.python_version()}
    with DomainLease() as lease, tempfile.TemporaryDirectory() as logdir:
        lease.apply()   # this process's own node must be in the plant's domain too
        for mode in ('free_run', 'lockstep'):
            results[f'plant_node_rtf_{mode}'] = measure(mode, args.seconds, lease, logdir)
    results['lockstep_over_free_run'] = (results['plant_node_rtf_lockstep']
                                         / results['plant_node_rtf_free_run'])
    print(f"plant node alone, free-run:            {results['plant_node_rtf_free_run']:6.2f} x "
          'real time')
    print(f"plant node + answering peer, lockstep: {results['plant_node_rtf_lockstep']:6.2f} x "
          'real time')
    write_json(args.json, results, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())
