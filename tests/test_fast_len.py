"""synth.fast_len.next_fast_len is scipy.fft.next_fast_len (the chain's transform lengths)."""

import numpy as np
import pytest
import scipy.fft

from synth.fast_len import next_fast_len


@pytest.mark.parametrize("real", [False, True])
def test_equals_scipys(real):
    targets = list(range(1, 3000)) + list(np.random.default_rng(0).integers(3000, 10**6, 400))
    for n in targets:
        assert next_fast_len(int(n), real) == scipy.fft.next_fast_len(int(n), real), (n, real)


def test_lengths_are_smooth_and_minimal_by_hand():
    assert next_fast_len(751) == 756 and next_fast_len(751, real=True) == 768   # 2^2 3^3 7; 2^8 3
    assert next_fast_len(13) == 14 and next_fast_len(13, real=True) == 15      # 2 7; 3 5
    assert next_fast_len(1) == 1 and next_fast_len(11) == 11
    assert next_fast_len(11, real=True) == 12


@pytest.mark.parametrize("bad", [0, -3, 2.5, True])
def test_refuses_what_is_not_a_length(bad):
    with pytest.raises(ValueError, match="whole number"):
        next_fast_len(bad)


def test_numpy_transforms_give_scipys_bits():
    """What the chain relies on to use numpy.fft: the same pocketfft, bit for bit, at the
    chain's kinds of lengths (smooth, odd with large factors)."""
    rng = np.random.default_rng(1)
    for n in (next_fast_len(3001, real=True), 1501, 2 * next_fast_len(16 * 751)):
        x = rng.standard_normal((4, n))
        spec = np.fft.rfft(x, axis=1)
        assert np.array_equal(spec, scipy.fft.rfft(x, axis=1))
        assert np.array_equal(np.fft.irfft(spec, n=n, axis=1), scipy.fft.irfft(spec, n=n, axis=1))
