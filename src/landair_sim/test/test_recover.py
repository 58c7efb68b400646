"""``recover`` on files cut or damaged at known places (pure; no ROS traffic).

The reference is the structure of the intact file, read from its own index: which messages sit
in which chunk and where each chunk ends. A file cut at byte n must recover to exactly the
messages of the chunks that end at or before n (content, times, topics and order unchanged),
whatever kind of record the cut falls into; a chunk whose bytes are damaged in the middle of the
file is skipped and every other chunk is kept. The output is a complete, indexed MCAP (footer,
summary, statistics) that replay's reader accepts. recover never writes over its input, and its
command line reports per-topic counts and exits non-zero on bad input.
"""
import os
import pathlib

import pytest
from landair_msgs.msg import Mode, PlantState
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from rclpy.serialization import serialize_message
from rosbags.highlevel import AnyReader

from landair_sim.bag_reader import BagError, BagReader
from landair_sim.msgdefs import DefinitionSource
from landair_sim.recorder import McapRecorder, RecorderConfig, resolve_output
from landair_sim.recover import RecoverError, default_output, main, recover

DEFS = DefinitionSource()
STATE, MODE = '/landair/plant_state', '/landair/mode'


def write_bag(path, n=300, chunk_size=4000, folder=False):
    rec = McapRecorder(resolve_output(str(path), folder=folder),
                       RecorderConfig(chunk_size=chunk_size))
    chans = {t: rec.add_channel(t, name, DEFS.full_text(name), '', DEFS.type_hash(name))
             for t, name in ((STATE, 'landair_msgs/msg/PlantState'),
                             (MODE, 'landair_msgs/msg/Mode'))}
    for k in range(n):
        msg = PlantState(step=k)
        msg.pose.position.z = 0.01 * k
        rec.write(chans[STATE].id, serialize_message(msg), 1000 * k, 1000 * k + 1)
        if k % 25 == 0:
            rec.write(chans[MODE].id, serialize_message(Mode(step=k, name=f'M{k}')), 1000 * k,
                      1000 * k)
    rec.close({'format': 'test'})
    return rec.paths.final


def structure(path):
    """[(chunk_start, chunk_end, [(topic, log, publish, data), ...])] in file order."""
    with open(path, 'rb') as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        topic_of = {c.id: c.topic for c in summary.channels.values()}
        chunks = []
        for idx in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(idx.chunk_start_offset + 9)
            chunk = Chunk.read(ReadDataStream(f))
            msgs = [(topic_of[r.channel_id], r.log_time, r.publish_time, r.data)
                    for r in breakup_chunk(chunk) if isinstance(r, Message)]
            chunks.append((idx.chunk_start_offset,
                           idx.chunk_start_offset + idx.chunk_length, msgs))
    return chunks


def messages_of(path):
    with open(path, 'rb') as f:
        reader = make_reader(f)
        return [(c.topic, m.log_time, m.publish_time, m.data)
                for _, c, m in reader.iter_messages(log_time_order=False)]


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = write_bag(tmp_path_factory.mktemp('orig') / 'orig.mcap')
    chunks = structure(path)
    assert len(chunks) >= 10
    return path, chunks


