"""Issue 14.9, malformed CDR on a command topic, at the middleware (rclpy 7.1, rmw_fastrtps_cpp
8.4, Fast DDS 2.14): what the plant's typed command subscriptions can and cannot see, and what a
raw one would cost. The commands come from a child process (as they reach the plant: between
processes; within one process Fast DDS hands an empty payload to a raw subscription too),
loopback only in the test's domain.

- A typed subscription never sees malformed CDR (cut short, bad lengths, garbage): rmw_fastrtps
  fails to deserialize it in the take and drops it (no callback, no failed take, no
  message-lost event), so there is nothing to count.
- A raw subscription (``raw=True``) gets the bytes, and ``rclpy.serialization.
  deserialize_message`` raises ``RMWError`` naming the type for each, so the plant, whose
  command subscriptions are raw, counts and names them on /diagnostics. An empty payload reaches
  neither.
- The cost of that, printed (never asserted): the raw take plus deserialize_message against the
  typed take, per message, medians over the same messages in one run (the README gives the
  figures). It is higher, by 10-15 us per command; the plant pays it (its command topics are
  raw, landair_sim.plant_node) so that malformed CDR is counted (README, Reliability).
"""
import statistics
import sys
import time

import pytest
from landair_msgs.msg import ActuatorCommand, ServoCommand
from rclpy.serialization import deserialize_message, serialize_message

from landair_common import qos, topics
from landair_common.process import ManagedProcess
from landair_common.testing import NodeHarness

DEADLINE = 120.0   # wall seconds for a wait (generous: load 8 on 2 cores)

# The sender: one line in, one line out. 'match S A T': wait (T s at most) until every servo
# writer has S readers and the actuator writer A; 'malformed HEX...': each payload (hex, '-' for
# an empty one) from a servo writer of its own, then three well-formed sentinels (steps
# 100..102) from the last; 'k K': an ActuatorCommand and a ServoCommand of step K.
SENDER = """
import sys, time
import rclpy
from landair_msgs.msg import ActuatorCommand, ServoCommand
from rclpy.serialization import serialize_message
from landair_common import qos, topics
rclpy.init()
node = rclpy.create_node('cdr_sender')
servo = [node.create_publisher(ServoCommand, topics.SERVO_COMMAND, qos.COMMAND)
         for _ in range(6)]     # five for malformed payloads, the last for well-formed ones
act = node.create_publisher(ActuatorCommand, topics.ACTUATOR_COMMAND, qos.COMMAND)
for line in sys.stdin:
    cmd = line.split()
    if cmd[0] == 'match':
        end = time.monotonic() + float(cmd[3])
        while not (all(p.get_subscription_count() >= int(cmd[1]) for p in servo)
                   and act.get_subscription_count() >= int(cmd[2])):
            if time.monotonic() > end:
                print('timeout', flush=True)
                break
            time.sleep(0.01)
        else:
            print('ok', flush=True)
    elif cmd[0] == 'malformed':
        for pub, data in zip(servo, cmd[1:]):
            pub.publish(bytes.fromhex(data.strip('-')))
        for step in range(100, 103):
            servo[-1].publish(ServoCommand(step=step, run_id=5, source_id=7))
        print('sent', flush=True)
    elif cmd[0] == 'k':
        k = int(cmd[1])
        act.publish(ActuatorCommand(step=k, run_id=5, source_id=7, rotor_speed=[100.0 + k] * 4,
                                    brake=0.5))
        servo[-1].publish(ServoCommand(step=k, run_id=5, source_id=7,
                                               fold_target=[0.1] * 4, lock_engage=[True] * 4))
        print('sent', flush=True)
node.destroy_node()
rclpy.try_shutdown()
"""


@pytest.fixture
def sender_and_receiver(tmp_path, ros_domain):
    sender = ManagedProcess('cdr_sender', [sys.executable, '-c', SENDER], env=ros_domain.env(),
                            log_path=str(tmp_path / 'sender.log'), pipes=True)
    receiver = NodeHarness('cdr_receiver')
    try:
        sender.start()

        def ask(line):
            sender.proc.stdin.write(line + '\n')
            reply = sender.proc.stdout.readline().strip()
            assert reply in ('ok', 'sent'), (line, reply, sender.read_log())
        yield ask, receiver
    finally:
        receiver.close()
        sender.stop()


def _step(data):
    try:
        return deserialize_message(data, ServoCommand).step
    except RuntimeError:
        return None


