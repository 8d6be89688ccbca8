"""The one MCAP writer configuration of gearcm files (dataset and feature shards).

Kept apart from :mod:`synth.dataset.mcap_io` so that a process that only
writes feature shards (a ``gearcm features`` worker) does not import the
simulator's modules that the dataset writer needs.

:func:`add_message_batches` adds many messages at once: a dataset shard has ~80
per record, and the library's ``Writer.add_message`` builds a record object and
makes a dozen calls per message (~0.7 ms per record in all); a record's messages
are written as one buffer.  It writes the same bytes and keeps the same
statistics and indexes (the tests compare it with ``add_message`` byte for
byte); on a version of the ``mcap`` library whose writer it does not know it
falls back to ``add_message``.
"""

from __future__ import annotations

import struct
from collections.abc import Iterable, Sequence
from itertools import chain

from mcap.opcode import Opcode
from mcap.records import MessageIndex
from mcap.writer import CompressionType, IndexType, Writer

__all__ = ["CHUNK_BYTES", "INDEX_TYPES", "add_message_batches", "add_messages",
           "new_writer"]

#: Indexes written: no attachment index (gearcm writes no attachments, and a summary
#: offset pointing to an empty group is SUMMARY_OFFSET_WITHOUT_GROUP to pymcap-cli doctor).
INDEX_TYPES = IndexType.CHUNK | IndexType.MESSAGE | IndexType.METADATA


#: Uncompressed bytes per chunk [B].  Larger than the mcap writer's 1 MiB: zstd then finds
#: the repeats of periodic records across more of them (a shard of 50 healthy ideal
#: records 14 % smaller, cracked ones 2 %); a reader holds one chunk at a time.
CHUNK_BYTES = 4 << 20

class _MessageIndex(MessageIndex):
    """The library's MessageIndex record, written with one pack of all its entries
    (the library writes each timestamp and offset with a call of its own: ~3800 per
    dataset shard): the same bytes, opcode, length, channel, entry bytes, entries."""

    def write(self, stream) -> None:
        n = len(self.records)
        stream.write(_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + 16 * n, self.channel_id, 16 * n))
        stream.write(struct.pack(f"<{2 * n}Q", *chain.from_iterable(self.records)))


_INDEX_HEAD = struct.Struct("<BQHI")
#: A Message record's head: opcode, record length, channel id, sequence, log and publish time.
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED = _MESSAGE_HEAD.size - 9      # the fields before the data, in the length


def new_writer(stream) -> Writer:
    """The mcap writer every gearcm MCAP file is written with (chunks, CRCs, full summary)."""
    return Writer(stream, compression=CompressionType.ZSTD, index_types=INDEX_TYPES,
                  chunk_size=CHUNK_BYTES,
                  use_chunking=True, use_statistics=True, use_summary_offsets=True,
                  enable_crcs=True, enable_data_crcs=True)


def _internals(writer: Writer):
    """(chunk builder, statistics, chunk size, finalize) of a chunking writer of the mcap
    versions this module knows (1.x), else None."""
    try:
        builder = writer._Writer__chunk_builder
        stats = writer._Writer__statistics
        size = writer._Writer__chunk_size
        finalize = writer._Writer__finalize_chunk
        builder.record_writer._buffer.tell()
        builder.message_indices, builder.num_messages   # noqa: B018  (present?)
        builder.message_start_time, builder.message_end_time  # noqa: B018
        stats.channel_message_counts, stats.message_count  # noqa: B018
    except AttributeError:
        return None
    if builder is None:
        return None
    return builder, stats, size, finalize


def add_messages(writer: Writer, messages: Iterable[tuple[int, int, int, bytes]]) -> None:
    """Add messages (channel id, sequence, time [ns], data) in order, log_time =
    publish_time = time: what ``writer.add_message`` does for each."""
    add_message_batches(writer, (([c], [s], [t], [d]) for c, s, t, d in messages))


def add_message_batches(writer: Writer, batches: Iterable[tuple[Sequence[int], Sequence[int],
                                                                Sequence[int], Sequence[bytes]]]
                        ) -> None:
    """Add batches of messages (channel ids, sequences, times [ns], data), each batch in
    order, log_time = publish_time = time: what ``writer.add_message`` does for each message.

    A batch (a dataset record's ~80 messages) is written to the chunk as one joined
    buffer, its message-index entries and statistics updated together; the chunk is
    still closed right after the message that takes it past the chunk size, as the
    library does, so the file's bytes do not depend on how the messages are batched.
    """
    parts = _internals(writer)
    if parts is None:
        for chans, seqs, times, datas in batches:
            for channel, seq, t, data in zip(chans, seqs, times, datas, strict=True):
                writer.add_message(channel, log_time=t, data=data, publish_time=t, sequence=seq)
        return
    builder, stats, size, finalize = parts
    for chans, seqs, times, datas in batches:
        start, n = 0, len(datas)
        while start < n:
            buf = builder.record_writer._buffer   # the builder starts a new one per chunk
            pos = buf.tell()
            offsets, end = [], start
            while end < n:               # the messages up to the one that fills the chunk
                offsets.append(pos)
                pos += _MESSAGE_HEAD.size + len(datas[end])
                end += 1
                if pos > size:
                    break
            _add_segment(builder, stats, buf, chans[start:end], seqs[start:end],
                         times[start:end], datas[start:end], offsets)
            if pos > size:               # Writer.__maybe_finalize_chunk
                finalize()
            start = end


def _add_segment(builder, stats, buf, chans: Sequence[int], seqs: Sequence[int],
                 times: Sequence[int], datas: Sequence[bytes], offsets: list[int]) -> None:
    """Messages that go into the open chunk: Writer.add_message's statistics,
    ChunkBuilder.add_message's times and index, and the records, for all at once."""
    lo, hi = min(times), max(times)
    # Writer.add_message: the file's statistics (the first message sets the start)
    stats.message_start_time = lo if stats.message_count == 0 else \
        min(lo, stats.message_start_time)
    stats.message_end_time = max(hi, stats.message_end_time)
    counts = stats.channel_message_counts
    for channel in chans:
        counts[channel] += 1
    stats.message_count += len(datas)
    # ChunkBuilder.add_message: the chunk's times, its message index, the records
    builder.message_start_time = lo if builder.num_messages == 0 else \
        min(lo, builder.message_start_time)
    builder.message_end_time = max(hi, builder.message_end_time)
    indices = builder.message_indices
    for channel, t, offset in zip(chans, times, offsets, strict=True):
        index = indices.get(channel)
        if not index:
            index = indices[channel] = _MessageIndex(channel_id=channel, records=[])
        index.records.append((t, offset))
    builder.num_messages += len(datas)
    pack, fixed, opcode = _MESSAGE_HEAD.pack, _MESSAGE_FIXED, Opcode.MESSAGE
    # each record's head and data straight into the chunk's buffer (no joined copy first)
    buf.writelines([piece for channel, seq, t, data in zip(chans, seqs, times, datas,
                                                           strict=True)
                    for piece in (pack(opcode, fixed + len(data), channel, seq, t, t), data)])
