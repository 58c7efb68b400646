"""``recover``: rebuild a valid, indexed MCAP from a file whose writer was killed (pure, no rclpy).

A file whose summary section (footer, summary, chunk indexes) is intact is rebuilt from it first:
schemas and channels from the summary, then every chunk the index names, read at its offset; a
damaged chunk (bad length, CRC, decompression) is skipped and every other chunk kept, so damage
in the first chunk (where the schema and channel records sit) costs that chunk only.

A recorder killed by SIGKILL (or a power cut, or a copy cut short) leaves ``<name>.mcap.part``
without summary, index or footer, possibly ending in half a chunk. ``recover`` then reads it record
by record from the start, keeps every complete record (schemas, channels, metadata, attachments and
every chunk whose CRC and decompression check out; a damaged chunk in the middle is skipped, not
fatal), stops at the first cut-off record, and writes a new file with summary and index. A record
length that cannot be right (past the end of the file, or an opcode no writer uses) is damage,
not the end: a chunk whose own fields give a length that checks out (CRC) is kept whole with that
length ("length repaired"); anything else is skipped up to the next chunk that checks out (the
bytes in between are counted), and only when there is none is the rest cut off.

It never writes over its input: by default ``x.mcap.part`` becomes ``x.mcap`` and any other
``x.mcap`` becomes ``x.recovered.mcap``; ``--output`` chooses the name, ``--in-place`` replaces
the input by an atomic rename once the new file is complete. A rosbag2-style folder is recovered
in place of its .part file, and its metadata.yaml is written. The report says how many messages
per topic were kept and what was dropped.
"""
import argparse
import collections
import dataclasses
import io
import json
import mmap
import os
import struct
import sys

import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import Attachment, Channel, Chunk, Header, Message, Metadata, Schema
from mcap.stream_reader import CRCValidationError, breakup_chunk
from mcap.writer import Writer

from landair_sim.bag_reader import MAGIC
from landair_sim.recorder import (COMPRESSIONS, DEFAULT_CHUNK_SIZE, PART_SUFFIX,
                                  rosbag2_metadata, write_text_atomic)

RECOVER_METADATA = 'landair_recover'
_CHUNK_ERRORS = (McapError, CRCValidationError, zstandard.ZstdError, ValueError, KeyError,
                 IndexError, EOFError, RuntimeError, MemoryError)


class RecoverError(Exception):
    """The input cannot be recovered or the output cannot be written (message says why)."""


@dataclasses.dataclass
class RecoveryReport:
    """What recover kept and dropped. messages: {topic: count kept}."""

    input: str
    output: str
    messages: dict
    chunks_kept: int = 0
    chunks_damaged: int = 0
    orphan_messages: int = 0     # messages of a channel whose record was lost
    truncated_bytes: int = 0     # bytes after the last complete record
    lengths_repaired: int = 0    # chunks with a bad record length, kept (own fields, CRC)
    skipped_bytes: int = 0       # damaged bytes skipped up to the next chunk that checks out
    input_complete: bool = False  # the input already had its data-end record
    profile: str = ''
    from_summary: bool = False   # rebuilt from the input's intact summary and chunk index

    @property
    def total(self):
        return sum(self.messages.values())

    def to_dict(self):
        d = dataclasses.asdict(self)
        d['total'] = self.total
        return d

    def lines(self):
        out = [f'recovered {self.total} messages from {self.input} into {self.output}']
        for topic, n in sorted(self.messages.items()):
            out.append(f'  {topic}: {n}')
        out.append(f'chunks kept: {self.chunks_kept}, damaged and skipped: '
                   f'{self.chunks_damaged}; bytes cut off at the end: {self.truncated_bytes}; '
                   f'messages without channel: {self.orphan_messages}')
        if self.lengths_repaired or self.skipped_bytes:
            out.append(f'bad record lengths: {self.lengths_repaired} chunks kept with the length '
                       f'of their own fields; {self.skipped_bytes} damaged bytes skipped to the '
                       'next good chunk')
        if self.from_summary:
            out.append('read through the input\'s intact summary and chunk index'
                       + (' (its damaged chunks skipped)' if self.chunks_damaged else ''))
        elif self.input_complete:
            out.append('note: the input was already a complete MCAP file')
        return out


