"""Periodic steady state with tooth separation by harmonic balance and an active set.

With tooth separation the mesh force of :mod:`synth.dynamics` is piecewise
linear in the state (docs/dynamics.md §1.5, docs/realism.md §5):

.. math::

    F = a(t)\\,k(θ)\\,s,\\qquad s = δ - e + β(\\dot δ - \\dot e),\\qquad
    a = [δ > e]\\,[s > 0]

For a fixed contact set a(t) the model is linear and time-periodic, with the
stiffness a k in place of k and the error force a k (e + βė): the harmonic
balance of :mod:`synth.harmonic_balance` solves it.  Splitting a k = k −
(1 − a) k keeps the exact band-limited convolution of the linear problem and
adds the contact-loss term (1 − a) k s, sampled on a time grid of N ≥ 4K + 1
points per span and a step of at most 5 µs:

.. math::

    δ_q + h_q\\Big[\\sum_j Δk_{q-j}(1 + iβω_j)δ_j - \\widehat{\\big((1-a)k\\,(δ + βδ̇)\\big)}_q
        + (k̄ - k̄_a)(1 + iβω_q)δ_q\\Big]
    = δ^f_q + h_q\\Big[ε_q - \\widehat{\\big((1-a)k\\,(e + βė)\\big)}_q\\Big]

with h_q = gᵀH(ω_q)g of the structure with the contact set's mean stiffness
k̄_a = mean(a k) (Sherman–Morrison; the choice of k̄_a changes the conditioning,
not the solution).  The contact set is found by the primal–dual active-set
iteration (a semismooth Newton method for the complementarity F ≥ 0, s ≤ 0
where F = 0 [R1]): start from the linear solution, take a from its δ, solve the
linear problem, take a again from the new δ, until a no longer changes — then
the solution satisfies the complementarity on the grid exactly.  Each linear
solve is restarted GMRES, started from the previous δ.  Where the teeth never
separate (a ≡ 1) the result is the linear harmonic balance, identical in value.

The contact switches are resolved to the grid step; the band of the record is
checked against the SDIRK time integrator with separation at its default and at
a quarter step (tests/test_contact_balance.py).  A contact set that does not settle (several
coexisting orbits, or a non-periodic response) is reported (``converged``
False) and the caller falls back to the time integrator.

References
----------
[R1] M. Hintermüller, K. Ito, K. Kunisch, "The primal-dual active set strategy as
a semismooth Newton method", SIAM J. Optim. 13 (2003) 865–888.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from scipy.fft import irfft, next_fast_len, rfft

try:        # pocketfft's transforms, which scipy.fft's rfft/irfft call (see _fft_pair)
    from scipy.fft._pocketfft import pypocketfft as _pfft
except ImportError:                                             # pragma: no cover
    _pfft = None

from synth.dynamics import (
    DynamicsParams,
    external_force,
    mass_matrix,
    mesh_vector,
    rigid_mode,
    shaft_speed,
    static_state,
    stiffness_matrix,
)
from synth.exceptions import InputError
from synth.harmonic_balance import (
    BalanceOperator,
    stiffness_fluctuation,
    structure_harmonics,
)
from synth.mesh_input import PeriodicStiffness, excitation_coefficients


def _private_fft_agrees() -> bool:
    """Whether scipy's private pocketfft entry points still take the arguments used here
    and give scipy.fft's bits (a private module may change between scipy releases:
    then the public transforms are used, slower by the temporaries only).

    Kept where harmonic_balance dropped them: the public transforms (numpy.fft with
    ``out``) make a ``field`` record 12 % slower, a steady realistic record 4.8 % and
    a shard of ``gearcm run``'s dataset 6 % (docs/measurements-throughput.md,
    ``benchmarks/fft_entry_points.py``)."""
    x = np.cos(np.arange(12.0) * 0.7) + 0.1 * np.arange(12.0)
    spec = rfft(x)
    try:
        out = np.empty(12)
        back = _pfft.c2r(spec, (0,), 12, False, 2, out, 1)
        fwd = _pfft.r2c(x, (0,), True, 0, None, 1)
    except Exception:                                           # pragma: no cover
        return False
    return bool(np.array_equal(back, irfft(spec, n=12)) and np.array_equal(fwd, spec))


if _pfft is not None and not _private_fft_agrees():              # pragma: no cover
    _pfft = None


#: largest grid step [s]: a contact switch falls between grid points, and the impact
#: force's jump there costs an error of the order of the step (a 15 µs grid, 4K + 2
#: points at 1500 rpm: 0.85 % over the band against the integrator; 5 µs: 0.06 %)
GRID_STEP = 5e-6
LOOSE_TOL = 1e-5          # GMRES tolerance while the contact set still changes
MAX_SETS = 40             # active-set iterations before giving up
#: operator applications before giving up (a record needs 20–40; one whose response is
#: not periodic, where the contact set wanders, would take thousands)
MAX_MATVECS = 400


@dataclass(frozen=True)
class SeparatedBalance:
    """The steady orbit with tooth separation of one scenario (span harmonics 0 … K).

    coefficients : (K+1, 6) complex X_q, x(t) = Re[X_0 + 2 Σ X_q e^{iqΩt/P}] [m, rad]
    mesh_force : (N,) F on the balance grid t_j = j span/N [N]
    contact : (N,) bool, teeth in contact at the grid points
    converged : the contact set settled and the last linear solve met ``tol``
    sets : active-set iterations; matvecs : operator applications in all solves
    residual : relative residual of the last linear solve
    excitation : (K+1,) complex W_q, the equivalent mesh-force input
        w = k̄(δ + βδ̇) − F (docs/realism.md §5.2): the force along g that drives the
        structure with the mean mesh stiffness k̄ through this orbit [N]
    """

    coefficients: np.ndarray
    mesh_force: np.ndarray
    contact: np.ndarray
    converged: bool
    sets: int
    matvecs: int
    residual: float
    excitation: np.ndarray | None = None


def product_grid(order: int) -> int:
    """The smallest fast FFT length on which the span harmonics 0 … K of the product of a
    K-band signal and a 2K-band fluctuation are alias-free: ≥ 4K + 2 (the product's band
    3K folds onto |q| ≤ K only from beyond N − 3K > K)."""
    return next_fast_len(4 * int(order) + 2, real=True)


def band_limited(fluct: np.ndarray, order: int) -> np.ndarray:
    """The fluctuation sampled on the N-point balance grid, reduced to its harmonics
    |p| ≤ 2K and sampled on :func:`product_grid` (K = ``order``).

    Why this is exact: on the N grid the DFT of Δk·s at a harmonic q ≤ K is
    Σ_p Δk̂_p ŝ_{q−p}, and ŝ vanishes beyond |q − p| ≤ K, so only |p| ≤ 2K of the
    fluctuation enter (docs/realism.md §5.1) — the contact-loss term's jumps (resolved
    to the grid step, which sets N) stay in those harmonics; the rest never reaches the
    balance.  So the products can be made on the 4K + 2 grid instead of N ≈ 3 (4K + 2)."""
    K = int(order)
    N = fluct.size
    Nc = product_grid(K)
    spec = np.zeros(Nc // 2 + 1, dtype=complex)
    spec[: 2 * K + 1] = _rfft(fluct)[: 2 * K + 1]
    return _irfft(spec, Nc) * (Nc / N)


def _rfft(x: np.ndarray) -> np.ndarray:
    """``scipy.fft.rfft(x)`` of one real row: pocketfft's transform called directly where
    scipy exposes it (what rfft calls: the same bits, without the dispatch, ~15 µs a call
    of the separated solves' per-iteration transforms)."""
    if _pfft is None:                                           # pragma: no cover
        return rfft(x)
    return _pfft.r2c(np.ascontiguousarray(x, dtype=float), (0,), True, 0, None, 1)


def _irfft(spec: np.ndarray, n: int) -> np.ndarray:
    """``scipy.fft.irfft(spec, n=n)`` of one row, as :func:`_rfft`."""
    if _pfft is None:                                           # pragma: no cover
        return irfft(spec, n=n)
    return _pfft.c2r(np.ascontiguousarray(spec, dtype=complex), (0,), int(n), False, 2,
                     None, 1)


def _norm(v: np.ndarray) -> float:
    """‖v‖ without BLAS (see :func:`_gmres`)."""
    return math.sqrt(float(np.einsum("n,n->", v, v)))


def _gmres(matvec, b: np.ndarray, x0: np.ndarray, *, atol: float, restart: int = 40,
           max_matvecs: int = 800) -> tuple[np.ndarray, float, int]:
    """Restarted GMRES for one real system A x = b from x0, to ‖b − A x‖ ≤ atol or
    about ``max_matvecs`` operator applications.

    Modified Gram–Schmidt Arnoldi, Givens rotations on Python floats (one system:
    no batch bookkeeping).  Returns (x, residual norm, matrix-vector products).
    """
    x = x0.copy()
    count = 0
    rnorm = math.inf
    while True:
        r = b - matvec(x)
        count += 1
        rnorm = float(_norm(r))
        if rnorm <= atol or count >= max_matvecs:
            break
        V = np.empty((restart + 1, b.size))
        V[0] = r / rnorm
        H = np.zeros((restart + 1, restart))
        cs, sn = [0.0] * restart, [0.0] * restart
        e = [rnorm] + [0.0] * restart
        m = 0
        for j in range(restart):
            w = matvec(V[j])
            count += 1
            # einsum, not BLAS: a threaded BLAS may split the sums by its thread count,
            # and a record's bits must not depend on the worker it runs in
            h = np.einsum("in,n->i", V[: j + 1], w)
            w = w - np.einsum("i,in->n", h, V[: j + 1])
            h2 = np.einsum("in,n->i", V[: j + 1], w)      # reorthogonalise once (CGS2)
            w = w - np.einsum("i,in->n", h2, V[: j + 1])
            h = h + h2
            hn = float(_norm(w))
            col = [float(v) for v in h] + [hn]
            for i in range(j):
                t = cs[i] * col[i] + sn[i] * col[i + 1]
                col[i + 1] = -sn[i] * col[i] + cs[i] * col[i + 1]
                col[i] = t
            rad = math.hypot(col[j], col[j + 1])
            cs[j], sn[j] = (col[j] / rad, col[j + 1] / rad) if rad > 0 else (1.0, 0.0)
            col[j] = rad if rad > 0 else 1.0
            H[: j + 1, j] = col[: j + 1]
            e[j + 1] = -sn[j] * e[j]
            e[j] = cs[j] * e[j]
            m = j + 1
            if hn <= 1e-14 * rnorm or abs(e[j + 1]) <= atol:
                break
            V[j + 1] = w / hn
        y = np.linalg.solve(np.triu(H[:m, :m]), np.array(e[:m]))
        x = x + np.einsum("i,in->n", y, V[:m])
    return x, rnorm, count


#: largest contraction of the residual per step, over the last three, that
#: :func:`_fixed_point_then_gmres` keeps iterating with (beyond it GMRES takes over)
FIXED_POINT_MAX_RATE = 0.85


def _fixed_point_then_gmres(matvec, b: np.ndarray, x0: np.ndarray, *, atol: float,
                            max_matvecs: int = 800) -> tuple[np.ndarray, float, int]:
    """A x = b (A = I + B) by the fixed-point iteration x ← x + (b − A x) while it
    contracts, then :func:`_gmres` from its last iterate; as :func:`_gmres`'s result.

    On the separated node orbits of the field preset B contracts the residual by ~0.6 per
    step (measured: 0.33–0.81), a little slower than GMRES's ~0.55, but a step is one
    operator application and a vector update where a GMRES step adds its Gram–Schmidt
    against the growing basis — about as long as the application itself at K ≈ 1000.
    Each step's residual is the true one, so the stopping test is exact.  Where the
    geometric-mean contraction of the last three steps exceeds
    :data:`FIXED_POINT_MAX_RATE` (near a resonance, or a stalling contact set) GMRES
    finishes the solve."""
    x = x0.copy()
    r = b - matvec(x)
    count = 1
    norms = [float(_norm(r))]
    while norms[-1] > atol and count < max_matvecs:
        rate = (norms[-1] / norms[-4]) ** (1 / 3) if len(norms) >= 4 else \
            norms[-1] / norms[-2] if len(norms) >= 2 else 0.0
        if rate > FIXED_POINT_MAX_RATE:
            y, rnorm, more = _gmres(matvec, b, x, atol=atol,
                                    max_matvecs=max(1, max_matvecs - count))
            return y, rnorm, count + more
        x += r
        r = b - matvec(x)
        count += 1
        norms.append(float(_norm(r)))
    return x, norms[-1], count


def _single_matvec(op: BalanceOperator):
    """``v ↦ op.matvec(v[None], [0])[0]`` for an operator of one scenario, with the same
    operations in the same order (so the same bits) and the spectrum buffer, the member's
    damping and receptance rows taken once instead of at every product (a quarter of a
    product's cost next to its two FFTs).

    The two FFTs call pocketfft's transforms directly, into kept buffers: the same
    functions scipy.fft's ``irfft``/``rfft`` call (same plans, same bits), without their
    argument checks and copies — about a third of a product's time at K ≈ 1000
    (benchmarks/bench_realism.py, docs/realism.md §5.2)."""
    K, N = op.K, op.N
    dk, damp, h = op.dk_t[op.owner[0]], op.damp[op.owner[0]], op.h[op.owner[0]]
    spec = np.zeros(N // 2 + 1, dtype=complex)
    head = spec[: K + 1]
    d = np.empty(K + 1, dtype=complex)
    grid = np.empty(N)
    c2r, r2c = _fft_pair(N)

    def matvec(y: np.ndarray) -> np.ndarray:
        # d = y[:K+1] + i (0, y[K+1:]): the unpacked harmonics (as BalanceOperator.unpack)
        d.real = y[: K + 1]
        d.imag[0] = 0.0
        d.imag[1:] = y[K + 1:]
        np.multiply(d, damp, out=head)
        prod = c2r(spec, grid)
        np.multiply(dk, prod, out=prod)
        c = r2c(prod)[: K + 1]
        np.multiply(h, c, out=c)
        c += d                                     # d + h c (IEEE addition commutes)
        return np.concatenate([c.real, c.imag[1:]])

    return matvec


def _fft_pair(N: int):
    """(c2r(spec, out) = irfft(spec, n=N), r2c(x) = rfft(x)) for one real length-N row:
    pocketfft's own transforms when scipy exposes them (what scipy.fft calls: the same
    bits), else scipy.fft's."""
    if _pfft is not None:
        def c2r(spec, out):
            return _pfft.c2r(spec, (0,), N, False, 2, out, 1)

        def r2c(x):
            return _pfft.r2c(x, (0,), True, 0, None, 1)
    else:                                                       # pragma: no cover
        def c2r(spec, out):
            out[:] = irfft(spec, n=N)
            return out

        def r2c(x):
            return rfft(x)
    return c2r, r2c


@dataclass(frozen=True, eq=False)
class SpeedGrid:
    """What :func:`separated_balance` computes from the speed alone (no torque): the
    balance grid, the stiffness, error and error rate on it, the fluctuation Δk, the
    structure's receptances and the error force's harmonics.  Built once per speed by
    :func:`speed_grid` and shared by the solves at several torques (the separated node
    solves of :mod:`synth.quasi_steady`); the same arrays a solve would make itself, so
    the same bits."""

    K: int
    N: int
    w: np.ndarray
    beta: float
    g: np.ndarray
    k: np.ndarray
    e: np.ndarray
    e_rate: np.ndarray
    k_bar: float
    dk_t: np.ndarray
    u_structure: np.ndarray
    s_struct: np.ndarray
    damp: np.ndarray
    eps: np.ndarray
    e0: float | None
    k0: float
    rpm: float
    stiffness_id: int
    dk_band: np.ndarray | None = None   # Δk on :func:`product_grid` (:func:`band_limited`)


def _curve_samples(stiffness: PeriodicStiffness, N: int, memo: dict | None):
    """(k, e, left + right slope of e on the N-point grid θ_j = 2πPj/N, k(0), e(0) or None)
    of a mesh curve, from ``memo`` (:func:`speed_grid`) if it holds them for N."""
    key = ("samples", int(N))
    if memo is not None and key in memo:
        return memo[key]
    P = stiffness.revolutions
    theta = np.arange(N) * (2 * math.pi * P / N)
    out = (stiffness(theta), stiffness.error_at(theta),
           stiffness.error_slope(theta, "left") + stiffness.error_slope(theta, "right"),
           float(stiffness(0.0)),
           None if stiffness.error is None else float(stiffness.error_at(0.0)))
    for a in out[:3]:
        a.setflags(write=False)
    if memo is not None:
        memo[key] = out
    return out


def speed_grid(params: DynamicsParams, stiffness: PeriodicStiffness, rpm: float, *,
               order: int, samples: int | None = None,
               memo: dict | None = None) -> SpeedGrid:
    """The torque-independent part of :func:`separated_balance` at one speed (its
    parameters ``rpm``, ``order``, ``samples``; :class:`SpeedGrid`).

    ``memo``: a dict kept by a caller that makes the grids of one ``stiffness`` at several
    speeds (the separated node solves): the curve's samples on an N-point grid (stiffness,
    error, its slopes) and at θ = 0 are taken from it where an earlier speed had the same
    N — the same values (functions of N alone), made once."""
    rpm = float(rpm)
    if not (math.isfinite(rpm) and rpm > 0):
        raise InputError(f"separated_balance: rpm must be positive, got {rpm!r}")
    K = int(order)
    if K != order or K < 1:
        raise InputError(f"separated_balance.order must be a whole number >= 1, got {order!r}")
    P = stiffness.revolutions
    span = 60.0 * P / rpm
    N = next_fast_len(max(4 * K + 2, math.ceil(span / GRID_STEP)), real=True) \
        if samples is None else int(samples)
    if N < 4 * K + 1:
        raise InputError(f"separated_balance.samples = {N} cannot hold the products of "
                         f"{K} harmonics (need >= {4 * K + 1})")
    Omega = float(shaft_speed(rpm)) / P
    q = np.arange(K + 1)
    w = Omega * q
    beta = params.mesh_damping_coef
    g = mesh_vector(params)
    k, e, slopes, k0, e0 = _curve_samples(stiffness, N, memo)
    # ė at the grid points: the mean of the slopes either side (e is piecewise linear)
    e_rate = 0.5 * Omega * P * slopes
    k_bar_arr, dk_t = stiffness_fluctuation([stiffness], K, N)
    u_structure = structure_harmonics(params, rpm, P, K)                # (K, 6) H₀g
    s_struct = np.einsum("qi,i->q", u_structure, g)
    damp = 1.0 + 1j * beta * w
    eps = np.zeros(K + 1, dtype=complex)
    if stiffness.error is not None:
        eps = excitation_coefficients(stiffness, Omega * P, beta, q)
    eps[0] = eps[0].real
    return SpeedGrid(K=K, N=N, w=w, beta=beta, g=g, k=k, e=e, e_rate=e_rate,
                     k_bar=float(k_bar_arr[0]), dk_t=dk_t, u_structure=u_structure,
                     s_struct=s_struct, damp=damp, eps=eps, e0=e0,
                     k0=k0, rpm=rpm, stiffness_id=id(stiffness),
                     dk_band=band_limited(dk_t[0], K))


def _rigid_level(params: DynamicsParams, grid: SpeedGrid, torque: float) -> float:
    """rᵀM x of the static state at ``torque`` (the rigid rotation's level the static
    solves keep)."""
    return _rigid_level_of(params, float(torque), grid.k0, grid.e0)


@lru_cache(maxsize=256)
def _rigid_level_of(params: DynamicsParams, torque: float, k0: float,
                    e0: float | None) -> float:
    """:func:`_rigid_level` by its inputs alone: the node solves of a record at one torque
    and several speeds share it (the same value, computed once)."""
    return float(static_state(params, torque, k0, e0)
                 @ (np.diag(mass_matrix(params)) * rigid_mode(params)))


@lru_cache(maxsize=16)
def _bordered_parts(params: DynamicsParams) -> tuple[np.ndarray, ...]:
    """(K₀, ggᵀ, M r) of :func:`synth.harmonic_balance.static_bordered`, made once per rig."""
    g = mesh_vector(params)
    parts = (stiffness_matrix(params), np.outer(g, g), mass_matrix(params) @ rigid_mode(params))
    for a in parts:
        a.setflags(write=False)
    return parts


def _bordered(params: DynamicsParams, kb: float, rhs: np.ndarray, level: float) -> np.ndarray:
    """``static_bordered(params, [kb], rhs[None], [level])[0]`` with the same arithmetic
    (the same bits), the rig's matrices taken from :func:`_bordered_parts`: a separated
    solve makes two per active-set iteration, and building the matrices was most of
    their cost."""
    K0, gg, mr = _bordered_parts(params)
    A = np.zeros((1, 7, 7))
    A[0, :6, :6] = K0 + float(kb) * gg
    A[0, :6, 6] = mr
    A[0, 6, :6] = mr
    b = np.empty((1, 7, 1))
    b[0, :6, 0] = rhs
    b[0, 6, 0] = level
    return np.linalg.solve(A, b)[0, :6, 0]


def _receptance(params: DynamicsParams, grid: SpeedGrid, kb: float, torque: float,
                level: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(h_q = gᵀH(ω_q)g of the structure with mesh stiffness ``kb`` (Sherman–Morrison on
    the grid's gᵀH₀g; q = 0 the bordered static solve), the static response u₀ to a unit
    force along g, the static state x₀ under ``torque`` at the rigid ``level``)."""
    K, g, damp, s_struct = grid.K, grid.g, grid.damp, grid.s_struct
    hq = np.empty(K + 1, dtype=complex)
    hq[1:] = s_struct / (1.0 + kb * damp[1:] * s_struct)
    u0 = _bordered(params, kb, g, 0.0)
    x0 = _bordered(params, kb, external_force(params, torque), float(level))
    hq[0] = u0 @ g
    return hq, u0, x0


def linear_deflection(params: DynamicsParams, grid: SpeedGrid, torque: float,
                      excitation: np.ndarray) -> np.ndarray:
    """δ_q, q = 0 … K, of the linear steady orbit from its mesh excitation w_q (``excitation``,
    (K+1,) complex: T w^T + w^e of :func:`synth.harmonic_balance.excitation_harmonics`).

    In the LTI form of docs/realism.md §4.1 the structure with the mean mesh stiffness k̄
    is driven by g w and the static torque, so δ_q = gᵀH̄(ω_q)g w_q for q ≥ 1 and
    δ₀ = gᵀK̄⁺(g w₀ + f_T T) (the bordered static solve): the linear solution to the
    excitation's own tolerance, without a balance solve — a start for
    :func:`separated_balance` (tested against :func:`synth.harmonic_balance.simulate_harmonic`)."""
    w = np.asarray(excitation, dtype=complex)
    if w.shape != (grid.K + 1,):
        raise InputError(f"linear_deflection: excitation of shape {w.shape}, need "
                         f"({grid.K + 1},)")
    torque = float(torque)
    hq, _, x0 = _receptance(params, grid, grid.k_bar, torque,
                            _rigid_level(params, grid, torque))
    delta = hq * w
    delta[0] = (hq[0] * w[0]).real + x0 @ grid.g
    return delta


def separated_balance(params: DynamicsParams, stiffness: PeriodicStiffness, rpm: float,
                      torque: float, *, order: int, start: np.ndarray | None = None,
                      samples: int | None = None, tol: float = 1e-9,
                      max_sets: int = MAX_SETS, grid: SpeedGrid | None = None,
                      max_matvecs: int = MAX_MATVECS, band_products: bool = False,
                      loose_first: bool = True, fixed_point: bool = False,
                      loose_tol: float = LOOSE_TOL,
                      max_solve_matvecs: int | None = None) -> SeparatedBalance:
    """Steady orbit with tooth separation by the active-set harmonic balance (module docstring).

    Parameters
    ----------
    params : :class:`~synth.dynamics.DynamicsParams` (its ``separation`` flag is ignored:
        separation is what this solves)
    stiffness : the scenario's :class:`~synth.mesh_input.PeriodicStiffness` (with its
        manufacturing errors, if any)
    rpm : pinion speed [rpm]; torque : motor torque [N m]
    order : span harmonics K kept (e.g. the linear harmonic balance's)
    start : (K+1,) complex mesh-deflection harmonics δ_q to start from (default: the
        linear harmonic balance's, solved here)
    samples : time-grid points per span (default: a step of at most :data:`GRID_STEP`,
        and at least the balance's 4K + 2)
    tol : relative residual of the final linear solve
    max_sets : active-set iterations allowed
    grid : :func:`speed_grid` of these ``stiffness``, ``rpm``, ``order`` and ``samples``,
        if already made (solves at several torques share it)
    max_matvecs : operator applications allowed (all linear solves together)
    band_products : the linear solves' products on :func:`product_grid` from the
        fluctuation's harmonics |p| ≤ 2K (:func:`band_limited`) instead of on the balance
        grid: the same operator (rounding apart), a third of its FFT length
    loose_first : solve to :data:`LOOSE_TOL` while the contact set still changes, then
        polish to ``tol``; False: to ``tol`` from the first solve — for a ``start`` whose
        contact set is nearly the answer (a neighbouring orbit's), where the polish would
        restart GMRES for the last decade (one active-set iteration and ~5 operator
        applications fewer)
    fixed_point : the linear solves by the fixed-point iteration while it contracts, GMRES
        after (:func:`_fixed_point_then_gmres`): the same tolerance, less time per
        operator application
    loose_tol : the relative residual of the solves while the contact set still changes
        (with ``loose_first``)
    max_solve_matvecs : operator applications allowed to one linear solve (one contact
        set); a solve that uses them without reaching its tolerance ends the iteration,
        not converged (a contact set whose linear problem stalls: near a resonance the
        iteration can wander into a set whose solve needs ~1000 applications and still
        does not settle); None: only ``max_matvecs``
    """
    rpm = float(rpm)
    torque = float(torque)
    if not (math.isfinite(rpm) and rpm > 0 and math.isfinite(torque) and torque > 0):
        raise InputError(f"separated_balance: rpm and torque must be positive, got {rpm!r}, "
                         f"{torque!r}")
    if grid is None:
        grid = speed_grid(params, stiffness, rpm, order=order, samples=samples)
    elif (grid.rpm != rpm or grid.K != order or grid.stiffness_id != id(stiffness)
          or (samples is not None and grid.N != int(samples))):
        raise InputError("separated_balance: the grid was made for another speed, order, "
                         "sample count or stiffness")
    K, N, w, beta, g = grid.K, grid.N, grid.w, grid.beta, grid.g
    k, e, e_rate, k_bar, dk_t = grid.k, grid.e, grid.e_rate, grid.k_bar, grid.dk_t
    u_structure, s_struct, damp, eps = grid.u_structure, grid.s_struct, grid.damp, grid.eps
    level = _rigid_level(params, grid, torque)
    error_force = e + beta * e_rate            # (1 − a)k times this: the lost error force

    def receptance(kb: float):
        return _receptance(params, grid, kb, torque, level)

    # δ and δ̇ on the grid: one batch of two rows, as irfft(spec, n=N, axis=1) (the same
    # pocketfft call, same bits) into kept buffers; the rows' tails stay zero
    spec2 = np.zeros((2, N // 2 + 1), dtype=complex)
    rotated = np.empty(K + 1, dtype=complex)
    on_grid_buf = np.empty((2, N))

    def on_grid(dh):
        spec2[0, : K + 1] = dh
        np.multiply(dh, 1j, out=rotated)
        np.multiply(rotated, w, out=spec2[1, : K + 1])                 # dh · 1j · w
        if _pfft is None:                                               # pragma: no cover
            on_grid_buf[:] = irfft(spec2, n=N, axis=1)
        else:
            _pfft.c2r(spec2, (1,), N, False, 2, on_grid_buf, 1)
        np.multiply(on_grid_buf, N, out=on_grid_buf)
        return on_grid_buf[0], on_grid_buf[1]

    def contact_set(dh):
        d, dd = on_grid(dh)
        gap = d - e
        s = gap + beta * (dd - e_rate)
        return (gap > 0) & (s > 0), s, d, dd

    if start is None:
        from synth.harmonic_balance import simulate_harmonic

        lin = simulate_harmonic(params, stiffness, rpm, torque, order=K)
        start = np.einsum("qi,i->q", lin.coefficients[0], g)
    delta = np.asarray(start, dtype=complex).copy()
    pack, unpack = BalanceOperator.pack, None
    a, _, _, _ = contact_set(delta)
    flips = np.zeros(N, dtype=np.int8)
    sets = matvecs = 0
    converged = False
    residual = 0.0
    kb = k_bar
    # all in contact: the linear problem, solved once
    loose = bool(loose_first) and not a.all()
    while True:
        a_solved = a
        off = np.where(a, 0.0, k)                                       # (1 − a) k
        kb = k_bar - float(off.mean())
        hq, u0, x0 = receptance(kb)
        # the whole fluctuation (Δk − (1 − a)k + k̄ − k̄_a) multiplies s(t) on the grid
        fluct = dk_t[0] - off + (k_bar - kb)
        if band_products:
            op = BalanceOperator(band_limited(fluct, K)[None], damp[None], hq[None], K,
                                 product_grid(K))
        else:
            op = BalanceOperator(fluct[None], damp[None], hq[None], K, N)
        unpack = op.unpack
        rhs = np.zeros(K + 1, dtype=complex)
        rhs[0] = x0 @ g
        rhs = rhs + hq * (eps - _rfft(off * error_force)[: K + 1] / N)
        b = pack(rhs[None])[0]
        scale = float(_norm(b))
        solve = _fixed_point_then_gmres if fixed_point else _gmres
        budget = max(1, int(max_matvecs) - matvecs)
        if max_solve_matvecs is not None:
            budget = min(budget, int(max_solve_matvecs))
        atol = (float(loose_tol) if loose else tol) * scale
        y, rnorm, count = solve(_single_matvec(op), b, pack(delta[None])[0], atol=atol,
                                max_matvecs=budget)
        matvecs += count
        sets += 1
        if max_solve_matvecs is not None and count >= max_solve_matvecs and rnorm > atol:
            delta = unpack(y[None])[0]
            residual = rnorm / scale
            s = contact_set(delta)[1]          # the result's terms with the set it solved
            break                              # a stalled solve: this set will not settle
        delta = unpack(y[None])[0]
        residual = rnorm / scale
        a_new, s, d, dd = contact_set(delta)
        # a grid point next to a contact switch can flip back and forth (the switch falls
        # between two points, and neither choice is consistent there): after three flips
        # it is held out of contact, which moves that switch by one grid step at most
        flips += a_new != a
        a_new &= flips < 3
        same = np.array_equal(a_new, a)
        a = a_new
        if same and not loose:
            converged = residual <= tol * 1.0001 or rnorm == 0
            break
        if same:
            loose = False                      # the set has settled: polish
        if sets >= max_sets or matvecs >= max_matvecs:
            break
    F = np.where(a, k * s, 0.0)
    # r = F − k̄_a(δ + βδ̇) = Δk∗s − ε + (k̄ − k̄_a)(δ + βδ̇) − (1 − a)k s: the exact
    # band-limited parts of the linear balance (k e ~ 10³ N cancels to ~0.1 N lines at
    # low orders, which a grid DFT of F would lose) plus the sampled contact-loss term
    if not np.array_equal(a, a_solved):
        # the iteration stopped with a set it did not solve for (out of budget): its terms
        # (a settled set is the last solve's: the same values)
        off = np.where(a, 0.0, k)
        kb = k_bar - float(off.mean())
        hq, u0, x0 = receptance(kb)
    if band_products and grid.dk_band is not None:
        # Δk ∗ s_δ for q ≤ K on the product grid: exact there (band_limited), a third of
        # the balance grid's FFT length
        base = BalanceOperator(grid.dk_band[None], damp[None], hq[None], K, product_grid(K))
    else:
        base = BalanceOperator(dk_t, damp[None], hq[None], K, N)
    r = base.convolve(delta[None])[0] + (k_bar - kb) * damp * delta - eps \
        - _rfft(off * s)[: K + 1] / N
    r[0] = r[0].real
    # w = k̄ s_δ − F = (k̄ − k̄_a) s_δ − r = ε − Δk∗s_δ + ((1 − a)k s)^: the linear
    # excitation plus the force the lost contact does not carry
    wq = (k_bar - kb) * damp * delta - r
    wq[0] = wq[0].real
    X = np.empty((K + 1, 6), dtype=complex)
    X[1:] = -(u_structure / (1.0 + kb * damp[1:] * s_struct)[:, None]) * r[1:, None]
    X[0] = x0 - u0 * r[0].real
    return SeparatedBalance(coefficients=X, mesh_force=F, contact=a, converged=converged,
                            sets=sets, matvecs=matvecs, residual=residual, excitation=wq)
