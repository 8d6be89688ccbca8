"""The line fit of :func:`features.order.nonsync_lines` with vectorised Newton steps instead of
Brent's method, against the fit the search uses: a measured alternative, not kept.

    python benchmarks/line_fit_newton.py DATASET [DATASET ...] [--records 200] [--rounds 3]

Issue #20 asked whether a cheaper estimator of a line's position than the grid of 41 points
and Brent's bounded minimisation (one fit at a time in pure Python) would make the line
search cheaper.  Here every fit of a step at once: the grid, the test for a fit pinned at
its half-bin limit, then safeguarded Newton steps on f' (central differences, bisection
when a step leaves the grid's bracket) to 1e-10 bins, all on numpy arrays.  For each
dataset folder (``gearcm generate``'s) the records' features are computed with both fits
(:func:`features.batch.analyse_records`, shards of 50) and printed: the largest difference
of the lines' positions [bins] and amplitudes (relative), of the stored noise n_h and leak
Λ_o (relative to the record's largest), whether the same lines and pinned orders were
found, and the CPU of the line search per record with each fit (medians of interleaved
rounds).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import line_search_ab
import numpy as np

import features.order as fo
from features.order import _FIT_HALF_WIDTH, _UNIT_GRID

_GRID_STEP = float(_UNIT_GRID[1] - _UNIT_GRID[0])


#: Absolute tolerance of the fitted line position m0 [bins]: the Newton steps of
#: :func:`_newton_maximum` stop when a step is below it (they converge quadratically: the
#: position is then closer still, to the error of the differences, :data:`_DIFF_STEP`).
NEWTON_XTOL = 1e-10
#: The step inwards from an end of the range at which :func:`newton_fit_positions_of` tests if the
#: objective still rises towards the end [bins] (far below features.order._PIN_TOLERANCE: a
#: maximum that close to the end counts as pinned there either way).
END_PROBE = 1e-6
#: Half the spacing h of the central differences of the Newton steps [bins]: they put the
#: zero of f' off by about f''' h² / (6 f'') ~ 1e-11 bins, their rounding by ~eps / h.
_DIFF_STEP = 1e-5
#: Newton or bisection steps at most (bisection alone halves the grid's bracket of 0.1 bin
#: to 1e-10 in 30).
_NEWTON_STEPS = 40


def _fit_windows(spec: np.ndarray, peaks: np.ndarray, r: int, n: int, rec: np.ndarray):
    """The fits about ``peaks`` (K,) at once: (a, offsets, valid, lo, hi).

    The bins w = peak − 3 … peak + 3 (K, 7), ``valid`` where inside the spectrum and not
    synchronous (the others are not read); a_w = (−1)^w e^{iπw(n−1)/n} y_w and o_w = peak − w:
    with whole w, sin π(m0 − w) = (−1)^w sin π m0 and the phase of K_n(m0 − w) is
    e^{iπ(m0 − w)(n−1)/n}, so the factors of m0 alone cancel in |Σ K̄ y|² / Σ |K|², which
    is |Σ a_w s_w|² / Σ s_w², s_w = 1 / sin(π(d + o_w)/n), d = m0 − peak (one sine per bin
    instead of the whole kernel).  [lo, hi] is the range of d: one bin either side, and half
    a bin from a neighbour that is a multiple of R (the peak itself is not one)."""
    half = _FIT_HALF_WIDTH
    w = peaks[:, None] + np.arange(-half, half + 1)
    valid = (w >= 0) & (w < spec.shape[-1]) & (w % r != 0)
    y = np.where(valid, spec[rec[:, None], np.clip(w, 0, spec.shape[-1] - 1)], 0.0)
    a = np.where(w % 2 == 0, 1.0, -1.0) * np.exp(1j * np.pi * w * ((n - 1) / n)) * y
    offsets = (peaks[:, None] - w).astype(float)
    lo = np.where((peaks - 1) % r == 0, -0.5, -1.0)
    hi = np.where((peaks + 1) % r == 0, 0.5, 1.0)
    return a, offsets, valid, lo, hi


def _fit_objective(a: np.ndarray, offsets: np.ndarray, valid: np.ndarray, n: int,
                   d: np.ndarray) -> np.ndarray:
    """f(d) = |Σ a_w s_w|² / Σ s_w² of each fit (:func:`_fit_windows`) at its points d:
    (K, M) → (K, M).  Each f is scaled by its least |sine| (the ratio does not change; no
    overflow), and a d on a bin takes the limit |a_w|²."""
    den = np.sin(np.pi / n * (d[:, None, :] + offsets[:, :, None]))    # (fits, bins, points)
    den = np.where(valid[:, :, None], den, np.inf)                    # bins not read: s = 0
    small = np.abs(den).min(axis=1)
    s = np.divide(small[:, None, :], den, out=np.ones_like(den), where=den != 0.0)
    t = (a[:, :, None] * s).sum(axis=1)
    return (t.real ** 2 + t.imag ** 2) / (s * s).sum(axis=1)


def newton_fit_positions_of(spec: np.ndarray, records: list[int], peaks: list[int], r: int,
                            n: int) -> list[float]:
    """m0 of :func:`_fit_line` about each peak, all fits at once (element by element and
    along each fit's bins: a fit's value does not depend on the others).

    f (:func:`_fit_objective`) on the 41 points of a grid of step 0.05 over [−1, 1] (those
    in [lo, hi]) first, for the best of them; then, when that is an end of the range and f
    still rises towards it there (a tone pinned at the half-bin limit: on records without
    noise nearly every fit), the end; else the maximum within the grid step either side of
    the best, by safeguarded Newton steps on f' (:func:`_newton_maximum`).  Brent's bounded
    minimisation of −f about the best did that one fit at a time in pure Python, to its
    tolerance of ~1.5e-8 bins; the two agree to that (``tests/test_order.py``)."""
    pk = np.asarray(peaks, dtype=np.int64)
    a, offsets, valid, lo, hi = _fit_windows(spec, pk, r, n, np.asarray(records))
    grid = np.broadcast_to(_UNIT_GRID, (pk.size, _UNIT_GRID.size))
    captured = _fit_objective(a, offsets, valid, n, grid)
    captured[(grid < lo[:, None]) | (grid > hi[:, None])] = -np.inf
    best = np.argmax(captured, axis=1)
    g = _UNIT_GRID[best]
    # the best at an end of the range, and f not rising inwards there: pinned at the end
    probe = np.where(g == lo, lo + END_PROBE, hi - END_PROBE)
    ends = _fit_objective(a, offsets, valid, n, np.column_stack([g, probe]))
    pinned = ((g == lo) | (g == hi)) & (ends[:, 1] <= ends[:, 0])
    d = g.copy()
    free = np.flatnonzero(~pinned)
    if free.size:
        d[free] = _newton_maximum(a[free], offsets[free], valid[free], n, g[free],
                                  np.maximum(g[free] - _GRID_STEP, lo[free]),
                                  np.minimum(g[free] + _GRID_STEP, hi[free]),
                                  captured[free, best[free]])
    return (pk + d).tolist()


def _newton_maximum(a: np.ndarray, offsets: np.ndarray, valid: np.ndarray, n: int,
                    start: np.ndarray, left: np.ndarray, right: np.ndarray,
                    f_start: np.ndarray) -> np.ndarray:
    """The maximum of each fit's f (:func:`_fit_objective`) within [left, right], from
    ``start`` (the grid's best; f there ``f_start``), all fits at once.

    Newton's method on f' (W. H. Press et al., Numerical Recipes, 3rd ed., CUP 2007, §9.4,
    with the bisection safeguard of its ``rtsafe``): f' and f'' from central differences of
    f at d ± h (:data:`_DIFF_STEP`); the bracket keeps the side f rises to (f' > 0: the
    maximum lies right of d), and a step that leaves it, or a d where f is not concave,
    bisects it.  Stops when a step is below :data:`NEWTON_XTOL`; never returns a point below
    the grid's best."""
    h = _DIFF_STEP
    d = start.copy()
    lo, hi = left.copy(), right.copy()
    active = np.ones(d.size, dtype=bool)
    around = np.array([-h, 0.0, h])
    for _ in range(_NEWTON_STEPS):
        k = np.flatnonzero(active)
        if not k.size:
            break
        dk = d[k]
        fm, f0, fp = _fit_objective(a[k], offsets[k], valid[k], n, dk[:, None] + around).T
        slope = (fp - fm) / (2.0 * h)
        curve = (fp - 2.0 * f0 + fm) / (h * h)
        lk = np.where(slope > 0.0, np.maximum(lo[k], dk), lo[k])
        hk = np.where(slope < 0.0, np.minimum(hi[k], dk), hi[k])
        with np.errstate(divide="ignore", invalid="ignore"):
            new = dk - slope / curve
        new = np.where((curve < 0.0) & (new > lk) & (new < hk), new, 0.5 * (lk + hk))
        d[k], lo[k], hi[k] = new, lk, hk
        active[k] = (np.abs(new - dk) > NEWTON_XTOL) & (hk - lk > NEWTON_XTOL)
    f_end = _fit_objective(a, offsets, valid, n, d[:, None])[:, 0]
    return np.where(f_end >= f_start, d, start)


# -- the comparison -------------------------------------------------------------------------

def compare(folder: Path, limit: int, rounds: int) -> dict:
    """Both searches on the records of a dataset folder, side by side
    (:func:`line_search_ab.compare`)."""
    return line_search_ab.compare(folder, limit, rounds, "_fit_positions_of",
                                  {"brent": fo._fit_positions_of,
                                   "newton": newton_fit_positions_of})


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("datasets", nargs="+", type=Path)
    ap.add_argument("--records", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds (medians)")
    args = ap.parse_args()
    for folder in args.datasets:
        c = compare(folder, args.records, args.rounds)
        print(f"{folder}: {c['records']} records, {c['lines']} lines (Brent); the same "
              f"number of lines in {c['same_lines']}, the same pinned orders in "
              f"{c['same_pinned']}; largest difference: position {c['pos']:.2e} bins, "
              f"amplitude {c['amp']:.2e} (relative), noise n_h {c['noise']:.2e}, leak "
              f"{c['leak']:.2e} (of the record's largest); line search CPU per record "
              f"{1e3 * c['brent']:.3f} ms (Brent) / {1e3 * c['newton']:.3f} ms (Newton): "
              f"x{c['newton'] / c['brent']:.2f}")


if __name__ == "__main__":
    main()
