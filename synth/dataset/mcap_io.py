"""MCAP writer of a dataset shard, viewable in Foxglove / Lichtblick.

Layout of ``OUT/mcap/part-NNNNN.mcap`` (same shards as the Parquet files):

- ``/scenario`` (``json`` messages, ``jsonschema`` schema ``gearcm.Scenario``):
  one message at the start of each record with its labels, operating point,
  seed and split group.  Small metadata stays JSON: readable anywhere.
- The waveforms are binary: ``protobuf`` messages whose schema (encoding
  ``protobuf``) is the ``FileDescriptorSet`` of package ``gearcm``
  (:data:`PROTO_MESSAGES`, written out in :func:`proto_text`); Foxglove and
  Lichtblick decode them natively.  For each ``output.channels`` entry:

  - ``/<channel>`` (``gearcm.WaveformBlock``): the samples in blocks of
    ``output.mcap_block``: ``scenario_id``, ``channel``, ``unit``,
    ``fs_hz``, ``first_sample``, ``t0_s`` (time of the block's first sample
    within the record [s]) and ``samples`` (packed float32, the record's
    values bit for bit).  ``/accel_y.samples[:]`` against the index shows
    one block in the Plot panel.
  - ``/<channel>/stats`` (``gearcm.BlockStatistics``; not for the
    tachometer, :data:`NO_DERIVED`): mean, RMS, min, max and peak |x| of each
    block (:func:`synth.dataset.views.block_statistics`, float32), at the
    block's time: ``/accel_y/stats.rms`` plots over time.
  - ``/<channel>/spectrum`` (``gearcm.Spectrum``; not for the tachometer):
    one message per record at its start, the Welch amplitude spectrum
    (:func:`synth.dataset.views.amplitude_spectrum`; segments of
    :data:`SPECTRUM_SEGMENT` samples) up to fs / 2.56: ``frequency_hz`` and
    ``amplitude`` arrays, to plot one against the other.

- Time: ``log_time = publish_time`` in ns from a fixed epoch,
  :data:`EPOCH_NS` (2000-01-01T00:00:00Z), never the wall clock.  Record with
  scenario index i starts at ``EPOCH_NS + i * slot_ns`` (slot = longest
  record rounded up to whole seconds, plus 1 s) so that records never overlap
  and times are unique across the dataset; a block starts at
  ``round(first_sample / fs_hz * 1e9)`` ns after its record.
- Metadata records (each name once): ``gearcm.dataset`` (key ``info``: the
  same JSON as the Parquet ``gearcm`` metadata) and ``gearcm.scenarios``
  (key: scenario id, value: that record's ``/scenario`` fields as JSON).
- zstd-compressed chunks, CRCs, message, chunk and metadata indexes,
  statistics and summary offsets (:func:`new_writer`); no attachment index,
  as there are no attachments (an empty indexed group is an error to
  ``pymcap-cli doctor``).
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from functools import lru_cache
from pathlib import Path

import numpy as np

from synth import __version__
from synth.crack import BODY_MODELS, CRACK_MODELS, DEFAULT_BODY
from synth.dataset.mcap_writer import CHUNK_BYTES as CHUNK_BYTES  # re-exported
from synth.dataset.mcap_writer import INDEX_TYPES as INDEX_TYPES  # re-exported
from synth.dataset.mcap_writer import add_message_batches, new_writer
from synth.dataset.protowire import ProtoField, ProtoMessage, file_descriptor_set, proto_source
from synth.dataset.spec import Scenario
from synth.dataset.views import STATISTICS, amplitude_spectrum, block_statistics
from synth.record import Record
from synth.sensor import ANALYSER_RATIO

#: 2000-01-01T00:00:00Z in ns since the Unix epoch: the fixed origin of log_time.
EPOCH_NS = 946_684_800 * 10**9
PROFILE = ""

SCENARIO_SCHEMA = {
    "title": "gearcm.Scenario",
    "description": "Labels, operating point and seed of one simulated record",
    "type": "object",
    "properties": {
        "index": {"type": "integer"}, "scenario_id": {"type": "string"},
        "seed": {"type": "integer"}, "repeat": {"type": "integer"},
        "split_group": {"type": "string"},
        "crack_level_pct": {"type": "number", "description": "crack level [%]"},
        "crack_angle_deg": {"type": "number", "description": "crack angle [deg]"},
        "limiting_line": {"type": "string", "enum": list(CRACK_MODELS)},
        "rpm": {"type": "number", "description": "pinion speed [rpm]"},
        "torque_nm": {"type": "number", "description": "pinion torque [N m]"},
        "snr_db": {"type": ["number", "null"], "description": "SNR [dB]; null: no noise"},
        "duration_s": {"type": "number"}, "fs_hz": {"type": "number"},
        "n_samples": {"type": "integer"},
        "crack_mouth": {"type": "string", "enum": ["on", "off"],
                        "description": "crack-mouth term forced on/off (absent: auto)"},
        "body": {"type": "string", "enum": list(BODY_MODELS),
                 "description": f"gear body (absent: {DEFAULT_BODY})"},
        "realism": {"type": "string",
                    "description": "the [realism] spec, JSON (absent: ideal signals)"},
        "machine_id": {"type": "string",
                       "description": "the record's machine ([realism] machines; absent: "
                                      "none)"},
        "machine_seed": {"type": "integer", "description": "that machine's seed"},
        "realised": {"type": "string",
                     "description": "the record's realised nuisance values, JSON (metadata, "
                                    "not features; absent: ideal signals)"},
    },
}
SCENARIO_SCHEMA["required"] = [k for k in SCENARIO_SCHEMA["properties"]
                               if k not in ("crack_mouth", "body", "realism", "realised",
                                            "machine_id", "machine_seed")]
#: Waveform channels without statistics and spectrum topics (pulse trains).
NO_DERIVED = ("tach",)
#: Welch segment of the spectrum topic [samples]: fs / 1024 resolution (25 Hz at 25.6 kHz),
#: about 400 bins up to fs / 2.56, so the topic costs ~2 kB per record.
SPECTRUM_SEGMENT = 1024
PROTO_PACKAGE = "gearcm"
PROTO_FILE = "gearcm/dataset.proto"
WAVEFORM_BLOCK = ProtoMessage("WaveformBlock", (
    ProtoField("scenario_id", 1, "string", description="record (16 hex digits)"),
    ProtoField("channel", 2, "string"),
    ProtoField("unit", 3, "string"),
    ProtoField("fs_hz", 4, "double", description="sampling rate [Hz]"),
    ProtoField("first_sample", 5, "uint64", description="index of samples[0] in the record"),
    ProtoField("t0_s", 6, "double", description="time of samples[0] in the record [s]"),
    ProtoField("samples", 7, "float", repeated=True, description="[unit]"),
), "A block of consecutive samples of one sensor channel")
BLOCK_STATISTICS = ProtoMessage("BlockStatistics", (
    ProtoField("scenario_id", 1, "string"),
    ProtoField("channel", 2, "string"),
    ProtoField("unit", 3, "string"),
    ProtoField("first_sample", 4, "uint64"),
    ProtoField("n_samples", 5, "uint32", description="samples in the block"),
    ProtoField("t0_s", 6, "double", description="time of the block's first sample [s]"),
    ProtoField("mean", 7, "float", description="[unit]"),
    ProtoField("rms", 8, "float", description="[unit]"),
    ProtoField("min", 9, "float", description="[unit]"),
    ProtoField("max", 10, "float", description="[unit]"),
    ProtoField("peak", 11, "float", description="max |x| [unit]"),
), "Statistics of one block of a channel (plottable over time)")
SPECTRUM = ProtoMessage("Spectrum", (
    ProtoField("scenario_id", 1, "string"),
    ProtoField("channel", 2, "string"),
    ProtoField("unit", 3, "string"),
    ProtoField("fs_hz", 4, "double", description="sampling rate [Hz]"),
    ProtoField("segment", 5, "uint32", description="Welch segment length [samples]"),
    ProtoField("df_hz", 6, "double", description="frequency resolution fs / segment [Hz]"),
    ProtoField("frequency_hz", 7, "float", repeated=True, description="[Hz]"),
    ProtoField("amplitude", 8, "float", repeated=True,
               description="single-sided peak amplitude [unit]"),
), "Welch amplitude spectrum of one record (Hann, half-overlapping segments)")
PROTO_MESSAGES = (WAVEFORM_BLOCK, BLOCK_STATISTICS, SPECTRUM)
_BY_SCHEMA_NAME = {f"gearcm.{m.name}": m for m in PROTO_MESSAGES}
#: The protobuf schema data of every binary channel: FileDescriptorSet of package gearcm.
PROTO_SCHEMA = file_descriptor_set(PROTO_FILE, PROTO_PACKAGE, PROTO_MESSAGES)


def proto_text() -> str:
    """The ``.proto`` source of :data:`PROTO_SCHEMA` (for the docs)."""
    return proto_source(PROTO_PACKAGE, PROTO_MESSAGES)


def message_problems(schema_name: str, topic: str, data: bytes) -> list[str]:
    """What is wrong with one binary gearcm message (empty: nothing), for validation.

    The message must decode with its schema and hold sensible values: finite
    numbers, a positive rate, a block's ``t0_s = first_sample / fs_hz`` and
    non-empty samples, statistics with min <= mean <= max and peak = max |x|,
    a spectrum's frequencies 0, df, 2 df, ... beside as many amplitudes >= 0,
    and a ``channel`` that the topic names.
    """
    msg = _BY_SCHEMA_NAME.get(schema_name)
    if msg is None:
        return [f"schema {schema_name!r} is not one of gearcm's ({sorted(_BY_SCHEMA_NAME)})"]
    try:
        v = msg.decode(data)
    except (ValueError, UnicodeDecodeError) as exc:
        return [f"does not decode as {schema_name}: {exc}"]
    out = []
    if not topic.startswith(f"/{v['channel']}") or not v["channel"]:
        out.append(f"channel {v['channel']!r} on topic {topic!r}")
    scalars = [k for k, val in v.items() if isinstance(val, float)]
    bad = [k for k in scalars if not math.isfinite(v[k])]
    if bad:
        out.append(f"non-finite {', '.join(bad)}")
    arrays = {k: val for k, val in v.items() if hasattr(val, "dtype")}
    for k, arr in arrays.items():
        if not np.all(np.isfinite(arr)):
            out.append(f"non-finite values in {k}")
    if msg is WAVEFORM_BLOCK:
        if not v["fs_hz"] > 0:
            out.append(f"fs_hz = {v['fs_hz']}")
        elif abs(v["t0_s"] - v["first_sample"] / v["fs_hz"]) > 1e-9 * (1 + abs(v["t0_s"])):
            out.append(f"t0_s = {v['t0_s']} is not first_sample / fs_hz")
        if v["samples"].size == 0:
            out.append("no samples")
    elif msg is BLOCK_STATISTICS and not bad:
        # float32 rounding is monotone, and min, max are samples: these hold exactly
        lo, hi = v["min"], v["max"]
        if v["n_samples"] < 1 or not lo <= v["mean"] <= hi:
            out.append(f"n_samples {v['n_samples']}, min {lo}, mean {v['mean']}, max {hi}")
        if v["peak"] != max(abs(lo), abs(hi)) or not 0 <= v["rms"] <= v["peak"]:
            out.append(f"peak {v['peak']} / rms {v['rms']} disagree with min {lo}, max {hi}")
    elif msg is SPECTRUM:
        f, a = v["frequency_hz"], v["amplitude"]
        want = (np.arange(f.size) * v["df_hz"]).astype(np.float32)
        if f.size != a.size or f.size == 0:
            out.append(f"{f.size} frequencies, {a.size} amplitudes")
        elif not np.array_equal(f, want):
            out.append("frequency_hz is not 0, df_hz, 2 df_hz, ...")
        if np.any(a < 0):
            out.append("negative amplitude")
    return out


def _dumps(obj: object) -> bytes:
    return json.dumps(obj, sort_keys=True, separators=(",", ":")).encode()


#: Encoders of the fields that differ from block to block (ProtoMessage.encoder): a
#: record's ~80 messages are encoded without a dict or a type dispatch per field.
_BLOCK_TAIL = WAVEFORM_BLOCK.encoder("first_sample", "t0_s", "samples")
_STATS_TAIL = BLOCK_STATISTICS.encoder("first_sample", "n_samples", "t0_s", *STATISTICS)
#: float32 values above this round to inf, which the field encoder refuses (OverflowError)
_FLOAT32_MAX = float(np.finfo(np.float32).max)


@lru_cache(maxsize=16)
def _block_layout(fs: float, n: int, block: int) -> tuple:
    """What the block messages of a record of ``n`` samples at ``fs`` share whatever its
    values: per block its first sample, its time offset [ns] and the encoded fields
    between the common prefix and the values (first_sample, t0_s and the samples'
    key and length of a WaveformBlock; first_sample, n_samples and t0_s of its
    BlockStatistics).  Made by the field encoders themselves (a None field is left
    out), so the bytes are theirs."""
    firsts = tuple(range(0, n, block))
    t0s = [first / fs for first in firsts]
    offsets = tuple(int(round(t0 * 1e9)) for t0 in t0s)
    wave_heads, stats_heads = [], []
    for first, t0 in zip(firsts, t0s, strict=True):
        count = min(block, n - first)
        probe = np.zeros(count, "<f4")              # the samples field without its values
        wave_heads.append(_BLOCK_TAIL(first, t0, probe)[:-probe.nbytes])
        stats_heads.append(_STATS_TAIL(first, count, t0, None, None, None, None, None))
    return firsts, offsets, tuple(wave_heads), tuple(stats_heads)


#: The key of each statistic's float field (fields 7-11), as the field encoder writes it.
_STATS_KEYS = tuple(BLOCK_STATISTICS.encoder(name)(1.0)[:-4] for name in STATISTICS)
_STATS_ROW = np.dtype([(f"{part}{k}", "u1" if part == "key" else "<f4")
                       for k in range(len(STATISTICS)) for part in ("key", "value")])


def _stats_values(stats: dict[str, np.ndarray], heads: tuple) -> list[bytes]:
    """The encoded statistic fields of each block, after its head: key and float32 of each
    value.  Built for all blocks at once when no value is left out or refused by the
    field encoder (0.0 is proto3's default, non-finite or out of float32 range values
    go through it), else block by block with the encoder: the same bytes either way."""
    columns = np.stack([stats[name] for name in STATISTICS])
    if np.all((columns != 0.0) & (np.abs(columns) < _FLOAT32_MAX)):
        rows = np.empty(columns.shape[1], _STATS_ROW)
        for k, key in enumerate(_STATS_KEYS):
            rows[f"key{k}"] = key[0]
            rows[f"value{k}"] = columns[k]
        raw = rows.tobytes()
        size = _STATS_ROW.itemsize
        return [raw[i * size:(i + 1) * size] for i in range(len(heads))]
    return [_STATS_TAIL(None, None, None, *values)
            for values in zip(*(c.tolist() for c in columns), strict=True)]


def _record_messages(scenario_id: str, record: Record, channels: Sequence[str], block: int,
                     start: int, cutoff_ratio: float) -> tuple[list[str], list[int], list[bytes]]:
    """(topics, log times, data) of one record's binary messages, in time order: each
    channel's spectrum at the start, then block by block each channel's samples and
    statistics.

    A message's fields are encoded in number order, so the fields every block of a
    channel shares are encoded once (``prefix``), those every record of the same length
    shares once per shard (:func:`_block_layout`), and the values appended (protobuf
    parses a concatenation as one message; the bytes equal the whole message's).
    """
    fs = record.fs_hz
    n = record.n_samples
    firsts, offsets, wave_heads, stats_heads = _block_layout(fs, n, block)
    per_block: list[list] = [[] for _ in firsts]
    topics, times, datas = [], [], []
    for ch in channels:
        wave, unit = record.waveforms[ch], record.units.get(ch, "")
        ident = {"scenario_id": scenario_id, "channel": ch, "unit": unit}
        prefix = WAVEFORM_BLOCK.encode(dict(ident, fs_hz=fs))
        # a view of the float32 bytes: a block's slice is joined into its message without
        # the two copies of ``tobytes`` and of slicing bytes
        raw = memoryview(np.ascontiguousarray(wave, dtype="<f4")).cast("B")
        topic = f"/{ch}"
        for msgs, first, head in zip(per_block, firsts, wave_heads, strict=True):
            msgs.append((topic, b"".join((prefix, head, raw[4 * first:4 * (first + block)]))))
        if ch not in NO_DERIVED:
            prefix = BLOCK_STATISTICS.encode(ident)
            values = _stats_values(block_statistics(wave, block), stats_heads)
            topic = f"/{ch}/stats"
            for msgs, head, tail in zip(per_block, stats_heads, values, strict=True):
                msgs.append((topic, b"".join((prefix, head, tail))))
            freq, amp = amplitude_spectrum(wave, fs, SPECTRUM_SEGMENT, cutoff=fs / cutoff_ratio)
            topics.append(f"/{ch}/spectrum")
            times.append(start)
            datas.append(SPECTRUM.encode(dict(
                ident, fs_hz=fs, segment=SPECTRUM_SEGMENT, df_hz=fs / SPECTRUM_SEGMENT,
                frequency_hz=freq, amplitude=amp)))
    for offset, msgs in zip(offsets, per_block, strict=True):
        for topic, data in msgs:
            topics.append(topic)
            times.append(start + offset)
            datas.append(data)
    return topics, times, datas


def _scenario_fields(scenario: Scenario, record: Record) -> dict:
    """The ``/scenario`` message of one record: its scenario, its length and what it realised."""
    fields = dict(scenario.to_dict(), n_samples=scenario.n_samples)
    if record.metadata:
        fields["realised"] = metadata_json(record.metadata)
    return fields


def write_mcap_shard(path: str | Path, scenarios: Sequence[Scenario], records: Sequence[Record],
                     channels: Sequence[str], info: dict, block: int, slot_ns: int) -> None:
    """Write one shard to ``path`` (the caller renames it into place)."""
    with open(path, "wb") as stream:
        writer = new_writer(stream)
        writer.start(profile=PROFILE, library=f"gearcm {__version__}")
        scen_schema = writer.register_schema("gearcm.Scenario", "jsonschema",
                                             _dumps(SCENARIO_SCHEMA))
        scen_channel = writer.register_channel("/scenario", "json", scen_schema)
        schema_ids = {m.name: writer.register_schema(f"{PROTO_PACKAGE}.{m.name}", "protobuf",
                                                     PROTO_SCHEMA) for m in PROTO_MESSAGES}
        topics = {}
        for ch in channels:
            topics[f"/{ch}"] = writer.register_channel(f"/{ch}", "protobuf",
                                                       schema_ids["WaveformBlock"])
            if ch not in NO_DERIVED:
                topics[f"/{ch}/stats"] = writer.register_channel(
                    f"/{ch}/stats", "protobuf", schema_ids["BlockStatistics"])
                topics[f"/{ch}/spectrum"] = writer.register_channel(
                    f"/{ch}/spectrum", "protobuf", schema_ids["Spectrum"])
        writer.add_metadata("gearcm.dataset", {"info": json.dumps(
            info, sort_keys=True, separators=(",", ":"))})
        fields_of = [_scenario_fields(s, r) for s, r in zip(scenarios, records, strict=True)]
        writer.add_metadata("gearcm.scenarios", {
            s.scenario_id: _dumps(f).decode() for s, f in zip(scenarios, fields_of, strict=True)})
        seq = dict.fromkeys([scen_channel, *topics.values()], 0)

        def batches():
            """(channel ids, sequences, times, data) of each record's messages, in order."""
            for n, (scenario, record) in enumerate(zip(scenarios, records, strict=True)):
                start = EPOCH_NS + scenario.index * slot_ns
                names, times, datas = _record_messages(scenario.scenario_id, record, channels,
                                                       block, start, ANALYSER_RATIO)
                chans = [scen_channel, *(topics[name] for name in names)]
                seqs = []
                for channel in chans:
                    seqs.append(seq[channel])
                    seq[channel] += 1
                yield chans, seqs, [start, *times], [_dumps(fields_of[n]), *datas]

        add_message_batches(writer, batches())
        writer.finish()


def metadata_json(metadata) -> str:
    """A record's metadata as canonical JSON (numpy scalars as numbers)."""
    def plain(v):
        if isinstance(v, np.generic):
            return v.item()
        raise TypeError(f"metadata value {v!r} is not JSON")

    return json.dumps(dict(metadata), sort_keys=True, separators=(",", ":"), default=plain)
