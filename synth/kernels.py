"""Compiled per-sample kernels of the non-stationary synthesis (numba, nopython).

The node-table gathers of :mod:`synth.quasi_steady` read 16 (linear excitation) and 64
(contact-loss part) table values per fine sample and combine them with the 4-point
Lagrange weights of docs/realism.md §4.2 and §5.2.  Written with ``np.take`` each read is a
pass over the record's samples with its own temporaries; here each sample is read and
summed once, with the same products and sums in the same order and the same precision
(float32 as ``GATHER_DTYPE``), so the results are the numpy path's bits
(``tests/test_kernels.py`` compares them with :func:`synth.quasi_steady._add_lagrange_gather`
and the numpy contact part, which stay as the oracle).

``numba.njit(cache=True)``: compiled once per machine into numba's cache (next to this file,
or the user's cache directory, ``~/.cache/numba`` or ``NUMBA_CACHE_DIR``, where the package
folder is read-only; with neither writable each process compiles them again, ~1.5 s); no
``fastmath`` (it would let LLVM contract or reorder the float32 sums), no ``parallel`` (a
record's bits must not depend on the thread count).  Imported only by processes that
synthesise non-stationary records (:func:`synth.quasi_steady._compiled_gathers`): numba's
import and the cached kernels' load cost ~0.7 s of CPU once per process.
"""

from __future__ import annotations

import numpy as np
from numba import njit


def _compiled(fn):
    """``njit(cache=True)(fn)``, or uncached where numba finds no writable cache directory
    (a read-only install and no writable home: numba refuses ``cache=True`` there)."""
    try:
        return njit(cache=True)(fn)
    except RuntimeError:                                        # pragma: no cover
        return njit(fn)


#: samples per block: each sample's sums are one chain of dependent float32 additions
#: (their order is the numpy path's, fixed), so the kernels run over a block of samples
#: per table read, the block's independent chains side by side, and keep the block's
#: accumulators and weights in the L1 cache
BLOCK = 256


@_compiled
def linear_gather(acc, flat, base, stride, ta, wts):  # pragma: no cover - compiled
    """acc[n] += Σ_k wts[k, n] Σ_j ta[j, n] T_k[i_n + j − 1] for complex64 tables.

    ``acc``: (N, 2) float32, the complex64 accumulator viewed as (re, im) pairs;
    ``flat``: (M, 2) float32, the tables' rows of ``stride`` values as (re, im);
    ``base``: (N,) int64, the first row's index of each sample's stencil; ``ta``, ``wts``:
    (4, N) float32 angle and node weights.  As the numpy path: part = T·ta₀, part += T·ta_j
    (j = 1, 2, 3), part *= wts_k, acc += part, per component (a complex64 times a real
    float32 is its components times it)."""
    n = base.size
    for s0 in range(0, n, BLOCK):
        s1 = min(n, s0 + BLOCK)
        for k in range(4):
            off = k * stride
            for s in range(s0, s1):
                row = base[s] + off
                t = ta[0, s]
                pr = flat[row, 0] * t
                pi = flat[row, 1] * t
                t = ta[1, s]
                pr = pr + flat[row + 1, 0] * t
                pi = pi + flat[row + 1, 1] * t
                t = ta[2, s]
                pr = pr + flat[row + 2, 0] * t
                pi = pi + flat[row + 2, 1] * t
                t = ta[3, s]
                pr = pr + flat[row + 3, 0] * t
                pi = pi + flat[row + 3, 1] * t
                w = wts[k, s]
                acc[s, 0] = acc[s, 0] + pr * w
                acc[s, 1] = acc[s, 1] + pi * w


@_compiled
def contact_gather(acc, flat, base, stride, nodes, ta, wts, lw):  # pragma: no cover
    """acc[n] += Σ_l Σ_k (wts[k, n] lw[l, n]) Σ_j ta[j, n] T_{l,k}[i_n + j − 1] for float32
    tables (torque node l, speed node k; rows of ``stride``, ``nodes`` speed rows per
    torque node), in the numpy path's order: l outer, k inner, the weight wts_k·lw_l
    rounded to float32 before it multiplies the angle sum."""
    n = base.size
    P = wts.shape[0]
    Q = lw.shape[0]
    for s0 in range(0, n, BLOCK):
        s1 = min(n, s0 + BLOCK)
        for l in range(Q):
            for k in range(P):
                off = (l * nodes + k) * stride
                for s in range(s0, s1):
                    row = base[s] + off
                    p = flat[row] * ta[0, s]
                    p = p + flat[row + 1] * ta[1, s]
                    p = p + flat[row + 2] * ta[2, s]
                    p = p + flat[row + 3] * ta[3, s]
                    acc[s] = acc[s] + p * (wts[k, s] * lw[l, s])


