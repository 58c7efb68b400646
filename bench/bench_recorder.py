"""Benchmark of the landair recorder: throughput and the highest rate it holds with zero drops.

    python bench/bench_recorder.py [--rates 250 500 1000 ...] [--seconds 3] [--json PATH]

1. Writer alone (no ROS): McapRecorder.write of the stack's message mix, per compression:
   messages/s, MB/s of message data, µs per message, compressed size ratio.
2. End to end: for every rate (control steps per second) a fresh ``record`` process (installed
   entry point, own DomainLease, loopback only) records the stack's mix published from this
   process for ``--seconds``: per step PlantState, Odometry, Imu, JointState, ServoFeedback,
   ActuatorCommand, ServoCommand, Mode (latched), PlannerStatus and /clock. The recorder's final
   stats give received counts per topic; a level "holds" when every topic's count equals the
   published count (zero drops, zero middleware losses) and the publisher kept the rate.
   Reported: messages/s and MB/s recorded, the recorder's CPU time per message, queue depth.

Bounded: at most 12 rates, at most 10 s each, every wait has a deadline; children are stopped
by PID. Prints the figures; ``--json PATH`` writes them.
"""
import argparse
import json
import os
import struct
import sys
import tempfile
import time

from landair_common.process import ManagedProcess, executable_path, wait_until
from landair_common.testing import DomainLease
from benchio import write_json

MAX_LEVELS = 12
MAX_SECONDS = 10.0


def stack_mix():
    """[(topic, msg class, qos, serialized template bytes)] of one control step."""
    from landair_msgs.msg import (ActuatorCommand, Mode, PlannerStatus, PlantState,
                                  ServoCommand, ServoFeedback)
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import Imu, JointState

    from landair_common import qos, topics
    js = JointState(name=[f'arm_{c}_fold' for c in ('fl', 'fr', 'rl', 'rr')]
                    + [f'arm_{c}_lock' for c in ('fl', 'fr', 'rl', 'rr')]
                    + [f'wheel_{c}' for c in ('fl', 'fr', 'rl', 'rr')]
                    + ['steer_fl', 'steer_fr'])
    js.position = [0.1] * 14
    js.velocity = [0.2] * 14
    js.effort = [0.3] * 14
    mix = [
        (topics.CLOCK, Clock, qos.CLOCK, Clock()),
        (topics.PLANT_STATE, PlantState, qos.STATE, PlantState()),
        (topics.ODOM, Odometry, qos.STATE, Odometry()),
        (topics.IMU, Imu, qos.STATE, Imu()),
        (topics.JOINT_STATES, JointState, qos.STATE, js),
        (topics.SERVO_FEEDBACK, ServoFeedback, qos.STATE, ServoFeedback()),
        (topics.ACTUATOR_COMMAND, ActuatorCommand, qos.COMMAND, ActuatorCommand()),
        (topics.SERVO_COMMAND, ServoCommand, qos.COMMAND, ServoCommand()),
        (topics.MODE, Mode, qos.LATCHED, Mode(name='HOVERING')),
        (topics.PLANNER_STATUS, PlannerStatus, qos.STATE, PlannerStatus(reason='ok')),
    ]
    out = []
    for topic, cls, profile, msg in mix:
        if hasattr(msg, 'header'):
            msg.header.frame_id = 'odom'
        out.append((topic, cls, profile, serialize_message(msg)))
    return out


def stamped(template, layout, step, ns):
    """The template with its stamp (and step) set: what the plant would publish at step k."""
    buf = bytearray(template)
    if layout.stamp:
        struct.pack_into('<iI', buf, 4, *divmod(ns, 1_000_000_000))
    if layout.step:
        (strlen,) = struct.unpack_from('<I', buf, 12)
        pos = 4 + -(-(16 + strlen - 4) // 8) * 8
        struct.pack_into('<Q', buf, pos, step)
    return bytes(buf)


def bench_writer(mix, steps=3000):
    """Writer-only cost of the mix, per compression."""
    from landair_sim.msgdefs import DefinitionSource
    from landair_sim.recorder import (McapRecorder, RecorderConfig, clock_cdr,
                                      resolve_output)
    source = DefinitionSource()
    results = {}
    with tempfile.TemporaryDirectory() as tmp:
        for compression in ('zstd', 'lz4', 'none'):
            paths = resolve_output(os.path.join(tmp, f'w_{compression}.mcap'))
            rec = McapRecorder(paths, RecorderConfig(compression=compression))
            chans = []
            for topic, cls, _, template in mix:
                type_name = f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}'
                ch = rec.add_channel(topic, type_name, source.full_text(type_name))
                chans.append((ch, template))
            payload = 0
            t0 = time.perf_counter()
            for k in range(steps):
                ns = (k + 1) * 1_000_000
                for ch, template in chans:
                    data = clock_cdr(ns) if ch.topic == '/clock' else template
                    rec.write(ch.id, data, ns, ns)
                    payload += len(data)
            rec.close({})
            dt = time.perf_counter() - t0
            n = steps * len(chans)
            results[compression] = {
                'messages': n, 'seconds': dt, 'messages_per_s': n / dt,
                'MB_per_s': payload / dt / 1e6, 'us_per_message': dt / n * 1e6,
                'file_bytes': os.path.getsize(paths.final), 'payload_bytes': payload,
                'size_ratio': os.path.getsize(paths.final) / payload}
    return results


