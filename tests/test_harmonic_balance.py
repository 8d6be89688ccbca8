"""Harmonic-balance steady state (synth.harmonic_balance) against independent solutions.

Checks: the closed-form static state (constant stiffness), the first-order
closed form of a weak single-harmonic stiffness, solve_ivp started on the
harmonic-balance orbit (it must stay on it), the ETDRK4 production solver on
the paper TVMS (healthy and 50 %/10° crack), convergence in the number of
harmonics K, batches of mixed speeds, and the sensor path.  The full
comparison with the transient-discarding solve_ivp reference is slow.
"""

import math

import numpy as np
import pytest

from synth.dynamics import (
    DynamicsParams,
    damping_matrix,
    mass_matrix,
    mesh_vector,
    reference_steady,
    simulate_steady,
    solve_reference,
    static_state,
    stiffness_matrix,
)
from synth.harmonic_balance import default_order, simulate_harmonic
from synth.mesh_input import PeriodicStiffness
from synth.sensor import measure, mesh_sidebands

TWO_PI = 2 * math.pi
Z = 36
P = DynamicsParams()


def fourier_stiffness(terms, n=Z * 16, mean=2.0e8, n_terms=None):
    """k(θ) = mean (1 + Σ a cos(mθ + φ)) for terms {m: (a, φ)}, as a Fourier series."""
    theta = TWO_PI * np.arange(n) / n
    k = np.full(n, mean)
    for m, (a, phi) in terms.items():
        k += mean * a * np.cos(m * theta + phi)
    return PeriodicStiffness(theta, k, method="fourier", n_terms=n_terms)


@pytest.fixture(scope="module")
def paper_curves():
    from synth.crack import Crack
    from synth.params import paper_pair
    from synth.tvms import mesh_stiffness

    pair = paper_pair()
    return pair, {
        "healthy": PeriodicStiffness.from_curve(mesh_stiffness(pair)),
        "crack50_10": PeriodicStiffness.from_curve(
            mesh_stiffness(pair, Crack(50.0, 10.0, "straight"))),
    }


def family_dev(a, b, healthy):
    """Largest relative deviation of 10 mesh harmonics ± 3 sidebands (healthy: mesh lines)."""
    A, B = mesh_sidebands(a)["amp"], mesh_sidebands(b)["amp"]
    if healthy:
        A, B = A[..., 3], B[..., 3]
    return float(np.max(np.abs(A / B - 1)))


# ------------------------------------------------------------------ closed forms


def test_constant_stiffness_gives_the_static_state_and_no_vibration():
    k = 2.3e8
    s = PeriodicStiffness(TWO_PI * np.arange(360) / 360, np.full(360, k))
    r = simulate_harmonic(P, s, 1000.0, 12.0)
    np.testing.assert_allclose(r.coefficients[0, 0].real, static_state(P, 12.0, k),
                               rtol=1e-10, atol=1e-18)
    delta0 = r.coefficients[0, 0] @ mesh_vector(P)
    assert delta0.real == pytest.approx(12.0 / (P.pinion_base_radius * k), rel=1e-10, abs=0)
    assert np.max(np.abs(r.coefficients[0, 1:])) < 1e-14 * np.max(np.abs(r.coefficients[0, 0]))
    assert r.force_coefficients[0, 0].real == pytest.approx(12.0 / P.pinion_base_radius,
                                                            rel=1e-10)


def test_weak_mesh_harmonic_matches_the_first_order_closed_form():
    # k = k̄ (1 + ε cos zθ): to first order in ε the mesh line is the linear
    # response to the force −g (ε k̄ / 2) δ_0, δ_0 = T / (r_b1 k̄):
    # X_z = −H(zΩ) g ε k̄ δ_0 / 2, with H the frequency response at k̄.
    eps, kbar, T, rpm = 1e-5, 2.0e8, 10.0, 1200.0
    s = fourier_stiffness({Z: (eps, 0.0)}, mean=kbar)
    r = simulate_harmonic(P, s, rpm, T)
    w = Z * TWO_PI * rpm / 60
    g = mesh_vector(P)
    A = (-w**2 * mass_matrix(P) + 1j * w * (damping_matrix(P) + P.mesh_damping_coef * kbar
                                            * np.outer(g, g))
         + stiffness_matrix(P) + kbar * np.outer(g, g))
    delta0 = T / (P.pinion_base_radius * kbar)
    X = -np.linalg.solve(A, g) * eps * kbar * delta0 / 2
    np.testing.assert_allclose(r.coefficients[0, Z], X, rtol=1e-4)
    accel = r.harmonics("pinion_accel", Z)[0, Z]
    assert accel == pytest.approx(-w**2 * X[0], rel=1e-4)
    # and nothing at non-multiples of z (no shaft-order content in the input)
    assert np.max(np.abs(r.coefficients[0, 1:Z])) < 1e-12 * np.abs(X).max()