def cut_points(chunks, size):
    """Cuts inside every kind of record: chunk headers and bodies, message indexes, exact
    boundaries, the summary, the footer."""
    points = {9, 20}
    for i, (start, end, _) in enumerate(chunks):
        points |= {start, start + 1, start + 9, (start + end) // 2, end - 1, end, end + 5}
    points |= {size - 30, size - 8, size - 1}
    return sorted(p for p in points if 8 < p < size)


def test_every_cut_keeps_exactly_the_complete_chunks(bag, tmp_path):
    path, chunks = bag
    data = open(path, 'rb').read()
    header_end = 8 + 9 + int.from_bytes(data[9:17], 'little')
    for cut in cut_points(chunks, len(data)):
        part = tmp_path / f'cut{cut}.mcap.part'
        part.write_bytes(data[:cut])
        if cut < header_end:
            with pytest.raises(RecoverError, match='nothing to recover'):
                recover(str(part))
            continue
        report = recover(str(part))
        expected = [m for start, end, msgs in chunks if end <= cut for m in msgs]
        got = messages_of(report.output)
        assert got == expected, f'cut at {cut}'
        assert report.total == len(expected)
        assert report.chunks_kept == sum(1 for _, end, _ in chunks if end <= cut)
        counts = {STATE: sum(1 for m in expected if m[0] == STATE),
                  MODE: sum(1 for m in expected if m[0] == MODE)}
        assert {t: n for t, n in report.messages.items() if n} == {
            t: n for t, n in counts.items() if n}, f'cut at {cut}'
        with BagReader(report.output) as reader:          # complete and indexed
            assert reader.message_count == len(expected)
        os.remove(report.output)


def test_a_damaged_chunk_is_skipped_and_the_rest_kept(bag, tmp_path):
    path, chunks = bag
    data = bytearray(open(path, 'rb').read())
    start, end, lost = chunks[3]
    data[(start + end) // 2] ^= 0xFF                  # inside the compressed data
    damaged = tmp_path / 'damaged.mcap'
    damaged.write_bytes(bytes(data))
    report = recover(str(damaged))
    assert report.chunks_damaged == 1 and report.input_complete
    expected = [m for i, (_, _, msgs) in enumerate(chunks) if i != 3 for m in msgs]
    assert messages_of(report.output) == expected
    assert report.total == len(expected) == len(messages_of(path)) - len(lost)


def test_complete_input_recovers_to_the_same_messages_and_metadata(bag, tmp_path):
    path, _ = bag
    report = recover(path, output=str(tmp_path / 'copy.mcap'))
    assert report.input_complete and report.truncated_bytes == 0
    assert messages_of(report.output) == messages_of(path)
    with BagReader(report.output) as reader:
        assert reader.stats() == {'format': 'test'}
        assert reader.topics[STATE].type_hash.startswith('RIHS01_')
        assert 'landair_recover' in reader.metadata


def test_never_overwrites_the_input(bag, tmp_path):
    path, _ = bag
    local = tmp_path / 'x.mcap'
    local.write_bytes(open(path, 'rb').read())
    assert default_output(str(local)) == str(tmp_path / 'x.recovered.mcap')
    assert default_output('/a/run.mcap.part') == '/a/run.mcap'
    first = recover(str(local))
    assert first.output == str(tmp_path / 'x.recovered.mcap')
    with pytest.raises(RecoverError, match='exists'):
        recover(str(local))
    with pytest.raises(RecoverError, match='never overwrites its input'):
        recover(str(local), output=str(local), overwrite=True)
    assert recover(str(local), overwrite=True).total == first.total


def test_in_place_replaces_atomically(bag, tmp_path):
    path, chunks = bag
    data = open(path, 'rb').read()
    target = tmp_path / 'cut.mcap'
    cut = chunks[4][1]
    target.write_bytes(data[:cut])
    with pytest.raises(BagError, match='recover'):
        BagReader(str(target))
    report = recover(str(target), in_place=True)
    assert report.output == str(target)
    assert sorted(os.listdir(tmp_path)) == ['cut.mcap']     # no temporary left behind
    with BagReader(str(target)) as reader:
        assert reader.message_count == sum(len(m) for _, _, m in chunks[:5])


def test_rosbag2_folder(tmp_path):
    final = write_bag(tmp_path / 'bag', n=200, folder=True)
    data = open(final, 'rb').read()
    os.remove(final)
    os.remove(tmp_path / 'bag' / 'metadata.yaml')
    (tmp_path / 'bag' / 'bag_0.mcap.part').write_bytes(data[:len(data) * 2 // 3])
    report = recover(str(tmp_path / 'bag'))
    assert report.output == final
    assert sorted(os.listdir(tmp_path / 'bag')) == ['bag_0.mcap', 'bag_0.mcap.part',
                                                    'metadata.yaml']
    with AnyReader([pathlib.Path(tmp_path / 'bag')]) as reader:   # rosbag2 layout + hashes
        count = sum(1 for _ in reader.messages())
    assert count == report.total > 0


def test_command_line(bag, tmp_path, capsys):
    path, chunks = bag
    part = tmp_path / 'run.mcap.part'
    part.write_bytes(open(path, 'rb').read()[:chunks[2][1] + 3])
    assert main([str(part)]) == 0
    out = capsys.readouterr().out
    expected = [m for _, _, msgs in chunks[:3] for m in msgs]
    assert f'recovered {len(expected)} messages' in out
    assert f'{STATE}: {sum(1 for m in expected if m[0] == STATE)}' in out
    assert (tmp_path / 'run.mcap').exists() and part.exists()
    assert main([str(tmp_path / 'missing.mcap')]) == 2
    assert 'is not a file' in capsys.readouterr().err
    (tmp_path / 'text.mcap').write_text('not an mcap file at all')
    assert main([str(tmp_path / 'text.mcap')]) == 2
    assert 'not an MCAP file' in capsys.readouterr().err
    assert main([str(part), '--json', '--overwrite']) == 0
    assert '"total": %d' % len(expected) in capsys.readouterr().out