def cpu_seconds(pid):
    """utime + stime of a process in s (Linux /proc), or None once it is gone."""
    try:
        with open(f'/proc/{pid}/stat') as f:
            fields = f.read().rsplit(')', 1)[1].split()
        return (int(fields[11]) + int(fields[12])) / os.sysconf('SC_CLK_TCK')
    except (OSError, IndexError, ValueError):
        return None


def run_level(node, publishers, mix, layouts, rate, seconds, env, workdir):
    """One end-to-end level at ``rate`` steps/s; returns its figures."""
    from rclpy.duration import Duration
    record = executable_path('landair_sim', 'record')
    out = os.path.join(workdir, f'rate_{rate:g}.mcap')
    stats = os.path.join(workdir, f'rate_{rate:g}.json')
    extra = os.environ.get('BENCH_RECORD_ARGS', '').split()
    proc = ManagedProcess('record', [record, '-o', out, '--stats', stats, '--stats-interval',
                                     '0.5', *extra], env=env, log_path=out + '.log')
    proc.start()
    try:
        wait_until(lambda: all(p.get_subscription_count() > 0 for p in publishers)
                   or not proc.running(), 30.0, 'the recorder to subscribe to every topic')
        if not proc.running():
            raise RuntimeError(f'record exited early:\n{proc.read_log()}')
        cpu0 = cpu_seconds(proc.pid)
        steps = int(rate * seconds)
        sent = 0
        nbytes = 0
        t0 = time.monotonic()
        for k in range(steps):
            due = t0 + k / rate
            while time.monotonic() < due:
                time.sleep(min(0.0005, max(0.0, due - time.monotonic())))
            ns = (k + 1) * 1_000_000_000 // int(rate) if rate >= 1 else k
            for pub, (_, _, _, template), layout in zip(publishers, mix, layouts):
                data = stamped(template, layout, k, ns)
                pub.publish(data)
                sent += 1
                nbytes += len(data)
        t_pub = time.monotonic() - t0
        for pub in publishers:
            pub.wait_for_all_acked(Duration(seconds=10))
        # The middleware acknowledged everything; let the recorder's writer drain its queue.
        _wait_settled(stats, sent, deadline=time.monotonic() + 20.0)
        cpu1 = cpu_seconds(proc.pid)
    finally:
        status = proc.stop()
    try:
        with open(stats) as f:
            doc = json.load(f)
    except (OSError, ValueError):
        return {'rate_steps_per_s': rate, 'holds': False, 'exit_status': status,
                'error': 'no stats from the recorder', 'log_tail': proc.read_log()[-2000:]}
    if not doc.get('complete'):
        return {'rate_steps_per_s': rate, 'holds': False, 'exit_status': status,
                'error': 'recorder did not finish its file', 'log_tail': proc.read_log()[-2000:]}
    received = {t: v['received'] for t, v in doc['topics'].items()}
    lost = sum(v['lost'] for v in doc['topics'].values())
    per_topic_sent = steps
    drops = {topic: per_topic_sent - received.get(topic, 0) for topic, *_ in mix}
    # Mode is latched: the recorder may also get the sample published before it subscribed.
    drops = {t: max(0, d) for t, d in drops.items()}
    achieved = steps / t_pub
    return {
        'rate_steps_per_s': rate, 'achieved_steps_per_s': achieved, 'seconds': t_pub,
        'published': sent, 'received': sum(min(received.get(t, 0), steps) for t, *_ in mix),
        'drops': sum(drops.values()), 'drops_by_topic': {t: d for t, d in drops.items() if d},
        'middleware_lost': lost,
        'messages_per_s': sent / t_pub, 'MB_per_s': nbytes / t_pub / 1e6,
        'recorder_cpu_s': None if cpu0 is None or cpu1 is None else cpu1 - cpu0,
        'recorder_cpu_us_per_message': None if cpu0 is None or cpu1 is None
        else (cpu1 - cpu0) / sent * 1e6,
        'max_queue_depth': doc['queue']['max_depth'], 'max_lag_s': doc['queue']['max_lag_s'],
        'exit_status': status,
        'holds': not any(drops.values()) and lost == 0 and achieved >= 0.95 * rate,
    }


def _counts(stats_path):
    try:
        with open(stats_path) as f:
            doc = json.load(f)
    except (OSError, ValueError):
        return None
    return (sum(v['received'] for v in doc['topics'].values()),
            sum(v['written'] for v in doc['topics'].values()), doc['queue']['depth'])


