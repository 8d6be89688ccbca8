"""Sensor model (synth.sensor): anti-aliased sampling, noise at an SNR, tachometer."""

import math

import numpy as np
import pytest

from synth.dynamics import DynamicsParams, SteadyResponse, response_quantity
from synth.sensor import (
    add_noise,
    band_harmonics,
    measure,
    sample_periodic,
    tachometer_signal,
    tachometer_times,
)

TWO_PI = 2 * math.pi


def synthetic_response(rpm=1000.0, n=3600, harmonics=((36, 1.0), (72, 0.5), (37, 0.1))):
    """A hand-made steady response: ÿ1 is a sum of revolution harmonics (closed form)."""
    T = 60.0 / rpm
    t = np.arange(n) * T / n

    def accel(tt):
        return sum(a * np.cos(TWO_PI * m * tt / T + 0.1 * m) for m, a in harmonics)

    a = np.zeros((1, n, 6))
    a[0, :, 0] = accel(t)
    zeros = np.zeros((1, n, 6))
    resp = SteadyResponse(time=t[None], x=zeros, v=zeros, a=a, stiffness=np.ones((1, n)),
                          rpm=np.array([rpm]),
                          torque=np.array([10.0]), span=np.array([T]), revolutions=1,
                          periodicity=np.zeros(1), params=DynamicsParams())
    return resp, accel


def test_sampling_reproduces_a_band_limited_periodic_signal_at_any_instant():
    # Closed form: fs = 25.6 kHz is incommensurate with the revolution (60 ms):
    # the samples fall between grid points; the cubic interpolation on the 16x
    # grid must reproduce the series to ~1e-5 of its amplitude.
    resp, accel = synthetic_response()
    m = measure(resp, fs=25600.0, duration=0.5)
    t = np.arange(m.signal.shape[1]) / 25600.0
    np.testing.assert_allclose(m.signal[0], accel(t), atol=2e-5)
    assert m.cutoff == pytest.approx(10000.0)


def test_anti_aliasing_removes_content_above_the_cutoff():
    # A 72 f_r = 1200 Hz line is above fs/2.56 for fs = 2 kHz: it must vanish
    # instead of folding to 800 Hz; the 600 Hz line stays.
    resp, accel = synthetic_response(harmonics=((36, 1.0), (72, 0.5)))
    m = measure(resp, fs=2000.0, duration=0.06 * 50)
    spec = 2 * np.abs(np.fft.rfft(m.signal[0])) / m.signal.shape[1]
    f = np.fft.rfftfreq(m.signal.shape[1], 1 / 2000.0)
    assert spec[np.argmin(np.abs(f - 600))] == pytest.approx(1.0, rel=1e-3)
    assert spec[np.argmin(np.abs(f - 800))] < 1e-6


def test_start_angle_shifts_the_record_and_the_tachometer():
    resp, accel = synthetic_response()
    th0 = 1.0
    m = measure(resp, fs=25600.0, duration=0.2, start_angle=th0)
    t = np.arange(m.signal.shape[1]) / 25600.0
    omega = TWO_PI * 1000 / 60
    np.testing.assert_allclose(m.signal[0], accel(t + th0 / omega), atol=2e-5)
    # pulse when Ω t + θ0 reaches 2π
    assert m.tach_times[0][0] == pytest.approx((TWO_PI - th0) / omega)


def test_noise_has_the_requested_snr_and_is_reproducible():
    x = np.sin(np.linspace(0, 200 * TWO_PI, 200_000)) + 3.0        # DC is not signal
    y1 = add_noise(x, 10.0, np.random.default_rng(7))
    y2 = add_noise(x, 10.0, np.random.default_rng(7))
    np.testing.assert_array_equal(y1, y2)
    noise = y1 - x
    snr = 10 * np.log10(0.5 / np.mean(noise**2))
    # the noise power estimate from M samples has relative std sqrt(2/M); 4 sigma
    tol_db = 10 * np.log10(1 + 4 * math.sqrt(2 / x.size))
    assert abs(snr - 10.0) < tol_db