@_compiled
def angle_weights(pos, i, out):  # pragma: no cover - compiled
    """out[:, n] = the 4-point Lagrange weights (quasi_steady.lagrange_weights) at
    u = pos[n] − i[n], in double precision, rounded to ``out``'s dtype on the store (as
    ``lagrange_weights(pos - i).astype(out.dtype)``)."""
    for s in range(pos.size):
        u = pos[s] - i[s]
        out[0, s] = -u * (u - 1.0) * (u - 2.0) / 6.0
        out[1, s] = (u + 1.0) * (u - 1.0) * (u - 2.0) / 2.0
        out[2, s] = -(u + 1.0) * u * (u - 2.0) / 2.0
        out[3, s] = (u + 1.0) * u * (u - 1.0) / 6.0


@_compiled
def floor_weights(x, first, out):  # pragma: no cover - compiled
    """first[n] = ⌊x[n]⌋ and out[:, n] the 4-point weights at x[n] − ⌊x[n]⌋ in double
    precision, rounded to ``out``'s dtype (as ``n0 = np.floor(x).astype(np.int64);
    lagrange_weights(x - n0).astype(out.dtype)``)."""
    for s in range(x.size):
        n0 = np.int64(np.floor(x[s]))
        first[s] = n0
        u = x[s] - n0
        out[0, s] = -u * (u - 1.0) * (u - 2.0) / 6.0
        out[1, s] = (u + 1.0) * (u - 1.0) * (u - 2.0) / 2.0
        out[2, s] = -(u + 1.0) * u * (u - 2.0) / 2.0
        out[3, s] = (u + 1.0) * u * (u - 1.0) / 6.0


@_compiled
def clipped_weights32(x, lo, hi, first, out):  # pragma: no cover - compiled
    """first[n] = clip(⌊x[n]⌋, lo, hi) − 1 and out[:, n] (float32) the 4-point weights at
    u = float32(x[n] − clip(…)) in single precision (quasi_steady._stencil_weights, 4
    points: its float32 arithmetic, operation by operation)."""
    one = np.float32(1.0)
    two = np.float32(2.0)
    six = np.float32(6.0)
    for s in range(x.size):
        n0 = np.int64(np.floor(x[s]))
        n0 = min(max(n0, lo), hi)
        first[s] = n0 - 1
        u = np.float32(x[s] - n0)
        out[0, s] = -u * (u - one) * (u - two) / six
        out[1, s] = (u + one) * (u - one) * (u - two) / two
        out[2, s] = -(u + one) * u * (u - two) / two
        out[3, s] = (u + one) * u * (u - one) / six


def as_pairs(z: np.ndarray) -> np.ndarray:
    """A contiguous complex64 array viewed as (…, 2) float32 (re, im) without a copy."""
    if z.dtype != np.complex64 or not z.flags.c_contiguous:
        raise ValueError("as_pairs: a C-contiguous complex64 array is needed")
    return z.view(np.float32).reshape(z.shape + (2,))


def warm() -> None:
    """Load (or compile) every kernel once on tiny arrays: a process's fixed cost of the
    kernels, which benchmarks count apart from the records (bench_realism.py)."""
    n = 4
    acc = np.zeros(n, dtype=np.complex64)
    w = np.full((4, n), 0.25, dtype=np.float32)
    base = np.zeros(n, dtype=np.int64)
    linear_gather(as_pairs(acc), as_pairs(np.zeros(8, dtype=np.complex64)), base, 4, w, w)
    contact_gather(np.zeros(n, dtype=np.float32), np.zeros(8, dtype=np.float32), base, 4, 1,
                   w, w, w)
    first = np.empty(n, dtype=np.int64)
    angle_weights(np.zeros(n), base, w)
    floor_weights(np.zeros(n), first, w)
    clipped_weights32(np.zeros(n), 1, 1, first, w)
