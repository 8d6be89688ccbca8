"""The ideal-observer bound: the best severity classification the synchronous content allows.

A classifier that reads a record only through its order-domain TSA (the stored
``ord_tsa``: orders 0 … (H + ½)z of one revolution, :func:`features.order.common_band`)
cannot do better than an observer that knows, for the record's machine, operating
point and crack angle, the noise-free TSA of every crack level (the **templates**)
and the noise in each order bin.  With the TSA's noise Gaussian, independent between
order bins and circular in each (E|n_o|² = v_o, half of it in the real part, half in
the imaginary), the observations of the levels are Gaussians of one covariance and
different means, and the observer that maximises the probability of a right answer
with equal priors is the **nearest template in the noise metric**
(docs/features.md §9):

.. math:: \\hat\\ell = \\arg\\min_\\ell \\; d^2(y, t_\\ell), \\qquad
          d^2(a, b) = \\sum_{o} \\frac{2\\,|a_o - b_o|^2}{v_o}

over the mesh band o = ⌈z/2⌉ … K (the band :mod:`learn.baseline` reads residuals in;
orders below it hold mains and shaft lines whose phase is each record's).  d is the
Mahalanobis distance of the 2B real coordinates, each of noise variance v_o / 2, so
two templates at distance d are told apart with probability Φ(d/2) each way.

**Monte Carlo in the templates' span.**  Whitened (each real coordinate divided by
its noise standard deviation) the noise is N(0, I), and its part orthogonal to the
span of the templates changes every distance ‖y − t_ℓ‖² by the same amount: only its
projection onto an orthonormal basis of that span (QR of the whitened templates,
rank ≤ the number of templates) decides.  So each draw is an r-dimensional standard
normal, r ≤ a few dozen, however many order bins the TSA has
(:func:`nearest_template_confusion`).

Every function takes and returns arrays; the study that builds the templates from a
spec and reads the records' noise is ``benchmarks/ideal_bound.py``.
"""

from __future__ import annotations

import numpy as np

from features.order import common_band


def mesh_orders(teeth: int, harmonics: int) -> np.ndarray:
    """The orders ⌈z/2⌉ … K of the stored TSA's mesh band (K = ⌊(H + ½)z⌋)."""
    if int(teeth) != teeth or teeth < 2 or int(harmonics) != harmonics or harmonics < 1:
        raise ValueError(f"mesh_orders: teeth = {teeth!r} (>= 2) and harmonics = "
                         f"{harmonics!r} (>= 1) must be whole numbers")
    k, _ = common_band(int(teeth), int(harmonics))
    return np.arange(int(np.ceil(teeth / 2)), k + 1)


def order_bins(averages, teeth: int, harmonics: int) -> np.ndarray:
    """The complex order spectrum (rfft) of one-revolution averages (..., P) at the mesh
    band's orders (:func:`mesh_orders`): shape (..., B)."""
    a = np.asarray(averages, dtype=float)
    orders = mesh_orders(teeth, harmonics)
    if a.ndim < 1 or a.shape[-1] // 2 < orders[-1]:
        raise ValueError(f"order_bins: averages of {a.shape[-1] if a.ndim else 0} points do "
                         f"not reach order {orders[-1]} (teeth {teeth}, {harmonics} harmonics)")
    return np.fft.rfft(a, axis=-1)[..., orders]


def bin_variance(band_noise, teeth: int, harmonics: int) -> np.ndarray:
    """E|n_o|² at each mesh-band order from the noise per bin of each mesh-harmonic band
    (``ord_tsa_noise``: n_h for (h − ½)z ≤ o < (h + ½)z, h = 1 … H; an order of the band's
    upper edge belongs to band H): shape (..., B)."""
    n = np.asarray(band_noise, dtype=float)
    if n.ndim < 1 or n.shape[-1] != harmonics:
        raise ValueError(f"bin_variance: {harmonics} band noises expected, got shape {n.shape}")
    return n[..., bin_band(teeth, harmonics)]


def bin_band(teeth: int, harmonics: int) -> np.ndarray:
    """The mesh-harmonic band h − 1 (0 … H − 1) of each mesh-band order (:func:`mesh_orders`):
    (h − ½)z ≤ o < (h + ½)z, the upper edge's order in band H."""
    orders = mesh_orders(teeth, harmonics)
    return np.clip(np.floor(orders / teeth + 0.5).astype(int), 1, harmonics) - 1


def whiten(bins, variance) -> np.ndarray:
    """Complex bins (..., B) with E|n_o|² = ``variance`` (B,) as 2B real coordinates of unit
    noise variance: [Re, Im] / √(v/2).  Euclidean distances there are d of the module
    docstring."""
    v = np.asarray(variance, dtype=float)
    if v.ndim != 1 or not np.all(np.isfinite(v)) or np.any(v <= 0):
        raise ValueError("whiten: the noise variance per bin must be a 1-D array of finite "
                         "positive numbers (a band without a noise estimate reads 0: leave "
                         "it out)")
    b = np.asarray(bins)
    s = np.sqrt(v / 2.0)
    return np.concatenate([b.real / s, b.imag / s], axis=-1)


def pairwise_distance(templates, variance) -> np.ndarray:
    """d between every two templates (L, B) in the noise metric: (L, L)."""
    w = whiten(templates, variance)
    g = w @ w.T
    sq = np.diag(g)[:, None] + np.diag(g)[None, :] - 2.0 * g
    return np.sqrt(np.maximum(sq, 0.0))


