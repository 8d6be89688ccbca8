"""Transfer path and sensor chain (synth.transfer): modes from the impulse response, the
time-domain filters against the frequency response, quantisation noise, clipping."""

import math

import numpy as np
import pytest
from scipy.signal import hilbert

from synth.transfer import (
    HousingMode,
    SensorChannel,
    anti_alias_response,
    channel_response,
    digitise,
    filter_time,
    housing_response,
    sensor_response,
)

FS = 25600.0


def test_mode_frequency_and_damping_from_the_impulse_response():
    """One mode: the impulse response of a s²/(s² + 2ζω s + ω²) rings at the damped
    frequency ω√(1−ζ²) with the envelope e^{−ζωt} (the closed form of an SDOF oscillator)."""
    f_r, zeta = 3150.0, 0.015
    ch = SensorChannel(modes=(HousingMode(f_r, zeta, (0.02, 0.0)),))
    h = 1 / (FS * 40)
    n = int(0.03 / h)
    force = np.zeros((1, n, 2))
    force[0, 1, 0] = 1.0 / h                     # unit impulse (a one-step triangle of area 1)
    y = filter_time(ch, force, h, FS)[0, 10:]
    t = np.arange(y.size) * h
    # frequency from the zero crossings, damping from the log of the Hilbert envelope
    zc = np.flatnonzero(np.diff(np.signbit(y)))
    f_d = (zc.size - 1) / (2 * (t[zc[-1]] - t[zc[0]]))
    assert f_d == pytest.approx(f_r * math.sqrt(1 - zeta**2), rel=2e-3)
    env = np.abs(hilbert(y))
    sel = slice(int(0.002 / h), int(0.02 / h))
    slope = np.polyfit(t[sel], np.log(env[sel]), 1)[0]
    assert -slope == pytest.approx(zeta * 2 * math.pi * f_r, rel=0.02)


def test_time_filters_match_the_frequency_response():
    """A steady sine through the discretised chain (two modes, accelerometer, 6th-order
    Butterworth) has the amplitude and phase of channel_response."""
    ch = SensorChannel(modes=(HousingMode(2200, 0.03, (0.01, -0.004)),
                              HousingMode(7400, 0.02, (0.003, 0.006))),
                       accel_resonance_hz=12000, accel_damping=0.05,
                       anti_alias="butterworth", aa_order=6)
    D = 20
    h = 1 / (FS * D)
    t = np.arange(int(0.08 / h)) * h
    for f in (400.0, 2200.0, 5000.0, 9000.0):
        force = np.stack([np.sin(2 * np.pi * f * t), 0.5 * np.cos(2 * np.pi * f * t)], -1)
        y = filter_time(ch, force[None], h, FS)[0]
        H = channel_response(ch, f, FS)
        expect = np.imag(H[0] * np.exp(2j * np.pi * f * t)) + \
            0.5 * np.real(H[1] * np.exp(2j * np.pi * f * t))
        tail = t > 0.05
        err = np.max(np.abs(y[tail] - expect[tail])) / np.max(np.abs(expect[tail]))
        assert err < 5e-3, (f, err)


def test_accelerometer_and_butterworth_limits():
    ch = SensorChannel(accel_resonance_hz=30000, accel_damping=0.02, anti_alias="butterworth")
    H = sensor_response(ch, np.array([1.0, FS / 2.56]), FS)
    assert abs(H[0]) == pytest.approx(1.0, rel=1e-6)
    # the Butterworth corner is −3 dB (times the accelerometer's slight rise there)
    r = (FS / 2.56) / 30000
    assert abs(H[1]) == pytest.approx(math.sqrt(0.5) / abs(1 - r**2 + 0.04j * r), rel=1e-6)
    ideal = sensor_response(SensorChannel(), np.array([9000.0, 10100.0]), FS)
    assert ideal[0] == 1 and ideal[1] == 0
    # the ideal anti-alias filter alone: the brick wall at fs/2.56 = 10 kHz (docs/dynamics.md
    # §4.2), passing 9.99 kHz and stopping 10.01 kHz, well below Nyquist (12.8 kHz)
    aa = anti_alias_response(SensorChannel(), np.array([9990.0, 10010.0, 12000.0]), FS)
    assert list(aa) == [1.0, 0.0, 0.0]
    # a housing mode's accelerance: the mass line a above resonance, a (f/f_r)² below
    m = HousingMode(1000, 0.02, (0.05, 0.0))
    Hh = housing_response(SensorChannel(modes=(m,)), np.array([10.0, 1e6]))[:, 0]
    assert abs(Hh[0]) < 1e-3 * 0.05 and Hh[1] == pytest.approx(0.05, rel=1e-4)


