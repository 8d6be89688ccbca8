"""The line search of :func:`features.order.nonsync_lines` compiled with numba, against the
numpy search the features use: a measured alternative, not kept (issue #20).

    pip install "numba>=0.60"        # not a dependency of gearcm
    python benchmarks/line_search_numba.py DATASET [DATASET ...] [--records 200] [--rounds 3]

Each round of the search (``features.order._search_round``: the strongest candidate, its
fit, the pinned test, the subtraction of a line, again up to the caps) as one numba
function per record (``search_round`` below: ``numba.njit(cache=True)``, nopython, no
fastmath, no parallel), the band medians and limits of a round left in numpy as they are.
For each dataset folder (``gearcm generate``'s) the records' features are computed with
both searches (:func:`features.batch.analyse_records`, shards of 50) and printed: whether
the same lines and pinned orders were found, the largest difference of the lines'
positions [bins] and amplitudes (relative), of the stored noise n_h and leak Λ_o
(relative to the record's largest), and the CPU of the line search per record with each
(medians of interleaved rounds).  Then what a ``gearcm features`` command pays for it
once: the CPU of a fresh interpreter that imports the workers' modules
(``features.options.WORKER_MODULES``, what the fork server imports before it forks the
workers) with and without this module's kernels loaded from numba's cache; and the
number of records at which the search's saving on W workers would repay that start-up in
wall time (the fork server's imports are on the command's path: the workers fork after
them).

What may differ from the numpy search: the sums of a few complex products (the grid
stage's Σ a_w s_w, the amplitude's Σ K̄ y, the subtraction) are taken in their order
here, where numpy's complex products use fused multiply-adds on an AVX2 machine and BLAS
(``@``, ``vdot``) its own order; so a fit's objective differs in its last bits, and
Brent's steps, which compare those values, may end elsewhere within their tolerance
(``features.order._FIT_XTOL``).  The sines are the C library's in both.
"""

from __future__ import annotations

import argparse
import math
import resource
import statistics
import subprocess
import sys
from pathlib import Path

import line_search_ab
import numpy as np
from numba import njit

import features.order as fo
from features.order import _UNIT_GRID

#: Bins each side of a line's peak its fit reads (features.order._FIT_HALF_WIDTH).
_HALF = 3
_FIT_XTOL = 1e-9
_END_PROBE = 1e-6
_PIN_TOLERANCE = 10 * (1.0 / 8000) / 20
_GOLDEN = 0.5 * (3.0 - math.sqrt(5.0))
_SQRT_EPS = math.sqrt(2.2e-16)


@njit(cache=True)
def _fit_terms(y, peak, r, n):
    """(o_w, Re a_w, Im a_w) of the fit about ``peak`` (features.order._fit_position): the
    non-synchronous bins within 3 of it, a_w = (−1)^w e^{iπw(n−1)/n} y_w, o_w = peak − w."""
    lo_bin = max(peak - _HALF, 0)
    hi_bin = min(peak + _HALF + 1, y.size)
    o = np.empty(2 * _HALF + 1)
    ar = np.empty(2 * _HALF + 1)
    ai = np.empty(2 * _HALF + 1)
    c = 0
    phase = (n - 1) / n
    for w in range(lo_bin, hi_bin):
        if w % r == 0:
            continue
        t = (math.pi * w) * phase
        cr, ci = math.cos(t), math.sin(t)
        if w % 2 != 0:
            cr, ci = -cr, -ci
        yr, yi = y[w].real, y[w].imag
        ar[c] = cr * yr - ci * yi
        ai[c] = cr * yi + ci * yr
        o[c] = float(peak - w)
        c += 1
    return o[:c], ar[:c], ai[:c]


@njit(cache=True)
def _grid_objective(o, ar, ai, n, grid, lo, hi, out):
    """f of features.order._grid_objective on the grid for one fit, −inf outside [lo, hi]."""
    scale = math.pi / n
    c = o.size
    den = np.empty(c)
    for j in range(grid.size):
        g = grid[j]
        if g < lo or g > hi:
            out[j] = -np.inf
            continue
        small = np.inf
        for k in range(c):
            den[k] = math.sin(scale * (g + o[k]))
            small = min(small, abs(den[k]))
        tr = ti = ss = 0.0
        for k in range(c):
            s = small / den[k] if den[k] != 0.0 else 1.0
            tr += ar[k] * s
            ti += ai[k] * s
            ss += s * s
        out[j] = (tr * tr + ti * ti) / ss