# ------------------------------------------------------------------ second methods


def test_solve_ivp_started_on_the_orbit_stays_on_it():
    # Smooth stiffness (a few mesh and shaft harmonics): the truncation is
    # negligible, so the harmonic-balance state at angle 0 must be a fixed point
    # of one revolution of solve_ivp, and the orbit must coincide.
    s = fourier_stiffness({Z: (0.25, 0.3), 2 * Z: (0.08, 1.0), 1: (0.05, 0.0),
                           Z + 1: (0.04, -0.5)}, n_terms=2 * 2 * Z + 5)
    rpm = 1500.0
    r = simulate_harmonic(P, s, rpm, 10.0, order=300, samples=720)
    z0 = np.concatenate([r.x[0, 0], r.v[0, 0]])
    t_eval = np.append(r.time[0], 60.0 / rpm)
    sol = solve_reference(P, s, rpm, 10.0, t_eval[-1], t_eval=t_eval, z0=z0, rtol=1e-9,
                          atol_scale=1e-10)
    x_ref = sol.y[:6, :-1].T
    scale = np.max(np.abs(r.x[0] - r.x[0].mean(axis=0)), axis=0)
    err = np.max(np.abs(x_ref - r.x[0]), axis=0) / scale
    assert err.max() < 1e-4, err


@pytest.mark.parametrize("case", ["healthy", "crack50_10"])
def test_agrees_with_the_etdrk4_production_solver(paper_curves, case):
    pair, curves = paper_curves
    params = DynamicsParams.from_pair(pair)
    hb = simulate_harmonic(params, curves[case], 1500.0, 10.0)
    etd = simulate_steady(params, curves[case], 1500.0, 10.0)
    assert family_dev(hb, etd, case == "healthy") < 0.01
    if case == "healthy":
        assert mesh_sidebands(hb)["sideband_rss"].max() < 1e-9 * mesh_sidebands(hb)["amp"].max()


def test_converges_in_the_number_of_harmonics(paper_curves):
    pair, curves = paper_curves
    params = DynamicsParams.from_pair(pair)
    s = curves["crack50_10"]
    # error at the 10th mesh harmonic falls roughly as K^-4.5 (stiffness jumps);
    # the default K must sit well inside the 1 % solver-agreement budget
    k_ref = default_order(1500.0, Z, margin=20)
    ref = mesh_sidebands(simulate_harmonic(params, s, 1500.0, order=k_ref))["amp"]
    errs = []
    for K in (400, 500, default_order(1500.0, Z)):
        amp = mesh_sidebands(simulate_harmonic(params, s, 1500.0, order=K))["amp"]
        errs.append(np.max(np.abs(amp / ref - 1)))
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 2e-3, errs


def test_mixed_speed_batch_equals_single_runs(paper_curves):
    """Members of a batch are solved independently: with the same order K every member's
    harmonics are, bit for bit, those of its run alone (what makes a dataset record
    independent of its shard), whatever the other members' speeds, loads and cracks."""
    pair, curves = paper_curves
    params = DynamicsParams.from_pair(pair)
    cs = [curves["healthy"], curves["crack50_10"], curves["crack50_10"]]
    rpms, torques = (800.0, 1500.0, 1500.0), (10.0, 20.0, 5.0)
    batch = simulate_harmonic(params, cs, rpms, torques, order=700)
    for b, (c, rpm, tq) in enumerate(zip(cs, rpms, torques, strict=True)):
        one = simulate_harmonic(params, c, rpm, tq, order=700)
        assert np.array_equal(batch.coefficients[b], one.coefficients[0])
        assert np.array_equal(batch.harmonics("pinion_accel", 400)[b],
                              one.harmonics("pinion_accel", 400)[0])
    pair_only = simulate_harmonic(params, cs[1:], rpms[1:], torques[1:], order=700)
    assert np.array_equal(pair_only.coefficients, batch.coefficients[1:])


def test_sensor_signal_matches_the_etd_solver(paper_curves):
    pair, curves = paper_curves
    params = DynamicsParams.from_pair(pair)
    s = curves["crack50_10"]
    m_hb = measure(simulate_harmonic(params, s, 1500.0), duration=0.2)
    m_etd = measure(simulate_steady(params, s, 1500.0), duration=0.2)
    rms = np.sqrt(np.mean(m_etd.signal**2))
    assert np.sqrt(np.mean((m_hb.signal - m_etd.signal) ** 2)) < 0.01 * rms
    np.testing.assert_array_equal(m_hb.tach, m_etd.tach)


