"""B-spline resampling of records at given sample positions, as a reusable linear operator.

The time-synchronous average (:mod:`features.tsa`) and computed order
tracking (:mod:`features.order`) read a record between its samples with a
B-spline of order m (1, 3 or 5) [1]_: the record x is first turned into
spline coefficients c (the "prefilter", the inverse of the B-spline's
sampled kernel, with the record mirrored about its end samples), and the
value at a position u [samples] is

.. math:: s(u) = \\sum_{k=0}^{m} c_{i_0 + k} \\, \\beta_m(u - i_0 - k), \\qquad
          i_0 = \\lfloor u \\rfloor - \\lfloor m / 2 \\rfloor,

with indices outside 0 … N−1 mirrored (−i → i, N−1+i → N−1−i). This is
exactly what :func:`scipy.ndimage.map_coordinates` computes with
``mode="mirror"`` (the same prefilter, :func:`scipy.ndimage.spline_filter1d`,
and the same weights β_m, written as scipy writes them), but split in two:

* the weights depend only on the positions, so for records that share their
  positions (same sampling rate, length and tachometer pulses: every record
  of a grid at one speed) they are computed once, as a sparse matrix S
  (M positions × N samples, m + 1 entries per row);
* the values of a batch of B records are then one sparse product S cᵀ.

For m = 1 there is no prefilter (c = x) and the weights are those of linear
interpolation (``numpy.interp``). Values agree with ``map_coordinates`` /
``numpy.interp`` to float rounding (``tests/test_resample.py``).

References
----------
.. [1] M. Unser, A. Aldroubi, M. Eden, "Fast B-spline transforms for
   continuous image representation and interpolation", IEEE Trans. Pattern
   Anal. Mach. Intell. 13 (1991) 277-285.
"""

from __future__ import annotations

import numpy as np

from synth.exceptions import InputError

SPLINE_ORDERS = (1, 3, 5)


def check_spline_order(order) -> int:
    """``order`` as an int, refused (InputError) unless one of :data:`SPLINE_ORDERS`."""
    if order not in SPLINE_ORDERS:
        raise InputError(f"spline_order = {order!r}; allowed: 1, 3, 5")
    return int(order)


def spline_coefficients(x: np.ndarray, order: int, axis: int = -1) -> np.ndarray:
    """B-spline coefficients of records along ``axis`` (mirror boundaries).

    Parameters
    ----------
    x : array of samples [any unit], the records along ``axis``
    order : spline order m (1: the samples themselves)
    axis : axis of the samples
    """
    order = check_spline_order(order)
    x = np.asarray(x, dtype=float)
    if order == 1:
        return x
    from scipy import ndimage  # lazily: a third of a second, paid by every worker

    return ndimage.spline_filter1d(x, order, axis=axis, mode="mirror", output=np.float64)


#: Positions whose weights :func:`_weights` computes at a time, in buffers reused from
#: piece to piece (the throughput benchmark's 49 152 positions of a plan, CPU medians at
#: load ~3: in pieces of 4096 1.16 ms, of 8192 1.01 ms, of 16 384 0.93 ms, in one piece
#: 4.9 ms, where the buffers fall out of the caches and are new pages each call; the
#: values are the same, element by element, whatever the size).
WEIGHT_CHUNK = 8192


def _weights(u: np.ndarray, order: int) -> np.ndarray:
    """β_m(u − i_0 − k), k = 0 … m, for positions u (M,): (M, m + 1), as scipy's ni_splines.c
    writes them (the same operations, so the same values), :data:`WEIGHT_CHUNK` positions
    at a time."""
    out = np.empty(u.shape + (order + 1,))
    c = min(u.size, WEIGHT_CHUNK)
    # tap-major while computing (contiguous rows), y = frac(u) and z = 1 - y side by side
    w, yz, t, a = np.empty((order + 1, c)), np.empty((2, c)), np.empty((2, c)), np.empty((2, c))
    for start in range(0, u.size, WEIGHT_CHUNK):
        piece = u[start:start + WEIGHT_CHUNK]
        k = piece.size
        _piece_weights(piece, order, w[:, :k], yz[:, :k], t[:, :k], a[:, :k])
        out[start:start + k] = w[:, :k].T
    return out


