"""Order domain: computed order tracking from a tachometer, order spectra and a common order band.

A gear's vibration is locked to shaft angle, not to time: its mesh harmonics
sit at shaft orders h·z whatever the speed. Computed order tracking (COT)
resamples the record at equal increments of shaft angle, so that features are
read at fixed orders and do not move with speed.

**Shaft angle from the tachometer.** Pulse k of a tachometer with p pulses per
revolution marks the shaft angle θ_k = k / p revolutions. The time at any
angle is interpolated through the pulses,

.. math:: t(\\theta) = \\mathrm{CubicSpline}\\big(\\{\\theta_k\\}, \\{t_k\\}\\big)(\\theta),

(``angle_model="cubic"``, not-a-knot, :mod:`features.cubic_spline`;
``"linear"`` is the piecewise-linear angle of classical TSA, exact only at
constant speed within a revolution).
The spline error is O(Δθ⁴ · |d⁴t/dθ⁴|): for a speed that changes smoothly
over several revolutions it is far below a sample.

**Angular resampling.** The record is sampled at the times of P equally
spaced angles per revolution, with a quintic B-spline between the samples
(:mod:`features.resample`: the values of :func:`scipy.ndimage.map_coordinates`),
over the whole revolutions between the first and the last pulse. P defaults
to the samples in the longest revolution, rounded up to the next whole number
with no prime factor above 5 (:func:`default_points_per_rev`), so that the
angular sampling is at least as fine as the time sampling everywhere and nothing
aliases, and the transform of the whole record (R·P points) needs no Bluestein
step (a P with a large prime factor, 1853 = 17·109 or 2195 = 5·439, cost 3-12
times as much as the 5-smooth P a few per cent above it).

**Order spectrum.** The DFT of R whole revolutions of the angle-domain signal
x(θ_j), θ_j = j / P, j = 0 … RP − 1, falls on orders o = m / R (resolution
1/R order), single-sided peak amplitudes as in :mod:`features.spectral`:

.. math:: A(m / R) = \\frac{2 |X_m|}{R P}

A component at an integer or half order (any multiple of 1/R) falls exactly
on a bin: no leakage, no window.

**Resampling error (stated, tested).** For a component at instantaneous
frequency f, the quintic B-spline interpolant's amplitude error is below
1e-4 relative for f ≤ 0.16 fs (9e-5 at 0.16 fs, :mod:`features.tsa`); with
the cubic angle model, a linear chirp of a shaft speed from 10 to 20 Hz in
2 s sampled at 5.12 kHz gives its orders 3, 10 and 27 within 1e-5 relative in
amplitude (measured 1.4e-6) and every other order bin below 1e-4 of the
largest (measured 3.2e-5; ``tests/test_order.py``); the linear angle model
misses order 27 by 2.2 % and leaks 2 % into other bins on the same chirp,
which is why the spline is the default.

**Common order band.** Metrics such as kurtosis or FM4 depend on the band
they are computed over. The TSA of a record has P/2 orders, and P changes
with speed (25.6 kHz at 800 rpm gives 1920 points per revolution, at
1500 rpm 1024), so the same gear read at two speeds would be compared over
different bands. :func:`band_limited_average` keeps orders 0 … K only and
resamples the (periodic) average exactly to a fixed number of points by
zero-padding its order spectrum; the order-domain gear metrics of
:func:`features.extract.record_features` use K = (harmonics + ½) · z.

References
----------
.. [1] K. R. Fyfe, E. D. S. Munck, "Analysis of computed order tracking",
   Mech. Syst. Signal Process. 11 (1997) 187-205.
.. [2] R. B. Randall, "Vibration-based condition monitoring", 2nd ed., Wiley
   (2021), ch. 3 (order tracking) and ch. 5 (synchronous averaging).
.. [3] P. D. McFadden, "A revised model for the extraction of periodic
   waveforms by time domain averaging", Mech. Syst. Signal Process. 1 (1987)
   83-95.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from .cubic_spline import cubic_spline
from .indicators import as_signal, check_sampling_rate
from .resample import SplineSampler, check_spline_order, spline_coefficients

ANGLE_MODELS = ("cubic", "linear")


@dataclass(frozen=True)
class AngularRecord:
    """A record resampled at equal shaft-angle increments.

    Attributes
    ----------
    samples : array (R, P), revolution r, point j at shaft angle r + j / P [rev]
    start : time of the first revolution's first point [s]
    periods : duration of each revolution [s], shape (R,)
    """

    samples: np.ndarray
    start: float
    periods: np.ndarray

    @property
    def revolutions(self) -> int:
        """R, whole revolutions resampled."""
        return int(self.samples.shape[0])

    @property
    def points_per_rev(self) -> int:
        """P, points per revolution."""
        return int(self.samples.shape[1])

    @property
    def shaft_frequency(self) -> float:
        """Mean shaft frequency R / (sum of periods) [Hz]."""
        return float(self.revolutions / np.sum(self.periods))

    def average(self) -> np.ndarray:
        """Time-synchronous average: the mean revolution, shape (P,)."""
        return self.samples.mean(axis=0)


def _check_pulses(pulses, n: int, fs: float, pulses_per_rev: int) -> np.ndarray:
    if pulses is None:
        raise ValueError("no tachometer: order tracking needs revolution pulse times")
    try:
        t = np.asarray(pulses, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError("tachometer pulse times must be an array of numbers [s]") from None
    if not np.all(np.isfinite(t)):
        raise ValueError("tachometer pulse times contain NaN or infinite values")
    if t.size > 1 and np.any(np.diff(t) <= 0):
        raise ValueError("tachometer pulse times must be strictly increasing")
    if int(pulses_per_rev) != pulses_per_rev or pulses_per_rev < 1:
        raise ValueError(f"pulses_per_rev = {pulses_per_rev!r} must be a positive integer")
    t_end = (n - 1) / fs
    inside = t[(t >= 0.0) & (t <= t_end)]
    if inside.size < 2 * pulses_per_rev + 1:
        raise ValueError(f"the record ({n} samples, {n / fs:.6g} s) holds "
                         f"{max((inside.size - 1) // pulses_per_rev, 0)} complete revolution(s) "
                         "between tachometer pulses; order tracking needs at least two")
    return inside


def time_at_angle(pulses, revs, *, pulses_per_rev: int = 1,
                  angle_model: str = "cubic") -> np.ndarray:
    """Time [s] at shaft angles ``revs`` [rev, 0 = first pulse] from tachometer pulse times.

    The angle model is a cubic spline through (k / p, t_k) (see the module
    docstring) or, with ``angle_model="linear"``, piecewise linear. Raises if
    the interpolated time is not strictly increasing (a tachometer that the
    spline cannot follow: use the linear model).
    """
    if angle_model not in ANGLE_MODELS:
        raise ValueError(f"angle_model = {angle_model!r}; allowed: {ANGLE_MODELS}")
    t = np.asarray(pulses, dtype=float)
    theta = np.arange(t.size) / float(pulses_per_rev)
    q = np.asarray(revs, dtype=float)
    if angle_model == "linear" or t.size < 4:
        out = np.interp(q, theta, t)
    else:
        out = cubic_spline(theta, t, q)
    if q.size > 1 and np.any(np.diff(out) <= 0):
        raise ValueError("the tachometer's angle-time curve is not monotonic under the cubic "
                         "spline (pulses too irregular); use angle_model='linear'")
    return out


def angular_resample(signal, fs: float, pulses, *, pulses_per_rev: int = 1,
                     points_per_rev: int | None = None, angle_model: str = "cubic",
                     spline_order: int = 5) -> AngularRecord:
    """Computed order tracking: a record resampled at P equal angles per revolution.

    .. math:: x_r(j) = x\\big(t(r + j / P)\\big), \\quad r = 0 … R − 1, \\; j = 0 … P − 1

    Parameters
    ----------
    signal : 1-D array, the record sampled at ``fs`` [any unit]
    fs : sampling rate [Hz]
    pulses : tachometer pulse times [s], time 0 = first sample (see
        :func:`features.tsa.pulse_times`)
    pulses_per_rev : tachometer pulses per shaft revolution [-]
    points_per_rev : P; default :func:`default_points_per_rev` of the samples in
        the longest revolution (no aliasing, see the module docstring); a P below
        those samples aliases the orders above P/2 and is refused
    angle_model : ``"cubic"`` (default) or ``"linear"`` angle between pulses
    spline_order : interpolation between samples, 1, 3 or 5 (quintic, default)

    Raises
    ------
    ValueError : NaN samples, bad pulses, fewer than two revolutions, a P that
        would alias.
    """
    fs = check_sampling_rate(fs)
    x = as_signal(signal, min_length=8)
    if x.ndim != 1:
        raise ValueError(f"angular_resample takes one record (1-D), got shape {x.shape}")
    check_spline_order(spline_order)
    plan = angular_plan(x.size, fs, pulses, pulses_per_rev=pulses_per_rev,
                        points_per_rev=points_per_rev, angle_model=angle_model)
    vals = SplineSampler(plan.positions, x.size, spline_order)(
        spline_coefficients(x[:, None], spline_order, axis=0))
    return AngularRecord(vals.reshape(plan.revolutions, plan.points_per_rev), plan.start,
                         plan.periods)


@dataclass(frozen=True)
class AngularPlan:
    """Where the equal-angle points of :func:`angular_resample` sit in a record.

    Attributes
    ----------
    positions : array (R·P,), resampling positions [samples], revolution by revolution
    revolutions : R
    points_per_rev : P
    start : time of the first revolution's first point [s]
    periods : duration of each revolution [s], shape (R,)
    """

    positions: np.ndarray
    revolutions: int
    points_per_rev: int
    start: float
    periods: np.ndarray

    def average(self, values: np.ndarray) -> np.ndarray:
        """The mean revolution (B, P) of B records' values at :attr:`positions`, (R·P, B)."""
        avg = values.reshape(self.revolutions, self.points_per_rev, -1).mean(axis=0)
        return np.ascontiguousarray(avg.T)


