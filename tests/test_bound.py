"""The ideal-observer bound (learn.bound) against closed forms and a brute-force second method."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from learn.bound import (
    accuracy_of_confusion,
    band_energy_confusion,
    band_noncentrality,
    bin_band,
    bin_variance,
    macro_f1_of_confusion,
    mesh_orders,
    nearest_template_confusion,
    order_bins,
    pairwise_distance,
    whiten,
)
from learn.shift import macro_f1


def _mahalanobis(a, b, v):
    """d of two complex templates in complex circular noise of E|n|² = v (independent of the
    module: 2B real coordinates, each of variance v/2)."""
    diff = np.asarray(a) - np.asarray(b)
    return float(np.sqrt(np.sum((diff.real ** 2 + diff.imag ** 2) / (np.asarray(v) / 2))))


def _mc_error(p, n):
    return float(np.sqrt(p * (1 - p) / n))


def test_two_templates_match_phi_of_half_the_distance():
    # the difference sits mostly in the noisy bin: a metric without the noise would weigh it
    # 100x too much and mistake the decision boundary
    v = np.array([0.01, 100.0, 1.0])
    t = np.array([[0.0, 0.0, 0.0], [0.05 + 0.02j, 12.0, 0.3j]])
    d = _mahalanobis(t[0], t[1], v)
    expect = float(norm.cdf(d / 2))
    assert 0.75 < expect < 0.95                     # a discriminating operating point
    n = 200_000
    conf = nearest_template_confusion(t, t, [0, 1], v, 2, n, np.random.default_rng(1))
    for i in range(2):
        assert abs(conf[i, i] - expect) < 4 * _mc_error(expect, n)
    assert np.isclose(pairwise_distance(t, v)[0, 1], d, rtol=1e-12)


def test_ignoring_the_noise_changes_the_answer():
    """The same templates classified with the noise left out of the metric (unit variance in
    every bin) are told apart at another rate: the test above would catch it."""
    v = np.array([0.01, 100.0, 1.0])
    t = np.array([[0.0, 0.0, 0.0], [0.05 + 0.02j, 12.0, 0.3j]])
    right = norm.cdf(_mahalanobis(t[0], t[1], v) / 2)
    wrong = norm.cdf(_mahalanobis(t[0], t[1], np.ones(3)) / 2)
    assert abs(right - wrong) > 0.05
    # and a draw with the true noise decided in the unit metric loses accuracy (brute force)
    rng = np.random.default_rng(2)
    n = 100_000
    noise = (rng.standard_normal((n, 3)) + 1j * rng.standard_normal((n, 3))) * np.sqrt(v / 2)
    y = t[0] + noise
    unit = np.argmin((np.abs(y[:, None, :] - t[None]) ** 2).sum(-1), axis=1)
    assert np.mean(unit == 0) < right - 10 * _mc_error(right, n)


def test_identical_templates_give_chance():
    v = np.array([1.0, 2.0])
    t = np.array([[1.0 + 1j, 2.0], [1.0 + 1j, 2.0], [1.0 + 1j, 2.0]])
    n = 60_000
    conf = nearest_template_confusion(t, t, [0, 1, 2], v, 3, n, np.random.default_rng(3))
    assert np.all(np.abs(conf - 1 / 3) < 4 * _mc_error(1 / 3, n))
    assert abs(macro_f1_of_confusion(conf) - 1 / 3) < 0.01


def test_many_templates_agree_with_brute_force():
    """Second method: draw the noise in every bin and take the nearest template directly."""
    rng = np.random.default_rng(4)
    b, L = 40, 5
    v = rng.uniform(0.2, 5.0, b)
    t = (rng.standard_normal((L, b)) + 1j * rng.standard_normal((L, b))) * 0.18
    n = 40_000
    conf = nearest_template_confusion(t, t, np.arange(L), v, L, n, np.random.default_rng(5))
    brute = np.zeros((L, L))
    w = 1.0 / v
    for i in range(L):
        noise = (rng.standard_normal((n, b)) + 1j * rng.standard_normal((n, b))) * np.sqrt(v / 2)
        y = t[i] + noise
        dist = (np.abs(y[:, None, :] - t[None]) ** 2 * w).sum(-1)
        brute[i] = np.bincount(dist.argmin(1), minlength=L) / n
    assert 0.3 < np.mean(np.diag(conf)) < 0.95
    assert np.all(np.abs(conf - brute) < 5 * np.sqrt(2 * 0.25 / n))


def test_shared_labels_and_foreign_truths():
    """Hypotheses of one label on two 'machines'; a truth that is none of the templates."""
    v = np.ones(2)
    hyp = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0], [10.0, 10.0]])
    lab = [0, 1, 0, 1]
    truth = np.array([[9.0, 9.0]])
    conf = nearest_template_confusion(truth, hyp, lab, v, 2, 20_000, np.random.default_rng(6))
    assert conf[0, 1] > 0.99


def test_band_energy_observer_against_the_closed_form():
    """One complex bin (2 degrees of freedom), healthy (λ = 0) against λ: the likelihood
    ratio decides 'crack' above the c* where ½e^{−c/2} = ½e^{−(c+λ)/2} I0(√(λc)), so
    P(right | healthy) = 1 − e^{−c*/2} (the χ²₂ is exponential of mean 2)."""
    from scipy.optimize import brentq
    from scipy.special import i0e

    lam = 9.0
    # ln I0(x) = ln i0e(x) + x
    c = brentq(lambda x: -lam / 2 + np.log(i0e(np.sqrt(lam * x))) + np.sqrt(lam * x),
               1e-9, 100.0)
    right0 = 1 - np.exp(-c / 2)
    n = 100_000
    conf = band_energy_confusion([[0.0], [lam]], [2.0], n, np.random.default_rng(8))
    assert abs(conf[0, 0] - right0) < 4 * _mc_error(right0, n)
    # equal noncentralities: chance
    eq = band_energy_confusion([[4.0, 1.0]] * 3, [2.0, 6.0], 30_000, np.random.default_rng(9))
    assert np.all(np.abs(eq - 1 / 3) < 4 * _mc_error(1 / 3, 30_000))


def test_band_energy_observer_is_below_the_coherent_one():
    """The same two templates over 200 bins: the phases the energy observer ignores cost it
    (coherent Φ(d/2) against energy in 400 degrees of freedom)."""
    rng = np.random.default_rng(10)
    b = 200
    v = np.ones(b)
    t = np.zeros((2, b), dtype=complex)
    t[1] = (rng.standard_normal(b) + 1j * rng.standard_normal(b)) * np.sqrt(9.0 / (4 * b))
    d = _mahalanobis(t[0], t[1], v)
    lam = band_noncentrality(t, t[0], v, np.zeros(b, dtype=int))
    assert np.isclose(lam[1, 0], d ** 2) and lam[0, 0] == 0
    energy = band_energy_confusion(lam, [2.0 * b], 40_000, np.random.default_rng(11))
    assert np.mean(np.diag(energy)) < norm.cdf(d / 2) - 0.2


def test_macro_f1_of_counts_is_the_reports():
    rng = np.random.default_rng(7)
    y = rng.integers(0, 4, 300)
    p = np.where(rng.random(300) < 0.6, y, rng.integers(0, 4, 300))
    cm = np.zeros((4, 4))
    np.add.at(cm, (y, p), 1)
    assert np.isclose(macro_f1_of_confusion(cm), macro_f1(y, p, 4))
    assert np.isclose(accuracy_of_confusion(cm), np.mean(y == p))


def test_orders_and_bands():
    o = mesh_orders(36, 20)
    assert o[0] == 18 and o[-1] == 738
    noise = np.arange(1.0, 21.0)
    v = bin_variance(noise, 36, 20)
    assert np.array_equal(v, noise[bin_band(36, 20)])
    assert v[0] == 1.0                               # order 18: band 1 starts at (1 - ½)z
    assert v[list(o).index(53)] == 1.0 and v[list(o).index(54)] == 2.0
    assert v[-1] == 20.0                              # order 738 = (20 + ½)·36: band 20
    # a pure order-72 cosine of amplitude 1 on 2048 points: rfft bin 1024 at order 72
    x = np.cos(2 * np.pi * 72 * np.arange(2048) / 2048)
    bins = order_bins(x, 36, 20)
    assert np.isclose(abs(bins[list(o).index(72)]), 1024)
    assert np.allclose(np.delete(bins, list(o).index(72)), 0, atol=1e-9)


def test_bad_input():
    with pytest.raises(ValueError, match="positive"):
        whiten(np.ones(3), np.array([1.0, 0.0, 1.0]))
    with pytest.raises(ValueError, match="do not reach"):
        order_bins(np.ones(64), 36, 20)
    with pytest.raises(ValueError, match="band noises"):
        bin_variance(np.ones(5), 36, 20)
    with pytest.raises(ValueError, match="do not agree"):
        nearest_template_confusion(np.ones((2, 3)), np.ones((2, 4)), [0, 1], np.ones(3), 2, 10,
                                   np.random.default_rng(0))


def _study():
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "ideal_bound.py"
    spec = importlib.util.spec_from_file_location("ideal_bound", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _study_on(spec_path, draws):
    study = _study()
    labels, clean, _ = study.records_of(spec_path, noise=False)
    labels_n, noisy, noise_h = study.records_of(spec_path, noise=True)
    assert labels.equals(labels_n)
    # noise off leaves nothing of the record's own: the healthy records of a machine and
    # operating point (two seeds, one per angle) have one noise-free TSA
    healthy = labels[labels["crack_level_pct"] == 0].groupby(
        ["machine_id", "rpm", "torque_nm"]).groups           # index labels: rows of labels
    for idx in healthy.values():
        assert len(idx) == 2 and np.array_equal(clean[idx[0]], clean[idx[1]])
        assert not np.array_equal(noisy[idx[0]], noisy[idx[1]])
    res = study.observers(labels, clean, noisy, noise_h, draws=draws, seed=1)
    return res, study.summary(res)


def test_study_on_the_quick_run():
    """The study's chain on `gearcm run --quick`'s design (16 records, about 2 s): the TSA's
    actual noise is what its estimate says, and the observers order as they must."""
    from synth.resources import QUICK_RUN_SPEC, data_path

    res, summ = _study_on(data_path(QUICK_RUN_SPEC), 2000)
    assert np.all(np.abs(res["noise_check"].to_numpy() - 1.0) < 0.15)
    assert summ["known"]["pooled"] == pytest.approx(1.0, abs=1e-3)   # 0 vs 50 %: d > 15
    assert summ["records"]["pooled"] == pytest.approx(1.0, abs=1e-3)
    assert summ["angle-unknown"]["pooled"] < summ["known"]["pooled"]


@pytest.mark.slow
def test_study_on_the_run_design():
    """`gearcm run`'s design (432 records, about 30 s of CPU): the bound is near the goal of
    0.9, held down by the 40° cracks whose tips reach the rigid body (README, Learning)."""
    from synth.resources import RUN_SPEC, data_path

    res, summ = _study_on(data_path(RUN_SPEC), 2000)
    known = summ["known"]
    assert 0.85 < known["pooled"] < 0.95
    assert known["angle 20"] > 0.99 and known["angle 40"] < 0.85
    assert abs(summ["records"]["pooled"] - known["pooled"]) < 0.05