@njit(cache=True)
def _minus_f(d, o, ar, ai, scale):
    """−f(d) of features.order._refine_terms (unscaled sines; on a bin its limit |a_w|²)."""
    re = im = ss = 0.0
    for k in range(o.size):
        sv = math.sin(scale * (d + o[k]))
        if sv == 0.0:
            best = -np.inf
            for q in range(o.size):
                if math.sin(scale * (d + o[q])) == 0.0:
                    best = max(best, ar[q] * ar[q] + ai[q] * ai[q])
            return -best
        v = 1.0 / sv
        re += ar[k] * v
        im += ai[k] * v
        ss += v * v
    return -(re * re + im * im) / ss


@njit(cache=True)
def _brent(o, ar, ai, scale, a, b, x, fx, w, fw, v, fv):
    """features.order._bounded_minimum of −f over [a, b] from its seeds (x least)."""
    d, e = 0.0, b - a
    for _ in range(200):
        xm = 0.5 * (a + b)
        tol1 = _SQRT_EPS * abs(x) + _FIT_XTOL / 3.0
        tol2 = 2.0 * tol1
        if abs(x - xm) <= tol2 - 0.5 * (b - a):
            break
        golden = True
        if abs(e) > tol1:
            rr = (x - w) * (fx - fv)
            q = (x - v) * (fx - fw)
            p = (x - v) * q - (x - w) * rr
            q = 2.0 * (q - rr)
            if q > 0.0:
                p = -p
            q = abs(q)
            e_prev, e = e, d
            if abs(p) < abs(0.5 * q * e_prev) and q * (a - x) < p and p < q * (b - x):
                d = p / q
                golden = False
                if (x + d - a) < tol2 or (b - x - d) < tol2:
                    d = tol1 if xm >= x else -tol1
        if golden:
            e = (a - x) if x >= xm else (b - x)
            d = _GOLDEN * e
        if abs(d) >= tol1:
            u = x + d
        else:
            u = x + (tol1 if d >= 0 else -tol1)
        fu = _minus_f(u, o, ar, ai, scale)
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


@njit(cache=True)
def _argmax(x):
    """np.argmax of a 1-D array: the first largest, a NaN first of all."""
    i = 0
    for j in range(x.size):
        if np.isnan(x[j]):
            return j
        if x[j] > x[i]:
            i = j
    return i


@njit(cache=True)
def fit_position(y, peak, r, n, grid):
    """m0 of features.order._fit_position: the grid's best point, the end of the range when
    f still rises there (pinned), else Brent's minimisation of −f about the best point."""
    o, ar, ai = _fit_terms(y, peak, r, n)
    lo = -0.5 if (peak - 1) % r == 0 else -1.0
    hi = 0.5 if (peak + 1) % r == 0 else 1.0
    f = np.empty(grid.size)
    _grid_objective(o, ar, ai, n, grid, lo, hi, f)
    i = _argmax(f)
    g = grid[i]
    scale = math.pi / n
    if g == lo and _minus_f(lo + _END_PROBE, o, ar, ai, scale) >= _minus_f(lo, o, ar, ai,
                                                                          scale):
        return peak + lo
    if g == hi and _minus_f(hi - _END_PROBE, o, ar, ai, scale) >= _minus_f(hi, o, ar, ai,
                                                                          scale):
        return peak + hi
    step = grid[1] - grid[0]
    left, right = max(g - step, lo), min(g + step, hi)
    x, fx = g, -f[i]
    # the neighbours that are finite, in Python's stable sort by their −f
    n_seed = 0
    sx = np.empty(2)
    sf = np.empty(2)
    for j in (i - 1, i + 1):
        if 0 <= j < f.size and np.isfinite(f[j]):
            sx[n_seed], sf[n_seed] = grid[j], -f[j]
            n_seed += 1
    if n_seed == 2 and sf[1] < sf[0]:
        sx[0], sx[1] = sx[1], sx[0]
        sf[0], sf[1] = sf[1], sf[0]
    if n_seed == 0:
        w, fw = x, fx
        v, fv = w, fw
    elif n_seed == 1:
        w, fw = sx[0], sf[0]
        v, fv = w, fw
    else:
        w, fw = sx[0], sf[0]
        v, fv = sx[1], sf[1]
    return peak + _brent(o, ar, ai, scale, left, right, x, fx, w, fw, v, fv)


