"""The waveform columns of a dataset's Parquet shards, in either layout (numpy and pyarrow only).

- ``gearcm-dataset/2`` (this version writes it): a ``binary`` column, one value per
  record holding its samples as little-endian float32 (:data:`WAVEFORM_ENCODING`, also
  the field's ``encoding`` metadata), ``n_samples`` x 4 bytes.  Parquet stores it as
  one BYTE_ARRAY per record; pyarrow writes it ~0.4 ms a record (50-record shards of
  1 s at 25.6 kHz, two channels) cheaper than a list column, whose repetition and
  definition levels it computes and encodes for every sample.
- ``gearcm-dataset/1`` (before): a ``list<float32>`` column.

Readers go through :func:`waveform_rows`, which takes both, so datasets written
before still read.  Kept apart from :mod:`synth.dataset.parquet_io` so that a feature
worker reads shards without importing the simulator's modules.
"""

from __future__ import annotations

import numpy as np
import pyarrow as pa

from synth.exceptions import InputError

#: Arrow type of a waveform column (layout gearcm-dataset/2).
WAVEFORM_TYPE = pa.binary()
#: How a value of :data:`WAVEFORM_TYPE` holds the samples (numpy dtype string).
WAVEFORM_ENCODING = "<f4"
#: Bytes per sample of :data:`WAVEFORM_ENCODING`.
SAMPLE_BYTES = 4


def is_waveform_type(typ: pa.DataType) -> bool:
    """Whether an Arrow type is a waveform column's, of either layout."""
    if pa.types.is_binary(typ) or pa.types.is_large_binary(typ):
        return True
    return (pa.types.is_list(typ) or pa.types.is_large_list(typ)) and \
        pa.types.is_floating(typ.value_type)


def waveform_array(waves: list[np.ndarray]) -> pa.Array:
    """A :data:`WAVEFORM_TYPE` array of 1-D waveforms (each cast to float32, little-endian)."""
    parts = [np.ascontiguousarray(w, dtype=WAVEFORM_ENCODING) for w in waves]
    offsets = np.zeros(len(parts) + 1, dtype=np.int64)
    np.cumsum([p.nbytes for p in parts], out=offsets[1:])
    if offsets[-1] > np.iinfo(np.int32).max:
        raise InputError(f"{len(parts)} records hold {offsets[-1] // SAMPLE_BYTES} samples per "
                         "channel, more than a Parquet binary column of a shard takes "
                         f"({(2**31 - 1) // SAMPLE_BYTES} samples of float32); lower "
                         "dataset.records_per_shard")
    data = np.concatenate(parts) if parts else np.zeros(0, WAVEFORM_ENCODING)
    return pa.Array.from_buffers(WAVEFORM_TYPE, len(parts), [
        None, pa.py_buffer(offsets.astype(np.int32)), pa.py_buffer(data)])


def _offsets(arr: pa.Array) -> np.ndarray:
    width = 8 if pa.types.is_large_binary(arr.type) or pa.types.is_large_list(arr.type) else 4
    return np.frombuffer(arr.buffers()[1], dtype=np.int64 if width == 8 else np.int32,
                         count=len(arr) + 1, offset=arr.offset * width)


def waveform_rows(column: pa.ChunkedArray | pa.Array) -> tuple[np.ndarray, np.ndarray]:
    """(samples, offsets) of a waveform column of either layout: record i is
    ``samples[offsets[i]:offsets[i + 1]]``; ``samples`` is float32 (a view of the
    column's buffer where it can be)."""
    arr = column.combine_chunks() if isinstance(column, pa.ChunkedArray) else column
    if arr.null_count:
        raise InputError("null waveform")
    typ = arr.type
    if not is_waveform_type(typ):
        raise InputError(f"a waveform column of type {typ}: expected binary (float32 samples, "
                         "gearcm-dataset/2) or list<float32> (gearcm-dataset/1)")
    offsets = _offsets(arr).astype(np.int64)
    if pa.types.is_binary(typ) or pa.types.is_large_binary(typ):
        if np.any(offsets % SAMPLE_BYTES):
            raise InputError(f"a binary waveform value is not a whole number of "
                             f"{SAMPLE_BYTES}-byte float32 samples")
        data = arr.buffers()[2]
        samples = np.frombuffer(data, dtype=WAVEFORM_ENCODING, count=offsets[-1] // SAMPLE_BYTES,
                                offset=0) if data is not None else np.zeros(0, np.float32)
        return samples, offsets // SAMPLE_BYTES
    values = arr.values
    if values.null_count:
        raise InputError("null sample in a waveform")
    dtype = np.float64 if pa.types.is_float64(values.type) else np.float32
    if not (pa.types.is_float32(values.type) or pa.types.is_float64(values.type)):
        raise InputError(f"a waveform column of type {typ}: expected float32 samples")
    # np.frombuffer, not Array.to_numpy (which imports pandas)
    samples = np.frombuffer(values.buffers()[1], dtype=dtype, count=len(values),
                            offset=values.offset * np.dtype(dtype).itemsize)
    return samples.astype(np.float32, copy=False), offsets


def as_list_column(column: pa.ChunkedArray | pa.Array) -> pa.Array:
    """A waveform column of either layout as list<float32> (a view of the same samples):
    what pandas turns into one float32 array per row."""
    samples, offsets = waveform_rows(column)
    n = len(offsets) - 1
    flat = pa.Array.from_buffers(pa.float32(), samples.size, [None, pa.py_buffer(samples)])
    return pa.Array.from_buffers(pa.list_(pa.float32()), n, [
        None, pa.py_buffer(offsets.astype(np.int32))], children=[flat])
