"""Parquet writer of a dataset shard: one row per record.

Layout of ``OUT/parquet/`` (a pyarrow dataset; read it with
``pyarrow.dataset.dataset(OUT / "parquet")``, ``pandas.read_parquet`` or
:func:`synth.dataset.readers.read_parquet`):

- ``part-NNNNN.parquet``, one file per shard, no directory partitioning.
  Shard k holds the scenarios with index ``k * records_per_shard`` up to the
  next shard's first, in index order, in one row group.  Filter on the
  columns (e.g. ``split_group``) rather than on paths.
- Columns, in this order:

  ========================  ==============  ====================================
  scenario_index            int64           position in the design order
  scenario_id               string          16 hex digits (stable content hash)
  split_group               string          operating-condition group label
  seed                      int64           per-scenario seed (< 2**63)
  repeat                    int32           repeat number of the design point
  crack_level_pct           float64         crack level [%]
  crack_angle_deg           float64         crack angle [deg]
  limiting_line             string          fe-map | mll | straight | parabolic
  rpm                       float64         pinion speed [rpm]
  torque_nm                 float64         pinion torque [N m]
  snr_db                    float64, null   SNR [dB]; null: no added noise
  duration_s                float64         record length [s]
  fs_hz                     float64         sampling rate [Hz]
  n_samples                 int64           samples per waveform
  gearbox_id                string          (specs with a ``gearbox`` key only)
  gearbox_hash              string          fingerprint of the gearbox's physics
  pinion_teeth, gear_teeth  int32           tooth counts (mesh order = pinion_teeth)
  machine_id                string          (``[realism] machines`` only) m0, m1, ...
  <channel> ...             binary          one column per ``output.channels``: per
                                            record its n_samples float32 samples,
                                            little-endian (field metadata ``encoding``
                                            ``<f4``; :mod:`synth.dataset.waveforms`;
                                            list<float32> before gearcm-dataset/2)
  ========================  ==============  ====================================

  Every column carries field metadata ``unit`` and ``description``
  (:data:`LABEL_DOCS`; a channel's unit is the simulator's, e.g. ``m/s^2``).
  Min / max statistics are written for the label columns only.

- File (schema) metadata key ``gearcm``: JSON with the normalised spec, its
  SHA-256, the package version, the simulator and calibration-table hash, the
  shard name and the channels' units (and, for datasets over gearboxes,
  ``gearboxes``: every parameter of each gearbox in the shard, by id).
  Nothing in it depends on time, host or worker, so the same spec gives the
  same bytes however it is run.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from synth.dataset.spec import Scenario
from synth.dataset.waveforms import WAVEFORM_ENCODING, WAVEFORM_TYPE, waveform_array
from synth.exceptions import InputError
from synth.record import Record

LABEL_FIELDS = [
    ("scenario_index", pa.int64()), ("scenario_id", pa.string()), ("split_group", pa.string()),
    ("seed", pa.int64()), ("repeat", pa.int32()), ("crack_level_pct", pa.float64()),
    ("crack_angle_deg", pa.float64()), ("limiting_line", pa.string()), ("rpm", pa.float64()),
    ("torque_nm", pa.float64()), ("snr_db", pa.float64()), ("duration_s", pa.float64()),
    ("fs_hz", pa.float64()), ("n_samples", pa.int64()),
]
#: Label columns of datasets over gearboxes (the full parameters are in the MCAP /scenario).
GEARBOX_FIELDS = [("gearbox_id", pa.string()), ("gearbox_hash", pa.string()),
                  ("pinion_teeth", pa.int32()), ("gear_teeth", pa.int32())]
#: Label column of datasets over machines (``[realism] machines``).
MACHINE_FIELDS = [("machine_id", pa.string())]
METADATA_KEY = b"gearcm"
#: Columns written with dictionary encoding (the rest plain).
DICTIONARY_COLUMNS = ["scenario_id", "split_group", "limiting_line", "gearbox_id", "gearbox_hash"]
#: Field metadata of the label columns: unit and description, as pyarrow, pandas,
#: polars and DuckDB users see them (``schema.field(name).metadata``).
LABEL_DOCS = {
    "scenario_index": ("1", "position in the design order"),
    "scenario_id": ("", "stable content hash of the scenario (16 hex digits)"),
    "split_group": ("", "operating-condition group label for grouped splits"),
    "seed": ("1", "per-scenario seed of the noise (numpy.random.default_rng)"),
    "repeat": ("1", "repeat number of the design point"),
    "crack_level_pct": ("%", "crack level q/q_f x 100"),
    "crack_angle_deg": ("deg", "crack angle from the tooth's y axis"),
    "limiting_line": ("", "crack model of the cracked tooth: fe-map | mll | straight | "
                          "parabolic"),
    "rpm": ("rpm", "pinion speed"),
    "torque_nm": ("N m", "pinion torque"),
    "snr_db": ("dB", "signal-to-noise ratio of the added white noise; null: none added"),
    "duration_s": ("s", "record length"),
    "fs_hz": ("Hz", "sampling rate of every waveform"),
    "n_samples": ("1", "samples per waveform"),
    "gearbox_id": ("", "id of the record's gearbox (synth.gearbox)"),
    "gearbox_hash": ("", "fingerprint of the gearbox's pair, rig and sensor"),
    "pinion_teeth": ("1", "pinion teeth (mesh order of the pinion shaft)"),
    "gear_teeth": ("1", "gear teeth"),
    "machine_id": ("", "the record's machine: records of one machine share its gear errors, "
                       "transfer path, sensor, shaft forces, tones and mains ([realism] "
                       "machines)"),
}


def label_fields(scenarios: Sequence[Scenario]) -> list:
    """:data:`LABEL_FIELDS`, :data:`GEARBOX_FIELDS` when the scenarios carry gearboxes and
    :data:`MACHINE_FIELDS` when they carry machines."""
    with_gearbox = any(s.gearbox is not None for s in scenarios)
    with_machine = any(s.machine is not None for s in scenarios)
    return LABEL_FIELDS + (GEARBOX_FIELDS if with_gearbox else []) + \
        (MACHINE_FIELDS if with_machine else [])


def _label(s: Scenario, name: str):
    if name == "scenario_index":
        return s.index
    if name == "machine_id":
        return s.machine_id
    if name in ("gearbox_id", "gearbox_hash", "pinion_teeth", "gear_teeth"):
        if s.gearbox is None:
            from synth.params import paper_pair

            pair, gid, digest = paper_pair(), "paper", ""
        else:
            pair, gid, digest = s.gearbox.pair, s.gearbox.id, s.gearbox.fingerprint
        return {"gearbox_id": gid, "gearbox_hash": digest,
                "pinion_teeth": int(pair.pinion.teeth), "gear_teeth": int(pair.gear.teeth)}[name]
    return getattr(s, name)


def label_columns(scenarios: Sequence[Scenario]) -> dict[str, list]:
    """The label columns of :func:`label_fields` as Python lists."""
    fields = label_fields(scenarios)
    cols: dict[str, list] = {name: [] for name, _ in fields}
    for s in scenarios:
        for name, _ in fields:
            cols[name].append(_label(s, name))
    return cols


_NUMPY_TYPES = {pa.int32(): np.int32, pa.int64(): np.int64, pa.float32(): np.float32,
                pa.float64(): np.float64}


def arrow_array(values, typ: pa.DataType) -> pa.Array:
    """``pa.array(values, type=typ)`` for the shard's types, built from NumPy buffers.

    ``pa.array`` imports pandas to recognise its types (~1 s); the dataset
    writer's workers never need it.  None entries of a list become nulls; a
    NumPy array has none.
    """
    n = len(values)
    bitmap = None
    if not isinstance(values, np.ndarray):
        valid = np.array([v is not None for v in values], dtype=bool)
        if not valid.all():
            bitmap = pa.py_buffer(np.packbits(valid, bitorder="little"))
            values = [v if ok else None for v, ok in zip(values, valid, strict=True)]
    if pa.types.is_string(typ):
        data = [b"" if v is None else str(v).encode() for v in values]
        offsets = np.zeros(n + 1, dtype=np.int32)
        np.cumsum([len(b) for b in data], out=offsets[1:])
        return pa.Array.from_buffers(typ, n, [bitmap, pa.py_buffer(offsets),
                                              pa.py_buffer(b"".join(data))])
    if typ not in _NUMPY_TYPES:
        raise ValueError(f"arrow_array: type {typ} not supported")
    if bitmap is not None:
        values = [0 if v is None else v for v in values]
    data = np.ascontiguousarray(values, dtype=_NUMPY_TYPES[typ])
    return pa.Array.from_buffers(typ, n, [bitmap, pa.py_buffer(data)])


def shard_table(scenarios: Sequence[Scenario], records: Sequence[Record],
                channels: Sequence[str], info: dict) -> pa.Table:
    """Arrow table of one shard with the ``gearcm`` file metadata."""
    cols = label_columns(scenarios)
    label_set = label_fields(scenarios)
    arrays = [arrow_array(cols[name], typ) for name, typ in label_set]
    fields = [pa.field(name, typ, metadata={"unit": LABEL_DOCS[name][0],
                                            "description": LABEL_DOCS[name][1]})
              for name, typ in label_set]
    for ch in channels:
        arrays.append(waveform_array([r.waveforms[ch] for r in records]))
    units = {ch: records[0].units.get(ch, "") for ch in channels} if records else {}
    for ch in channels:
        fields.append(pa.field(ch, WAVEFORM_TYPE, nullable=False, metadata={
            "unit": units.get(ch, ""), "encoding": WAVEFORM_ENCODING,
            "description": f"waveform {ch} sampled at fs_hz: the n_samples float32 samples, "
                           "little-endian (numpy.frombuffer(value, '<f4'))"}))
    if any(r.metadata for r in records):
        from synth.dataset.mcap_io import metadata_json

        # arrow_array, not pa.array: the latter imports pandas (~0.5 s in every worker)
        arrays.append(arrow_array([metadata_json(r.metadata) for r in records], pa.string()))
        fields.append(pa.field("realised", pa.string(), metadata={
            "unit": "", "description": "realised nuisance values of the record ([realism]), "
                                       "JSON; metadata, not features"}))
    meta = dict(info, units=units)
    boxes = {sc.gearbox.id: sc.gearbox for sc in scenarios if sc.gearbox is not None}
    if boxes:   # every parameter of the shard's gearboxes, by id (the rows carry the id)
        meta["gearboxes"] = {gid: {"fingerprint": gb.fingerprint, "name": gb.name,
                                   "source": gb.source, "parameters": gb.parameters()}
                             for gid, gb in sorted(boxes.items())}
    schema = pa.schema(fields, metadata={METADATA_KEY: json.dumps(
        meta, sort_keys=True, separators=(",", ":")).encode()})
    return pa.Table.from_arrays(arrays, schema=schema)


def write_parquet_shard(path: str | Path, scenarios: Sequence[Scenario],
                        records: Sequence[Record], channels: Sequence[str], info: dict,
                        compression: str = "zstd") -> None:
    """Write one shard to ``path`` (the caller renames it into place)."""
    table = shard_table(scenarios, records, channels, info)
    # Dictionary encoding only where values repeat (the text labels): tried on a waveform
    # it fails and falls back after building the dictionary, making the file 1.5 x larger
    # and twice as slow to write.  Statistics (min / max) only of the label columns: a
    # waveform's would be of its bytes, meaningless, and cost a pass over them.
    pq.write_table(table, str(path), compression=None if compression == "none" else compression,
                   row_group_size=max(1, table.num_rows), use_dictionary=DICTIONARY_COLUMNS,
                   write_statistics=[name for name in table.column_names
                                     if name not in channels])


def read_info(path: str | Path) -> dict:
    """The ``gearcm`` metadata of one Parquet file."""
    meta = pq.read_schema(str(path)).metadata or {}
    if METADATA_KEY not in meta:
        raise InputError(f"{path}: not a gearcm Parquet shard (no '{METADATA_KEY.decode()}' "
                         "metadata)")
    return json.loads(meta[METADATA_KEY])
