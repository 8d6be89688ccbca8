"""The feature vectors on their own MCAP topic, to replay beside a dataset's signals.

Layout of ``OUT/mcap/part-NNNNN.mcap`` written by ``gearcm features`` (one
file per dataset shard, the same shard names as the dataset's own
``mcap/part-NNNNN.mcap``):

- Channel ``/features`` (schema ``gearcm.Features``, ``json`` message
  encoding, ``jsonschema`` schema): one message per record holding its
  ``scenario_index``, ``scenario_id``, the dataset's label columns
  (crack level, angle, limiting line, rpm, torque, SNR, split group, ...),
  ``healthy_scenario_id`` (the partner of methods 1 and 2, null if none) and
  one number per feature, all at the top level so that a plot path is
  ``/features.kurtosis``.  A feature that is NaN (undefined, e.g. method 1
  without a healthy record) is written as ``null``: JSON has no NaN.
  Numbers are written with Python's shortest round-trip ``repr``, so they
  read back as exactly the float64 of the Parquet table.
- Time: ``log_time = publish_time`` of a record's message equals the
  ``log_time`` of that record's ``/scenario`` message in the dataset's MCAP
  (ns from :data:`synth.dataset.mcap_io.EPOCH_NS`), so that opened together
  in Foxglove / Lichtblick the features appear at the start of the record
  they describe.
- The order-domain TSA column of the Parquet table (``ord_tsa``, a waveform),
  its noise per mesh-harmonic band (``ord_tsa_noise``) and its lines' order
  spectrum (``ord_tsa_leak``) are not repeated here.
- Metadata record ``gearcm.features`` (key ``info``: the same JSON as the
  feature Parquet ``gearcm`` metadata).
- zstd-compressed chunks, CRCs, indexes, statistics and summary offsets,
  written as in :mod:`synth.dataset.mcap_io` (:func:`~synth.dataset.mcap_writer.new_writer`).
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from mcap.reader import make_reader

from synth import __version__
from synth.dataset.mcap_writer import new_writer
from synth.exceptions import InputError

if TYPE_CHECKING:  # pandas is imported by the reader only: writers (workers) never need it
    import pandas as pd

FEATURES_TOPIC = "/features"
SCHEMA_NAME = "gearcm.Features"
METADATA_NAME = "gearcm.features"
MCAP_MAGIC = b"\x89MCAP0\r\n"
_STRING_LABELS = ("scenario_id", "split_group", "limiting_line", "healthy_scenario_id")


def _dumps(obj: object) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), allow_nan=False).encode()


def feature_schema(labels: Sequence[str], names: Sequence[str],
                   text_labels: Sequence[str] = ()) -> dict:
    """JSON schema of a ``gearcm.Features`` message with these label and feature fields;
    ``text_labels``: labels whose values are text besides the usual ones (a dataset's
    ``gearbox_id``, ``machine_id``, ``realised``, an ingested one's ``record_name``)."""
    props: dict[str, dict] = {}
    for k in labels:
        if k in _STRING_LABELS or k in text_labels:
            props[k] = {"type": ["string", "null"]}
        elif k in ("scenario_index", "seed", "repeat", "n_samples"):
            props[k] = {"type": "integer"}
        else:
            props[k] = {"type": ["number", "null"]}
    props["healthy_scenario_id"] = {
        "type": ["string", "null"],
        "description": "healthy record of methods 1 and 2 (null: none at this operating point)"}
    for k in names:
        props[k] = {"type": ["number", "null"], "description": "null: undefined (NaN)"}
    return {"title": SCHEMA_NAME,
            "description": "Feature vector of one record (gearcm features)",
            "type": "object", "properties": props}


def _json_value(v: object) -> object:
    kind = type(v)
    if kind is float:          # most values: the features (a fast path, same result)
        return v if math.isfinite(v) else None
    if kind is str or kind is int or v is None:
        return v
    if hasattr(v, "item"):     # numpy scalar -> Python
        v = v.item()
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v


def feature_message(row: Mapping[str, object]) -> bytes:
    """JSON bytes of one ``gearcm.Features`` message (NaN and inf become null)."""
    return _dumps({str(k): _json_value(v) for k, v in row.items()})


def _message_sorted(row: Mapping[str, object], keys: list[str]) -> bytes:
    """:func:`feature_message` of a row whose keys are ``keys`` (sorted): the same bytes,
    without sorting every row's keys again."""
    if len(row) == len(keys):
        try:
            return json.dumps({k: _json_value(row[k]) for k in keys}, separators=(",", ":"),
                              allow_nan=False).encode()
        except KeyError:
            pass
    return feature_message(row)


def write_features_mcap(path: str | Path, rows: Sequence[Mapping[str, object]],
                        log_times: Sequence[int], labels: Sequence[str],
                        names: Sequence[str], info: dict) -> None:
    """Write one feature shard to ``path`` (the caller renames it into place).

    Parameters
    ----------
    rows : per record, the label fields, ``healthy_scenario_id`` and the features
    log_times : per record, log_time of its record in the dataset's MCAP [ns]
    labels, names : label and feature field names (for the schema)
    info : dataset-level metadata (JSON-serialisable)
    """
    if len(rows) != len(log_times):
        raise InputError(f"write_features_mcap: {len(rows)} rows but {len(log_times)} log times")
    with open(path, "wb") as stream:
        writer = new_writer(stream)
        writer.start(profile="", library=f"gearcm {__version__}")
        # the labels' types from their values: a realistic or multi-gearbox dataset's text
        # labels typed as numbers failed `gearcm inspect --validate` on every message
        text = [k for k in labels if any(isinstance(row.get(k), str) for row in rows)]
        schema = writer.register_schema(SCHEMA_NAME, "jsonschema",
                                        _dumps(feature_schema(labels, names, text)))
        channel = writer.register_channel(FEATURES_TOPIC, "json", schema)
        writer.add_metadata(METADATA_NAME, {"info": json.dumps(
            info, sort_keys=True, separators=(",", ":"), allow_nan=False)})
        keys = sorted(str(k) for k in rows[0]) if rows else []
        for n, (row, t) in enumerate(zip(rows, log_times, strict=True)):
            writer.add_message(channel, log_time=int(t), publish_time=int(t),
                               data=_message_sorted(row, keys), sequence=n)
        writer.finish()


def _check_whole(path: Path) -> None:
    try:
        size = path.stat().st_size
        with open(path, "rb") as f:
            head = f.read(8)
            f.seek(max(size - 8, 0), os.SEEK_SET)
            tail = f.read(8)
    except OSError as exc:
        raise InputError(f"{path}: cannot read the MCAP file ({exc.strerror})") from None
    if head != MCAP_MAGIC:
        raise InputError(f"{path}: not an MCAP file (bad magic)")
    if size < 16 or tail != MCAP_MAGIC:
        raise InputError(f"{path}: truncated MCAP file (no closing magic); regenerate it")


def record_log_times(path: str | Path, topic: str = "/scenario", *, checked: bool = False
                     ) -> dict[str, int]:
    """log_time [ns] of each record's ``/scenario`` message in a dataset MCAP shard.

    Returns ``scenario_id -> log_time``. Checks the file's magic at both ends
    and the CRC of every chunk read; a truncated or corrupt file raises a
    ValueError naming it.  ``checked``: the caller has checked the whole file's
    SHA-256 (the dataset manifest's, a stronger check than the chunks' CRCs), so the
    times may come from the summary alone (:func:`_summary_log_times`: no chunk is
    read; the chunks hold the waveforms too, and decompressing them was 0.3-0.4 ms a
    record of ``gearcm features``); the same times (tested), read from the chunks
    where the summary does not give them.
    """
    path = Path(path)
    _check_whole(path)
    out: dict[str, int] = {}
    try:
        with open(path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            if checked:
                times = _summary_log_times(f, reader, topic)
                if times is not None:
                    return times
            messages = _indexed_messages(f, reader, topic)
            if messages is None:        # no message index: read every message
                f.seek(0)
                messages = (m for _s, _c, m in make_reader(f, validate_crcs=True).iter_messages(
                    topics=[topic], log_time_order=False))
            for message in messages:
                sid = json.loads(message.data)["scenario_id"]
                out[sid] = int(message.log_time)
    except InputError:
        raise
    except Exception as exc:  # the mcap reader raises many types on a damaged file
        raise InputError(f"{path}: corrupt MCAP file ({type(exc).__name__}: {exc})") from None
    return out


def _summary_log_times(f, reader, topic: str) -> dict[str, int] | None:
    """``scenario_id -> log_time`` of a dataset shard from its summary: the message indexes
    of ``topic`` give the log times, and the ``gearcm.scenarios`` metadata (one entry per
    record, its ``/scenario`` fields) the ids and scenario indexes.  A record with scenario
    index i starts at EPOCH_NS + i·slot (synth.dataset.mcap_io: the layout), so the times
    in increasing order are the records' in increasing index.  None where the summary
    lacks any of it or the counts disagree (then the chunks are read)."""
    from mcap.data_stream import ReadDataStream
    from mcap.records import MessageIndex, Metadata

    summary = reader.get_summary()
    if summary is None or not summary.chunk_indexes:
        return None
    meta = [m for m in summary.metadata_indexes if m.name == "gearcm.scenarios"]
    channels = [cid for cid, ch in summary.channels.items() if ch.topic == topic]
    if len(meta) != 1 or len(channels) != 1 or \
            not all(ci.message_index_offsets for ci in summary.chunk_indexes):
        return None
    f.seek(meta[0].offset + 9)                                 # opcode and record length
    entries = Metadata.read(ReadDataStream(f)).metadata
    try:
        order = sorted((int(json.loads(v)["index"]), sid) for sid, v in entries.items())
    except (ValueError, KeyError, TypeError):   # not this layout's entries: read the chunks
        return None
    times = []
    for ci in summary.chunk_indexes:
        offset = ci.message_index_offsets.get(channels[0])
        if offset is not None:
            f.seek(offset + 9)
            times += [t for t, _pos in MessageIndex.read(ReadDataStream(f)).records]
    times.sort()
    if len(times) != len(order) or len(set(times)) != len(times) or \
            len({i for i, _ in order}) != len(order):
        return None
    return {sid: int(t) for (_i, sid), t in zip(order, times, strict=True)}


def _indexed_messages(f, reader, topic: str) -> list | None:
    """The messages of ``topic``, read through the message indexes; None without them.

    A dataset shard holds ~80 messages per record, one of them on ``/scenario``:
    decoding only the indexed ones (each chunk read, decompressed and its CRC
    checked once) instead of every record of every chunk.
    """
    import struct
    from io import BytesIO

    from mcap.data_stream import ReadDataStream
    from mcap.records import Chunk, Message, MessageIndex
    from mcap.stream_reader import get_chunk_data_stream

    summary = reader.get_summary()
    if summary is None or not summary.chunk_indexes or \
            not all(ci.message_index_offsets for ci in summary.chunk_indexes):
        return None
    channels = [cid for cid, ch in summary.channels.items() if ch.topic == topic]
    out = []
    for ci in summary.chunk_indexes:
        offsets = [ci.message_index_offsets[c] for c in channels
                   if c in ci.message_index_offsets]
        if not offsets:
            continue
        f.seek(ci.chunk_start_offset + 9)                     # opcode and record length
        stream, size = get_chunk_data_stream(Chunk.read(ReadDataStream(f)), validate_crc=True)
        data = stream.read(size)
        for offset in offsets:
            f.seek(offset + 9)
            for _t, pos in MessageIndex.read(ReadDataStream(f)).records:
                (length,) = struct.unpack_from("<Q", data, pos + 1)
                out.append(Message.read(ReadDataStream(BytesIO(data[pos + 9:pos + 9 + length])),
                                        length))
    return out


def read_features_mcap(path: str | Path) -> pd.DataFrame:
    """Read the ``/features`` messages of one file, or of ``OUT/mcap/part-*.mcap``, into a frame.

    One row per message, sorted by ``scenario_index``, with a ``log_time``
    column [ns]; null values come back as NaN (numbers) or None (text).
    """
    path = Path(path)
    files = [path] if path.is_file() else sorted((path / "mcap" if (path / "mcap").is_dir()
                                                  else path).glob("part-*.mcap"))
    if not files:
        raise InputError(f"{path}: no feature MCAP files found")
    rows = []
    for file in files:
        _check_whole(file)
        with open(file, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            for _s, _c, message in reader.iter_messages(topics=[FEATURES_TOPIC],
                                                        log_time_order=False):
                rows.append(dict(json.loads(message.data), log_time=message.log_time))
    import pandas as pd

    df = pd.DataFrame(rows)
    if "scenario_index" in df.columns:
        df = df.sort_values("scenario_index", kind="stable")
    return df.reset_index(drop=True)
