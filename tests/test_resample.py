"""features.resample, features.cubic_spline: the precomputed operators give the values of the
scipy routines they replace (map_coordinates, CubicSpline), on random signals and a chirp."""

import numpy as np
import pytest
from scipy import ndimage
from scipy.interpolate import CubicSpline

from features.cubic_spline import cubic_spline
from features.order import angular_resample
from features.resample import SplineSampler, resample, spline_coefficients
from features.tsa import time_synchronous_average


def reference_tsa(x, fs, pulses, order=5):
    """The time-synchronous average as written before the operator: map_coordinates per record."""
    n = x.size
    bounds = pulses[(pulses >= 0) & (pulses <= (n - 1) / fs)]
    periods = np.diff(bounds)
    p = int(np.ceil(np.mean(periods) * fs - 1e-9))
    pos = ((bounds[:-1, None] + (np.arange(p) / p)[None, :] * periods[:, None]) * fs).ravel()
    vals = ndimage.map_coordinates(x, pos[None, :], order=order, mode="mirror")
    return vals.reshape(bounds.size - 1, p).mean(axis=0)


def reference_angular(x, fs, pulses):
    """Computed order tracking as written before: CubicSpline angle, map_coordinates values."""
    revs = pulses.size - 1
    p = int(np.ceil(np.max(np.diff(pulses)) * fs - 1e-9))
    times = CubicSpline(np.arange(pulses.size), pulses)(np.arange(revs * p) / p)
    return ndimage.map_coordinates(x, (times * fs)[None, :], order=5, mode="mirror")


@pytest.mark.parametrize("order", [3, 5])
@pytest.mark.parametrize("n", [8, 9, 100, 25600])
def test_sampler_gives_the_values_of_map_coordinates(order, n):
    rng = np.random.default_rng(n + order)
    x = rng.standard_normal((3, n))
    # the end samples, positions next to them (mirrored taps) and random ones
    u = np.concatenate([[0.0, n - 1.0, 0.25, n - 1.25, 1.5], rng.uniform(0, n - 1, 300)])
    want = np.array([ndimage.map_coordinates(r, u[None], order=order, mode="mirror")
                     for r in x])
    np.testing.assert_array_equal(resample(x, u, order), want)
    # a spline of another order gives other values: the comparison can fail
    other = 3 if order == 5 else 5
    assert np.abs(resample(x, u, other) - want).max() > 1e-3


def test_weights_computed_in_pieces_are_map_coordinates_values_across_the_pieces():
    """More positions than features.resample.WEIGHT_CHUNK (the weights are computed that
    many at a time): the values stay map_coordinates' bit for bit at every piece's edges."""
    from features.resample import WEIGHT_CHUNK

    rng = np.random.default_rng(3)
    n = 25600
    x = rng.standard_normal(n)
    u = rng.uniform(0, n - 1, 3 * WEIGHT_CHUNK + 17)
    want = ndimage.map_coordinates(x, u[None], order=5, mode="mirror")
    np.testing.assert_array_equal(resample(x, u, 5), want)


def test_linear_sampler_is_numpy_interp():
    rng = np.random.default_rng(0)
    x = rng.standard_normal((2, 50))
    u = np.concatenate([[0.0, 49.0], rng.uniform(0, 49, 200)])
    want = np.array([np.interp(u, np.arange(50), r) for r in x])
    np.testing.assert_allclose(resample(x, u, 1), want, rtol=0, atol=1e-15)


def test_sampler_refuses_positions_outside_the_record_and_bad_shapes():
    with pytest.raises(ValueError, match="within the record"):
        SplineSampler([0.0, 10.0], 10, 5)
    s = SplineSampler([0.0, 1.5], 10, 5)
    with pytest.raises(ValueError, match="samples first"):
        s(np.zeros((2, 10)))
    with pytest.raises(ValueError, match="spline_order"):
        spline_coefficients(np.zeros(10), 2)


def chirp(fs=5120.0, f0=10.0, rate=5.0, duration=2.0):
    t = np.arange(int(duration * fs)) / fs
    theta = f0 * t + 0.5 * rate * t * t
    x = sum(a * np.cos(2 * np.pi * k * theta + 0.3 * k) for k, a in {3: 1.0, 10: 0.5,
                                                                    27: 0.2}.items())
    n = np.arange(int(theta[-1]) + 1)
    return x, (-f0 + np.sqrt(f0 * f0 + 2 * rate * n)) / rate


def test_order_tracking_of_a_chirp_equals_the_scipy_routines():
    x, pulses = chirp()
    got = angular_resample(x, 5120.0, pulses)
    np.testing.assert_array_equal(got.samples.ravel(), reference_angular(x, 5120.0, pulses))


def test_tsa_of_random_records_equals_map_coordinates():
    rng = np.random.default_rng(5)
    fs = 25600.0
    for rpm in (800.0, 1111.0, 1500.0):
        x = rng.standard_normal(25600)
        pulses = np.arange(0.0, 1.0, 60.0 / rpm) + rng.uniform(0, 1 / fs) + rng.uniform(
            -0.4, 0.4, int(np.ceil(rpm / 60))) / fs
        pulses = np.sort(pulses[(pulses >= 0) & (pulses < 1.0)])
        got = time_synchronous_average(x, fs, pulses).average
        np.testing.assert_array_equal(got, reference_tsa(x, fs, pulses))


