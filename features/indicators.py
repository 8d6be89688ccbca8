"""Time-domain statistical indicators of a vibration record.

The seed paper's Eqs. (36)-(39) (RMS, skewness, kurtosis, crest factor), the
peak-to-peak value, and the paper's two ways of turning them into crack
indicators: method 1 (percentage difference from the healthy record at the same
operating point, Eq. (40)) and method 2 (the indicators of the residual signal
faulty - healthy around its maximum-amplitude zone).

All functions reduce over ``axis`` (default: the last one), so a batch of
records of equal length, shape ``(..., N)``, is processed in one call.

Conventions (the paper does not state them; these reproduce its formulas):

* RMS is the paper's Eq. (36): the mean is removed first, so it equals the
  population standard deviation (divisor N). ``center=False`` gives the plain
  root mean square sqrt(mean(x^2)).
* Skewness, Eq. (37) with the cube the printed equation lost,
  sum (x - x̄)^3 / ((N - 1) σ^3), with σ the sample standard deviation (divisor
  N - 1), i.e. the mean of the cubed standardised values with N - 1 throughout.
  It equals ``scipy.stats.skew(x, bias=True) * sqrt((N - 1) / N)``.
* Kurtosis, Eq. (38): non-excess (Gaussian = 3), divisor N everywhere:
  ``scipy.stats.kurtosis(x, fisher=False, bias=True)``.
* Crest factor, Eq. (39): max |x - x̄| / RMS (the printed max(x_i) without the
  absolute value would miss a negative peak). With ``center=False`` it is
  max |x| / sqrt(mean(x^2)); for a zero-mean record the two agree.

References
----------
.. [1] Seed paper, section "Influence of Crack on Time Domain Statistical
   Indicators", Eqs. (36)-(40).
.. [2] D. N. Joanes, C. A. Gill, "Comparing measures of sample skewness and
   kurtosis", J. R. Stat. Soc. D 47 (1998) 183-189 (the bias conventions).
"""

from __future__ import annotations

import numpy as np

from synth.exceptions import InputError

INDICATOR_NAMES = ("rms", "skewness", "kurtosis", "crest_factor", "peak_to_peak")


def check_sampling_rate(fs) -> float:
    """``fs`` as a float, refused (InputError) unless a positive, finite rate [Hz]."""
    try:
        ok = np.isfinite(float(fs)) and float(fs) > 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError(f"fs = {fs!r} must be a positive sampling rate [Hz]")
    return float(fs)


def as_signal(x, axis: int = -1, *, min_length: int = 2, name: str = "signal") -> np.ndarray:
    """Validate a (batch of) record(s): real, finite, at least ``min_length`` samples."""
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be an array of real numbers") from None
    if arr.ndim == 0:
        raise InputError(f"{name} must be an array of samples, got a scalar")
    n = arr.shape[axis]
    if n < min_length:
        raise InputError(f"{name} has {n} samples along axis {axis}; at least {min_length} "
                         "are needed")
    if not np.all(np.isfinite(arr)):
        bad = int(np.size(arr) - np.count_nonzero(np.isfinite(arr)))
        raise InputError(f"{name} contains {bad} NaN or infinite sample(s)")
    return arr


def _central(x: np.ndarray, axis: int) -> np.ndarray:
    return x - np.mean(x, axis=axis, keepdims=True)


def rms(x, axis: int = -1, *, center: bool = True) -> np.ndarray:
    """Root mean square of a record [signal units].

    Seed paper Eq. (36) (``center=True``, the default):

    .. math:: \\mathrm{RMS} = \\sqrt{\\frac{1}{N} \\sum_{i=1}^{N} (x_i - \\bar{x})^2}

    Parameters
    ----------
    x : array (..., N) [any unit]
    axis : axis of the samples
    center : remove the mean first (Eq. (36)); ``False`` gives sqrt(mean(x²))
    """
    x = as_signal(x, axis)
    d = _central(x, axis) if center else x
    return np.sqrt(np.mean(d * d, axis=axis))


