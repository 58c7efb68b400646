"""kill -9 of a real ``record`` process in the middle of a run, then the real ``recover``.

The recorder (installed entry point, private loopback domain) records PlantState and /clock
with 16 KiB chunks (no age limit, so only the size closes a chunk). When its live stats show
that it has written every message published so far, it is killed by PID with SIGKILL while
its publishers are still up and its file is open. Then:

- the file it leaves is the ``.part`` file (no summary, no footer) and replay's reader refuses it
  with the hint to run recover;
- ``recover`` (installed entry point) turns it into a complete, indexed MCAP and reports the
  per-topic counts it kept;
- the kept PlantStates are exactly the first m published ones (steps 0..m-1, content unchanged),
  at least as many as the recorder had reported flushed in complete chunks, and what is lost
  fits in the one chunk that was open: its MCAP records total less than the chunk size.
"""
import json
import os
import signal

import pytest
import rclpy
from landair_common.process import run as run_child
from landair_msgs.msg import PlantState
from mcap.reader import make_reader
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock

from landair_common import qos, topics
from landair_sim.bag_reader import BagError, BagReader
from landair_common.process import ManagedProcess, executable_path, wait_until
from landair_sim.recorder import MESSAGE_RECORD_OVERHEAD

CHUNK = 16 * 1024
BATCHES, BATCH = 12, 40


def live_stats(path):
    try:
        with open(path) as f:
            return json.load(f)
    except (OSError, ValueError):
        return None


def written(path, topic):
    doc = live_stats(path)
    return doc['topics'].get(topic, {}).get('written', 0) if doc else 0


def test_kill_9_then_recover_keeps_all_but_the_open_chunk(tmp_path, ros_domain):
    out, stats = tmp_path / 'run.mcap', tmp_path / 'stats.json'
    context = rclpy.Context()
    rclpy.init(context=context)
    node = rclpy.create_node('kill_publisher', context=context)
    state = node.create_publisher(PlantState, topics.PLANT_STATE, qos.STATE)
    clock = node.create_publisher(Clock, topics.CLOCK, qos.CLOCK)
    proc = ManagedProcess('record', [executable_path('landair_sim', 'record'), '-o', str(out),
                                     '--chunk-size', str(CHUNK), '--max-chunk-interval', '3600',
                                     '--stats', str(stats), '--stats-interval', '0.1'],
                          env=ros_domain.env(), cwd=str(tmp_path),
                          log_path=str(tmp_path / 'record.log'))
    sent = []
    try:
        proc.start()
        wait_until(lambda: (state.get_subscription_count() > 0
                            and clock.get_subscription_count() > 0) or not proc.running(),
                   60.0, 'the recorder to subscribe')
        assert proc.running(), proc.read_log()
        for b in range(BATCHES):
            for i in range(BATCH):
                k = b * BATCH + i
                c = Clock()
                c.clock.nanosec = (k + 1) * 1_000_000
                clock.publish(c)
                msg = PlantState(step=k)
                msg.header.stamp = c.clock
                msg.pose.position.z = 0.001 * k
                state.publish(msg)
                sent.append(serialize_message(msg))
            # Back-pressure (the publisher's history is 50 deep): on to the next batch once the
            # recorder has written this one.
            wait_until(lambda: written(stats, topics.PLANT_STATE) == len(sent), 30.0,
                       f'the recorder to write {len(sent)} states')
        flushed_before_kill = live_stats(stats)['flushed_messages']
        proc.signal(signal.SIGKILL)
        wait_until(lambda: proc.poll() is not None, 10.0, 'record to die')
        assert proc.poll() == -signal.SIGKILL
    finally:
        proc.stop()
        node.destroy_node()
        rclpy.try_shutdown(context=context)

    part = tmp_path / 'run.mcap.part'
    assert part.exists() and not out.exists()
    with pytest.raises(BagError, match='recover'):
        BagReader(str(part))
    done = run_child([executable_path('landair_sim', 'recover'), str(part)],
                     capture_output=True, text=True, timeout=120, env=ros_domain.env())
    assert done.returncode == 0, done.stderr
    assert out.exists() and part.exists()          # a new file; the input is untouched

    with open(out, 'rb') as f:
        reader = make_reader(f)
        kept = [m.data for _, _, m in reader.iter_messages(
            topics=[topics.PLANT_STATE], log_time_order=False)]
        total = reader.get_summary().statistics.message_count
    # A prefix, content unchanged. (Compared decoded: CDR padding bytes are not initialized by
    # the serializer, so two serializations of one message may differ in them.)
    assert [deserialize_message(d, PlantState) for d in kept] == [
        deserialize_message(d, PlantState) for d in sent[:len(kept)]]
    assert f'{topics.PLANT_STATE}: {len(kept)}' in done.stdout
    assert total >= flushed_before_kill
    lost_bytes = sum(len(d) + MESSAGE_RECORD_OVERHEAD for d in sent[len(kept):])
    # The clock messages lost with the open chunk count against the same budget.
    lost_clocks = len(sent) - (total - len(kept))
    lost_bytes += max(0, lost_clocks) * (12 + MESSAGE_RECORD_OVERHEAD)
    assert lost_bytes < CHUNK, f'lost {len(sent) - len(kept)} states, {lost_bytes} B'
    assert len(kept) > 0 and os.path.getsize(out) > 0