def test_cubic_spline_is_scipys_to_the_bit():
    rng = np.random.default_rng(2)
    for trial in range(60):
        n = int(rng.integers(4, 50))
        # uniform knots (the tachometer's angles) and irregular ones (pivoting in the solve)
        x = np.arange(n) / 2.0 if trial % 2 else np.cumsum(10 ** rng.uniform(-3, 1, n))
        y = np.cumsum(rng.uniform(0.01, 0.1, n)) if trial % 3 else rng.standard_normal(n)
        q = np.concatenate([np.linspace(x[0] - 0.5, x[-1] + 0.5, 400), x])
        np.testing.assert_array_equal(cubic_spline(x, y, q), CubicSpline(x, y)(q))


def test_cubic_spline_checks_its_input():
    with pytest.raises(ValueError, match="n >= 4"):
        cubic_spline([0, 1, 2], [0, 1, 2], [0.5])
    with pytest.raises(ValueError, match="strictly increasing"):
        cubic_spline([0, 1, 1, 2], [0, 1, 2, 3], [0.5])


def bspline(x, m):
    """β_m(x), the centred B-spline of degree m, from its closed form (de Boor, ch. IX):
    (1 / m!) Σ_j (−1)^j C(m + 1, j) (x + (m + 1) / 2 − j)_+^m — independent of the Horner
    forms features.resample writes as scipy does."""
    from math import comb, factorial

    x = np.asarray(x, dtype=float)
    total = sum((-1) ** j * comb(m + 1, j) * np.maximum(x + (m + 1) / 2 - j, 0.0) ** m
                for j in range(m + 2))
    return total / factorial(m)


@pytest.mark.parametrize("order", [1, 3, 5])
def test_sampler_weights_are_the_b_spline_of_each_tap(order):
    """Every entry of the operator is β_m(u − i) at its tap i (mirrored taps away from the
    ends), and a wrong polynomial or a tap written in another's place fails."""
    rng = np.random.default_rng(order)
    n = 1000
    u = np.concatenate([rng.uniform(3, n - 4, 2 * 8192 + 5), [10.0, 10.5]])
    m = SplineSampler(u, n, order).matrix.tocoo()
    want = bspline(u[m.row] - m.col, order)
    # the closed form's truncated powers cancel terms of up to ~4 (m = 5): rounding ~1e-14
    np.testing.assert_allclose(m.data, want, rtol=0, atol=1e-13)
    assert np.all(np.diff(m.tocsr().indptr) == order + 1)


def test_feature_plans_give_map_coordinates_values_at_the_benchmark_speeds():
    """The plan ``gearcm features`` builds per speed (TSA and order-tracking positions, one
    operator) reads records bit for bit as map_coordinates does at those positions."""
    from features.batch import SPLINE_ORDER, _plan, clear_plan_cache
    from features.options import FeatureOptions

    fs, n = 25600.0, 25600
    rng = np.random.default_rng(11)
    x = rng.standard_normal((2, n))
    clear_plan_cache()
    for rpm in (800.0, 1179.167, 1500.0):
        period = 60.0 / rpm
        pulses = 0.37 * period + period * np.arange(int((1.0 - 0.37 * period) / period) + 1)
        plan = _plan(n, fs, pulses, FeatureOptions())[1]
        pos = np.concatenate([plan.tsa.positions, plan.angular.positions])
        got = plan.sampler(np.ascontiguousarray(spline_coefficients(x, SPLINE_ORDER).T))
        want = np.array([ndimage.map_coordinates(r, pos[None], order=SPLINE_ORDER,
                                                 mode="mirror") for r in x]).T
        np.testing.assert_array_equal(got, want)
    clear_plan_cache()


def test_cubic_spline_on_a_sorted_grid_is_scipys_to_the_bit():
    """A non-decreasing q (the angle grid: its pieces spread by np.repeat) and the same
    points shuffled (gathered point by point) give CubicSpline's values, including points
    on the knots, repeated points and points outside the knots."""
    rng = np.random.default_rng(4)
    for trial in range(20):
        n = int(rng.integers(4, 30))
        x = np.arange(n) / 3.0 if trial % 2 else np.cumsum(10 ** rng.uniform(-2, 0, n))
        y = np.cumsum(rng.uniform(0.01, 0.1, n))
        q = np.sort(np.concatenate([np.linspace(x[0] - 0.3, x[-1] + 0.3, 500), x, x[:3]]))
        want = CubicSpline(x, y)(q)
        np.testing.assert_array_equal(cubic_spline(x, y, q), want)
        shuffle = rng.permutation(q.size)
        np.testing.assert_array_equal(cubic_spline(x, y, q[shuffle]), want[shuffle])
    assert cubic_spline(x, y, 0.5) == CubicSpline(x, y)(0.5)
    assert np.ndim(cubic_spline(x, y, 0.5)) == 0