def default_points_per_rev(samples_per_rev: int) -> int:
    """The default P of :func:`angular_plan`: the least 5-smooth number (no prime factor
    above 5) not below ``samples_per_rev`` (:func:`synth.fast_len.next_fast_len` for a real
    transform, scipy.fft's).

    Any P at or above the samples of the longest revolution samples the angle at least as
    finely as the record samples time, so nothing aliases and the orders (bins m / R) are
    the same; only the points between the samples move.  The transform of the whole
    angle-domain record has R·P points, and a P with a large prime factor sends it through
    Bluestein's algorithm (P = 1853 = 17·109 at R = 12: 0.53 against 0.16 ms for P = 1875;
    2195 = 5·439 at R = 22: 10.4 against 0.8 ms).  The 5-smooth P is at most a few per cent
    larger (1853 → 1875, 1731 → 1800, 2195 → 2250; 1024, 1280, 1536, 1920 stay)."""
    from synth.fast_len import next_fast_len

    return int(next_fast_len(int(samples_per_rev), real=True))


def angular_plan(n: int, fs: float, pulses, *, pulses_per_rev: int = 1,
                 points_per_rev: int | None = None, angle_model: str = "cubic") -> AngularPlan:
    """The resampling positions of :func:`angular_resample` for a record of ``n`` samples.

    Raises ValueError: bad pulses, fewer than two revolutions, a P that would alias.
    """
    t = _check_pulses(pulses, n, fs, pulses_per_rev)
    p_rev = int(pulses_per_rev)
    revs = (t.size - 1) // p_rev
    bounds = t[::p_rev][:revs + 1]
    periods = np.diff(bounds)
    need = int(np.ceil(np.max(periods) * fs - 1e-9))
    if points_per_rev is None:
        points_per_rev = default_points_per_rev(need)
    if int(points_per_rev) != points_per_rev or points_per_rev < 8:
        raise ValueError(f"points_per_rev = {points_per_rev!r} must be an integer >= 8")
    p = int(points_per_rev)
    if p < need:
        raise ValueError(f"points_per_rev = {p} is fewer than the {need} samples of the longest "
                         "revolution: orders above P/2 would alias (resample at the default P "
                         "and band-limit with band_limited_average)")
    grid = np.arange(revs * p) / p
    # spline over the pulses actually used (the first revs * p_rev + 1 of them)
    times = time_at_angle(t[:revs * p_rev + 1], grid, pulses_per_rev=p_rev,
                          angle_model=angle_model)
    return AngularPlan(times * fs, int(revs), p, float(bounds[0]), periods)


def order_spectrum(angular: AngularRecord) -> tuple[np.ndarray, np.ndarray]:
    """Orders [-] and single-sided peak amplitudes of an angle-domain record (resolution 1/R).

    .. math:: A(m / R) = 2 |X_m| / (R P), \\quad A(0) = |X_0| / (R P)
    """
    y = angular.samples.ravel()
    n = y.size
    amps = np.abs(np.fft.rfft(y)) * (2.0 / n)
    amps[0] *= 0.5
    if n % 2 == 0:
        amps[-1] *= 0.5
    orders = np.arange(amps.size) / angular.revolutions
    return orders, amps


