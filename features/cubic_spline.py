"""Not-a-knot cubic spline interpolation, the shaft-angle model of :mod:`features.order`.

The interpolant through (x_k, y_k), k = 0 … n−1 (n ≥ 4, x increasing) is the
piecewise cubic with continuous first and second derivatives whose third
derivative is also continuous at x_1 and x_{n−2} ("not-a-knot" [1]_). Its
slopes s_k solve the tridiagonal system (interior rows, h_k = x_{k+1} − x_k,
m_k = (y_{k+1} − y_k) / h_k)

.. math:: h_k s_{k-1} + 2 (h_{k-1} + h_k) s_k + h_{k-1} s_{k+1}
          = 3 (h_k m_{k-1} + h_{k-1} m_k),

closed by the not-a-knot rows, and on [x_k, x_{k+1}] with u = x − x_k

.. math:: y(x) = y_k + s_k u + c_{1,k} u^2 + c_{0,k} u^3,\\quad
          c_{0,k} = \\frac{s_k + s_{k+1} - 2 m_k}{h_k^2},\\quad
          c_{1,k} = \\frac{m_k - s_k}{h_k} - \\frac{s_k + s_{k+1} - 2 m_k}{h_k}.

This is :class:`scipy.interpolate.CubicSpline` (``bc_type="not-a-knot"``)
written out with the same operations in the same order (the system solved
by Gaussian elimination with partial pivoting, as LAPACK's ``dgtsv`` does,
and the cubic summed as scipy's ``PPoly`` sums it), so the values agree to
float rounding (``tests/test_cubic_spline.py``), without importing
``scipy.interpolate`` (about a second per worker process).

References
----------
.. [1] C. de Boor, "A practical guide to splines", Springer (1978), ch. IV.
"""

from __future__ import annotations

import numpy as np

from synth.exceptions import InputError


def _solve_tridiagonal(dl: list, d: list, du: list, b: list) -> list:
    """x with (dl, d, du) x = b: LAPACK dgtsv's elimination, one right-hand side."""
    n = len(d)
    for i in range(n - 1):
        if abs(d[i]) >= abs(dl[i]):          # no row interchange
            if d[i] == 0.0:
                raise InputError("singular angle-spline system (repeated tachometer pulses)")
            fact = dl[i] / d[i]
            d[i + 1] = d[i + 1] - fact * du[i]
            b[i + 1] = b[i + 1] - fact * b[i]
            dl[i] = 0.0
        else:                                # interchange rows i and i + 1
            fact = d[i] / dl[i]
            d[i] = dl[i]
            temp = d[i + 1]
            d[i + 1] = du[i] - fact * temp
            if i < n - 2:
                dl[i] = du[i + 1]
                du[i + 1] = -fact * dl[i]
            du[i] = temp
            temp = b[i]
            b[i] = b[i + 1]
            b[i + 1] = temp - fact * b[i + 1]
    if d[n - 1] == 0.0:
        raise InputError("singular angle-spline system (repeated tachometer pulses)")
    b[n - 1] = b[n - 1] / d[n - 1]
    b[n - 2] = (b[n - 2] - du[n - 2] * b[n - 1]) / d[n - 2]
    for i in range(n - 3, -1, -1):
        b[i] = (b[i] - du[i] * b[i + 1] - dl[i] * b[i + 2]) / d[i]
    return b


def not_a_knot_slopes(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """Slopes s_k of the not-a-knot cubic spline through (x, y), n >= 4 points."""
    n = x.size
    dx = np.diff(x)
    slope = np.diff(y) / dx
    diag = np.zeros(n)
    upper = np.zeros(n)      # upper[k]: row k-1, column k (scipy's banded row 0)
    lower = np.zeros(n)      # lower[k]: row k+1, column k (scipy's banded row 2)
    b = np.empty(n)
    diag[1:-1] = 2 * (dx[:-1] + dx[1:])
    upper[2:] = dx[:-1]
    lower[:-2] = dx[1:]
    b[1:-1] = 3 * (dx[1:] * slope[:-1] + dx[:-1] * slope[1:])
    diag[0] = dx[1]
    upper[1] = x[2] - x[0]
    d = x[2] - x[0]
    b[0] = ((dx[0] + 2 * d) * dx[1] * slope[0] + dx[0] ** 2 * slope[1]) / d
    diag[-1] = dx[-2]
    lower[-2] = x[-1] - x[-3]
    d = x[-1] - x[-3]
    b[-1] = (dx[-1] ** 2 * slope[-2] + (2 * d + dx[-1]) * dx[-2] * slope[-1]) / d
    s = _solve_tridiagonal(lower[:-1].tolist(), diag.tolist(), upper[1:].tolist(),
                           b.tolist())
    return np.array(s)


def cubic_spline(x, y, q) -> np.ndarray:
    """Values at ``q`` of the not-a-knot cubic spline through (x, y) (extrapolated outside).

    Parameters
    ----------
    x : array (n,), n >= 4, strictly increasing knots
    y : array (n,) of values at the knots
    q : array of points
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim != 1 or x.shape != y.shape or x.size < 4:
        raise InputError(f"cubic_spline needs n >= 4 knots and values of equal shape, got "
                         f"{x.shape} and {y.shape}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y)) and np.all(np.diff(x) > 0)):
        raise InputError("cubic_spline: knots must be finite and strictly increasing, "
                         "values finite")
    s = not_a_knot_slopes(x, y)
    dx = np.diff(x)
    slope = np.diff(y) / dx
    t = (s[:-1] + s[1:] - 2 * slope) / dx
    c0 = t / dx
    c1 = (slope - s[:-1]) / dx - t
    q = np.asarray(q, dtype=float)
    pieces = _sorted_pieces(x, q)
    if pieces is None:
        k = np.clip(np.searchsorted(x, q, side="right") - 1, 0, x.size - 2)

        def at(a: np.ndarray) -> np.ndarray:
            return np.asarray(a[k])         # an array to compute in, also for a scalar q
    else:
        def at(a: np.ndarray) -> np.ndarray:
            return np.repeat(a[:x.size - 1], pieces)
    # ((y_k + s_k u) + c1_k u²) + c0_k (u² u), u = q − x_k, in place in the gathered arrays
    u = at(x)
    np.subtract(q, u, out=u)
    uu = u * u
    out = at(s)
    out *= u
    out += at(y)
    term = at(c1)
    term *= uu
    out += term
    uu *= u
    term = at(c0)
    term *= uu
    out += term
    return out[()] if out.ndim == 0 else out


def _sorted_pieces(x: np.ndarray, q: np.ndarray) -> np.ndarray | None:
    """For non-decreasing 1-D q (an angle grid): how many points fall in each piece k =
    0 … n − 2 (those before x_1 in the first, from x_{n−2} on in the last: the clipped
    ``searchsorted(x, q, "right") − 1``), so that the pieces' coefficients are spread by
    ``np.repeat`` instead of gathered point by point (the same values; with the in-place
    sums, a 14-knot spline on a plan's 24 960-point grid 0.81 ms of CPU against 1.33 ms,
    medians of interleaved rounds at load ~2); None for other q."""
    if q.ndim != 1 or q.size < 2 or not np.all(q[1:] >= q[:-1]):
        return None
    # piece k starts at the first point with q >= x_k (the first piece at point 0)
    starts = np.searchsorted(q, x[1:-1], side="left")
    return np.diff(starts, prepend=0, append=q.size)
