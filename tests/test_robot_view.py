"""Seeing the robot the ROS way, on the bag of a real run (the short full mission, fusion, the
real executables as separate processes with the recorder's defaults, shared with the mission and
pure-loop tests):

- both independent readers, mcap-ros2-support and rosbags, decode every message of the bag, and
  it holds no hidden topic (rosbag2's default);
- /tf holds odom -> base_link and the arm, wheel and steering links in every message, /tf_static
  the fixed joints, /robot_description a URDF a standard XML parser reads, with four arm and four
  wheel joints and the TF frames as its links; the wheel joints turn while driving;
- the report built from the bag has every plot, and the displacement plot fits each DRIVE phase
  on its own.
"""
import os
import pathlib
import xml.etree.ElementTree as ET

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from support.mission_runs import mission_run

ARMS = ('fl', 'fr', 'rl', 'rr')


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    _run, result = mission_run('fusion', str(tmp_path_factory.getbasetemp() / 'missions'))
    assert result.bag and os.path.exists(result.bag), result.error
    return result.bag


def _summary_counts(path):
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
    names = {cid: ch.topic for cid, ch in summary.channels.items()}
    return {names[cid]: n for cid, n in summary.statistics.channel_message_counts.items()}


def _decoded(path, topics=None):
    """{topic: [decoded message]} with mcap-ros2-support."""
    out = {}
    with open(path, 'rb') as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        messages = reader.iter_decoded_messages(topics=topics, log_time_order=False)
        for _, channel, _, msg in messages:
            out.setdefault(channel.topic, []).append(msg)
    return out


def test_both_independent_readers_decode_every_message(bag):
    from rosbags.highlevel import AnyReader
    counts = _summary_counts(bag)
    assert not [t for t in counts if any(p.startswith('_') for p in t.split('/'))]
    for topic in ('/tf', '/tf_static', '/robot_description'):
        assert counts.get(topic, 0) >= 1, topic
    decoded = _decoded(bag)
    assert {t: len(m) for t, m in decoded.items()} == {t: n for t, n in counts.items() if n}
    seen = {}
    # no default typestore: rosbags has only the definitions stored in the file
    with AnyReader([pathlib.Path(bag)]) as reader:
        for conn, _, raw in reader.messages():
            reader.deserialize(raw, conn.msgtype)
            seen[conn.topic] = seen.get(conn.topic, 0) + 1
    assert seen == {t: n for t, n in counts.items() if n}


def test_tf_static_and_the_robot_description(bag):
    msgs = _decoded(bag, ['/tf', '/tf_static', '/robot_description', '/landair/joint_states'])
    (description,) = msgs['/robot_description']
    root = ET.fromstring(description.data)
    links = {link.get('name') for link in root.findall('link')}
    joints = {j.get('name'): j.get('type') for j in root.findall('joint')}
    assert [joints[f'arm_{a}_fold'] for a in ARMS] == ['revolute'] * 4
    assert [joints[f'wheel_{a}_spin'] for a in ARMS] == ['continuous'] * 4
    (static,) = msgs['/tf_static']
    frames = {(t.header.frame_id, t.child_frame_id) for t in static.transforms}
    assert ('base_link', 'chassis_link') in frames
    tf = msgs['/tf']
    # /tf with the joint states of every tf_every-th step (the plant's default, 5)
    from landair_sim.robot_model import TF_EVERY
    joint_ns = [j.header.stamp.sec * 10 ** 9 + j.header.stamp.nanosec
                for j in msgs['/landair/joint_states']]
    tf_ns = [m.transforms[0].header.stamp.sec * 10 ** 9 + m.transforms[0].header.stamp.nanosec
             for m in tf]
    step_ns = 4_000_000    # 250 Hz control
    assert tf_ns == [ns for ns in joint_ns if (ns // step_ns) % TF_EVERY == 0]
    assert len(tf_ns) > 1000
    for msg in tf:
        pairs = [(t.header.frame_id, t.child_frame_id) for t in msg.transforms]
        assert pairs[0] == ('odom', 'base_link')
        children = {c for _, c in pairs}
        assert {f'arm_{a}_link' for a in ARMS} | {f'wheel_{a}_link' for a in ARMS} | {
            'wheel_fl_steer_link', 'wheel_fr_steer_link'} <= children
        assert len({t.header.stamp.sec * 10 ** 9 + t.header.stamp.nanosec
                    for t in msg.transforms}) == 1
    moving = {f for t in tf[0].transforms for f in (t.header.frame_id, t.child_frame_id)}
    all_frames = {f for p in frames for f in p} | moving
    assert all_frames - {'odom'} == links
    # the wheel joints carry the integrated angle: they turned while the robot drove
    last = msgs['/landair/joint_states'][-1]
    wheels = [last.position[last.name.index(f'wheel_{a}_spin')] for a in ARMS]
    assert min(abs(w) for w in wheels) > 1.0


def test_the_report_has_every_plot_and_fits_each_drive_phase_alone(bag, tmp_path):
    from landair_bringup import metrics, report
    data = metrics.read_bag(bag)
    row = {'run_id': 'fusion_run', 'controller': 'fusion', 'seed': 1, 'scenario': 'short',
           'slope_deg': 10.0, 'disturbance_n': 0.0, 'arms': 'folded', 'success': True,
           'outcome': 'succeeded', 'motor_vertical_disp_mm': 0.5, 'landing_time_s': 3.0}
    path, plots = report.write_report(str(tmp_path), 'short', [row], {'fusion_run': data})
    names = {os.path.basename(p) for p in plots}
    for suffix in ('modes', 'rotors', 'plan', 'angles'):
        assert f'fusion_run-{suffix}.png' in names
    assert 'motor_displacement.png' in names
    for name in names:
        assert os.path.getsize(tmp_path / name) > 0
    text = open(path, encoding='utf-8').read()
    for name in names:
        assert f'*{name}*: ' in text and report.caption_of(name), name
    # two DRIVE phases (before the flight and after the landing), each fitted on its own: its
    # deviation is orthogonal to a constant and a slope over that phase alone
    phases = report.drive_deviations(data)
    assert len(phases) == 2
    for t, dev in phases:
        assert abs(dev.mean()) < 1e-9 and abs(np.dot(t - t.mean(), dev)) < 1e-9
    # the phases are apart in time (the flight between them), not one fit over the gap
    assert phases[1][0][0] - phases[0][0][-1] > 5.0