def band_limited_average(average, max_order: int, points: int, *,
                         beyond_nyquist: str = "raise") -> np.ndarray:
    """A one-revolution average keeping orders 0 … ``max_order``, exactly resampled to ``points``.

    The average is periodic in angle, so the resampling is exact: its order
    spectrum is truncated above ``max_order`` and zero-padded to ``points``
    points (``points`` > 2 · ``max_order``), and transformed back.

    An average that does not reach ``max_order`` (its Nyquist order is below it:
    a record sampled too slowly for this band) raises, or with
    ``beyond_nyquist="zero"`` keeps the orders it has, those above being zero
    (what a record whose anti-alias filter removed them holds there).
    """
    if beyond_nyquist not in ("raise", "zero"):
        raise ValueError(f"beyond_nyquist = {beyond_nyquist!r}; allowed: raise, zero")
    x = as_signal(average, min_length=8, name="average")
    if x.ndim != 1:
        raise ValueError(f"band_limited_average takes one average (1-D), got shape {x.shape}")
    k = int(max_order)
    if k != max_order or k < 1:
        raise ValueError(f"max_order = {max_order!r} must be a positive integer")
    if int(points) != points or points <= 2 * k:
        raise ValueError(f"points = {points!r} must be an integer above 2 * max_order = {2 * k}")
    p = x.size
    if beyond_nyquist == "zero":
        k = min(k, p // 2 - 1)
    if k >= p // 2:
        raise ValueError(f"the {p}-point average reaches order {p // 2 - 1} below its Nyquist "
                         f"order; the common band needs order {k} (a higher sampling rate, or "
                         "fewer harmonics)")
    return band_limit(x, k, int(points))


def band_limit(averages: np.ndarray, max_order: int, points: int) -> np.ndarray:
    """:func:`band_limited_average` of each row of ``averages`` (..., P), unchecked."""
    p = averages.shape[-1]
    spec = np.fft.rfft(averages, axis=-1)[..., :max_order + 1]
    full = np.zeros(averages.shape[:-1] + (points // 2 + 1,), dtype=complex)
    full[..., :max_order + 1] = spec
    return np.fft.irfft(full, n=points, axis=-1) * (points / p)


def common_band(teeth: int, harmonics: int) -> tuple[int, int]:
    """(K, P): the common order band K = ⌊(harmonics + ½) · z⌋ and its points P = 2^⌈log2(2K+2)⌉."""
    k = int(np.floor((harmonics + 0.5) * teeth))
    p = 1 << int(np.ceil(np.log2(2 * k + 2)))
    return k, p


def _band_medians(power: np.ndarray, lo: np.ndarray, hi: np.ndarray, r: int) -> np.ndarray:
    """Median of ``power[lo_h:hi_h]`` over the bins m with R ∤ m, for every band at once.

    The bands are padded to the widest, the excluded and padded bins set to +inf,
    each row sorted; the median is read at the middle of the row's own count (the
    mean of the two middle values for an even count, as :func:`numpy.median`: the
    same set of values gives the same bits).  A band with no bin left reads 0.
    """
    width = int((hi - lo).max())
    idx = lo[:, None] + np.arange(width)
    keep = (idx < hi[:, None]) & (idx % r != 0)
    rows = np.where(keep, power[np.minimum(idx, power.size - 1)], np.inf)
    rows.sort(axis=1)
    n = keep.sum(axis=1)
    pick = np.arange(len(lo))
    a = rows[pick, np.maximum((n - 1) // 2, 0)]
    b = rows[pick, n // 2]
    return np.where(n == 0, 0.0, np.where(n % 2 == 1, a, (a + b) / 2.0))


def _record_power(samples) -> np.ndarray:
    """|X_m|² of the DFT of the whole angle-domain record (R revolutions, read row by row)."""
    # scipy.fft, not numpy.fft: the same pocketfft transform, bit for bit, but it keeps its
    # plans (R·P follows the speed, often with a large prime factor; numpy builds the plan
    # anew at every record): 0.9 -> 0.65 ms per record over a fifth of the benchmark's grid
    from scipy.fft import rfft

    x = np.ascontiguousarray(np.asarray(samples, dtype=float))
    return np.abs(rfft(x.ravel())) ** 2


def nonsync_band_noise(samples: np.ndarray, teeth: int, harmonics: int, points: int
                       ) -> np.ndarray:
    """Noise per order bin that a stored order-domain TSA holds, per mesh-harmonic band.

    The DFT of R revolutions of the angle-domain record (``samples``, (R, P))
    falls on orders m / R; the bins between the synchronous orders (m not a
    multiple of R) hold what is not locked to the shaft — noise, and tones of
    other sources.  In band h, (h − ½)z ≤ m / R < (h + ½)z, the median of
    their |X_m|² over ln 2 (|X_m|² of Gaussian noise is exponential: mean =
    median / ln 2; the median ignores the few bins a tone fills) estimates the
    noise power per bin.  The synchronous average keeps 1/R of every
    synchronous bin (X_avg[o] = X[oR] / R) and the stored average is scaled by
    P_s / P (:func:`band_limit`, P_s = ``points``), so each order of band h
    of the stored average holds

    .. math:: n_h = \\frac{\\operatorname{median}_{m \\in h,\\, R \\nmid m} |X_m|^2}
              {\\ln 2 \\; R^2} \\left(\\frac{P_s}{P}\\right)^2

    Returns n_h for h = 1 … ``harmonics`` (0 where a band lies beyond the
    record's Nyquist order, or R < 2).
    """
    r, p = np.shape(samples)
    out = np.zeros(int(harmonics))
    if r < 2:
        return out
    power = _record_power(samples)
    h = np.arange(1, int(harmonics) + 1)
    lo = np.ceil((h - 0.5) * teeth * r).astype(int)
    hi = np.minimum(np.ceil((h + 0.5) * teeth * r).astype(int), power.size)
    # lo grows with h and hi stops at the Nyquist bin: the bands with bins are a prefix
    inside = np.flatnonzero(hi > lo)
    if inside.size:
        out[inside] = _band_medians(power, lo[inside], hi[inside], r) / (
            np.log(2.0) * r * r) * (points / p) ** 2
    return out


def _median_of_middle_axis(block: np.ndarray) -> np.ndarray:
    """``np.median(block, axis=1)`` of a finite (a, c, b) array, the same bits (the middle
    value, or the mean of the two middle ones as numpy takes it, (u + v) / 2: any exact
    selection finds the same values), at a third of the cost for the band medians: the c
    values of each median made contiguous first, then sorted in place (numpy's median
    partitions along a strided axis; on rows of a few dozen values numpy's sort is faster
    than its partition: 20 bands x 24 j of 36 orders, 225 -> 77 us)."""
    c = block.shape[1]
    rows = np.ascontiguousarray(block.transpose(0, 2, 1))
    rows.sort(axis=-1)
    if c % 2:
        return rows[..., c // 2]
    return (rows[..., c // 2 - 1] + rows[..., c // 2]) / 2.0


def extrapolated_band_noise(samples: np.ndarray, teeth: int, harmonics: int, points: int
                            ) -> np.ndarray:
    """Noise per order bin of a stored order-domain TSA per mesh-harmonic band, read at the
    synchronous orders: the non-synchronous bins' power extrapolated to them.

    Bin m = oR + j (order o, 0 < j < R) of the DFT of R revolutions samples the
    revolution-to-revolution spectrum of the angle-domain record at j / R cycles per
    revolution; the synchronous average keeps what lies at 0 cycles per revolution
    (j = 0), and that is the average's noise.  :func:`nonsync_band_noise` takes the
    median over every j, right for noise white from revolution to revolution.  On the
    test-bench machines it is not, where the gear signal is strong: in the bands 30 dB
    above the noise of the 0.5-s records of ``gearcm run --quick`` (R = 6 and 9), the
    medians over o of |X_{oR+j}|² read 0.3-0.4 / 1.6-2.5 / 0.5-0.9 / 1.4-2.2 / 0.3-0.6
    of their mean at j = 1 … 5 (R = 6): lines at j = R/3 and 2R/3, a modulation of the
    gear signal every third revolution, which the average of R = 6 or 9 revolutions
    cancels, and the healthy TSA residual held 0.15-0.5 of the all-j median there.  (The
    difference of the even and the odd revolutions' averages, j = R/2, read higher still.)
    Here, per band h (orders ⌈(h − ½)z⌉ ≤ o < ⌈(h + ½)z⌉, c_h of them),
    m_j = median_o |X_{oR+j}|² / μ(c_h) for every j (μ(c): :func:`exponential_median`, the
    mean of the median of c exponential variables, ln 2 in the limit) is fitted by least
    squares with the lowest-order even shape in j,

    .. math:: m_j \\approx a_h + b_h \\left(1 - \\cos\\frac{2\\pi j}{R}\\right),
              \\qquad n_h = \\frac{\\max(a_h, 0)}{R^2}\\left(\\frac{P_s}{P}\\right)^2

    (scaled as in :func:`nonsync_band_noise`; a_h is the fit's value at j = 0; for white
    noise b_h = 0 and a_h is the mean of the m_j, so the estimate is unbiased, as the m_j
    are: over ln 2 instead of μ(c_h) they read white noise +2.0 % high in a band of 36
    orders and +4.6 % in one of 15, a band the record's Nyquist order cuts, measured as
    such, ``tests/test_order.py``; a smooth rise or fall towards j = 0, as slow wander gives, is
    followed.  R < 4 leaves one value of the
    shape: the mean of the m_j.)  The fit's weights vanish at j = R/3 and 2R/3 and are
    negative near j = R/2: a line there pulls a_h down (a noise read too low raises the
    statistic, a false alarm), and a band whose a_h is not positive reads 0, which
    :func:`learn.baseline.noise_referenced` leaves out.  (A floor at the least m_j was
    measured and left out: it read the quick run's healthy records at 0.86 / 0.65.)
    Measured on the healthy
    records of ``gearcm run --quick`` (README, Learning): the noise-referenced residual
    reads 0.99 / 0.78 on its two machines (all-j median 0.58 / 0.40).

    Returns n_h for h = 1 … ``harmonics`` (0 beyond the record's Nyquist order, or R < 2).
    """
    r, p = np.shape(samples)
    if r < 2:
        return np.zeros(int(harmonics))
    bands = _BandMedians.of(_record_power(samples), r, teeth, harmonics)
    return bands.noise(p, harmonics, points)


def exponential_median(counts) -> np.ndarray:
    """E[median of c independent exponential variables of mean 1], per count c (numpy's
    median: the middle value, or the mean of the two middle ones for an even c).

    The k-th smallest of c has mean H_c − H_{c−k} (H_n = 1 + ½ + … + 1/n, Rényi's
    representation of exponential order statistics: H. A. David, H. N. Nagaraja, Order
    Statistics, 3rd ed., Wiley 2003, §2.5), so the median's mean is H_c − H_{(c−1)/2} for an
    odd c and H_c − (H_{c/2} + H_{c/2−1}) / 2 for an even one: above its limit ln 2 by about
    1/(2c) relative (+2.0 % for the 36 orders of a band of z = 36, +4.6 % for 15, +13 % for
    5).  A median of c bins' |X|² over ln 2 reads the noise that much too high; divided by
    this it reads it without bias.  0 for c = 0."""
    c = np.asarray(counts, dtype=int)
    if np.any(c < 0):
        raise ValueError("counts must be non-negative")
    harmonic = np.concatenate([[0.0], np.cumsum(1.0 / np.arange(1, int(c.max(initial=0)) + 1))])
    odd = harmonic[c] - harmonic[np.maximum(c - 1, 0) // 2]
    even = harmonic[c] - (harmonic[c // 2] + harmonic[np.maximum(c // 2 - 1, 0)]) / 2.0
    return np.where(c == 0, 0.0, np.where(c % 2 == 1, odd, even))


@lru_cache(maxsize=64)
def _exponential_medians(counts: tuple[int, ...]) -> np.ndarray:
    """:func:`exponential_median` of the bands' order counts, kept per layout (the same few
    for every record of a speed; 50 us a call, two or three calls a record)."""
    out = exponential_median(np.array(counts, dtype=int))
    out.setflags(write=False)
    return out


@dataclass(frozen=True)
class _BandMedians:
    """m_j of every mesh-harmonic band that holds orders (``inside``, orders lo … hi − 1):
    median_o |X_{oR+j}|² / ln 2 for j = 1 … R − 1, shape (bands, R − 1)."""

    r: int
    lo: np.ndarray
    hi: np.ndarray
    inside: np.ndarray
    m: np.ndarray

    @classmethod
    def of(cls, power: np.ndarray, r: int, teeth: int, harmonics: int) -> _BandMedians:
        """The medians of one record's ``power`` |X_m|²: :func:`_band_medians_batch` of a
        batch of one (one implementation of the medians for a record alone and for a
        group's lockstep search)."""
        return _band_medians_batch(np.asarray(power)[None], r, teeth, harmonics)[0]

    def noise(self, p: int, harmonics: int, points: int) -> np.ndarray:
        """n_h of :func:`extrapolated_band_noise`."""
        out = np.zeros(int(harmonics))
        if self.inside.size:
            r = self.r
            at_zero = _fit_terms(r)[1][0]      # least-squares a_h = at_zero · m
            out[self.inside] = np.maximum(self.m @ at_zero, 0.0) / (r * r) * (points / p) ** 2
        return out

    def counts(self) -> np.ndarray:
        """Orders of each band that holds orders."""
        return self.hi[self.inside] - self.lo[self.inside]

    def band_noise(self) -> tuple[np.ndarray, np.ndarray]:
        """(level, dof) per band, shapes (bands, R − 1) and (bands,): the noise mean at the
        non-synchronous bins oR + j of each order of band h (the same for all its orders),
        the fit a_h + b_h (1 − cos 2πj/R) of the band's m_j read at j, floored at the band's
        least m_j (a fit is no noise level where it dips below every median); and the
        degrees of freedom ν of that mean, as the scatter of a mean of ν exponential
        variables: a median of c exponential variables scatters by 1/(c (ln 2)²) of its
        square (the median's asymptotic variance 1/(4 c f²), f = ½ the density at the
        median ln 2), and the fit's value by its largest leverage of that, so
        ν_h = (ln 2)² c_h / max_j λ_j."""
        basis, hat, leverage = _fit_terms(self.r)
        level = (self.m @ hat.T) @ basis.T                          # (bands, R − 1)
        level = np.maximum(level, self.m.min(axis=1, keepdims=True))
        dof = np.log(2.0) ** 2 * self.counts() / leverage
        return level, dof


# -- non-synchronous lines and what the average keeps of them ----------------------------------

#: Family-wise false-alarm probability of :func:`nonsync_lines` per record: the chance that
#: white Gaussian noise alone puts one of the tested bins above the threshold.
LINE_FALSE_ALARM = 0.01
#: Lines fitted per record at most (the strongest first), and fits tried at most twice that
#: (a fit refused, one that adds power, counts).  Of the realistic 2 s records of
#: ``gearcm run`` and of the six-machine design (864), two thirds hold one to three lines,
#: medians 1-3 per speed, the most 8-32 (not examined one by one; on ideal signals such
#: records' lines lie near the Nyquist order, where a band's noise falls across it: README,
#: Learning); without noise the non-synchronous bins hold the
#: analysis's own leakage (the constant-speed fit's period error spreads each strong order
#: into its neighbouring bins, -30 to -50 dB), which took 32 lines and up to 67 fits a
#: record, 24 ms of the throughput benchmark's 25 ms.  More lines hardly change a noise
#: estimate: 220 fitted in one record of the six-machine design moved its strongest band
#: by 18 %, and 8 instead of 32 moved 68 of ``gearcm run``'s 432 records' by at most 1.2 %.
MAX_LINES = 8
#: Bins each side of a line's peak its fit reads (synchronous bins left out).
_FIT_HALF_WIDTH = 3
_UNIT_GRID = np.linspace(-1.0, 1.0, 41)


def dirichlet_kernel(u: np.ndarray, n: int) -> np.ndarray:
    """DFT at bin offset u of a unit complex tone over n samples (docs/features.md §7.1):

    .. math:: K_n(u) = \\sum_{k=0}^{n-1} e^{2\\pi i u k / n}
              = e^{i\\pi u (n-1)/n}\\,\\frac{\\sin \\pi u}{\\sin(\\pi u / n)}

    (u in bins of the n-point DFT; K_n(0) = n, zero at every other whole u of (−n, n))."""
    u = np.asarray(u, dtype=float)
    den = np.sin(np.pi * u / n)
    small = np.abs(den) < 1e-300
    if small.any():
        ratio = np.where(small, float(n), np.sin(np.pi * u) / np.where(small, 1.0, den))
    else:
        ratio = np.sin(np.pi * u) / den
    return np.exp(1j * np.pi * u * (n - 1) / n) * ratio


def line_threshold(tested: int, false_alarm: float = LINE_FALSE_ALARM,
                   dof: float | np.ndarray = np.inf) -> float | np.ndarray:
    """The power over the estimated local noise mean that M = ``tested`` bins of white
    Gaussian noise exceed anywhere with probability at most α = ``false_alarm``
    (Bonferroni over M: each bin at α/M).  |X_m|² over its mean is Exp(1) (a chi-square of
    2 degrees of freedom over 2); over a mean estimated with the scatter of a mean of ν
    such variables (``dof``, a Gamma(ν, 1/ν) variable independent of the bin),

    .. math:: P(|X_m|^2 / \\hat\\mu > t) = (1 + t/\\nu)^{-\\nu}, \\qquad
              t = \\nu\\left((M/\\alpha)^{1/\\nu} - 1\\right)

    (an F(2, 2ν) tail), which tends to t = ln(M / α) as ν → ∞."""
    if not 0.0 < false_alarm < 1.0:
        raise ValueError(f"false_alarm = {false_alarm!r} must lie in (0, 1)")
    log_odds = float(np.log(max(int(tested), 1) / false_alarm))
    nu = np.asarray(dof, dtype=float)
    with np.errstate(over="ignore", invalid="ignore"):
        t = np.where(np.isfinite(nu), nu * np.expm1(log_odds / np.where(nu > 0, nu, 1.0)),
                     log_odds)
    return float(t) if t.ndim == 0 else t


def _band_layout(power_size: int, r: int, teeth: int, harmonics: int):
    """(orders, lo, hi, inside): whole orders with all R bins, the bands' order bounds
    ⌈(h ∓ ½)z⌉ cut at them, and the bands that hold orders."""
    orders = (power_size - 1) // r
    h = np.arange(1, int(harmonics) + 1)
    lo = np.ceil((h - 0.5) * teeth).astype(int)
    hi = np.minimum(np.ceil((h + 0.5) * teeth).astype(int), orders)
    return orders, lo, hi, np.flatnonzero(hi > lo)


#: Relative rounding of a stored sample: waveforms are written as float32 (24-bit
#: significand), a rounding error uniform within ±½ ulp, ulp ≤ 2^−23 |x|.
_STORED_ROUNDING = 2.0 ** -23


def rounding_noise(spectrum: np.ndarray, n: int) -> float:
    """The least noise power per bin a record of float32 samples holds: their rounding,
    at most uniform within ±½ ulp (variance ulp² / 12, ulp ≤ 2^−23 |x|), white, so
    E|X_m|² = n σ² with σ² = 2^−46 ⟨x²⟩ / 12 and n⟨x²⟩ = Σ x² = (|X_0|² + 2 Σ |X_m|²) / n
    (Parseval over the rfft ``spectrum`` of the n samples; the Nyquist bin of an even n
    counted twice, a bound).  In a record without noise (``snr_db = "none"``) the
    non-synchronous bins hold the round-off of the arithmetic, far below that, and bins of
    it stand out as "lines" against each other: the search for lines measures against
    this floor at least."""
    return _rounding_power(np.abs(np.asarray(spectrum)) ** 2, n)


def _rounding_power(power: np.ndarray, n: int) -> float:
    """:func:`rounding_noise` from the spectrum's power |X_m|²."""
    total = (2.0 * power.sum() - power[0]) / n
    return float(total * _STORED_ROUNDING ** 2 / 12.0)


def _fit_basis(r: int) -> np.ndarray:
    shape = 1.0 - np.cos(2.0 * np.pi * np.arange(1, r) / r)
    # R = 3 gives one value of the shape for both j: no fit, their mean
    return np.column_stack([np.ones(r - 1), shape]) if r >= 4 else np.ones((r - 1, 1))


@lru_cache(maxsize=64)
def _fit_terms(r: int) -> tuple[np.ndarray, np.ndarray, float]:
    """(basis, pseudo-inverse, largest leverage) of the band medians' fit for R revolutions:
    pure functions of R, computed once (an SVD per call was a tenth of the line search)."""
    basis = _fit_basis(r)
    hat = np.linalg.pinv(basis)
    leverage = float(np.max(np.sum(basis * hat.T, axis=1)))
    for a in (basis, hat):
        a.setflags(write=False)
    return basis, hat, leverage


def _fit_line(spec: np.ndarray, peak: int, r: int, n: int) -> tuple[float, complex]:
    """(m0, C): the tone C·K_n(m0 − m) that fits ``spec`` best in least squares over the
    non-synchronous bins within :data:`_FIT_HALF_WIDTH` of ``peak``, m0 in [peak − 1, peak + 1]
    (C in closed form for each m0, which leaves |Σ K̄ y|² / Σ |K|² to maximise: on a grid of
    41 points, then by Brent's bounded minimisation about the best to :data:`_FIT_XTOL`,
    :func:`_fit_offsets`).  m0 stays at least half a bin from every synchronous bin: a tone
    closer than that puts most of itself in the bin the fit does not read (the gear's), and
    fitted there C would be ill-conditioned."""
    m0 = _fit_position(spec, peak, r, n)
    return m0, _fit_amplitude(spec, peak, r, n, m0)


def _fit_bins(spec: np.ndarray, peak: int, r: int) -> np.ndarray:
    """The bins the line fit about ``peak`` reads: within :data:`_FIT_HALF_WIDTH`, not
    synchronous."""
    w = np.arange(max(peak - _FIT_HALF_WIDTH, 0), min(peak + _FIT_HALF_WIDTH + 1, spec.size))
    return w[w % r != 0]


def _fit_amplitude(spec: np.ndarray, peak: int, r: int, n: int, m0: float) -> complex:
    """C of :func:`_fit_line` for its m0: Σ K̄ y / Σ |K|² over the fit's bins."""
    w = _fit_bins(spec, peak, r)
    y = spec[w]
    k = dirichlet_kernel(m0 - w, n)
    return complex(np.vdot(k, y) / np.vdot(k, k).real)


def _fit_position(spec: np.ndarray, peak: int, r: int, n: int) -> float:
    """m0 of :func:`_fit_line` (its C is :func:`_fit_amplitude`: the search needs none for a
    fit pinned at the half-bin limit): :func:`_fit_positions_of` of one fit."""
    return _fit_positions_of(np.asarray(spec)[None], [0], [peak], r, n)[0]


def _fit_positions(spec: np.ndarray, peaks: list[int], r: int, n: int) -> list[float]:
    """[:func:`_fit_position` of each peak]: :func:`_fit_positions_of` on one spectrum."""
    return _fit_positions_of(np.asarray(spec)[None], [0] * len(peaks), peaks, r, n)


def _fit_positions_of(spectra: np.ndarray, records: list[int], peaks: list[int], r: int,
                      n: int) -> list[float]:
    """[m0 of :func:`_fit_line` on ``spectra[record]`` about each peak], the grid stage of
    the fits whose bins lie inside the spectrum done together, as many at a time as read the
    same number of bins, whatever record they belong to (the same values: every step is
    element by element or along one fit's bins); a fit the spectrum's end cuts, alone."""
    out: dict[int, float] = {}
    half = _FIT_HALF_WIDTH
    size = spectra.shape[-1]
    pk = np.asarray(peaks, dtype=np.int64)
    rec = np.asarray(records, dtype=np.int64)
    inner = (pk - half >= 0) & (pk + half < size)
    for i in np.flatnonzero(~inner).tolist():
        w = _fit_bins(spectra[records[i]], peaks[i], r)[None]
        out.update(_fit_offsets(spectra, rec[[i]], pk[[i]], w, [i], r, n))
    idx = np.flatnonzero(inner)
    if idx.size:
        window = pk[idx, None] + np.arange(-half, half + 1)
        keep = window % r != 0
        count = keep.sum(axis=1)
        for c in np.unique(count).tolist():
            rows = np.flatnonzero(count == c)
            w = window[rows][keep[rows]].reshape(rows.size, c)
            fits = idx[rows]
            out.update(_fit_offsets(spectra, rec[fits], pk[fits], w, fits.tolist(), r, n))
    return [out[i] for i in range(len(peaks))]


def _fit_offsets(spectra: np.ndarray, rec: np.ndarray, pk: np.ndarray, w: np.ndarray,
                 keys: list[int], r: int, n: int) -> dict[int, float]:
    """{key: m0} of K fits that read the same number of bins: fit k about peak ``pk[k]`` of
    ``spectra[rec[k]]`` over its bins ``w[k]`` (K, bins).  m0 = peak + d, d in [lo, hi]
    maximising f(d) = |Σ a_w s_w|² / Σ s_w², s_w = 1/sin(π(d + o_w)/n), o_w = peak − w
    (:func:`_fit_line`).

    f on the 41 points of a grid of step 0.05 over [−1, 1] (those in [lo, hi]) first, for the
    best of them; then, when that is an end of the range and f still rises towards it there
    (a tone pinned at the half-bin limit: on records without noise nearly every fit), the
    end; else Brent's bounded minimisation of −f (golden section and parabolic steps,
    :func:`_bounded_minimum`) over the grid step either side, which keeps to the maximum
    the grid brackets and reads it to :data:`_FIT_XTOL` with about ten evaluations in pure
    Python (each a handful of scalars: cheaper than the three finer grids of 41 points
    each it replaced, which stopped at 6.25e-6 bins; ``tests/test_order.py`` checks that its
    f is never below theirs).  Each f on the grid is scaled by its least |sine| (the ratio
    does not change; no overflow), and a d on a bin takes the limit |a_w|²."""
    y = spectra[rec[:, None], w]
    # With whole w, sin π(m0 − w) = (−1)^w sin π m0 and the phase of K_n(m0 − w) is
    # e^{iπ(m0 − w)(n−1)/n}: the factors of m0 alone cancel in |Σ K̄ y|² / Σ |K|², which is
    # |Σ a_w s_w|² / Σ s_w² with a_w = (−1)^w e^{iπw(n−1)/n} y_w, s_w = 1 / sin(π(m0 − w)/n)
    # (one sine per bin instead of the whole kernel).
    a = np.where(w % 2 == 0, 1.0, -1.0) * np.exp(1j * np.pi * w * ((n - 1) / n)) * y
    offsets = (pk[:, None] - w).astype(float)
    captured = _grid_objective(a, offsets, n)
    # the range of m0 − peak: one bin either side, and half a bin from a neighbour that is a
    # multiple of R (the peak itself is not one)
    lo = np.where((pk - 1) % r == 0, -0.5, -1.0)
    hi = np.where((pk + 1) % r == 0, 0.5, 1.0)
    captured[(_UNIT_GRID < lo[:, None]) | (_UNIT_GRID > hi[:, None])] = -np.inf
    best = np.argmax(captured, axis=1).tolist()
    values = zip(pk.tolist(), offsets.tolist(), a.real.tolist(), a.imag.tolist(),
                 captured.tolist(), lo.tolist(), hi.tolist(), best, strict=True)
    out = {}
    for key, (peak, o, re, im, f, lo_k, hi_k, b) in zip(keys, values, strict=True):
        out[key] = peak + _refine_terms(list(zip(o, re, im, strict=True)), n, lo_k, hi_k, f, b)
    return out


#: Absolute tolerance of the fitted line position m0 [bins] (:func:`_fit_offsets`): the
#: objective's rounding resolves m0 to about 1e-8 bins; the nested grids it replaced stopped
#: at 6.25e-6.
_FIT_XTOL = 1e-9
#: The step inwards from an end of the range at which :func:`_fit_offsets` tests whether the
#: objective still rises towards the end [bins] (far below :data:`_PIN_TOLERANCE`: a
#: maximum that close to the end counts as pinned there either way).
_END_PROBE = 1e-6


def _grid_objective(a: np.ndarray, offsets: np.ndarray, n: int) -> np.ndarray:
    """f of :func:`_fit_offsets` on its 41-point grid for K fits at once: ``a``, ``offsets``
    (K, bins) → (K, 41).  Element by element and along the bins the operations of one fit
    (the same values whatever K: ``tests/test_order.py``)."""
    den = np.sin(np.pi / n * (_UNIT_GRID + offsets[:, :, None]))    # (fits, bins, grid points)
    small = np.abs(den).min(axis=1)
    # the grid's middle point lies on the peak's own bin (a sine of zero) in every fit
    s = np.divide(small[:, None, :], den, out=np.ones_like(den), where=den != 0.0)
    t = np.stack([a[k] @ s[k] for k in range(a.shape[0])])
    return (t.real ** 2 + t.imag ** 2) / (s * s).sum(axis=1)


def _refine_terms(terms: list, n: int, lo: float, hi: float, captured: list, i: int) -> float:
    """The refinement of :func:`_fit_offsets` from the fit's (o_w, Re a_w, Im a_w) and its
    grid's f with the points outside [lo, hi] at −inf (``captured``), the best at index
    ``i``: as plain floats (one conversion for all the fits of a grid stage instead of three
    numpy calls each)."""
    g = _GRID_LIST[i]
    scale = float(np.pi / n)
    sin = math.sin

    def minus_f(d: float) -> float:
        # unscaled: 1/sin² overflows only within 1e-150 bins of a bin, and on it exactly
        # (a sine of zero) f is that bin's limit
        re = im = ss = 0.0
        try:
            for o, ar, ai in terms:
                v = 1.0 / sin(scale * (d + o))
                re += ar * v
                im += ai * v
                ss += v * v
        except ZeroDivisionError:
            return -max(ar * ar + ai * ai for o, ar, ai in terms if sin(scale * (d + o)) == 0.0)
        return -(re * re + im * im) / ss

    for end, inwards in ((lo, 1.0), (hi, -1.0)):
        if g == end and minus_f(end + inwards * _END_PROBE) >= minus_f(end):
            return end
    # Brent about the grid's best, its neighbours the first parabola's other points
    left, right = max(g - _GRID_STEP, lo), min(g + _GRID_STEP, hi)
    seeds = [(g, -captured[i])]
    for j in (i - 1, i + 1):
        if 0 <= j < len(captured) and math.isfinite(captured[j]):
            seeds.append((_GRID_LIST[j], -captured[j]))
    return _bounded_minimum(minus_f, left, right, _FIT_XTOL, seeds=seeds)


_GRID_STEP = float(_UNIT_GRID[1] - _UNIT_GRID[0])
_GRID_LIST = _UNIT_GRID.tolist()
_GOLDEN = 0.5 * (3.0 - math.sqrt(5.0))


def _bounded_minimum(f, a: float, b: float, xatol: float, maxiter: int = 200,
                     seeds: list[tuple[float, float]] | None = None) -> float:
    """A local minimum of f in [a, b] to about ``xatol``: Brent's method (golden section
    and successive parabolic interpolation; R. P. Brent, Algorithms for Minimization
    without Derivatives, Prentice-Hall 1973, ch. 5), the steps of
    :func:`scipy.optimize.fminbound` (here: scipy.optimize's import costs every feature
    worker a tenth of a second).  ``seeds``: (x, f(x)) already known, the least first (it
    starts there, and the others are the first parabola's points) instead of the golden
    point of [a, b]."""
    sqrt_eps = math.sqrt(2.2e-16)
    if seeds:
        (x, fx), rest = seeds[0], sorted(seeds[1:], key=lambda p: p[1])
        w, fw = rest[0] if rest else (x, fx)
        v, fv = rest[1] if len(rest) > 1 else (w, fw)
        d, e = 0.0, b - a      # as after a step as wide as the bracket: a parabola may go
    else:
        x = v = w = a + _GOLDEN * (b - a)
        fx = fv = fw = f(x)
        d = e = 0.0
    for _ in range(maxiter):
        xm = 0.5 * (a + b)
        tol1 = sqrt_eps * abs(x) + xatol / 3.0
        tol2 = 2.0 * tol1
        if abs(x - xm) <= tol2 - 0.5 * (b - a):
            break
        golden = True
        if abs(e) > tol1:                       # try a parabola through x, v, w
            r = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * r
            q = 2.0 * (q - r)
            if q > 0.0:
                p = -p
            q = abs(q)
            e_prev, e = e, d
            if abs(p) < abs(0.5 * q * e_prev) and q * (a - x) < p < q * (b - x):
                d = p / q
                golden = False
                if (x + d - a) < tol2 or (b - x - d) < tol2:
                    d = tol1 if xm >= x else -tol1
        if golden:
            e = (a - x) if x >= xm else (b - x)
            d = _GOLDEN * e
        u = x + (d if abs(d) >= tol1 else (tol1 if d >= 0 else -tol1))
        fu = f(u)
        if fu <= fx:
            if u >= x:
                a = x
            else:
                b = x
            v, fv, w, fw, x, fx = w, fw, x, fx, u, fu
        else:
            if u < x:
                a = u
            else:
                b = u
            if fu <= fw or w == x:
                v, fv, w, fw = w, fw, u, fu
            elif fu <= fv or v == x or v == w:
                v, fv = u, fu
    return x


def nonsync_lines(spectrum: np.ndarray, n: int, r: int, teeth: int, harmonics: int, *,
                  false_alarm: float = LINE_FALSE_ALARM, max_lines: int = MAX_LINES
                  ) -> tuple[np.ndarray, np.ndarray]:
    """(positions, amplitudes): the non-synchronous spectral lines of a whole record.

    ``spectrum``: the rfft X_m of the n = R·P points of the R revolutions of an
    angle-domain record.  The bins tested are m = oR + j, 0 < j < R, of the mesh-harmonic
    bands h = 1 … ``harmonics`` (what the stored average and the baseline residual read); a
    bin whose |X_m|² stands above t = :func:`line_threshold` (M tested bins, α =
    ``false_alarm``) times its local noise mean holds a line (the mean: the fit
    a_h + b_h (1 − cos 2πj/R) of the band's medians m_j of :func:`extrapolated_band_noise`
    read at j, so that a smooth rise of the noise towards the synchronous orders is not
    taken for lines).  The strongest is fitted as one tone C·K_n(m0 − m)
    (:func:`dirichlet_kernel`, m0 the line's position in bins, between the peak's
    neighbours), subtracted from the spectrum wherever its sidelobes exceed the least noise
    mean of its band (|K_n(u)| ≤ n / (2|u|) for |u| ≤ n/2, within one band of it), and
    the search repeats (at most ``max_lines`` lines and twice as many fits, :data:`MAX_LINES`):
    a strong tone's sidelobes go with it instead of reading as lines of
    their own.  Then the medians are taken again without the lines found (a strong tone's
    sidelobes fill the bins of its band and raise them) and the search goes on against
    them, :data:`_ROUNDS` times at most.  White noise alone gives no line with
    probability ≥ 1 − α."""
    pos, amp, _, _ = _find_lines(spectrum, n, r, teeth, harmonics, false_alarm, max_lines)
    return pos, amp


#: Rounds of :func:`nonsync_lines`: searches against medians taken without the lines found.
_ROUNDS = 3


#: How close to the half-bin limit of :func:`_fit_line` a fitted position counts as pinned
#: there [bins]: 6.25e-5, ten steps of the last of the nested grids the fit first searched
#: (a fit the limit stops ends at it, :func:`_fit_offsets`; a free one lands within this of
#: it with odds of ~1e-4).
_PIN_TOLERANCE = 10 * (1.0 / 8000) / 20


def _find_lines(spectrum, n, r, teeth, harmonics, false_alarm, max_lines):
    """(positions, amplitudes, medians without the lines, pinned orders) of
    :func:`nonsync_lines` (the medians of ``spectrum`` itself when no line is found; None
    for R < 2): :func:`_find_lines_batch` of one spectrum."""
    return _find_lines_batch(np.asarray(spectrum)[None], n, r, teeth, harmonics, false_alarm,
                             max_lines)[0]


def _find_lines_batch(spectra: np.ndarray, n: int, r: int, teeth: int, harmonics: int,
                      false_alarm: float, max_lines: int) -> list[tuple]:
    """:func:`_find_lines` of each row of ``spectra`` (B, n // 2 + 1: records of one length,
    R and tooth count, so one band layout), the records' searches run in lockstep: each
    step takes every searching record's strongest candidate, and the numpy work of a step
    (its argmaxes, the fits' grid stage, the band medians and limits of a round) is done
    for all of them at once, where a record alone paid each call's overhead for itself.
    Every operation is element by element, along one record's own axis, or one record's
    own (its subtraction of a line), so a record's lines do not depend on the batch, bit
    for bit (``tests/test_order.py``).

    A fit that ends at its half-bin limit from a synchronous bin qR (a tone within half a
    bin of order q: :func:`_fit_line`) is no line: it is not subtracted and q is returned
    among the pinned orders, whose whole content the caller treats as a line's
    (:func:`band_noise_and_leak`)."""
    spectra = np.asarray(spectra)
    b = spectra.shape[0]
    if r < 2:
        return [(np.zeros(0), np.zeros(0, dtype=complex), None, np.zeros(0, dtype=int))] * b
    max_lines = int(max_lines)
    power = np.abs(spectra) ** 2
    bands = _band_medians_batch(power, r, teeth, harmonics)
    y = np.array(spectra, dtype=complex)
    least = [_rounding_power(power[k], n) for k in range(b)]
    positions: list[list[float]] = [[] for _ in range(b)]
    amplitudes: list[list[complex]] = [[] for _ in range(b)]
    pinned: list[set] = [set() for _ in range(b)]
    fits = [0] * b
    inside = bands[0].inside

    def capped(k: int) -> bool:
        return len(positions[k]) >= max_lines or fits[k] >= 2 * max_lines

    live = list(range(b))
    for _ in range(_ROUNDS):
        live = [k for k in live if not capped(k)]   # no fit left: the medians found stand
        if not live or not inside.size:
            break
        live, search = _round_limits(y, live, bands, least, r, false_alarm)
        if not live:
            break
        found = _search_round(y, live, search, positions, amplitudes, pinned, fits, capped,
                              n, r, teeth, max_lines)
        live = [k for k in live if found[k]]
        if live:
            for k, bm in zip(live, _band_medians_batch(np.abs(y[live]) ** 2, r, teeth,
                                                       harmonics), strict=True):
                bands[k] = bm
    return [(np.asarray(positions[k], dtype=float), np.asarray(amplitudes[k], dtype=complex),
             bands[k], np.array(sorted(pinned[k]), dtype=int)) for k in range(b)]


def _round_limits(y: np.ndarray, live: list[int], bands: list, least: list, r: int,
                  false_alarm: float) -> tuple[list[int], dict]:
    """The records of ``live`` that a round searches (those where a bin can pass,
    :func:`_no_bin_can_pass_batch`) and, for them, what the search reads: {record: (o0, tested,
    ratio, limit, floor, row)}, ``tested`` a view of the record's row of y, (orders, R − 1),
    ``ratio`` one of the rows of the searched records' ratios, ``search["ratio"]``."""
    first = bands[live[0]]
    o0 = int(first.lo[first.inside[0]])
    counts = first.counts()
    tested = y[:, o0 * r:(o0 + int(counts.sum())) * r].reshape(y.shape[0], -1, r)[:, :, 1:]
    rows = np.asarray(live)
    tested_power = tested[rows].real ** 2 + tested[rows].imag ** 2
    levels, dofs = zip(*(bands[k].band_noise() for k in live), strict=True)
    level, dof = np.stack(levels), np.stack(dofs)
    low = np.asarray([least[k] for k in live])
    starts = np.r_[0, np.cumsum(counts)[:-1]]
    can = ~_no_bin_can_pass_batch(tested_power, level, dof, low, counts, false_alarm)
    if not can.any():
        return [], {}
    keep = np.flatnonzero(can)
    # the noise mean of every tested bin (:meth:`_BandMedians.band_noise`), floored at the
    # rounding of the stored samples (no record holds less noise)
    mean = np.maximum(np.repeat(level[keep], counts, axis=1), low[keep, None, None])
    # the least noise mean of each tested order's band (a line's sidelobes are taken off where
    # they exceed it)
    floor = np.repeat(np.minimum.reduceat(mean.min(axis=2), starts, axis=1), counts, axis=1)
    # the power each bin must exceed: its mean times the threshold of that mean's degrees of
    # freedom
    limit = mean * line_threshold(mean[0].size, false_alarm,
                                  np.repeat(dof[keep], counts, axis=1))[:, :, None]
    ratio = tested_power[keep] / limit
    search = {"ratio": ratio.reshape(keep.size, -1)}     # every searched record's, one array
    for j, i in enumerate(keep.tolist()):
        k = live[i]
        search[k] = (o0, tested[k], ratio[j], limit[j], floor[j], j)
    return [live[i] for i in keep.tolist()], search


def _search_round(y: np.ndarray, live: list[int], search: dict, positions: list,
                  amplitudes: list, pinned: list, fits: list, capped, n: int, r: int,
                  teeth: int, max_lines: int) -> dict[int, int]:
    """One round of the search of :func:`nonsync_lines` for the records ``live``, in lockstep:
    every step takes the strongest candidate of each record still searching, fits those
    not fitted ahead (all of them at once, :func:`_fit_positions_of`), then, record by
    record, drops a pinned or refused fit or subtracts the line.  After a fit that leaves a
    record's spectrum as it was (pinned or refused), the next candidates it would take are
    fitted ahead with it (up to :data:`SPECULATIVE_FITS`, in the order successive argmaxes
    take them, :func:`_next_candidates`; a subtraction drops them): a record searched alone
    does its fits in a few grid stages too.  Returns the lines found per record."""
    found = dict.fromkeys(live, 0)
    ahead: dict[int, dict[int, float]] = {k: {} for k in live}
    spare = dict.fromkeys(live, False)      # the record's last fit left its spectrum as it was
    active = list(live)
    while active:
        active = [k for k in active if not capped(k)]
        if not active:
            break
        active, cand = _strongest(search, active)
        if not active:
            break
        _fit_ahead(y, [(k, kk) for k, kk in zip(active, cand, strict=True)
                       if kk not in ahead[k]], search, ahead, spare, fits, r, n, max_lines)
        for k, kk in zip(active, cand, strict=True):
            o0, tested, ratio, limit, floor, _ = search[k]
            peak = (o0 + kk // (r - 1)) * r + kk % (r - 1) + 1
            m0 = ahead[k].pop(kk)
            fits[k] += 1
            spare[k] = True
            q = int(round(m0 / r))
            if abs(abs(m0 - q * r) - 0.5) < _PIN_TOLERANCE:
                # pinned at the half-bin limit: the tone lies closer to order q than the
                # record resolves, so no fit can tell it from the order's own content
                ratio.flat[kk] = 0.0
                pinned[k].add(q)
                continue
            row = y[k]
            c = _fit_amplitude(row, peak, r, n, m0)
            o = kk // (r - 1)
            near = _sidelobe_bins(m0, c, n, floor[o], teeth * r, row.size)
            after = row[near] - c * dirichlet_kernel(m0 - near, n)
            if np.vdot(after, after).real >= np.vdot(row[near], row[near]).real:
                ratio.flat[kk] = 0.0        # no tone explains this bin: not a line
                continue
            row[near] = after
            ahead[k], spare[k] = {}, False
            # the tested orders the subtraction touched
            rows = slice(max(near[0] // r - o0, 0), max(near[-1] // r - o0 + 1, 0))
            part = tested[rows]
            ratio[rows] = (part.real ** 2 + part.imag ** 2) / limit[rows]
            positions[k].append(m0)
            amplitudes[k].append(c)
            found[k] += 1
    return found


def _strongest(search: dict, active: list[int]) -> tuple[list[int], list[int]]:
    """The records of ``active`` whose strongest tested bin holds a candidate (ratio above 1;
    a NaN ratio is taken too, as numpy's argmax takes it), and that bin's flat index in each:
    one argmax over the searched records' ratios (a record alone: its own)."""
    if len(active) == 1:
        ratio = search[active[0]][2]
        kk = int(np.argmax(ratio))
        return ([], []) if ratio.flat[kk] <= 1.0 else (active, [kk])
    flat = search["ratio"]
    rows = np.array([search[k][5] for k in active])
    best = np.argmax(flat, axis=1)[rows]      # (the rows of records done are not read)
    keep = ~(flat[rows, best] <= 1.0)
    return ([k for k, ok in zip(active, keep.tolist(), strict=True) if ok],
            best[keep].tolist())


def _fit_ahead(y: np.ndarray, wanted: list[tuple[int, int]], search: dict, ahead: dict,
               spare: dict, fits: list, r: int, n: int, max_lines: int) -> None:
    """Fit the candidates ``wanted`` ((record, flat index of its tested bins)) and, for a
    record whose last fit left its spectrum as it was, the candidates it takes next, all in
    one :func:`_fit_positions_of`; into each record's ``ahead`` (index → m0)."""
    if not wanted:
        return
    records, peaks, keys = [], [], []
    for k, _kk in wanted:
        budget = min(2 * max_lines - fits[k], SPECULATIVE_FITS) if spare[k] else 1
        o0, ratio = search[k][0], search[k][2]
        ks = _next_candidates(ratio, budget)
        keys.append((k, ks))
        records += [k] * len(ks)
        peaks += [(o0 + kk // (r - 1)) * r + kk % (r - 1) + 1 for kk in ks]
    m0s = iter(_fit_positions_of(y, records, peaks, r, n))
    for k, ks in keys:
        ahead[k] = {kk: next(m0s) for kk in ks}


#: Fits whose grid stage a record's search does together at most, on candidates taken in the
#: order the search would take them (after a fit that leaves the spectrum as it was: pinned
#: or refused).
SPECULATIVE_FITS = 16


def _next_candidates(ratio: np.ndarray, count: int) -> list[int]:
    """The flat indices of the ``count`` largest ratios above 1, in the order successive
    argmaxes take them when each is zeroed in turn (largest first, ties by index)."""
    flat = ratio.ravel()
    if count <= 1:
        return [int(np.argmax(flat))]
    above = np.flatnonzero(flat > 1.0)
    if above.size > count:
        above = above[np.argpartition(-flat[above], count - 1)[:count]]
    order = np.lexsort((above, -flat[above]))
    return above[order].tolist()


def _band_medians_batch(power: np.ndarray, r: int, teeth: int, harmonics: int) -> list:
    """The :class:`_BandMedians` of each row of ``power`` (B, size), the medians of all rows
    at once (each median sorts one record's values: the same bits whatever B; a record
    alone is a batch of one, :meth:`_BandMedians.of`)."""
    b = power.shape[0]
    orders, lo, hi, inside = _band_layout(power.shape[1], r, teeth, harmonics)
    m = np.zeros((b, 0, r - 1))
    if inside.size:
        grid = power[:, :orders * r].reshape(b, orders, r)[:, :, 1:]   # (record, order, j)
        l, h = lo[inside], hi[inside]
        full = int(np.sum(h - l == teeth))
        m = np.empty((b, l.size, r - 1))
        if full:
            block = grid[:, l[0]:l[0] + full * teeth].reshape(b * full, teeth, r - 1)
            m[:, :full] = _median_of_middle_axis(block).reshape(b, full, r - 1)
        for k in range(full, l.size):
            m[:, k] = _median_of_middle_axis(grid[:, l[k]:h[k]])
        # the mean of each median of c exponential variables, not its limit ln 2
        m /= _exponential_medians(tuple((h - l).tolist()))[:, None]
    return [_BandMedians(r, lo, hi, inside, m[k]) for k in range(b)]


#: Relative margin of :func:`_no_bin_can_pass_batch`'s bound below the detection limit: far above
#: the few ulps by which the threshold of a band's degrees of freedom, computed once per band,
#: may differ from the one computed per order, far below any line's excess.
_PRETEST_MARGIN = 1e-9


def _no_bin_can_pass_batch(tested_power: np.ndarray, level: np.ndarray, dof: np.ndarray,
                           least: np.ndarray, counts: np.ndarray, false_alarm: float
                           ) -> np.ndarray:
    """Per record, True when no tested bin can exceed its detection limit (so the search has
    nothing to fit and the per-bin limits need not be built): the limit of bin oR + j, the
    noise mean max(level_hj, least) of :meth:`_BandMedians.band_noise` times the threshold
    of band h's degrees of freedom, is the same for every order of the band, so comparing
    each band's largest power per j with it decides the same as comparing every bin, up to
    :data:`_PRETEST_MARGIN` (taken on the safe side: when in doubt, the full test runs).

    B records of one band layout at once: ``tested_power`` |X_m|² of the tested bins as the
    search reads them (B, orders, R − 1), the bands' ``level`` (B, bands, R − 1) and ``dof``
    (B, bands) of :meth:`_BandMedians.band_noise`, ``least`` (B,), the bands' order
    ``counts`` → (B,)."""
    t = line_threshold(tested_power[0].size, false_alarm, dof)
    bound = np.maximum(level, least[:, None, None]) * (t[:, :, None] * (1.0 - _PRETEST_MARGIN))
    peak = np.maximum.reduceat(tested_power, np.r_[0, np.cumsum(counts)[:-1]], axis=1)
    return np.all(peak <= bound, axis=(1, 2))


def _sidelobe_bins(m0: float, c: complex, n: int, floor: float, band_bins: int,
                   size: int) -> np.ndarray:
    """The bins about a line C·K_n(m0 − m) whose sidelobes its subtraction takes off: where
    they may exceed the least noise mean of the line's band, |C| |K_n(u)| ≤ |C| n / (2|u|)
    (|u| ≤ n/2) above √floor, and at most one band (``band_bins`` = zR bins) each side.
    Beyond one band a sidelobe is below 1 / (2zR) of the line's amplitude (−68 dB for
    z = 36, R = 33): it matters only where the line stands more than that above the noise
    of each bin, in records without noise, where the search is otherwise unbounded (a
    sidelobe above a floor near 0 reaches across the whole spectrum) and its reads are
    not a noise level anyway."""
    if floor > 0.0:
        reach = min(float(np.ceil(abs(c) * n / (2.0 * np.sqrt(floor)))), float(band_bins))
    else:
        reach = float(band_bins)
    reach = int(reach) + _FIT_HALF_WIDTH + 1
    return np.arange(max(int(m0) - reach, 0), min(int(m0) + reach + 1, size))


def line_leak(positions: np.ndarray, amplitudes: np.ndarray, r: int, p: int, points: int
              ) -> np.ndarray:
    """What non-synchronous lines leave in a stored order-domain TSA: its order spectrum.

    The average of R revolutions keeps bin oR of the whole record's DFT, X_avg[o] = X[oR]/R
    (docs/features.md §7.1), and a tone C·K_n(m0 − m) (:func:`nonsync_lines`, n = R·P)
    puts C·K_n(m0 − oR) there: for a tone at order o + δ, |K_n(Rδ)| / n ≈
    |sin πRδ / (R sin πδ)| · |sinc δ| of its amplitude, the Dirichlet kernel of the
    R-revolution average.  In the unit of the stored average's rfft (P_s = ``points``
    points, :func:`band_limit`), at its orders o = 0 … P_s/2:

    .. math:: \\Lambda_o = \\frac{P_s}{P R} \\sum_l C_l K_n(m_l - oR)

    (complex: a line whose phase repeats from record to record, a sideband of the other
    gear's rotation, cancels against a baseline's; a tone of another source with its own
    phase does not; 0 above the record's Nyquist order)."""
    out = np.zeros(int(points) // 2 + 1, dtype=complex)
    if not np.size(positions):
        return out
    n = int(r) * int(p)
    orders = np.arange(min(out.size, (n // 2) // int(r) + 1))
    k = dirichlet_kernel(np.asarray(positions)[:, None] - orders[None, :] * int(r), n)
    out[orders] = (np.asarray(amplitudes)[:, None] * k).sum(axis=0) * (points / (p * r))
    return out


def band_noise_and_leak(samples: np.ndarray, teeth: int, harmonics: int, points: int, *,
                        false_alarm: float = LINE_FALSE_ALARM
                        ) -> tuple[np.ndarray, np.ndarray]:
    """(n_h, Λ_o): the :func:`line_leak` of the lines :func:`nonsync_lines` finds, and
    :func:`extrapolated_band_noise` of the record without them (its value where there is
    none), from one DFT of the angle-domain record ``samples`` (R, P) (both zero for
    R < 2)."""
    r, p = np.shape(samples)
    return band_noise_and_leak_batch(np.asarray(samples, dtype=float).reshape(1, r, p), teeth,
                                     harmonics, points, false_alarm=false_alarm)[0]


def band_noise_and_leak_batch(samples: np.ndarray, teeth: int, harmonics: int, points: int, *,
                              false_alarm: float = LINE_FALSE_ALARM
                              ) -> list[tuple[np.ndarray, np.ndarray]]:
    """:func:`band_noise_and_leak` of each of B angle-domain records ``samples`` (B, R, P):
    one transform of all of them and their line searches in lockstep
    (:func:`_find_lines_batch`); each record's values are those it has alone, bit for bit."""
    from scipy.fft import rfft

    b, r, p = np.shape(samples)
    if r < 2:
        return [(np.zeros(int(harmonics)), np.zeros(int(points) // 2 + 1, dtype=complex))] * b
    x = np.ascontiguousarray(np.asarray(samples, dtype=float)).reshape(b, r * p)
    n = r * p
    # scipy.fft, not numpy.fft: the same pocketfft transform, bit for bit (and row by row
    # the bits of each row alone), but it keeps its plans (R·P follows the speed)
    spectra = rfft(x, axis=-1)
    out = []
    for k, (pos, amp, bands, pinned) in enumerate(_find_lines_batch(
            spectra, n, r, teeth, harmonics, false_alarm, MAX_LINES)):
        leak = line_leak(pos, amp, r, p, points)
        # a tone the record cannot tell from order q: all of what the average keeps there,
        # X[qR]/R in the stored average's units, may be the tone's, so it counts as a line's
        q = pinned[pinned < min(leak.size, (n // 2) // r + 1)]
        leak[q] = spectra[k, q * r] * (points / (p * r))
        # the noise from the medians without the lines (those of the record when there is
        # none)
        out.append((bands.noise(p, harmonics, points), leak))
    return out
