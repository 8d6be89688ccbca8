"""Gear metrics: decomposition on the order bins, closed forms, Gaussian sampling theory."""

import math

import numpy as np
import pytest

from features import gear_metrics as gm
from features.tsa import time_synchronous_average

FS = 25600.0
Z = 36
P = 1536
THETA = 2 * np.pi * np.arange(P) / P


def test_decomposition_puts_each_order_in_its_signal():
    comp = {
        1: 0.5, 2: 0.3, 5: 0.2,                 # shaft 1x, 2x regular; 5x residual
        Z: 1.0, 2 * Z: 0.6, 7 * Z: 0.1,         # mesh harmonics: regular
        Z - 1: 0.05, Z + 1: 0.07, 2 * Z + 1: 0.04,  # first sidebands: residual, not difference
        Z + 2: 0.03, 3 * Z - 3: 0.02,           # further sidebands: difference
    }
    x = 4.0 + sum(a * np.cos(k * THETA + 0.1 * k) for k, a in comp.items())
    s = gm.gear_signals(x, Z)

    def part(keys):
        return sum(comp[k] * np.cos(k * THETA + 0.1 * k) for k in keys)

    regular = part([1, 2, Z, 2 * Z, 7 * Z])
    residual = part([5, Z - 1, Z + 1, 2 * Z + 1, Z + 2, 3 * Z - 3])
    difference = part([5, Z + 2, 3 * Z - 3])
    assert np.allclose(s.regular, regular, atol=1e-12)
    assert np.allclose(s.residual, residual, atol=1e-12)
    assert np.allclose(s.difference, difference, atol=1e-12)
    assert np.allclose(x, 4.0 + s.regular + s.residual, atol=1e-12)


def test_fm0_of_a_pure_mesh_tone_is_two():
    # phase 0: samples fall on both the maximum (j = 0) and a minimum (j = 64)
    x = 0.8 * np.cos(Z * THETA)
    assert gm.fm0(x, Z) == pytest.approx(2.0, rel=1e-12)
    # two in-phase harmonics: peak-to-peak over the sum of amplitudes
    y = np.cos(Z * THETA) + 0.5 * np.cos(2 * Z * THETA)
    assert gm.fm0(y, Z) == pytest.approx(np.ptp(y) / 1.5, rel=1e-12)


def test_moment_metrics_of_a_sine_closed_form():
    # normalised moments of cos: 4th 3/2, 6th 5/2, 8th 35/8
    d = np.cos(11 * THETA)
    assert gm.fm4(d) == pytest.approx(1.5, rel=1e-12)
    assert gm.m6a(d) == pytest.approx(2.5, rel=1e-12)
    assert gm.m8a(d) == pytest.approx(35 / 8, rel=1e-12)


def test_energy_ratio_closed_form():
    g = 2.0 * np.cos(Z * THETA)
    d = 0.5 * np.cos(5 * THETA) + 0.5 * np.sin(50 * THETA)
    # RMS(d) = 0.5, RMS(g) = sqrt(2)
    assert gm.energy_ratio(d, g) == pytest.approx(0.5 / math.sqrt(2), rel=1e-12)


def _noise_tsas(count, seed):
    rng = np.random.default_rng(seed)
    n = int(FS)
    pulses = np.arange(0.0, (n - 1) / FS, 0.06)  # 1000 rpm: 1536 samples per revolution
    x = rng.standard_normal((count, n))
    return time_synchronous_average(x, FS, pulses).average


def _effective_length(p, removed_orders):
    # a projection of white Gaussian noise onto the kept orders: 2 degrees of
    # freedom per order (1 at Nyquist), none for the mean
    return p - 1 - 2 * removed_orders


def test_fm4_of_gaussian_noise_is_three_within_sampling_error():
    m = 40
    tsas = _noise_tsas(m, seed=11)
    s = gm.gear_signals(tsas, Z)
    f = gm.fm4(s.difference)
    # removed: shaft 1, 2; 21 mesh harmonics (up to 756 < Nyquist 768); their
    # +-1 sidebands (42, 757 included) -> 65 orders
    n_eff = _effective_length(P, 2 + 21 + 42)
    sd = math.sqrt(24 / n_eff)  # sample kurtosis of n iid normals, large n
    assert abs(f.mean() - 3 * (n_eff - 1) / (n_eff + 1)) < 4 * sd / math.sqrt(m)
    assert np.all(np.abs(f - 3) < 5 * sd)


