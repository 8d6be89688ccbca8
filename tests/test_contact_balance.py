"""The active-set harmonic balance with tooth separation (synth.contact_balance) against
the time integrators, and the linear solution as the check that ignoring separation fails."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from synth.chain import RecordRequest, periodic_stiffness, run_chain
from synth.contact_balance import separated_balance
from synth.dynamics import SDIRK_MAX_STEP, mesh_vector, simulate_steady
from synth.harmonic_balance import simulate_harmonic
from synth.realism import parse_realism
from synth.realistic import mesh_curve, realise, separated_orbit
from synth.static_te import loaded_mesh

GRADE8 = parse_realism({"errors": {"grade_pinion": 8, "grade_gear": 8}})


def _separating(seed: int = 1, rpm: float = 1000.0):
    """A grade-8 pair at 10 N m whose linear mesh force goes well below zero: request,
    its mesh curve with errors, and its linear harmonic balance."""
    req = RecordRequest(rpm=rpm, seed=seed, realism=GRADE8)
    real = realise(GRADE8, seed, req.pair, req.dynamics, rpm, req.torque_nm, 1.0, None)
    curve = mesh_curve(req.pair, req.crack, req.mesh_model, float(req.torque_nm),
                       int(req.positions_per_period))
    stiff = loaded_mesh(curve, real.errors).periodic()
    lin = simulate_harmonic(req.dynamics, stiff, rpm, req.torque_nm, band=req.fs_hz / 2)
    return req, stiff, lin


def _band_error(X, X_ref, req, span: float) -> float:
    """Relative L2 error of the pinion acceleration over the record's band (0 … fs/2.56):
    spectral and, by Parseval, the RMS error of the band-limited time signal."""
    K = min(X.shape[0], X_ref.shape[0]) - 1
    f = np.arange(K + 1) / span
    w2 = (2 * np.pi * f) ** 2
    band = (f > 0) & (f < req.fs_hz / 2.56)
    a, a_ref = w2[band] * X[: K + 1][band, 0], w2[band] * X_ref[: K + 1][band, 0]
    return float(np.linalg.norm(a - a_ref) / np.linalg.norm(a_ref))


def test_without_separation_it_is_the_linear_balance():
    """Teeth always in contact: one linear solve, the harmonic balance's values."""
    req = RecordRequest(rpm=1000.0, torque_nm=20.0)
    stiff = periodic_stiffness(*req.tvms_key())
    lin = simulate_harmonic(req.dynamics, stiff, 1000.0, 20.0, band=req.fs_hz / 2)
    assert lin.mesh_force.min() > 0
    sol = separated_balance(req.dynamics, stiff, 1000.0, 20.0, order=lin.order)
    assert sol.converged and sol.contact.all() and sol.sets == 1
    scale = np.abs(lin.coefficients[0, 1:, 0]).max()
    assert np.abs(sol.coefficients[1:, 0] - lin.coefficients[0, 1:, 0]).max() < 1e-8 * scale


def test_separated_orbit_agrees_with_the_time_integrator_and_linear_does_not():
    """Grade-8 gears at 10 N m (linear min F ≈ −0.5 × mean): the balance's pinion
    acceleration within 1 % of the SDIRK orbit with separation over the band, the linear
    solution (separation ignored) outside it; the contact force never pulls."""
    req, stiff, lin = _separating()
    assert lin.mesh_force.min() < -0.2 * lin.mesh_force.mean()
    g = mesh_vector(req.dynamics)
    sol = separated_balance(req.dynamics, stiff, req.rpm, req.torque_nm, order=lin.order,
                            start=lin.coefficients[0] @ g)
    assert sol.converged
    lost = ~sol.contact
    assert lost.mean() > 0.01                                   # it does separate
    assert sol.mesh_force.min() >= 0 and np.all(sol.mesh_force[lost] == 0)
    # consistency: δ_q = gᵀX_q of the returned state
    ref, solver = separated_orbit(req, stiff, lin.order, method="integrator")
    assert solver == "integrator"
    span = 60.0 * stiff.revolutions / req.rpm
    err = _band_error(sol.coefficients, ref.coefficients[0], req, span)
    err_linear = _band_error(lin.coefficients[0], ref.coefficients[0], req, span)
    print(f"balance vs SDIRK {err:.2%}, linear vs SDIRK {err_linear:.2%}")
    assert err <= 0.01
    assert err_linear > 0.01