@pytest.mark.parametrize("snr", [float("nan"), "loud", None, float("inf")])
def test_snr_must_be_a_number(snr):
    with pytest.raises(ValueError, match="snr_db"):
        add_noise(np.ones(10), snr, np.random.default_rng(0))


def test_band_harmonics_stop_at_the_anti_alias_edge():
    """The highest harmonic m of a span T with m/T ≤ f_c: 600 for T = 60 ms and f_c = 10.01 kHz
    (the 601st, 10.017 kHz, is above the edge); the largest over a batch; exactly on the edge
    is kept."""
    assert band_harmonics(0.06, 10010.0) == 600
    assert band_harmonics(np.array([0.05, 0.06]), 10010.0) == 600
    assert band_harmonics(0.06, 10000.0) == 600


def test_tachometer_pulses_once_per_revolution():
    times = tachometer_times(1200.0, 1.0)
    np.testing.assert_allclose(np.diff(times), 0.05)
    assert times[0] == 0.0 and times.size == 20
    sig = tachometer_signal(times, 10000.0, 10000, pulse_width=1e-3)
    rising = np.flatnonzero(np.diff(np.r_[0.0, sig]) > 0)
    np.testing.assert_array_equal(rising, np.round(times * 10000).astype(int))
    assert sig.sum() == 20 * 10
    # a pulse shorter than a sample still marks the first sample at or after it (docstring)
    short = tachometer_signal(np.array([1.05e-3, 2.0e-3]), 10000.0, 40, pulse_width=1e-6)
    np.testing.assert_array_equal(np.flatnonzero(short), [11, 20])


def test_quantities_and_their_units():
    resp, _ = synthetic_response()
    for q, unit in (("pinion_accel", "m/s^2"), ("mesh_force", "N"),
                    ("transmission_error", "m"), ("gear_accel", "m/s^2")):
        m = measure(resp, fs=25600.0, duration=0.06, quantity=q)
        assert m.unit == unit and m.signal.shape == (1, 1536)
    with pytest.raises(ValueError, match="quantity"):
        response_quantity(resp, "velocity")


@pytest.mark.parametrize("kwargs, match", [
    ({"duration": 0.01}, "shorter than one pinion revolution"),
    ({"fs": 10000.0, "band": 6000.0}, "too low for the requested band"),
    ({"fs": -1.0}, "fs"),
    ({"snr_db": 20.0}, "rng"),
    ({"snr_db": "x", "rng": np.random.default_rng(0)}, "snr_db"),
])
def test_bad_sampling_input(kwargs, match):
    resp, _ = synthetic_response()
    with pytest.raises(ValueError, match=match):
        measure(resp, **kwargs)


def test_sample_periodic_over_several_revolutions_and_batches():
    n = 1000
    t = np.arange(n) / n * 2.0                                   # span 2 s
    vals = np.stack([np.cos(TWO_PI * 3 * t / 2.0), np.sin(TWO_PI * 5 * t / 2.0)])
    out = sample_periodic(vals, [2.0, 2.0], 37.0, 100, cutoff=10.0, start_time=[0.0, 0.5])
    tk = np.arange(100) / 37.0
    np.testing.assert_allclose(out[0], np.cos(TWO_PI * 1.5 * tk), atol=1e-6)
    np.testing.assert_allclose(out[1], np.sin(TWO_PI * 2.5 * (tk + 0.5)), atol=1e-6)