def test_time_series_are_consistent_with_the_harmonics():
    s = fourier_stiffness({Z: (0.3, 0.0), 1: (0.05, 0.2)})
    r = simulate_harmonic(P, s, 1000.0, samples=4000)
    dt = r.time[0, 1]
    # central differences of x reproduce v, and of v reproduce a
    v_fd = (np.roll(r.x[0], -1, axis=0) - np.roll(r.x[0], 1, axis=0)) / (2 * dt)
    np.testing.assert_allclose(v_fd, r.v[0], atol=2e-3 * np.abs(r.v[0]).max())
    X = np.fft.rfft(r.a[0, :, 0]) / r.samples
    np.testing.assert_allclose(X[:100], r.harmonics("pinion_accel", 99)[0], atol=1e-10
                               * np.abs(X).max())


def test_bad_input_is_a_clear_value_error():
    s = fourier_stiffness({Z: (0.2, 0.0)})
    with pytest.raises(ValueError, match="separation"):
        simulate_harmonic(DynamicsParams(separation=True), s, 1000.0)
    with pytest.raises(ValueError, match="order"):
        simulate_harmonic(P, s, 1000.0, order=0)
    with pytest.raises(ValueError, match="rpm"):
        simulate_harmonic(P, s, -5.0)
    with pytest.raises(ValueError, match="samples"):
        simulate_harmonic(P, s, 1000.0, order=100, samples=50)
    with pytest.raises(ValueError, match="batch"):
        simulate_harmonic(P, [s, s, s], [1000.0, 900.0])
    with pytest.warns(RuntimeWarning, match="GMRES"):
        simulate_harmonic(P, fourier_stiffness({Z: (0.5, 0.0), 1: (0.2, 0.0)}), 1000.0,
                          restart=2, max_restarts=1)
    # a sensor band above the solved band is refused, not silently low-passed
    r = simulate_harmonic(P, s, 1000.0)
    measure(r, fs=25600.0, duration=0.1)
    with pytest.raises(ValueError, match="larger band"):
        measure(r, fs=51200.0, duration=0.1)
    measure(simulate_harmonic(P, s, 1000.0, band=25600.0), fs=51200.0, duration=0.1)


# ------------------------------------------------------------------ slow: solve_ivp reference


@pytest.mark.slow
@pytest.mark.parametrize("rpm", [800.0, 1000.0, 1500.0])
@pytest.mark.parametrize("case", ["healthy", "crack50_10"])
def test_matches_solve_ivp_reference_and_etd(paper_curves, rpm, case):
    pair, curves = paper_curves
    params = DynamicsParams.from_pair(pair)
    s = curves[case]
    hb = simulate_harmonic(params, s, rpm, 10.0)
    etd = simulate_steady(params, s, rpm, 10.0)
    # The reference's harmonics come from its samples (SteadyResponse.harmonics:
    # DFT of the mesh deflection, which has kinks); on the integrator's grid that
    # aliasing reaches ~0.7 % on the smallest sidebands, so sample it 4× finer
    # (dense output; the solve_ivp steps are the same).
    ref = reference_steady(params, s, rpm, 10.0, steps=4 * etd.samples, rtol=1e-9)
    assert family_dev(hb, ref, case == "healthy") < 0.01
    assert family_dev(hb, etd, case == "healthy") < 0.01


@pytest.mark.parametrize("K", [7, 300, 1000])
def test_the_lean_fixed_point_map_gives_the_operator_s_bits(K):
    """excitation_harmonics' fixed-point map (kept buffers, numpy.fft's ``out``) is
    ``h · op.convolve`` bit for bit, on any rows and with its buffers reused: a second
    application leaves the first's result as it was."""
    from synth.fast_len import next_fast_len
    from synth.harmonic_balance import BalanceOperator, _lean_fixed_point

    rng = np.random.default_rng(K)
    N = next_fast_len(4 * K + 2, real=True)
    scenarios = 3

    def cplx(*shape):
        return rng.standard_normal(shape) + 1j * rng.standard_normal(shape)

    owner = np.array([0, 1, 2, 0, 2])
    op = BalanceOperator(rng.standard_normal((scenarios, N)), cplx(scenarios, K + 1),
                         cplx(scenarios, K + 1), K, N, owner=owner)
    apply = _lean_fixed_point(op, op.h)
    for rows in (np.arange(5), np.array([1, 3]), np.array([4]), np.array([1, 3])):
        d = cplx(rows.size, K + 1)
        got = apply(d, rows)
        kept = got.copy()
        want = op.h[owner[rows]] * op.convolve(d, rows)
        np.testing.assert_array_equal(got, want)
        apply(cplx(rows.size, K + 1), rows)
        np.testing.assert_array_equal(got, kept)