def _wait_settled(stats_path, sent, deadline):
    """Until the live stats show everything written, or no progress between two refreshes
    with an empty queue (then some messages never arrived), or the deadline."""
    previous = None
    while time.monotonic() < deadline:
        counts = _counts(stats_path)
        if counts is not None:
            received, written, depth = counts
            if written >= sent or (counts == previous and depth == 0):
                return
            previous = counts
        time.sleep(0.6)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    parser.add_argument('--rates', type=float, nargs='+',
                        default=[250.0, 500.0, 1000.0, 1500.0, 2000.0, 3000.0])
    parser.add_argument('--seconds', type=float, default=3.0)
    parser.add_argument('--json', metavar='PATH')
    parser.add_argument('--publisher-depth', type=int, metavar='N',
                        help='override the history depth of the QoS roles (default: the '
                        "stack's, landair_common.qos)")
    opts = parser.parse_args(argv)
    if len(opts.rates) > MAX_LEVELS or not (0 < opts.seconds <= MAX_SECONDS):
        parser.error(f'at most {MAX_LEVELS} rates and 0 < seconds <= {MAX_SECONDS:g}')

    with DomainLease() as lease:
        lease.apply()
        import rclpy
        from rclpy.qos import QoSProfile

        from landair_sim.recorder import MESSAGE_RECORD_OVERHEAD, CdrLayout
        from landair_sim.msgdefs import DefinitionSource
        mix = stack_mix()
        source = DefinitionSource()
        layouts = [CdrLayout.from_definition(source.full_text(
            f'{cls.__module__.split(".")[0]}/msg/{cls.__name__}')) for _, cls, _, _ in mix]
        step_bytes = sum(len(t) + MESSAGE_RECORD_OVERHEAD for *_, t in mix)
        results = {'domain_id': lease.domain_id, 'step_bytes': step_bytes,
                   'messages_per_step': len(mix)}
        print(f'stack mix: {len(mix)} messages, {step_bytes} B of MCAP records per step '
              f'({step_bytes * 250 / 1e6:.2f} MB/s at 250 Hz, {step_bytes * 1000 / 1e6:.2f} '
              'MB/s at 1 kHz)')
        results['writer'] = bench_writer(mix)
        for comp, r in results['writer'].items():
            print(f'writer only [{comp}]: {r["messages_per_s"]:.0f} msg/s, '
                  f'{r["MB_per_s"]:.1f} MB/s, {r["us_per_message"]:.1f} us/msg, '
                  f'file/payload {r["size_ratio"]:.3f}')
        rclpy.init()
        node = rclpy.create_node('bench_recorder_pub')
        publishers = []
        for topic, cls, profile, _ in mix:
            if opts.publisher_depth:
                profile = QoSProfile(history=profile.history, depth=opts.publisher_depth,
                                     reliability=profile.reliability,
                                     durability=profile.durability)
            publishers.append(node.create_publisher(cls, topic, profile))
        results['publisher_depth'] = opts.publisher_depth
        levels = []
        try:
            with tempfile.TemporaryDirectory() as tmp:
                for rate in opts.rates:
                    r = run_level(node, publishers, mix, layouts, rate, opts.seconds,
                                  lease.env(), tmp)
                    levels.append(r)
                    if 'error' in r:
                        print(f'rate {rate:g} steps/s: {r["error"]} (exit {r["exit_status"]})'
                              f'\n{r["log_tail"]}')
                        continue
                    print(f'rate {rate:g} steps/s (achieved {r["achieved_steps_per_s"]:.0f}): '
                          f'{r["messages_per_s"]:.0f} msg/s, {r["MB_per_s"]:.2f} MB/s, drops '
                          f'{r["drops"]}, lost {r["middleware_lost"]}, recorder CPU '
                          f'{r["recorder_cpu_us_per_message"] or float("nan"):.1f} us/msg, '
                          f'max queue {r["max_queue_depth"]} -> '
                          f'{"holds" if r["holds"] else "DOES NOT HOLD"}')
        finally:
            node.destroy_node()
            rclpy.try_shutdown()
        results['levels'] = levels
        held = [r['rate_steps_per_s'] for r in levels if r['holds']]
        results['highest_rate_held'] = max(held) if held else None
        best = max((r for r in levels if r['holds']), key=lambda r: r['messages_per_s'],
                   default=None)
        results['throughput_messages_per_s'] = best['messages_per_s'] if best else None
        results['throughput_MB_per_s'] = best['MB_per_s'] if best else None
        print(f'highest rate held with zero drops: {results["highest_rate_held"]} steps/s '
              f'({results["throughput_messages_per_s"] or 0:.0f} msg/s, '
              f'{results["throughput_MB_per_s"] or 0:.2f} MB/s)')
        write_json(opts.json, results)
    return 0


if __name__ == '__main__':
    sys.exit(main())
