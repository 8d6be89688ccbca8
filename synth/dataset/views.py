"""What the MCAP viewers show besides the samples: block statistics and a spectrum.

Foxglove's and Lichtblick's Plot panel draws one value per message against
time, or one array of a message against its index or another array.  A
record's samples come in blocks (:mod:`synth.dataset.mcap_io`), so two
small derived topics make a record readable at a glance:

- per-block statistics (:func:`block_statistics`): mean, RMS, minimum,
  maximum and peak |x| of each block, one message per block, plotted over
  time;
- the record's amplitude spectrum (:func:`amplitude_spectrum`): Welch's
  average over half-overlapping Hann-windowed segments, scaled so that a
  sinusoid of amplitude A at a bin centre reads A (the single-sided peak
  amplitude, in the channel's unit), up to the analyser band fs / 2.56.

With a window w of N samples, segment s and X_k^{(s)} = Σ_n w_n x_n^{(s)} e^{−2πikn/N}:

.. math:: A_k = \\frac{c_k}{\\sum_n w_n}\\sqrt{\\frac{1}{S}\\sum_s |X_k^{(s)}|^2},
          \\qquad c_0 = 1,\\ c_{k \\ge 1} = 2

(Welch 1967; the amplitude normalisation of e.g. Heinzel, Rüdiger & Schilling,
"Spectrum and spectral density estimation by the DFT", 2002, §9).
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np

STATISTICS = ("mean", "rms", "min", "max", "peak")


def block_statistics(wave: np.ndarray, block: int) -> dict[str, np.ndarray]:
    """Mean, RMS, min, max and peak |x| of consecutive blocks of ``block`` samples.

    The last block may be shorter.  Computed in float64; each result has one
    value per block.
    """
    x = np.asarray(wave, dtype=np.float64)
    if x.ndim != 1 or x.size == 0:
        raise ValueError("block_statistics: need a non-empty 1-D waveform")
    if block < 1:
        raise ValueError(f"block_statistics: block = {block} must be >= 1")
    starts = np.arange(0, x.size, block)
    counts = np.diff(np.append(starts, x.size))
    return {"mean": np.add.reduceat(x, starts) / counts,
            "rms": np.sqrt(np.add.reduceat(x * x, starts) / counts),
            "min": np.minimum.reduceat(x, starts), "max": np.maximum.reduceat(x, starts),
            "peak": np.maximum.reduceat(np.abs(x), starts)}


@lru_cache(maxsize=8)
def _hann(segment: int) -> np.ndarray:
    """The periodic Hann window of ``segment`` samples (read-only; one per length)."""
    window = np.hanning(segment + 1)[:-1]
    window.flags.writeable = False
    return window


def amplitude_spectrum(wave: np.ndarray, fs: float, segment: int,
                       cutoff: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies [Hz] and Welch amplitude spectrum [unit of ``wave``] (module docstring).

    Parameters
    ----------
    wave : 1-D record
    fs : sampling rate [Hz]
    segment : samples per segment N (the resolution is fs / N); a record
        shorter than one segment is one zero-padded segment
    cutoff : highest frequency kept [Hz] (default fs / 2)
    """
    x = np.asarray(wave, dtype=np.float64)
    if x.ndim != 1 or x.size == 0:
        raise ValueError("amplitude_spectrum: need a non-empty 1-D waveform")
    if segment < 2:
        raise ValueError(f"amplitude_spectrum: segment = {segment} must be >= 2")
    if x.size < segment:
        x = np.concatenate([x, np.zeros(segment - x.size)])
    hop = segment // 2
    n_seg = 1 + (x.size - segment) // hop
    window = _hann(segment)
    # the half-overlapping segments as a strided view (what sliding_window_view(x,
    # segment)[::hop] is, without its checks: ~0.1 ms of a record's 0.3 ms)
    frames = np.lib.stride_tricks.as_strided(
        x, shape=(n_seg, segment), strides=(hop * x.strides[0], x.strides[0]), writeable=False)
    power = np.mean(np.abs(np.fft.rfft(frames * window, axis=-1)) ** 2, axis=0)
    amp = np.sqrt(power) * (2.0 / window.sum())
    amp[0] /= 2.0
    if segment % 2 == 0:
        amp[-1] /= 2.0                            # the Nyquist bin has no mirror either
    freq = np.arange(amp.size) * (fs / segment)
    keep = freq <= (fs / 2.0 if cutoff is None else cutoff) * (1 + 1e-12)
    return freq[keep], amp[keep]