@pytest.mark.slow
def test_separated_orbit_agrees_with_the_integrator_at_a_quarter_step():
    """The integrator's own step error (its contact switches snap to the stages): the
    same orbit by SDIRK2 at a quarter of its default step, from the quasi-static start
    settled as in production — the balance within 1 % of it, the linear solution not."""
    req, stiff, lin = _separating()
    g = mesh_vector(req.dynamics)
    sol = separated_balance(req.dynamics, stiff, req.rpm, req.torque_nm, order=lin.order,
                            start=lin.coefficients[0] @ g)
    fine = simulate_steady(replace(req.dynamics, separation=True), stiff, req.rpm,
                           req.torque_nm, method="sdirk2", max_step=SDIRK_MAX_STEP / 4)
    n = fine.samples
    X = np.fft.rfft(fine.x[0], axis=0) / n
    X *= np.exp(-2j * np.pi * np.arange(X.shape[0]) * fine.time[0, 0] / fine.span[0])[:, None]
    default, _ = separated_orbit(req, stiff, lin.order, method="integrator")
    span = float(fine.span[0])
    err = _band_error(sol.coefficients, X, req, span)
    err_step = _band_error(default.coefficients[0], X, req, span)
    err_linear = _band_error(lin.coefficients[0], X, req, span)
    print(f"balance vs SDIRK at h/4 {err:.2%}, SDIRK at h {err_step:.2%}, "
          f"linear {err_linear:.2%}")
    assert err <= 0.01
    assert err_linear > 0.01


def test_separated_records_do_not_depend_on_their_batch():
    """A record that loses contact has the same bytes alone and among others."""
    reqs = [RecordRequest(rpm=1000.0, seed=s, duration_s=0.1, realism=GRADE8)
            for s in (1, 2, 3)]
    together = run_chain(reqs)
    alone = run_chain(reqs[1:2])[0]
    assert together[1].record.metadata["realism.mesh.separation_modelled"]
    assert together[1].record.metadata["realism.mesh.separation_solver"] == "balance"
    for name, wave in alone.record.waveforms.items():
        assert together[1].record.waveforms[name].tobytes() == wave.tobytes()


def test_products_on_the_band_grid_are_the_balance_grids():
    """The linear solves' products from the fluctuation's harmonics |p| <= 2K on the
    4K + 2 grid (band_products) against the same products on the balance grid, with a
    fluctuation that jumps (contact lost at random grid points): the same operator to
    rounding; one harmonic fewer (2K - 1) is visibly another."""
    from synth.contact_balance import _single_matvec, band_limited, product_grid
    from synth.harmonic_balance import BalanceOperator

    rng = np.random.default_rng(7)
    K, N = 300, 4000
    fluct = 2e7 * rng.standard_normal(N) - 3e8 * (rng.random(N) > 0.7)
    damp = 1 + 1j * 1e-5 * np.arange(K + 1)
    h = 1e-9 * (rng.standard_normal(K + 1) + 1j * rng.standard_normal(K + 1))
    fine = _single_matvec(BalanceOperator(fluct[None], damp[None], h[None], K, N))
    Nc = product_grid(K)
    assert 4 * K + 2 <= Nc < N
    band = _single_matvec(BalanceOperator(band_limited(fluct, K)[None], damp[None], h[None],
                                          K, Nc))
    y = rng.standard_normal(2 * K + 1)
    ref = fine(y)
    assert np.abs(band(y) - ref).max() < 1e-13 * np.abs(ref).max()
    # the check can fail: the fluctuation's top harmonic left out
    short = band_limited(fluct, K)
    spec = np.fft.rfft(short)
    spec[2 * K] = 0
    cut = _single_matvec(BalanceOperator(np.fft.irfft(spec, Nc)[None], damp[None], h[None],
                                         K, Nc))
    assert np.abs(cut(y) - ref).max() > 1e-6 * np.abs(ref).max()


def test_band_products_give_the_same_orbit():
    """A separating grade-8 orbit solved with the products on the band grid: the same
    contact set and orbit as on the balance grid, to the solves' tolerance."""
    req, stiff, lin = _separating()
    a = separated_balance(req.dynamics, stiff, req.rpm, req.torque_nm, order=lin.order)
    b = separated_balance(req.dynamics, stiff, req.rpm, req.torque_nm, order=lin.order,
                          band_products=True)
    assert a.converged and b.converged and (~a.contact).mean() > 0.01
    assert np.array_equal(a.contact, b.contact)
    scale = np.abs(a.excitation).max()
    assert np.abs(a.excitation - b.excitation).max() < 1e-7 * scale


def test_straight_to_the_tolerance_from_a_neighbour_gives_the_same_orbit():
    """loose_first=False from a neighbouring torque's orbit (the separated node solves'
    start): the same contact set and orbit as the loose-then-polish iteration, to the
    solves' tolerance, in fewer active-set iterations."""
    req, stiff, lin = _separating()
    kw = dict(order=lin.order, tol=1e-6, band_products=True)
    near = separated_balance(req.dynamics, stiff, req.rpm, req.torque_nm * 1.05, **kw)
    start = np.einsum("qi,i->q", near.coefficients, mesh_vector(req.dynamics))
    a = separated_balance(req.dynamics, stiff, req.rpm, req.torque_nm, start=start, **kw)
    b = separated_balance(req.dynamics, stiff, req.rpm, req.torque_nm, start=start,
                          loose_first=False, **kw)
    assert a.converged and b.converged and (~a.contact).mean() > 0.01
    assert np.array_equal(a.contact, b.contact)
    assert b.sets < a.sets
    scale = np.abs(a.excitation).max()
    assert np.abs(a.excitation - b.excitation).max() < 1e-5 * scale


