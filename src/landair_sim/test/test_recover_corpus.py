"""A corpus of damaged MCAP files, generated here, with the expected outcome of each (issue 14.6).

One intact bag (two topics, many chunks) is damaged in one place per case: cut, a flipped byte,
a zeroed range, or a bad record length, at each record kind (header, first chunk, a middle
chunk, data end, summary, footer). With an intact summary and chunk index, recover rebuilds
from them and loses exactly the damaged chunk (damage in the first chunk, where the schema and
channel records sit, used to cost most of the file, or all of it with a bad length); with a
damaged or missing summary it scans the data section: a bad record length there (a killed
recorder's .part) is repaired from the chunk's own fields or skipped to the next good chunk, so
it costs at most the damaged chunk (it used to end the scan). ``replay`` on damaged channel
metadata exits 2 with the recover hint, no traceback.
"""
import pytest
from landair_msgs.msg import Mode, PlantState
from mcap.data_stream import ReadDataStream
from mcap.reader import make_reader
from mcap.records import Chunk, Message
from mcap.stream_reader import breakup_chunk
from rclpy.serialization import serialize_message

from landair_sim.msgdefs import DefinitionSource
from landair_sim.recorder import McapRecorder, RecorderConfig, resolve_output
from landair_sim.recover import recover

DEFS = DefinitionSource()
STATE, MODE = '/landair/plant_state', '/landair/mode'


def write_bag(path, n=300, chunk_size=4000, qos=''):
    rec = McapRecorder(resolve_output(str(path)), RecorderConfig(chunk_size=chunk_size))
    chans = {t: rec.add_channel(t, name, DEFS.full_text(name), qos, DEFS.type_hash(name))
             for t, name in ((STATE, 'landair_msgs/msg/PlantState'),
                             (MODE, 'landair_msgs/msg/Mode'))}
    for k in range(n):
        rec.write(chans[STATE].id, serialize_message(PlantState(step=k)), 1000 * k, 1000 * k)
        if k % 25 == 0:
            rec.write(chans[MODE].id, serialize_message(Mode(step=k)), 1000 * k, 1000 * k)
    rec.close({'format': 'test'})
    return rec.paths.final


@pytest.fixture(scope='module')
def bag(tmp_path_factory):
    path = write_bag(tmp_path_factory.mktemp('corpus') / 'orig.mcap')
    data = open(path, 'rb').read()
    with open(path, 'rb') as f:
        summary = make_reader(f).get_summary()
        chunks = []
        for idx in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            f.seek(idx.chunk_start_offset + 9)
            n = sum(isinstance(r, Message) for r in breakup_chunk(Chunk.read(ReadDataStream(f))))
            chunks.append((idx.chunk_start_offset, idx.chunk_length, n))
    summary_start = int.from_bytes(data[-8 - 4 - 8 - 8:-8 - 4 - 8], 'little')
    data_end = data.rindex(b'\x0f', 0, summary_start)     # DATA_END opcode before the summary
    assert len(chunks) >= 10
    return data, chunks, summary_start, data_end


def _flip(data, at):
    out = bytearray(data)
    out[at] ^= 0xFF
    return bytes(out)


def _set(data, at, raw):
    return data[:at] + raw + data[at + len(raw):]