def test_sampling_nodes_cache_gives_the_uncached_samples():
    """The interpolation nodes are cached per grid, span, start and rate: a warm call
    equals a cold one, and another span or start gets its own nodes."""
    from synth import sensor

    rng = np.random.default_rng(3)
    X = rng.standard_normal((1, 40)) + 1j * rng.standard_normal((1, 40))
    X[0, 0] = X[0, 0].real
    cases = [(0.05, 0.0), (0.06, 0.0), (0.05, 1e-3)]
    cold = []
    for span, t0 in cases:
        sensor._NODES.clear()
        cold.append(sensor.sample_harmonics(X, span, 25600.0, 3000, start_time=t0))
    sensor._NODES.clear()
    for (span, t0), want in zip(cases * 2, cold * 2, strict=True):
        got = sensor.sample_harmonics(X, span, 25600.0, 3000, start_time=t0)
        assert np.array_equal(got, want)
    # and the samples are the series' values (to the cubic's accuracy at 16x oversampling)
    t = np.arange(3000) / 25600.0
    q = np.arange(40)[:, None]
    exact = np.real(X[0, 0] + 2 * np.sum(X[0, 1:, None] * np.exp(2j * np.pi * q[1:] * t / 0.05),
                                         axis=0))
    assert np.max(np.abs(cold[0][0] - exact)) < 1e-3 * np.max(np.abs(exact))


@pytest.mark.parametrize("harmonics", [750, 508, 400])   # 32 x (H + 1) with a factor 751, 509
def test_sample_harmonics_keeps_numpys_bits(harmonics):
    """sample_harmonics' fine grid comes from scipy.fft (it keeps its plans): the same
    pocketfft transform as numpy.fft, so the samples are the bits a numpy.fft fine grid
    gives, here where 32 (H + 1) has a large prime factor; the grid is that length rounded
    up to a half-length of factors 2-11 (pocketfft's radices: no Bluestein transform),
    never coarser."""
    from scipy.fft import next_fast_len

    from synth.sensor import _apply_cubic, _cubic_nodes, sample_harmonics

    rng = np.random.default_rng(harmonics)
    X = rng.standard_normal((2, harmonics + 1)) + 1j * rng.standard_normal((2, harmonics + 1))
    X[:, 0] = X[:, 0].real
    span, fs, n = np.array([0.075, 0.06]), 25600.0, 4000
    got = sample_harmonics(X, span, fs, n)
    length = 2 * next_fast_len(16 * (harmonics + 1))
    assert length >= 32 * (harmonics + 1)
    half = length // 2
    for f in (2, 3, 5, 7, 11):
        while half % f == 0:
            half //= f
    assert half == 1
    spec = np.zeros((2, length // 2 + 1), dtype=complex)
    spec[:, :harmonics + 1] = X * length
    fine = np.fft.irfft(spec, n=length, axis=1)
    for b in range(2):
        want = _apply_cubic(fine[b], _cubic_nodes(length, np.mod(np.arange(n) / fs / span[b],
                                                                  1.0)))
        assert got[b].tobytes() == want.tobytes()


def test_sample_harmonics_on_a_rounded_grid_is_the_series():
    """Where 32 (H + 1) has the prime factor 751 (800 rpm) the fine grid is rounded up:
    the samples are still the Fourier series' values, to the 4-point cubic's error at
    16 x oversampling (its bound for the top harmonic, (π/16)^4 · 3/128 ≈ 3.4e-5 of that
    harmonic's amplitude; each harmonic q at (πq/(16(H+1)))^4 · 3/128 of its own)."""
    from synth.sensor import sample_harmonics

    rng = np.random.default_rng(751)
    H = 750
    X = (rng.standard_normal(H + 1) + 1j * rng.standard_normal(H + 1)) / np.arange(1, H + 2)
    X[0] = X[0].real
    span, fs, n = 0.075, 25600.0, 1500
    got = sample_harmonics(X[None], span, fs, n)[0]
    t = np.arange(n) / fs
    q = np.arange(1, H + 1)[:, None]
    exact = np.real(X[0] + 2 * np.sum(X[1:, None] * np.exp(2j * np.pi * q * t / span), axis=0))
    bound = 2 * np.sum(np.abs(X[1:]) * (np.pi * q[:, 0] / (16 * (H + 1))) ** 4 * 3 / 128)
    assert np.max(np.abs(got - exact)) < bound
