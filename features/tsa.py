"""Time-synchronous averaging (TSA) from a once-per-revolution tachometer.

The record is resampled on the shaft angle: between two consecutive
revolution pulses t_k and t_{k+1} the shaft angle is taken as linear in time,
so the P points of revolution k sit at

.. math:: t_{kj} = t_k + \\frac{j}{P} (t_{k+1} - t_k), \\qquad j = 0, \\dots, P-1,

where the signal is interpolated (quintic B-spline by default, see
:func:`time_synchronous_average`); the TSA is the mean over the R complete
revolutions in the record:

.. math:: \\bar{x}(\\theta_j) = \\frac{1}{R} \\sum_{k=0}^{R-1} x(t_{kj}),
          \\qquad \\theta_j = 2\\pi j / P

Components locked to the shaft (integer shaft orders: shaft harmonics, gear
mesh and its sidebands) pass unchanged; a tone at a non-integer order ν is
multiplied by the Dirichlet kernel |sin(πRν) / (R sin(πν))|, and stationary
noise uncorrelated between revolutions is reduced in amplitude by 1/√R.

References
----------
.. [1] P. D. McFadden, "A revised model for the extraction of periodic
   waveforms by time domain averaging", Mech. Syst. Signal Process. 1 (1987)
   83-95.
.. [2] E. Bechhoefer, M. Kingsley, "A review of time synchronous average
   algorithms", Annual Conference of the PHM Society (2009).
.. [3] MathWorks, Signal Processing Toolbox ``tsa`` (pulse times in,
   resampled revolutions averaged in the time domain).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from synth.exceptions import InputError

from .indicators import as_signal, check_sampling_rate
from .resample import SplineSampler, check_spline_order, spline_coefficients


@dataclass(frozen=True)
class SynchronousAverage:
    """A time-synchronous average over whole shaft revolutions.

    Attributes
    ----------
    average : array (..., P), the averaged revolution, sample j at shaft angle 2πj/P
    revolutions : R, number of complete revolutions averaged
    period : mean revolution period [s]
    start : time of the first revolution pulse used [s]
    """

    average: np.ndarray
    revolutions: int
    period: float
    start: float

    @property
    def points_per_rev(self) -> int:
        """P, samples per revolution of the average."""
        return int(self.average.shape[-1])

    @property
    def shaft_frequency(self) -> float:
        """Mean shaft rotation frequency 1 / period [Hz]."""
        return 1.0 / self.period

    @property
    def angle(self) -> np.ndarray:
        """Shaft angle of each sample of the average, 2πj/P [rad]."""
        return 2.0 * np.pi * np.arange(self.points_per_rev) / self.points_per_rev


def pulse_times(tach, fs: float, *, threshold: float | None = None) -> np.ndarray:
    """Times of the rising edges of a sampled tachometer signal [s].

    An edge is where the signal passes from below ``threshold`` to at or above
    it; its time is interpolated linearly between the two samples (sub-sample
    timing, which matters: a timing error δt shifts the phase of shaft order n
    by 2πnδt/T).

    Parameters
    ----------
    tach : 1-D array, the tachometer signal sampled at ``fs`` [any unit]
    fs : sampling rate [Hz]
    threshold : crossing level [tach units]; default halfway between the
        signal's minimum and maximum

    Raises
    ------
    ValueError
        if the signal is not finite, is constant (no pulses), or has no edge.
    """
    s = as_signal(tach, name="tachometer signal")
    if s.ndim != 1:
        raise InputError(f"tachometer signal must be 1-D, got shape {s.shape}")
    check_sampling_rate(fs)
    lo, hi = float(np.min(s)), float(np.max(s))
    if threshold is None:
        if hi == lo:
            raise InputError("tachometer signal is constant: it has no pulses")
        threshold = 0.5 * (lo + hi)
    below = s[:-1] < threshold
    above = s[1:] >= threshold
    i = np.flatnonzero(below & above)
    if i.size == 0:
        raise InputError(f"tachometer signal has no rising edge through {threshold:g}")
    frac = (threshold - s[i]) / (s[i + 1] - s[i])
    return (i + frac) / fs


def constant_speed_pulses(times) -> np.ndarray:
    """Least-squares constant-speed fit t_k = t_0 + k T of revolution pulse times [s].

    For a shaft known to run at constant speed this removes the pulse timing
    jitter of a sampled tachometer (up to half a sample), which otherwise
    smears the high shaft orders of the average.
    """
    t = _check_pulses(times)
    k = np.arange(t.size, dtype=float)
    slope, intercept = np.polyfit(k, t, 1)
    return intercept + slope * k


#: How far [sample periods] measured pulses may lie from their constant-speed fit for
#: :func:`steady_pulses` to take the fit: a sampled edge is timed within ±½ sample (a hard
#: 0/1 edge interpolated linearly between the samples either side reads ½ sample after
#: the last 0), and the least-squares line through errors bounded by ½ is itself off by
#: less than ½ for the dozens of revolutions of a record.
CONSTANT_SPEED_TOLERANCE = 1.0


def steady_pulses(times, fs: float, tolerance: float = CONSTANT_SPEED_TOLERANCE
                  ) -> np.ndarray:
    """The constant-speed fit of revolution pulse times [s] where the pulses are
    consistent with a constant speed, else the pulses as measured.

    Consistent: every pulse within ``tolerance`` sample periods 1 / ``fs`` of the
    least-squares line t_k = t_0 + kT (:func:`constant_speed_pulses`).  A sampled
    tachometer times its edges to the sample grid only; where a revolution is not a
    whole number of samples (T·fs = N + φ) the timing error e_k repeats the fractional
    parts of kφ, a sawtooth whose phase advances by φ per revolution, and the
    angle-domain record is phase-modulated at ± φ (mod 1) orders: the resampled 1150 rpm
    records of 25.6 kHz (T·fs = 1335.65) carried lines at ±0.348 orders about every
    strong mesh order, and their high mesh harmonics lost 5-10 % (README, Features).  A
    speed that moves the pulses by more than a sample from the line (a run-up, a
    fluctuation) keeps the measured pulses."""
    fitted = constant_speed_pulses(times)
    t = np.asarray(times, dtype=float).ravel()     # checked by the fit
    if np.max(np.abs(t - fitted)) * float(fs) <= float(tolerance):
        return fitted
    return t


def _check_pulses(times) -> np.ndarray:
    if times is None:
        raise InputError("no tachometer: time-synchronous averaging needs revolution pulse "
                         "times or a tachometer signal")
    try:
        t = np.asarray(times, dtype=float).ravel()
    except (TypeError, ValueError):
        raise InputError("tachometer pulse times must be an array of numbers [s]") from None
    if t.size < 2:
        raise InputError(f"tachometer gives {t.size} pulse(s); at least three (two complete "
                         "revolutions) are needed")
    if not np.all(np.isfinite(t)):
        raise InputError("tachometer pulse times contain NaN or infinite values")
    if np.any(np.diff(t) <= 0):
        raise InputError("tachometer pulse times must be strictly increasing")
    return t


def time_synchronous_average(signal, fs: float, pulses, *, points_per_rev: int | None = None,
                             pulses_per_rev: int = 1, spline_order: int = 5,
                             axis: int = -1) -> SynchronousAverage:
    """Time-synchronous average of a record over its complete shaft revolutions.

    .. math:: \\bar{x}(2\\pi j / P) = \\frac{1}{R} \\sum_{k=0}^{R-1}
              x\\left(t_k + \\tfrac{j}{P}(t_{k+1} - t_k)\\right)

    (see the module docstring; McFadden 1987, Bechhoefer & Kingsley 2009).
    Only revolutions whose two bounding pulses lie inside the record are used.

    Parameters
    ----------
    signal : array (..., N), the record(s) sampled at ``fs``; a batch shares one tachometer
    fs : sampling rate [Hz]
    pulses : tachometer pulse times [s], strictly increasing, time 0 = first sample
        (use :func:`pulse_times` to get them from a tachometer signal)
    points_per_rev : P; default the mean number of samples per revolution,
        rounded up (no loss of bandwidth; when a revolution is a whole number
        of samples and the pulses fall on samples, the average uses the
        samples themselves, without interpolation error)
    pulses_per_rev : tachometer pulses per shaft revolution
    spline_order : interpolation between samples: 1 (linear), 3 (cubic
        B-spline) or 5 (quintic B-spline, default). Relative amplitude error of
        a tone at 0.16 fs (the 7th mesh harmonic of the reference pair at
        1000 rpm, 25.6 kHz): 9e-2, 2.5e-3 and 9e-5 respectively.
    axis : axis of the samples

    Raises
    ------
    ValueError
        no tachometer, bad pulse times, fewer than two complete revolutions in
        the record, NaN/inf samples, or bad options.
    """
    check_sampling_rate(fs)
    x = as_signal(signal, axis)
    x = np.moveaxis(x, axis, -1)
    check_spline_order(spline_order)
    plan = tsa_plan(x.shape[-1], fs, pulses, points_per_rev=points_per_rev,
                    pulses_per_rev=pulses_per_rev)
    sampler = SplineSampler(plan.positions, x.shape[-1], spline_order)
    cols = np.ascontiguousarray(x.reshape(-1, x.shape[-1]).T)
    avg = plan.average(sampler(spline_coefficients(cols, spline_order, axis=0)))
    return SynchronousAverage(average=avg.reshape(x.shape[:-1] + (plan.points_per_rev,)),
                              revolutions=plan.revolutions, period=plan.period,
                              start=plan.start)


@dataclass(frozen=True)
class TsaPlan:
    """Where the points of a time-synchronous average sit in a record (see the module doc).

    Attributes
    ----------
    positions : array (R·P,), the resampling positions [samples], revolution by revolution
    revolutions : R
    points_per_rev : P
    period : mean revolution period [s]
    start : time of the first revolution pulse used [s]
    """

    positions: np.ndarray
    revolutions: int
    points_per_rev: int
    period: float
    start: float

    def average(self, values: np.ndarray) -> np.ndarray:
        """The mean revolution (B, P) of B records' values at :attr:`positions`, (R·P, B)."""
        avg = values.reshape(self.revolutions, self.points_per_rev, -1).mean(axis=0)
        return np.ascontiguousarray(avg.T)