def _piece_weights(u: np.ndarray, order: int, w: np.ndarray, yz: np.ndarray, t: np.ndarray,
                   a: np.ndarray) -> None:
    """The weights of positions u (C,) into w (m + 1, C); yz, t, a: (2, C) work space.

    The weights of taps k and m − k are one polynomial, of y and of z, so each step runs
    over both rows of yz at once, in place: element by element the operations of scipy's
    expressions in their order (so the same bits), without their temporaries."""
    np.subtract(u, np.floor(u), out=yz[0])
    np.subtract(1.0, yz[0], out=yz[1])
    z = yz[1]
    if order == 1:
        w[0] = z
    elif order == 3:
        # w1, w2 = (y y (y − 2) 3 + 4) / 6 of y and z; w0 = z z z / 6
        np.multiply(yz, yz, out=t)
        np.subtract(yz, 2.0, out=a)
        a *= t
        a *= 3.0
        a += 4.0
        np.divide(a, 6.0, out=w[1:3])
        np.multiply(z, z, out=w[0])
        w[0] *= z
        w[0] /= 6.0
    else:
        # w2, w3 = t (t (1/4 − y / 12) − 1/2) + 0.55, t = y y, of y and z
        np.multiply(yz, yz, out=t)
        np.divide(yz, 12.0, out=a)
        np.subtract(0.25, a, out=a)
        a *= t
        a -= 0.5
        a *= t
        np.add(a, 0.55, out=w[2:4])
        # w0 = z t t / 120, t = z z
        np.multiply(z, t[1], out=w[0])
        w[0] *= t[1]
        w[0] /= 120.0
        # w1, w4: Horner in y + 1 and z + 1 (yz is not needed after this)
        yz += 1.0
        np.divide(yz, 24.0, out=a)
        for c, op in ((0.375, np.subtract), (1.25, np.add), (1.75, np.subtract),
                      (0.625, np.add)):
            op(a, c, out=a)
            a *= yz
        np.add(a, 0.425, out=w[1::3])
    # the weights add up to one: the last is what the others leave (as scipy does)
    w[order] = 1.0
    for k in range(order):
        w[order] -= w[k]


class SplineSampler:
    """The values of records of N samples at fixed positions, as one sparse operator.

    Parameters
    ----------
    positions : array (M,) of positions in [0, N − 1] [samples]
    n : N, samples per record
    order : spline order m, 1, 3 or 5

    ``sampler(c)`` takes the spline coefficients (:func:`spline_coefficients`)
    of B records as an array (N, B), samples first (the sparse product then
    runs over contiguous rows of B values), and returns the values (M, B).
    """

    def __init__(self, positions, n: int, order: int) -> None:
        from scipy import sparse

        order = check_spline_order(order)
        u = np.asarray(positions, dtype=float).ravel()
        # within the samples, give or take the rounding of a position computed as time x fs
        if u.size and not (np.all(np.isfinite(u)) and u.min() >= -0.5 and u.max() <= n - 0.5):
            raise InputError(f"resampling positions must lie within the record's samples "
                             f"[0, {n - 1}]")
        base = np.floor(u).astype(np.int64) - order // 2
        # int32 from the start (the CSR's index type): no (M, m + 1) int64 temporary
        idx = np.empty((u.size, order + 1), dtype=np.int32)
        np.add(base.astype(np.int32)[:, None], np.arange(order + 1, dtype=np.int32), out=idx)
        edge = np.flatnonzero((base < 0) | (base + order > n - 1))
        if edge.size:  # mirror about the end samples: period 2 (N - 1), reflected in its 2nd half
            e = np.abs(base[edge, None] + np.arange(order + 1)) % max(2 * (n - 1), 1)
            idx[edge] = np.where(e > n - 1, 2 * (n - 1) - e, e)
        w = _weights(u, order)
        # CSR built directly, entries in tap order (a mirrored index may repeat in a row: the
        # product sums the repeats, as scipy sums its taps)
        self.matrix = sparse.csr_matrix(
            (w.ravel(), idx.ravel(), np.arange(0, idx.size + 1, order + 1, dtype=np.int32)),
            shape=(u.size, n))
        self.order = order
        self.n = int(n)
        self.size = int(u.size)

    @property
    def nbytes(self) -> int:
        m = self.matrix
        return int(m.data.nbytes + m.indices.nbytes + m.indptr.nbytes)

    def __call__(self, coefficients: np.ndarray) -> np.ndarray:
        """Values (M, B) at the positions of B records' coefficients, given as (N, B)."""
        c = np.asarray(coefficients, dtype=float)
        if c.ndim != 2 or c.shape[0] != self.n:
            raise InputError(f"SplineSampler of {self.n}-sample records got shape {c.shape} "
                             "(samples first)")
        return self.matrix @ c


def resample(x, positions, order: int) -> np.ndarray:
    """Records x (..., N) read at ``positions`` (M,) [samples]: values (..., M)."""
    x = np.asarray(x, dtype=float)
    n = x.shape[-1]
    cols = np.ascontiguousarray(x.reshape(-1, n).T)
    vals = SplineSampler(positions, n, order)(spline_coefficients(cols, order, axis=0))
    return np.ascontiguousarray(vals.T).reshape(x.shape[:-1] + (vals.shape[0],))