def default_output(path):
    """``x.mcap.part`` -> ``x.mcap``; ``x.mcap`` (or anything else) -> ``x.recovered.mcap``."""
    if path.endswith('.mcap' + PART_SUFFIX):
        return path[:-len(PART_SUFFIX)]
    stem = path[:-5] if path.endswith('.mcap') else path
    return stem + '.recovered.mcap'


def _read(body, cls):
    return cls.read(ReadDataStream(io.BytesIO(body)))


# Opcodes an MCAP writer uses (0x80 and up are private records, skipped as the spec says).
_OPCODES = frozenset(int(op) for op in Opcode)
_CHUNK_FIXED = struct.Struct('<QQQII')   # start, end, uncompressed size, CRC, compression length
_COMPRESSION_NAMES = (b'', b'zstd', b'lz4')


def _chunk_length(buf, pos):
    """Length of the chunk record body at ``pos`` (its opcode byte) from the chunk's own
    fields, or None when they are not those of a chunk that fits in ``buf``."""
    at = pos + 9
    if at + _CHUNK_FIXED.size > len(buf):
        return None
    n = _CHUNK_FIXED.unpack_from(buf, at)[4]
    at += _CHUNK_FIXED.size
    if n > 4 or bytes(buf[at:at + n]) not in _COMPRESSION_NAMES or at + n + 8 > len(buf):
        return None
    records = int.from_bytes(buf[at + n:at + n + 8], 'little')
    length = _CHUNK_FIXED.size + n + 8 + records
    return length if pos + 9 + length <= len(buf) else None


def _good_chunk(buf, pos, length):
    """The records of the chunk at ``pos`` with body ``length`` if its CRC and decompression
    check out, else None."""
    if length is None:
        return None
    records = list(_chunk_records(bytes(buf[pos + 9:pos + 9 + length])))
    return records if records[0][0] == 'chunk_ok' else None


def _next_good_chunk(buf, start):
    """(offset, records) of the first chunk at or after ``start`` whose declared length is
    that of its own fields and whose CRC checks out, or None."""
    at = buf.find(b'\x06', start)
    while at >= 0:
        length = _chunk_length(buf, at)
        if length is not None and int.from_bytes(buf[at + 1:at + 9], 'little') == length:
            records = _good_chunk(buf, at, length)
            if records is not None:
                return at, length, records
        at = buf.find(b'\x06', at + 1)
    return None


def scan(path):
    """Yield ``(kind, record)`` for every complete record of the data section of ``path``.

    kind: 'header', 'schema', 'channel', 'message', 'metadata', 'attachment',
    'chunk_ok', 'chunk_damaged', 'length_repaired' (a chunk kept with the length of its own
    fields), 'skipped' (record: damaged bytes skipped to the next good chunk), 'data_end',
    'truncated' (record: number of bytes left over).
    """
    with open(path, 'rb') as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise RecoverError(f'{path}: not an MCAP file (bad magic at the start)')
        with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as buf:
            yield from _scan(buf)


