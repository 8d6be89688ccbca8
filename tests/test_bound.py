"""The ideal-observer bound (learn.bound) against closed forms and a brute-force second method."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.stats import norm

from learn.bound import (
    accuracy_of_confusion,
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