def nearest_template_confusion(truths, hypotheses, labels, variance, n_labels: int,
                               draws: int, rng: np.random.Generator) -> np.ndarray:
    """P(decided label k | true template t): the nearest-template observer by Monte Carlo.

    Parameters
    ----------
    truths : (T, B) complex: the noise-free TSA bins a record is drawn around
    hypotheses : (H, B) complex: the templates the observer knows, each with its label
        ``labels`` (H,) in 0 … ``n_labels`` − 1 (several templates may share one: a
        level seen on several machines)
    variance : (B,) E|n_o|² of the noise in each bin
    draws : noise draws per truth; ``rng`` their generator (seeded by the caller)

    Returns (T, n_labels): the fraction of draws decided as each label.  Ties (equal
    templates) are broken uniformly at random among the tied hypotheses.
    """
    t = np.atleast_2d(np.asarray(truths))
    h = np.atleast_2d(np.asarray(hypotheses))
    lab = np.asarray(labels, dtype=int)
    if t.shape[-1] != h.shape[-1] or lab.shape != (h.shape[0],):
        raise ValueError(f"nearest_template_confusion: truths {t.shape}, hypotheses {h.shape} "
                         f"and labels {lab.shape} do not agree")
    if lab.size and (lab.min() < 0 or lab.max() >= n_labels):
        raise ValueError(f"labels must lie in 0 … {n_labels - 1}")
    if int(draws) != draws or draws < 1:
        raise ValueError(f"draws = {draws!r} must be a whole number >= 1")
    w = whiten(np.concatenate([t, h]), variance)                 # (T + H, 2B)
    # coordinates in an orthonormal basis of the span (R of w.T = Q R): exact distances
    c = np.linalg.qr(w.T, mode="r").T                            # (T + H, r)
    ct, ch = c[:t.shape[0]], c[t.shape[0]:]
    out = np.zeros((t.shape[0], int(n_labels)))
    norms = np.sum(ch * ch, axis=1)
    scale = 1e-9 * (1.0 + float(norms.max()))
    for i in range(t.shape[0]):
        y = ct[i] + rng.standard_normal((int(draws), c.shape[1]))
        dist = norms[None, :] - 2.0 * y @ ch.T                   # ‖y − t_k‖² − ‖y‖²
        tied = dist <= dist.min(axis=1, keepdims=True) + scale
        pick = np.argmax(np.where(tied, rng.random(dist.shape), -1.0), axis=1)
        out[i] = np.bincount(lab[pick], minlength=int(n_labels)) / float(draws)
    return out


def band_noncentrality(templates, reference, variance, band) -> np.ndarray:
    """λ_ℓh = Σ_{o ∈ h} 2|t_ℓo − r_o|² / v_o: each template's distance² from a reference
    (the healthy TSA) within each band (``band`` (B,): the band index 0 … H − 1 of each
    bin), shape (L, H)."""
    w = np.abs(np.asarray(templates) - np.asarray(reference)) ** 2 * (
        2.0 / np.asarray(variance, dtype=float))
    b = np.asarray(band, dtype=int)
    out = np.zeros(w.shape[:-1] + (int(b.max()) + 1,))
    np.add.at(out.T, b, np.moveaxis(w, -1, 0))
    return out


def band_energy_confusion(noncentrality, dof, draws: int, rng: np.random.Generator
                          ) -> np.ndarray:
    """P(decided level k | true level ℓ) of the observer that reads only each band's
    residual energy over its noise, R_h = Σ_{o ∈ h} 2|y_o − t_0o|² / v_o (docs/features.md
    §9): R_h is noncentral χ² with ``dof`` (H,) degrees of freedom (two per order bin) and
    noncentrality λ_ℓh (``noncentrality`` (L, H), :func:`band_noncentrality`); the
    observer knows every λ_ℓh and takes the most likely level, Σ_h ln f(R_h; λ_kh).  What
    the residual's phases carry is lost to it: the bound of band-energy features at a known
    condition.  Ties broken at random as in :func:`nearest_template_confusion`."""
    from scipy.stats import ncx2

    lam = np.atleast_2d(np.asarray(noncentrality, dtype=float))
    k = np.asarray(dof, dtype=float)
    if lam.shape[-1] != k.size or np.any(k <= 0) or np.any(lam < 0):
        raise ValueError(f"band_energy_confusion: noncentrality {lam.shape} (>= 0) and dof "
                         f"{k.shape} (> 0) do not agree")
    L = lam.shape[0]
    out = np.zeros((L, L))
    for i in range(L):
        r = ncx2.rvs(k, lam[i], size=(int(draws), k.size), random_state=rng)
        ll = ncx2.logpdf(r[:, None, :], k, lam[None]).sum(axis=-1)        # (draws, L)
        tied = ll >= ll.max(axis=1, keepdims=True) - 1e-9 * (1.0 + np.abs(ll).max())
        pick = np.argmax(np.where(tied, rng.random(ll.shape), -1.0), axis=1)
        out[i] = np.bincount(pick, minlength=L) / float(draws)
    return out


def macro_f1_of_confusion(confusion) -> float:
    """Macro-F1 of a confusion matrix of (expected) counts, rows true, columns decided, over
    the classes present in truth or decision (as :func:`learn.shift.macro_f1`)."""
    cm = np.asarray(confusion, dtype=float)
    if cm.ndim != 2 or cm.shape[0] != cm.shape[1] or np.any(cm < 0):
        raise ValueError(f"a confusion matrix is square and non-negative, got shape {cm.shape}")
    tp = np.diag(cm)
    total = cm.sum(axis=1) + cm.sum(axis=0)
    present = total > 0
    if not present.any():
        return 0.0
    return float(np.mean(2.0 * tp[present] / total[present]))


def accuracy_of_confusion(confusion) -> float:
    """The fraction of the (expected) counts on the diagonal."""
    cm = np.asarray(confusion, dtype=float)
    return float(np.trace(cm) / cm.sum()) if cm.sum() > 0 else 0.0