@njit(cache=True)
def _kernel(u, n):
    """features.order.dirichlet_kernel at one u: e^{iπu(n−1)/n} sin πu / sin(πu/n)."""
    den = math.sin(math.pi * u / n)
    if abs(den) < 1e-300:
        ratio = float(n)
    else:
        ratio = math.sin(math.pi * u) / den
    t = ((math.pi * u) * (n - 1)) * (1.0 / n)
    return complex(math.cos(t) * ratio, math.sin(t) * ratio)


@njit(cache=True)
def fit_amplitude(y, peak, r, n, m0):
    """C of features.order._fit_amplitude: Σ K̄ y / Σ |K|² over the fit's bins."""
    num = 0j
    den = 0.0
    for w in range(max(peak - _HALF, 0), min(peak + _HALF + 1, y.size)):
        if w % r == 0:
            continue
        k = _kernel(m0 - w, n)
        num += k.conjugate() * y[w]
        den += k.real * k.real + k.imag * k.imag
    scale = 1.0 / den           # numpy's complex / real: times the reciprocal
    return complex(num.real * scale, num.imag * scale)


@njit(cache=True)
def search_round(y, o0, ratio, limit, floor, r, n, teeth, max_lines, fits, lines, grid,
                 positions, amplitudes, pinned):
    """One round of features.order._search_round for one record.

    ``y``: the record's spectrum (changed in place: the lines found are subtracted);
    ``ratio`` (orders, R − 1): the tested bins' power over their limit (changed: bins
    dropped and the orders a subtraction touched); ``limit`` the same shape; ``floor``
    (orders,); ``fits`` and ``lines``: the record's fits and lines before the round;
    ``positions``, ``amplitudes`` (at least ``max_lines``): its lines, the round's
    appended at ``lines``; ``pinned`` (at least 2·``max_lines``): the pinned orders of
    the round.  Returns (lines, fits, pinned count) after the round."""
    orders, cols = ratio.shape
    size = y.size
    n_pinned = 0
    while lines < max_lines and fits < 2 * max_lines:
        flat = ratio.reshape(-1)
        kk = _argmax(flat)          # np.argmax of the flat ratios
        best = flat[kk]
        if best <= 1.0:
            break
        o, j = kk // cols, kk % cols
        peak = (o0 + o) * r + j + 1
        m0 = fit_position(y, peak, r, n, grid)
        fits += 1
        q = int(np.rint(m0 / r))
        if abs(abs(m0 - q * r) - 0.5) < _PIN_TOLERANCE:
            ratio[o, j] = 0.0
            pinned[n_pinned] = q
            n_pinned += 1
            continue
        c = fit_amplitude(y, peak, r, n, m0)
        band_bins = teeth * r
        if floor[o] > 0.0:
            reach = min(math.ceil(abs(c) * n / (2.0 * math.sqrt(floor[o]))), float(band_bins))
        else:
            reach = float(band_bins)
        span = int(reach) + _HALF + 1
        first = max(int(m0) - span, 0)
        last = min(int(m0) + span + 1, size)
        after = np.empty(last - first, dtype=np.complex128)
        before_e = after_e = 0.0
        for m in range(first, last):
            a = y[m] - c * _kernel(m0 - m, n)
            after[m - first] = a
            after_e += a.real * a.real + a.imag * a.imag
            before_e += y[m].real * y[m].real + y[m].imag * y[m].imag
        if after_e >= before_e:
            ratio[o, j] = 0.0
            continue
        y[first:last] = after
        for oo in range(max(first // r - o0, 0), min(max((last - 1) // r - o0 + 1, 0), orders)):
            for jj in range(cols):
                t = y[(o0 + oo) * r + jj + 1]
                ratio[oo, jj] = (t.real * t.real + t.imag * t.imag) / limit[oo, jj]
        positions[lines] = m0
        amplitudes[lines] = c
        lines += 1
    return lines, fits, n_pinned


def warm() -> None:
    """Load (or compile) the kernels for the types the search passes them."""
    r, n = 3, 30
    y = np.zeros(n // 2 + 1, dtype=np.complex128)
    y[5] = 1.0
    search_round(y, 1, np.zeros((1, r - 1)), np.ones((1, r - 1)), np.ones(1), r, n, 1, 1, 0, 0,
                 np.linspace(-1.0, 1.0, 41), np.zeros(1), np.zeros(1, dtype=np.complex128),
                 np.zeros(2, dtype=np.int64))


def search_round_compiled(y: np.ndarray, live: list[int], search: dict, positions: list,
                          amplitudes: list, pinned: list, fits: list, capped, n: int, r: int,
                          teeth: int, max_lines: int) -> dict[int, int]:
    """features.order._search_round by :func:`search_round`, record by record."""
    found = {}
    pos = np.empty(max_lines)
    amp = np.empty(max_lines, dtype=complex)
    pins = np.empty(2 * max_lines, dtype=np.int64)
    for k in live:
        o0, _, ratio, limit, floor, _ = search[k]
        had = len(positions[k])
        lines, fits[k], n_pins = search_round(y[k], o0, ratio, limit, floor, r, n, teeth,
                                              max_lines, fits[k], had, _UNIT_GRID, pos, amp,
                                              pins)
        positions[k].extend(pos[had:lines].tolist())
        amplitudes[k].extend(amp[had:lines].tolist())
        pinned[k].update(pins[:n_pins].tolist())
        found[k] = lines - had
    return found


# -- the comparison -------------------------------------------------------------------------

def compare(folder: Path, limit: int, rounds: int) -> dict:
    """Both searches on the records of a dataset folder, side by side
    (:func:`line_search_ab.compare`)."""
    return line_search_ab.compare(folder, limit, rounds, "_search_round",
                                  {"numpy": fo._search_round, "numba": search_round_compiled})


def startup_cpu(with_kernels: bool) -> float:
    """CPU seconds of a fresh interpreter importing the feature workers' modules, and this
    module's kernels from numba's cache (``warm``) if ``with_kernels``."""
    from features.options import WORKER_MODULES

    code = "import " + ", ".join(WORKER_MODULES)
    if with_kernels:
        code += f"; import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); " \
                "import line_search_numba as k; k.warm()"
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-c", code], check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("datasets", nargs="+", type=Path)
    ap.add_argument("--records", type=int, default=200)
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds (medians)")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    warm()              # compiles once into benchmarks/__pycache__, then loads from there
    saving = []
    for folder in args.datasets:
        c = compare(folder, args.records, args.rounds)
        saving.append(c["numpy"] - c["numba"])
        print(f"{folder}: {c['records']} records, {c['lines']} lines (numpy); the same "
              f"number of lines in {c['same_lines']}, the same pinned orders in "
              f"{c['same_pinned']}; largest difference: position {c['pos']:.2e} bins, "
              f"amplitude {c['amp']:.2e} (relative), noise n_h {c['noise']:.2e}, leak "
              f"{c['leak']:.2e} (of the record's largest); line search CPU per record "
              f"{1e3 * c['numpy']:.3f} ms (numpy) / {1e3 * c['numba']:.3f} ms (numba): "
              f"x{c['numba'] / c['numpy']:.2f}")
    plain, kern = [], []
    for k in range(args.rounds):
        for w in ((False, True) if k % 2 == 0 else (True, False)):
            (kern if w else plain).append(startup_cpu(w))
    extra = statistics.median(kern) - statistics.median(plain)
    print(f"the workers' imports in a fresh interpreter: {statistics.median(plain):.3f} s of "
          f"CPU, with numba and the kernels loaded from its cache "
          f"{statistics.median(kern):.3f} s (+{extra:.3f} s, paid once in the fork server "
          f"before the workers fork)")
    for folder, s in zip(args.datasets, saving, strict=True):
        if s > 0:
            print(f"{folder}: the search's saving ({1e3 * s:.3f} ms a record) repays that on "
                  f"{args.workers} workers from about {extra * args.workers / s:.0f} records "
                  f"(wall), {extra / s:.0f} records (CPU)")


if __name__ == "__main__":
    main()