def _scan(buf):
    size = len(buf)
    pos = len(MAGIC)
    while True:
        if size - pos < 9:
            yield 'truncated', size - pos
            return
        opcode = buf[pos]
        length = int.from_bytes(buf[pos + 1:pos + 9], 'little')
        if opcode == Opcode.CHUNK:
            # A record length that is not the chunk's own: kept whole if its fields check out.
            own = _chunk_length(buf, pos)
            records = _good_chunk(buf, pos, own) if own not in (None, length) else None
            if records is not None:
                yield 'length_repaired', None
                yield from records
                pos += 9 + own
                continue
        if length > size - pos - 9 or not (opcode in _OPCODES or opcode >= 0x80):
            # Damage, or the cut-off end of a .part file: skip to the next good chunk; the end
            # only if there is none.
            found = _next_good_chunk(buf, pos + 1)
            if found is None:
                yield 'truncated', size - pos
                return
            at, length, records = found
            yield 'skipped', at - pos
            yield from records
            pos = at + 9 + length
            continue
        body = bytes(buf[pos + 9:pos + 9 + length])
        pos += 9 + length
        try:
            if opcode == Opcode.HEADER:
                yield 'header', _read(body, Header)
            elif opcode == Opcode.SCHEMA:
                yield 'schema', _read(body, Schema)
            elif opcode == Opcode.CHANNEL:
                yield 'channel', _read(body, Channel)
            elif opcode == Opcode.MESSAGE:
                yield 'message', Message.read(ReadDataStream(io.BytesIO(body)), length)
            elif opcode == Opcode.METADATA:
                yield 'metadata', _read(body, Metadata)
            elif opcode == Opcode.ATTACHMENT:
                yield 'attachment', _read(body, Attachment)
            elif opcode == Opcode.CHUNK:
                yield from _chunk_records(body)
            elif opcode in (Opcode.DATA_END, Opcode.FOOTER):
                yield 'data_end', None
                return
        except _CHUNK_ERRORS:
            # A complete record whose content does not parse: skip it, keep going.
            yield 'chunk_damaged', None


def _chunk_records(body):
    try:
        chunk = _read(body, Chunk)
        records = breakup_chunk(chunk, validate_crc=True)
    except _CHUNK_ERRORS:
        yield 'chunk_damaged', None
        return
    yield 'chunk_ok', chunk.compression
    for record in records:
        kind = {Schema: 'schema', Channel: 'channel', Message: 'message'}.get(type(record))
        if kind:
            yield kind, record


def _resolve(input_path, output, in_place, overwrite):
    folder = None
    if os.path.isdir(input_path):
        folder = input_path
        names = sorted(os.listdir(folder))
        parts = [n for n in names if n.endswith('.mcap' + PART_SUFFIX)]
        mcaps = [n for n in names if n.endswith('.mcap')]
        candidates = parts or mcaps
        if len(candidates) != 1:
            raise RecoverError(f'{folder}: expected one .mcap.part or .mcap file in the folder, '
                               f'found {len(candidates)}')
        input_path = os.path.join(folder, candidates[0])
    if not os.path.isfile(input_path):
        raise RecoverError(f'input {input_path} is not a file')
    if in_place:
        if output is not None:
            raise RecoverError('give either --output or --in-place, not both')
        return input_path, input_path, folder
    output = os.path.abspath(output or default_output(input_path))
    if os.path.exists(output) and os.path.samefile(output, input_path):
        raise RecoverError(f'output {output} is the input; recover never overwrites its input '
                           '(use --in-place to replace it atomically)')
    if os.path.exists(output) and not overwrite:
        raise RecoverError(f'output {output} exists; choose --output or allow --overwrite')
    return input_path, output, folder