def test_a_shared_speed_grid_gives_the_same_bits_and_a_foreign_one_is_refused():
    """speed_grid made once for several torques: each solve's bits are those of the solve
    that makes its own; a grid of another speed is an InputError, not a wrong orbit."""
    from synth.contact_balance import speed_grid
    from synth.exceptions import InputError

    req, stiff, lin = _separating()
    grid = speed_grid(req.dynamics, stiff, req.rpm, order=lin.order)
    for torque in (9.0, 11.0):
        own = separated_balance(req.dynamics, stiff, req.rpm, torque, order=lin.order,
                                tol=1e-6)
        shared = separated_balance(req.dynamics, stiff, req.rpm, torque, order=lin.order,
                                   tol=1e-6, grid=grid)
        assert own.converged and np.array_equal(own.excitation, shared.excitation)
        assert np.array_equal(own.coefficients, shared.coefficients)
    with pytest.raises(InputError, match="another speed"):
        separated_balance(req.dynamics, stiff, req.rpm * 1.01, 10.0, order=lin.order,
                          grid=grid)


def test_the_fixed_point_solver_meets_its_tolerance_and_hands_a_slow_system_to_gmres():
    """_fixed_point_then_gmres on A = I + B against numpy's direct solve: with B's
    spectral radius 0.5 it converges by the fixed point alone (one application per step,
    ~20 steps for 6 decades); at 1.5, where the fixed point diverges, GMRES takes over
    after a few steps and still meets the tolerance."""
    from synth.contact_balance import _fixed_point_then_gmres

    rng = np.random.default_rng(3)
    n = 60
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    b = rng.standard_normal(n)
    # B's eigenvalues on the circle |z| = 0.5, then on |z − 1.2| = 0.3 (spectral radius
    # 1.5: the fixed point diverges; A's eigenvalues 2.2 ± 0.3 suit GMRES)
    for centre, radius, fixed_point_only in ((0.0, 0.5, True), (1.2, 0.3, False)):
        lam = centre + radius * np.exp(2j * np.pi * rng.random(n // 2))
        D = np.zeros((n, n))
        for i, z in enumerate(lam):             # real 2×2 blocks with eigenvalues z, z̄
            D[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[z.real, z.imag], [-z.imag, z.real]]
        A = np.eye(n) + Q @ D @ Q.T
        x, rnorm, count = _fixed_point_then_gmres(lambda v, A=A: A @ v, b, np.zeros(n),
                                                  atol=1e-6 * np.linalg.norm(b))
        exact = np.linalg.solve(A, b)
        assert np.linalg.norm(b - A @ x) <= 1e-6 * np.linalg.norm(b) * 1.0001
        assert rnorm == pytest.approx(np.linalg.norm(b - A @ x), rel=1e-6)
        assert np.linalg.norm(x - exact) < 1e-4 * np.linalg.norm(exact)
        if fixed_point_only:
            assert count <= 25                 # 0.5 per step: ~20 for 6 decades
        else:
            assert count < 40                  # a few fixed-point steps, then GMRES


def test_the_fixed_point_linear_solves_give_the_same_orbit():
    """fixed_point=True (the separated node solves' linear solver): the same contact set
    and orbit as GMRES, to the solves' tolerance."""
    req, stiff, lin = _separating()
    kw = dict(order=lin.order, tol=1e-6, band_products=True)
    a = separated_balance(req.dynamics, stiff, req.rpm, req.torque_nm, **kw)
    b = separated_balance(req.dynamics, stiff, req.rpm, req.torque_nm, fixed_point=True, **kw)
    assert a.converged and b.converged and (~a.contact).mean() > 0.01
    assert np.array_equal(a.contact, b.contact)
    scale = np.abs(a.excitation).max()
    assert np.abs(a.excitation - b.excitation).max() < 1e-5 * scale


def test_private_pocketfft_path_gives_scipy_fft_bits():
    """The separated solves call scipy's private pocketfft entry points for speed; they
    must give exactly scipy.fft's bits (else the module falls back to scipy.fft)."""
    from scipy.fft import irfft, rfft

    from synth import contact_balance as cb

    if cb._pfft is None:
        pytest.skip("this scipy's private pocketfft entry points differ: scipy.fft is used")
    assert cb._private_fft_agrees()
    c2r, r2c = cb._fft_pair(30)
    x = np.random.default_rng(3).normal(size=30)
    spec = rfft(x)
    out = np.empty(30)
    assert np.array_equal(c2r(spec, out), irfft(spec, n=30))
    assert np.array_equal(r2c(x), spec)