def test_quantisation_noise_is_q_squared_over_twelve():
    ch = SensorChannel(sensitivity_v_per_ms2=0.01, adc_range_v=5.0, adc_bits=12)
    q = ch.quantum_ms2
    assert q == pytest.approx(2 * 500.0 / 4096)
    rng = np.random.default_rng(3)
    x = rng.normal(0, 80.0, 400_000)                  # spans ~600 steps, no clipping
    y, info = digitise(ch, x, FS)
    assert info["clipped_fraction"] < 1e-4
    err = y - x
    assert np.var(err) == pytest.approx(q**2 / 12, rel=0.01)
    assert np.max(np.abs(err)) <= q / 2 * (1 + 1e-9)
    # ignoring the quantiser fails this: a 16-bit ADC leaves a 256× smaller error power
    fine = SensorChannel(sensitivity_v_per_ms2=0.01, adc_range_v=5.0, adc_bits=16)
    assert np.var(digitise(fine, x, FS)[0] - x) < q**2 / 12 / 100


def test_clipping_offset_and_drift():
    ch = SensorChannel(sensitivity_v_per_ms2=0.01, adc_range_v=1.0, dc_offset_ms2=5.0,
                       drift_ms2_per_s=2.0)
    t = np.arange(25600) / FS
    x = 150.0 * np.sin(2 * np.pi * 50 * t)
    y, info = digitise(ch, x, FS)
    assert y.max() == pytest.approx(100.0) and y.min() == pytest.approx(-100.0)
    inside = np.abs(x + 5 + 2 * t) < 100
    np.testing.assert_allclose(y[inside], (x + 5 + 2 * t)[inside], rtol=1e-12)
    assert info["clipped_fraction"] == pytest.approx(np.mean(~inside))
    assert 0.2 < info["clipped_fraction"] < 0.6
    with pytest.raises(ValueError, match="adc_range_v"):
        SensorChannel(adc_bits=16)
    with pytest.raises(ValueError, match="damping_ratio"):
        HousingMode(1000, 0.0)


@pytest.mark.parametrize("anti_alias", ["ideal", "butterworth"])
def test_grid_response_is_the_channel_response(anti_alias):
    """The non-stationary synthesis' grid form of the chain (modes in real arithmetic, cached
    Butterworth) equals channel_response bin by bin."""
    from synth.transfer import grid_channel_response

    ch = SensorChannel(name="a", modes=(HousingMode(1500.0, 0.02, (0.05, -0.02)),
                                        HousingMode(4200.0, 0.01, (-0.03, 0.01))),
                       accel_resonance_hz=9000.0, anti_alias=anti_alias)
    n_bins, step = 4001, 3.2
    f = np.arange(n_bins) * step
    ideal = np.cos(f / 1e4)
    ref = channel_response(ch, f, FS, ideal=ideal)
    got = grid_channel_response(ch, n_bins, step, FS, ideal=ideal)
    assert np.max(np.abs(got - ref)) <= 1e-12 * np.max(np.abs(ref))
    # the modes matter: without them the response is zero
    assert np.max(np.abs(grid_channel_response(SensorChannel(name="b"), n_bins, step, FS,
                                               ideal=ideal))) == 0.0