def _case(name, bag):
    """(damaged bytes, expected: dict(from_summary, kept_chunks, damaged))."""
    data, chunks, summary_start, data_end = bag
    total = sum(n for _, _, n in chunks)
    first, mid = chunks[0], chunks[len(chunks) // 2]
    all_but = {'first': total - first[2], 'mid': total - mid[2]}
    huge = (2 ** 40).to_bytes(8, 'little')
    part = data[:data_end]       # a killed recorder's file: no data end, no summary
    cases = {
        # Intact summary and index: exactly the damaged chunk is lost.
        'flipped byte in the first chunk': (_flip(data, first[0] + first[1] - 5),
                                            (True, all_but['first'], 1)),
        'bad length of the first chunk': (_set(data, first[0] + 1, huge),
                                          (True, all_but['first'], 1)),
        'zeroed middle chunk': (_set(data, mid[0] + 40, bytes(60)), (True, all_but['mid'], 1)),
        'bad length of a middle chunk': (_set(data, mid[0] + 1, huge),
                                         (True, all_but['mid'], 1)),
        'flipped header opcode': (_flip(data, 8), (True, total, 0)),
        'bad length of data end': (_set(data, data_end + 1, huge), (True, total, 0)),
        # Damaged summary or footer: a scan of the data section keeps every complete chunk.
        'flipped byte in the summary': (_flip(data, summary_start + 20), (False, total, 0)),
        'cut in the footer': (data[:-10], (False, total, 0)),
        'cut at the summary': (data[:summary_start], (False, total, 0)),
        'zeroed footer': (_set(data, len(data) - 28, bytes(20)), (False, total, 0)),
        'cut in the middle': (data[:mid[0] + mid[1] // 2],
                              (False, sum(n for s, ln, n in chunks if s + ln <= mid[0]), 0)),
        # Without a summary (a killed recorder's .part: no summary, no data end) a bad length
        # is damage, not the end: a chunk whose own fields check out keeps its messages (the
        # first chunk holds the schemas and channels: everything used to be lost), garbage
        # in a chunk's header costs that chunk, the scan going on at the next good chunk.
        'cut file, bad length of the first chunk': (
            _set(data[:summary_start], first[0] + 1, huge), (False, total, 0)),
        '.part, bad length of the first chunk': (
            _set(part, first[0] + 1, huge), (False, total, 0)),
        '.part, too short a length of a middle chunk': (
            _set(part, mid[0] + 1, (mid[1] - 100).to_bytes(8, 'little')), (False, total, 0)),
        '.part, zeroed middle chunk header': (
            _set(part, mid[0], bytes(60)), (False, all_but['mid'], 0)),
        '.part, bad length of the index after a middle chunk': (
            _set(part, mid[0] + mid[1] + 1, huge), (False, total, 0)),
        '.part, bad opcode after a middle chunk': (
            _set(part, mid[0] + mid[1], b'\x42'), (False, total, 0)),
    }
    return cases[name]


# What each .part case repairs: (lengths repaired, damaged bytes skipped > 0).
REPAIRS = {'cut file, bad length of the first chunk': (1, False),
           '.part, bad length of the first chunk': (1, False),
           '.part, too short a length of a middle chunk': (1, False),
           '.part, zeroed middle chunk header': (0, True),
           '.part, bad length of the index after a middle chunk': (0, True),
           '.part, bad opcode after a middle chunk': (0, True)}


CASES = ('flipped byte in the first chunk', 'bad length of the first chunk', 'zeroed middle chunk',
         'bad length of a middle chunk', 'flipped header opcode', 'bad length of data end',
         'flipped byte in the summary', 'cut in the footer', 'cut at the summary',
         'zeroed footer', 'cut in the middle', 'cut file, bad length of the first chunk',
         '.part, bad length of the first chunk', '.part, too short a length of a middle chunk',
         '.part, zeroed middle chunk header',
         '.part, bad length of the index after a middle chunk',
         '.part, bad opcode after a middle chunk')


@pytest.mark.parametrize('name', CASES)
def test_damaged_file_corpus(bag, tmp_path, name):
    damaged, (from_summary, kept, damaged_chunks) = _case(name, bag)
    path = tmp_path / 'damaged.mcap'
    path.write_bytes(damaged)
    report = recover(str(path), str(tmp_path / 'out.mcap'))
    assert report.from_summary is from_summary, report.lines()
    assert report.total == kept, report.lines()
    assert report.chunks_damaged == damaged_chunks, report.lines()
    repaired, skipped = REPAIRS.get(name, (0, False))
    assert report.lengths_repaired == repaired, report.lines()
    assert (report.skipped_bytes > 0) is skipped, report.lines()
    with open(tmp_path / 'out.mcap', 'rb') as f:     # the output is a complete, indexed file
        assert sum(1 for _ in make_reader(f).iter_messages()) == kept


def test_replay_refuses_damaged_channel_metadata_with_exit_2(tmp_path, capsys):
    from landair_sim.replay_node import main as replay_main
    path = write_bag(tmp_path / 'qos.mcap', n=10, qos='- {depth: not-a-number}')
    assert replay_main([path]) == 2
    err = capsys.readouterr().err
    assert 'offered_qos_profiles entry is damaged' in err and f'recover {path}' in err, err