def tsa_plan(n: int, fs: float, pulses, *, points_per_rev: int | None = None,
             pulses_per_rev: int = 1) -> TsaPlan:
    """The resampling positions of :func:`time_synchronous_average` for a record of ``n`` samples.

    Raises ValueError: bad pulse times, fewer than two complete revolutions in
    the record, bad options.
    """
    t = _check_pulses(pulses)
    if int(pulses_per_rev) != pulses_per_rev or pulses_per_rev < 1:
        raise InputError(f"pulses_per_rev = {pulses_per_rev!r} must be a positive integer")
    t_end = (n - 1) / fs
    inside = t[(t >= 0.0) & (t <= t_end)]
    bounds = inside[::int(pulses_per_rev)]
    revs = bounds.size - 1
    if revs < 2:
        raise InputError(f"the record ({n} samples, {t_end + 1 / fs:.6g} s) holds {max(revs, 0)} "
                         "complete revolution(s) between tachometer pulses; time-synchronous "
                         "averaging needs at least two")
    periods = np.diff(bounds)
    if points_per_rev is None:
        points_per_rev = int(np.ceil(np.mean(periods) * fs - 1e-9))
    if int(points_per_rev) != points_per_rev or points_per_rev < 8:
        raise InputError(f"points_per_rev = {points_per_rev!r} must be an integer >= 8")
    p = int(points_per_rev)
    frac = np.arange(p) / p
    # positions in samples of every resampled point, revolution by revolution
    pos = (bounds[:-1, None] + frac[None, :] * periods[:, None]) * fs
    return TsaPlan(pos.ravel(), int(revs), p, float(np.mean(periods)), float(bounds[0]))
