"""synth.dataset.waveforms: the Parquet waveform column of either layout, read alike."""

import numpy as np
import pyarrow as pa
import pytest

from synth.dataset.waveforms import as_list_column, is_waveform_type, waveform_array, waveform_rows
from synth.exceptions import InputError


def _waves():
    rng = np.random.default_rng(0)
    return [rng.standard_normal(n).astype(np.float32) for n in (5, 0, 7, 3)]


def _rows(column):
    samples, offsets = waveform_rows(column)
    return [samples[offsets[i]:offsets[i + 1]] for i in range(len(offsets) - 1)]


def test_binary_and_list_layouts_give_the_same_rows_also_sliced_and_chunked():
    waves = _waves()
    binary = waveform_array(waves)
    assert binary.type == pa.binary()
    assert [np.frombuffer(v, "<f4").tolist() for v in binary.to_pylist()] == \
        [w.tolist() for w in waves]                         # the documented encoding
    listed = pa.array([w.tolist() for w in waves], type=pa.list_(pa.float32()))
    for column in (binary, listed, as_list_column(binary)):
        for got, want in zip(_rows(column), waves, strict=True):
            assert got.dtype == np.float32 and got.tobytes() == want.tobytes()
        for got, want in zip(_rows(column.slice(1, 3)), waves[1:4], strict=True):
            assert got.tobytes() == want.tobytes()
        chunked = pa.chunked_array([column.slice(0, 2), column.slice(2)])
        assert [g.tobytes() for g in _rows(chunked)] == [w.tobytes() for w in waves]


def test_types_and_bad_columns():
    assert is_waveform_type(pa.binary()) and is_waveform_type(pa.list_(pa.float32()))
    assert not is_waveform_type(pa.string()) and not is_waveform_type(pa.list_(pa.int32()))
    with pytest.raises(InputError, match="whole number"):
        waveform_rows(pa.array([b"abcde"], type=pa.binary()))
    with pytest.raises(InputError, match="null waveform"):
        waveform_rows(pa.array([b"abcd", None], type=pa.binary()))
    with pytest.raises(InputError, match="expected binary"):
        waveform_rows(pa.array(["x"]))