def recover(input_path, output=None, in_place=False, overwrite=False,
            chunk_size=DEFAULT_CHUNK_SIZE, compression='zstd'):
    """Rebuild ``input_path`` into a valid indexed MCAP; returns a RecoveryReport.

    output: target path (default: default_output()); in_place: replace the input atomically;
    overwrite: allow an existing output; chunk_size: bytes per chunk of the new file;
    compression: 'zstd', 'lz4' or 'none' for the new file. One streaming pass over the input.
    """
    if compression not in COMPRESSIONS:
        raise RecoverError(f'compression {compression!r} is not one of {sorted(COMPRESSIONS)}')
    input_path, output, folder = _resolve(os.path.abspath(input_path), output, in_place,
                                          overwrite)
    records = _summary_records(input_path)
    from_summary = records is not None
    if records is None:
        records = _collect(input_path)
    first = next(records, (None, None))
    if first[0] != 'header':
        raise RecoverError(f'{input_path}: the file ends before its MCAP header record is '
                           'complete: nothing to recover')
    report = RecoveryReport(input=input_path, output=output, messages={},
                            from_summary=from_summary)
    tmp = f'{output}.recovering{os.getpid()}'
    counts = collections.Counter()
    channel_info = {}
    first_last = [None, None]
    try:
        with open(tmp, 'wb') as f:
            writer = Writer(f, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
            report.profile = first[1].profile
            writer.start(profile=report.profile, library='landair_sim recover')
            schema_ids, channel_ids, topics = {}, {}, {}
            schemas = {}
            for kind, rec in records:
                if kind == 'schema':
                    schemas.setdefault(rec.id, rec)
                elif kind == 'channel' and rec.id not in channel_ids:
                    if rec.schema_id and rec.schema_id not in schema_ids:
                        s = schemas.get(rec.schema_id)
                        if s is None:
                            continue
                        schema_ids[rec.schema_id] = writer.register_schema(
                            s.name, s.encoding, s.data)
                    channel_ids[rec.id] = writer.register_channel(
                        rec.topic, rec.message_encoding, schema_ids.get(rec.schema_id, 0),
                        dict(rec.metadata))
                    topics[rec.id] = rec.topic
                    s = schemas.get(rec.schema_id)
                    channel_info[rec.topic] = (s.name if s else '', dict(rec.metadata))
                elif kind == 'message':
                    new_id = channel_ids.get(rec.channel_id)
                    if new_id is None:
                        report.orphan_messages += 1
                        continue
                    writer.add_message(new_id, rec.log_time, rec.data, rec.publish_time,
                                       rec.sequence)
                    counts[topics[rec.channel_id]] += 1
                    first_last[0] = rec.log_time if first_last[0] is None else min(
                        first_last[0], rec.log_time)
                    first_last[1] = rec.log_time if first_last[1] is None else max(
                        first_last[1], rec.log_time)
                elif kind == 'metadata' and rec.name != RECOVER_METADATA:
                    writer.add_metadata(rec.name, dict(rec.metadata))
                elif kind == 'attachment':
                    writer.add_attachment(rec.create_time, rec.log_time, rec.name,
                                          rec.media_type, rec.data)
                elif kind == 'chunk_ok':
                    report.chunks_kept += 1
                elif kind == 'chunk_damaged':
                    report.chunks_damaged += 1
                elif kind == 'truncated':
                    report.truncated_bytes = rec
                elif kind == 'length_repaired':
                    report.lengths_repaired += 1
                elif kind == 'skipped':
                    report.skipped_bytes += rec
                elif kind == 'data_end':
                    report.input_complete = True
            report.messages = {t: counts.get(t, 0) for t in topics.values()}
            writer.add_metadata(RECOVER_METADATA, {'json': json.dumps(report.to_dict())})
            writer.finish()
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, output)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)
    if folder is not None:
        _write_folder_metadata(folder, output, channel_info, counts, first_last)
    return report


def _summary_records(path):
    """(kind, record) as scan() yields them, from the intact summary section of ``path``:
    the header, the summary's schemas and channels, every indexed chunk read at its offset
    ('chunk_damaged' when it does not check out), the indexed metadata and attachments, then
    'data_end'. None when there is no readable summary with a chunk index (a .part file, a
    damaged footer or summary): the caller scans the file instead."""
    try:
        with open(path, 'rb') as f:
            summary = SeekingReader(f, validate_crcs=True).get_summary()
            f.seek(len(MAGIC))
            head = f.read(9)
            header = None
            if len(head) == 9 and head[0] == Opcode.HEADER:
                header = _read(f.read(int.from_bytes(head[1:], 'little')), Header)
    except (OSError, *_CHUNK_ERRORS):
        return None
    if summary is None or not summary.chunk_indexes or not summary.channels:
        return None
    return _summary_walk(path, summary, header)