def skewness(x, axis: int = -1) -> np.ndarray:
    """Skewness [-], seed paper Eq. (37) with the cube restored.

    .. math:: S = \\frac{\\sum_{i=1}^{N} (x_i - \\bar{x})^3}{(N - 1)\\, \\sigma^3},
              \\qquad \\sigma^2 = \\frac{1}{N-1} \\sum_{i=1}^{N} (x_i - \\bar{x})^2

    σ is the sample standard deviation (divisor N − 1); the result equals
    ``scipy.stats.skew(x, bias=True) * sqrt((N-1)/N)``. A constant record has no
    defined skewness: NaN.

    Parameters
    ----------
    x : array (..., N), N >= 2 [any unit]
    axis : axis of the samples
    """
    x = as_signal(x, axis, min_length=2)
    n = x.shape[axis]
    d = _central(x, axis)
    m2 = np.sum(d * d, axis=axis) / (n - 1)
    m3 = np.sum(d * d * d, axis=axis) / (n - 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(m2 > 0, m3 / np.where(m2 > 0, m2, 1.0) ** 1.5, np.nan)


def standardized_moment(x, order: int, axis: int = -1) -> np.ndarray:
    """Standardised central moment m_k / m_2^(k/2) [-] (divisor N throughout).

    .. math:: \\frac{N^{k/2 - 1} \\sum (x_i - \\bar{x})^k}
                   {\\left[\\sum (x_i - \\bar{x})^2\\right]^{k/2}}

    k = 4 is the kurtosis of Eq. (38); k = 6 and 8 give M6A and M8A when applied
    to a difference signal (see :mod:`features.gear_metrics`). NaN for a
    constant record.
    """
    if int(order) != order or order < 2:
        raise InputError(f"standardized_moment: order = {order!r} must be an integer >= 2")
    x = as_signal(x, axis, min_length=2)
    d = _central(x, axis)
    d2 = d * d
    m2 = np.mean(d2, axis=axis)
    if order % 2 == 0:
        mk = np.mean(d2 ** (order // 2), axis=axis)
    else:
        mk = np.mean(d2 ** (order // 2) * d, axis=axis)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(m2 > 0, mk / np.where(m2 > 0, m2, 1.0) ** (order / 2), np.nan)


def kurtosis(x, axis: int = -1) -> np.ndarray:
    """Kurtosis [-], non-excess (Gaussian = 3), seed paper Eq. (38).

    .. math:: K = \\frac{\\frac{1}{N}\\sum_{i=1}^{N} (x_i - \\bar{x})^4}
                       {\\left[\\frac{1}{N}\\sum_{i=1}^{N} (x_i - \\bar{x})^2\\right]^2}

    Equals ``scipy.stats.kurtosis(x, fisher=False, bias=True)``; NaN for a
    constant record.
    """
    return standardized_moment(x, 4, axis)


def crest_factor(x, axis: int = -1, *, center: bool = True) -> np.ndarray:
    """Crest factor [-], seed paper Eq. (39): peak over RMS.

    .. math:: \\mathrm{CF} = \\frac{\\max_i |x_i - \\bar{x}|}{\\mathrm{RMS}}

    With ``center=False``: max |x_i| / sqrt(mean(x²)). NaN for a constant
    (centred) or all-zero record.
    """
    x = as_signal(x, axis)
    d = _central(x, axis) if center else x
    r = np.sqrt(np.mean(d * d, axis=axis))
    peak = np.max(np.abs(d), axis=axis)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(r > 0, peak / np.where(r > 0, r, 1.0), np.nan)


def peak_to_peak(x, axis: int = -1) -> np.ndarray:
    """Peak-to-peak value max(x) − min(x) [signal units]."""
    x = as_signal(x, axis)
    return np.max(x, axis=axis) - np.min(x, axis=axis)


#: Samples the indicators of a batch (B, N) take at a time, whole rows: a few rows' temporaries
#: stay in the cache (16 records of 25 600 samples: 0.64 -> 0.11 ms a record in pieces of
#: 5 rows; the reductions run along each row either way, so the values are the same).
INDICATOR_CHUNK = 131072


def indicators(x, axis: int = -1) -> dict[str, np.ndarray]:
    """The five time-domain indicators of a (batch of) record(s), keyed by :data:`INDICATOR_NAMES`.

    One pass computes the central moments once (this is the fast path used by
    :func:`features.extract.record_features`); the values equal the separate
    functions :func:`rms`, :func:`skewness`, :func:`kurtosis`,
    :func:`crest_factor` (centred) and :func:`peak_to_peak`.  A batch of records
    (B, N) is taken :data:`INDICATOR_CHUNK` samples (whole rows) at a time.
    """
    x = as_signal(x, axis, min_length=2)
    if x.ndim == 2 and axis in (-1, 1) and x.shape[0] > 1 and x.size > INDICATOR_CHUNK:
        rows = max(1, INDICATOR_CHUNK // x.shape[1])
        parts = [_indicators(x[k:k + rows], -1) for k in range(0, x.shape[0], rows)]
        return {name: np.concatenate([p[name] for p in parts]) for name in INDICATOR_NAMES}
    return _indicators(x, axis)


def _indicators(x: np.ndarray, axis: int) -> dict[str, np.ndarray]:
    n = x.shape[axis]
    d = _central(x, axis)
    d2 = d * d
    s2 = np.sum(d2, axis=axis)
    s3 = np.sum(d2 * d, axis=axis)
    s4 = np.sum(d2 * d2, axis=axis)
    m2 = s2 / n
    ok = m2 > 0
    safe = np.where(ok, m2, 1.0)
    r = np.sqrt(m2)
    with np.errstate(divide="ignore", invalid="ignore"):
        var1 = np.where(ok, s2 / (n - 1), 1.0)
        skew = np.where(ok, (s3 / (n - 1)) / var1 ** 1.5, np.nan)
        kurt = np.where(ok, (s4 / n) / safe ** 2, np.nan)
        crest = np.where(ok, np.max(np.abs(d), axis=axis) / np.sqrt(safe), np.nan)
    return {"rms": r, "skewness": skew, "kurtosis": kurt, "crest_factor": crest,
            "peak_to_peak": np.max(x, axis=axis) - np.min(x, axis=axis)}


def percent_difference(faulty, healthy) -> np.ndarray:
    """Percentage difference of an indicator from its healthy value, seed paper Eq. (40) [%].

    .. math:: D = \\frac{I_f - I_h}{I_h} \\times 100

    Where the healthy value is exactly zero the difference is undefined: NaN
    (skewness of a symmetric healthy record can come close to zero, which makes
    method 1 ill-conditioned for it; that is a property of Eq. (40)).

    Parameters
    ----------
    faulty : I_f, indicator(s) of the faulty record(s)
    healthy : I_h, indicator(s) of the healthy record at the same operating point
    """
    f = np.asarray(faulty, dtype=float)
    h = np.asarray(healthy, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(h != 0, 100.0 * (f - h) / np.where(h != 0, h, 1.0), np.nan)


def method1_indicators(faulty, healthy, axis: int = -1) -> dict[str, np.ndarray]:
    """The paper's method 1: Eq. (40) applied to each indicator of faulty and healthy records [%].

    ``faulty`` and ``healthy`` are records at the same operating point (same
    speed, torque, sampling rate); their lengths may differ. Keys are
    :data:`INDICATOR_NAMES`.
    """
    fi = indicators(faulty, axis)
    hi = indicators(healthy, axis)
    return {k: percent_difference(fi[k], hi[k]) for k in INDICATOR_NAMES}


def max_amplitude_zone(residual, zone_samples: int, axis: int = -1) -> tuple[int, int]:
    """Sample range [start, stop) of the maximum-amplitude zone of a residual signal.

    The zone is the window of ``zone_samples`` samples centred on the sample
    where |r| is largest (the first such sample if several tie),
    ``start = argmax|r| − zone_samples // 2``, shifted, if it would leave the
    record, so that it lies wholly inside it. 1-D input only.
    """
    r = as_signal(residual, axis, name="residual")
    if r.ndim != 1:
        raise InputError(f"max_amplitude_zone works on one record (1-D), got shape {r.shape}")
    n = r.size
    zone_samples = int(zone_samples)
    if not 3 <= zone_samples <= n:
        raise InputError(f"max_amplitude_zone: zone_samples = {zone_samples} is outside the "
                         f"allowed range [3, {n}] (the record has {n} samples)")
    peak = int(np.argmax(np.abs(r)))
    start = min(max(peak - zone_samples // 2, 0), n - zone_samples)
    return start, start + zone_samples


def method2_indicators(faulty, healthy, fs: float, zone_duration: float) -> dict[str, float]:
    """The paper's method 2: indicators of the residual faulty − healthy around its peak.

    The residual r = faulty − healthy of two time-aligned records of equal
    length at the same operating point (no alignment is attempted: in the
    simulator both start from the same shaft angle). The indicators of
    :data:`INDICATOR_NAMES` are computed on the maximum-amplitude zone of r
    (see :func:`max_amplitude_zone`): ``round(zone_duration * fs)`` samples
    centred on the largest |r|. A natural zone is a few mesh periods, the time
    during which the cracked tooth is in contact (contact ratio ≈ 1.7 mesh
    periods) plus the decay of the response it excites.

    Parameters
    ----------
    faulty, healthy : 1-D arrays of equal length [signal units]
    fs : sampling rate [Hz]
    zone_duration : length of the zone [s]

    Returns
    -------
    dict with the five indicators of the zone and ``zone_start`` /
    ``zone_stop`` [s] (times of its first sample and one past its last).
    """
    f = as_signal(faulty, name="faulty")
    h = as_signal(healthy, name="healthy")
    if f.ndim != 1 or h.ndim != 1:
        raise InputError("method2_indicators: faulty and healthy must be 1-D records")
    if f.shape != h.shape:
        raise InputError(f"method2_indicators: faulty has {f.size} samples and healthy "
                         f"{h.size}; the residual needs records of equal length")
    if not (np.isfinite(fs) and fs > 0):
        raise InputError(f"method2_indicators: fs = {fs!r} must be a positive number [Hz]")
    if not (np.isfinite(zone_duration) and zone_duration > 0):
        raise InputError(f"method2_indicators: zone_duration = {zone_duration!r} must be "
                         "positive [s]")
    r = f - h
    start, stop = max_amplitude_zone(r, int(round(zone_duration * fs)))
    out = {k: float(v) for k, v in indicators(r[start:stop]).items()}
    out["zone_start"] = start / fs
    out["zone_stop"] = stop / fs
    return out