def test_malformed_cdr_reaches_a_raw_subscription_only(sender_and_receiver):
    ask, receiver = sender_and_receiver
    typed, raw = [], []
    receiver.node.create_subscription(ServoCommand, topics.SERVO_COMMAND, typed.append,
                                      qos.COMMAND)
    receiver.node.create_subscription(ServoCommand, topics.SERVO_COMMAND, raw.append,
                                      qos.COMMAND, raw=True)
    # Made here and sent as they are (rclpy's serializer leaves its alignment padding
    # uninitialised: the sender's own serialization would differ in those bytes).
    good = serialize_message(ServoCommand(step=3, run_id=5, source_id=7))
    malformed = {'cut short': good[:len(good) // 2], 'header only': good[:4],
                 'bad lengths': good[:4] + b'\xff' * (len(good) - 4),
                 'garbage': bytes(range(37))}
    ask(f'match 2 0 {DEADLINE}')
    ask(' '.join(['malformed', *(d.hex() for d in malformed.values()), '-']))   # '-': empty

    def arrived(data):   # Fast DDS pads a payload to 4 bytes: 37 of garbage arrive as 40
        return [b for b in raw if b[:len(data)] == data and len(b) - len(data) < 4]
    receiver.spin_until(lambda: len(typed) == 3 and sum(_step(b) is not None for b in raw) == 3
                        and all(arrived(d) for d in malformed.values()), DEADLINE,
                        'the sentinels and the malformed payloads')
    receiver.spin_for(1.0)   # anything else on its way (the empty payload never comes)
    assert [m.step for m in typed] == [100, 101, 102]          # the typed one: sentinels only
    assert len(raw) == 3 + len(malformed), [len(b) for b in raw]
    assert b'' not in raw
    for name, data in malformed.items():
        (got,) = arrived(data)
        with pytest.raises(RuntimeError) as caught:             # rclpy's RMWError
            deserialize_message(got, ServoCommand)
        assert type(caught.value).__name__ == 'RMWError', repr(caught.value)
        assert 'landair_msgs::msg::dds_::ServoCommand_' in str(caught.value), str(caught.value)


def test_cost_of_a_raw_take_plus_deserialize_against_the_typed_take(sender_and_receiver):
    """Printed, not asserted (speed is never a test's criterion). Both subscriptions get the
    same messages; each is taken the way the executor takes it (``handle.take_message``), the
    raw one then deserialized as a raw command subscription would; the order alternates."""
    ask, receiver = sender_and_receiver
    count = 300
    subs = []
    for msg_type, topic in ((ActuatorCommand, topics.ACTUATOR_COMMAND),
                            (ServoCommand, topics.SERVO_COMMAND)):
        # On the receiver but never spun: the test takes the messages itself.
        subs.append((msg_type.__name__,
                     receiver.node.create_subscription(msg_type, topic, lambda m: None,
                                                       qos.COMMAND),
                     receiver.node.create_subscription(msg_type, topic, lambda m: None,
                                                       qos.COMMAND, raw=True)))
    ask(f'match 2 2 {DEADLINE}')

    def take(sub):
        wall, cpu = time.perf_counter_ns(), time.thread_time_ns()
        got = sub.handle.take_message(sub.msg_type, sub.raw)
        if got is not None and sub.raw:
            deserialize_message(got[0], sub.msg_type)
        return got, time.perf_counter_ns() - wall, time.thread_time_ns() - cpu

    cost = {(name, way): [] for name, _, _ in subs for way in ('typed', 'raw')}
    deadline = time.monotonic() + DEADLINE
    for k in range(count):
        ask(f'k {k}')
        for name, typed, raw in subs:
            order = [('typed', typed), ('raw', raw)]
            for way, sub in (order if k % 2 else order[::-1]):
                while True:
                    assert time.monotonic() < deadline, f'message {k} never arrived ({way})'
                    got, wall, cpu = take(sub)
                    if got is not None:
                        cost[name, way].append((wall, cpu))
                        break
                    time.sleep(0.0005)
    for name, _, _ in subs:
        typed_wall, typed_cpu = (statistics.median(c) for c in zip(*cost[name, 'typed']))
        raw_wall, raw_cpu = (statistics.median(c) for c in zip(*cost[name, 'raw']))
        print(f'{name}: median per message over {count}: typed take {typed_cpu / 1e3:.1f} us '
              f'CPU ({typed_wall / 1e3:.1f} us wall); raw take + deserialize_message '
              f'{raw_cpu / 1e3:.1f} us CPU ({raw_wall / 1e3:.1f} us wall)')
    assert all(len(v) == count for v in cost.values())