def test_na4_of_a_stationary_run_stays_near_three():
    # NA4_j = g_j (v_j / vbar_j)^2 with g_j the kurtosis of record j (3 +- sqrt(24/n))
    # and v_j its variance; for Gaussian records g_j is independent of v_j (Basu).
    # With e_i = v_i/v - 1 (var 2/n): mean_j NA4_j - 3 ~ mean(g - 3) + 6 mean_j(delta_j),
    # delta_j = e_j - (1/j) sum_{i<=j} e_i, so mean_j delta_j = (1/M) sum_i c_i e_i,
    # c_i = 1 - sum_{j=i..M} 1/j.
    m = 30
    tsas = _noise_tsas(m, seed=5)
    r = gm.gear_signals(tsas, Z).residual
    vals = gm.na4(r)
    assert vals.shape == (m,)
    assert vals[0] == pytest.approx(gm.fm4(r[0]), rel=1e-12)  # first record: its kurtosis
    n_eff = _effective_length(P, 2 + 21)
    c = np.array([1 - sum(1 / j for j in range(i, m + 1)) for i in range(1, m + 1)])
    var = 24 / n_eff / m + 36 * (2 / n_eff) * np.sum(c ** 2) / m ** 2
    assert abs(vals.mean() - 3) < 4 * math.sqrt(var)


def test_na4_grows_with_a_growing_fault_faster_than_kurtosis():
    rng = np.random.default_rng(3)
    bump = np.exp(-((THETA - 2.0) / 0.02) ** 2)
    seq = np.stack([rng.standard_normal(P) + a * bump for a in np.linspace(0, 6, 12)])
    vals = gm.na4(seq)
    kurt = gm.fm4(seq)
    assert vals[-1] > kurt[-1]  # the baseline variance lags behind the damage
    assert vals[-1] > 2 * vals[0]


def test_running_na4_equals_sequence_na4():
    rng = np.random.default_rng(8)
    seq = rng.standard_normal((7, 300)) * np.linspace(1, 2, 7)[:, None]
    run = gm.RunningNA4()
    stream = [run.update(r) for r in seq]
    assert np.allclose(stream, gm.na4(seq), rtol=1e-12)
    assert run.count == 7
    run.reset()
    assert run.update(seq[0]) == pytest.approx(gm.fm4(seq[0]), rel=1e-12)


def test_nb4_of_am_mesh_tone_is_the_envelope_kurtosis():
    # envelope A (1 + m cos theta): centred it is a cosine, kurtosis 3/2
    x = 2.0 * (1 + 0.3 * np.cos(THETA)) * np.cos(Z * THETA) + np.cos(2 * Z * THETA)
    env = gm.mesh_envelope(x, Z)
    assert np.allclose(env, 2.0 * (1 + 0.3 * np.cos(THETA)), atol=1e-12)
    assert gm.nb4(env[None, :])[0] == pytest.approx(1.5, rel=1e-9)


def test_mesh_envelope_band_reaches_halfway_to_the_next_mesh_harmonics():
    """Lebold (2000): the NB4 band holds as many sidebands as fit, z ± ⌊(z − 1)/2⌋ = 36 ± 17:
    a modulation at 17 shaft orders is in the envelope, a tone at order 36 + 18 is not."""
    b = (Z - 1) // 2
    x = 2.0 * (1 + 0.3 * np.cos(b * THETA)) * np.cos(Z * THETA)
    np.testing.assert_allclose(gm.mesh_envelope(x, Z), 2.0 * (1 + 0.3 * np.cos(b * THETA)),
                               atol=1e-12)
    outside = np.cos((Z + b + 1) * THETA)
    assert np.max(gm.mesh_envelope(outside, Z)) < 1e-12


def test_bad_options():
    x = np.cos(Z * THETA)
    with pytest.raises(ValueError, match="sidebands"):
        gm.gear_signals(x, Z, sidebands=18)
    with pytest.raises(ValueError, match="Nyquist"):
        gm.gear_signals(x, Z, mesh_harmonics=30)
    with pytest.raises(ValueError, match="2-D"):
        gm.na4(x)
    with pytest.raises(ValueError, match="NaN"):
        gm.fm4(np.array([1.0, np.nan, 3.0]))