def _summary_walk(path, summary, header):
    size = os.path.getsize(path)
    yield 'header', header or Header(profile='ros2', library='')
    for schema in summary.schemas.values():
        yield 'schema', schema
    for channel in summary.channels.values():
        yield 'channel', channel
    with open(path, 'rb') as f:
        def record_at(offset, length, opcode):
            if offset < len(MAGIC) or offset + length > size or length < 9:
                return None
            f.seek(offset)
            head = f.read(9)
            if head[0] != opcode or int.from_bytes(head[1:], 'little') != length - 9:
                return None
            return f.read(length - 9)
        for idx in sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset):
            body = record_at(idx.chunk_start_offset, idx.chunk_length, Opcode.CHUNK)
            if body is None:
                yield 'chunk_damaged', None
            else:
                yield from _chunk_records(body)
        for kind, cls, indexes, opcode in (
                ('metadata', Metadata, summary.metadata_indexes, Opcode.METADATA),
                ('attachment', Attachment, summary.attachment_indexes, Opcode.ATTACHMENT)):
            for idx in indexes:
                body = record_at(idx.offset, idx.length, opcode)
                try:
                    if body is not None:
                        yield kind, _read(body, cls)
                except _CHUNK_ERRORS:
                    pass
    yield 'data_end', None


def _collect(path):
    try:
        yield from scan(path)
    except OSError as exc:
        raise RecoverError(f'{path}: cannot read ({exc.strerror})') from None


def _write_folder_metadata(folder, output, channel_info, counts, first_last):
    topics = [{'name': topic, 'type': type_name,
               'offered_qos_profiles': meta.get('offered_qos_profiles', ''),
               'type_description_hash': meta.get('topic_type_hash', ''),
               'message_count': counts.get(topic, 0)}
              for topic, (type_name, meta) in channel_info.items()]
    name = os.path.basename(output)
    if name.endswith(PART_SUFFIX):
        return  # in-place on a .part file: not a finished rosbag2 folder yet
    write_text_atomic(os.path.join(folder, 'metadata.yaml'), rosbag2_metadata(
        name, topics, first_last[0] or 0, first_last[1] or 0))


def build_parser():
    parser = argparse.ArgumentParser(
        prog='recover',
        description='Rebuild a valid, indexed MCAP file from one whose writer was killed '
                    '(no summary/footer). Never overwrites its input.')
    parser.add_argument('input', help='MCAP file (e.g. run.mcap.part) or rosbag2 folder')
    parser.add_argument('-o', '--output', help='output file (default: x.mcap.part -> x.mcap, '
                        'x.mcap -> x.recovered.mcap)')
    parser.add_argument('--in-place', action='store_true',
                        help='replace the input by the recovered file (atomic rename)')
    parser.add_argument('--overwrite', action='store_true', help='allow an existing output')
    parser.add_argument('--json', action='store_true', help='print the report as JSON')
    return parser


def main(args=None):
    """Entry point of ``recover``; returns the exit status (0 ok, 2 bad input, 1 failure)."""
    opts = build_parser().parse_args(sys.argv[1:] if args is None else args)
    try:
        report = recover(opts.input, opts.output, opts.in_place, opts.overwrite)
    except RecoverError as exc:
        print(f'recover: error: {exc}', file=sys.stderr)
        return 2
    except OSError as exc:
        print(f'recover: error: {exc}', file=sys.stderr)
        return 1
    if opts.json:
        print(json.dumps(report.to_dict(), indent=2, sort_keys=True))
    else:
        print('\n'.join(report.lines()))
    return 0


if __name__ == '__main__':
    sys.exit(main())
