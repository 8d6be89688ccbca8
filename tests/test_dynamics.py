"""6-DOF gear dynamics (synth.dynamics): balance laws, limits, spectra, solver agreement.

The TVMS here is synthetic (independent of synth.tvms): a rectangular
double/single-contact wave of period 2π/36 with levels 2.6e8 / 1.6e8 N/m, and
a "crack" as a stiffness dip while tooth 0 is engaged (its two mesh periods).
"""

import math

import numpy as np
import pytest

from synth.dynamics import (
    DynamicsParams,
    external_force,
    mass_matrix,
    mesh_vector,
    reference_steady,
    rigid_mode,
    settle_time,
    simulate_steady,
    solve_reference,
    static_state,
)
from synth.mesh_input import PeriodicStiffness
from synth.params import paper_pair

TWO_PI = 2 * math.pi
Z = 36
PER = 100                                      # TVMS samples per mesh period
EPS = 1.693                                    # contact ratio of the paper pair
P = DynamicsParams()


def tvms(dip=0.0, per=PER):
    """Rectangular TVMS; ``dip`` = relative stiffness loss while tooth 0 is engaged."""
    a = TWO_PI * np.arange(Z * per) / (Z * per)
    # integer positions, so that every mesh period is bit-identical
    k = np.where(np.arange(Z * per) % per < round((EPS - 1.0) * per), 2.6e8, 1.6e8)
    # tooth 0 enters at angle 0 (double contact), then carries the single zone of
    # period 0 and leaves during the double zone of period 1
    k[: per] *= 1.0 - dip
    k[per: per + int(round((EPS - 1.0) * per))] *= 1.0 - 0.5 * dip
    return PeriodicStiffness(a, k)


def spectrum(signal):
    """One-sided amplitude spectrum of whole revolutions: bin j is j × f_r."""
    n = signal.shape[-1]
    return 2 * np.abs(np.fft.rfft(signal, axis=-1)) / n


def family(spec, harmonics=range(1, 11), sidebands=3):
    """Bins of the mesh harmonics N (bin 36N) and their ±n shaft sidebands (one revolution)."""
    return np.array([[36 * N + s for s in range(-sidebands, sidebands + 1)] for N in harmonics])


# --------------------------------------------------------------------------- parameters


def test_table3_defaults_and_pair_radii():
    assert P.pinion_mass == 0.2327 and P.motor_inertia == 0.0021 and P.load_inertia == 0.0105
    assert P.pinion_inertia == 9.6454e-5 and P.coupling_damping == 5e5
    assert P.pinion_base_radius == pytest.approx(25.372e-3, rel=1e-4)  # docs/physics.md §2.2
    p = DynamicsParams.from_pair(paper_pair(module=2e-3))
    assert p.pinion_base_radius == pytest.approx(36 * 2e-3 / 2 * math.cos(math.radians(20)))


@pytest.mark.parametrize("field, value", [("pinion_mass", 0.0), ("coupling_damping", -1.0),
                                          ("mesh_damping_coef", float("nan")),
                                          ("pinion_teeth", 3.5), ("separation", "yes")])
def test_params_validate_and_name_the_field(field, value):
    with pytest.raises(ValueError, match=field):
        DynamicsParams(**{field: value})


@pytest.mark.parametrize("rpm, torque", [(0.0, 10.0), (-100.0, 10.0), (float("nan"), 10.0),
                                         (1000.0, 0.0), ("fast", 10.0)])
def test_bad_operating_point_is_a_value_error(rpm, torque):
    with pytest.raises(ValueError, match="rpm|torque"):
        simulate_steady(P, tvms(), rpm, torque, steps=3600)


# --------------------------------------------------------------------------- statics


def test_static_state_gives_mesh_force_T_over_rb_and_coupling_windup_T_over_kc():
    # Closed form of the statics: pinion-side balance F = T/r_b1, bearings y = ±F/k_b.
    k = 2.1e8
    x = static_state(P, 10.0, k)
    g = mesh_vector(P)
    F = 10.0 / P.pinion_base_radius
    assert k * (g @ x) == pytest.approx(F, rel=1e-12)
    assert x[0] == pytest.approx(F / P.bearing_stiffness, rel=1e-12, abs=0)
    assert x[1] == pytest.approx(-F / P.bearing_stiffness, rel=1e-12, abs=0)
    assert x[4] - x[2] == pytest.approx(10.0 / P.coupling_stiffness, rel=1e-12)
    assert rigid_mode(P) @ x == pytest.approx(0.0, abs=1e-15)
    # with a static transmission error e the mesh still carries F = k(δ − e) = T/r_b1,
    # so the deflection grows by e (docstring of static_state)
    e = 3e-6
    xe = static_state(P, 10.0, k, error=e)
    assert k * (g @ xe - e) == pytest.approx(F, rel=1e-9)
    assert g @ xe - g @ x == pytest.approx(e, rel=1e-9, abs=0)


def test_gear_ratio_other_than_one():
    p = DynamicsParams(gear_base_radius=2 * P.pinion_base_radius, gear_inertia=8 * P.gear_inertia)
    f = external_force(p, 10.0)
    assert f[5] == pytest.approx(-20.0)                   # T_b = T_m r_b2 / r_b1
    assert rigid_mode(p) @ f == pytest.approx(0.0, abs=1e-12)
    r = simulate_steady(p, tvms(), 1000.0, 10.0, steps=3600)
    F = r.mesh_force[0]
    assert F.mean() == pytest.approx(10.0 / p.pinion_base_radius, rel=1e-3)


def test_settle_time_rule_uses_the_slowest_excited_mode():
    # The bearing relaxation k_b/c_b = 364 1/s is the slowest mode above 1 1/s.
    t = settle_time(P, 2.1e8, tol=1e-6)
    assert t == pytest.approx(math.log(1e6) / (P.bearing_stiffness / P.bearing_damping), rel=0.02)


# --------------------------------------------------------------------------- balance laws


@pytest.fixture(scope="module")
def reference_run():
    """solve_ivp with the balance quadratures over three mesh periods, cracked TVMS, 1000 rpm."""
    s = tvms(dip=0.3)
    t_end = 3 / 600.0
    t_eval = np.linspace(0.0, t_end, 301)
    sol = solve_reference(P, s, 1000.0, 10.0, t_end, t_eval=t_eval, quadratures=True,
                          rtol=1e-10)
    return s, sol


def test_linear_momentum_balance_newton_third_law(reference_run):
    # d/dt (m1 ẏ1 + m2 ẏ2) = −(bearing forces): the mesh forces cancel.  With the
    # printed Eq. (31) (+F on the gear too) the balance would be off by 2∫F dt.
    _, sol = reference_run
    v = sol.y[6:12]
    p_lin = P.pinion_mass * v[0] + P.gear_mass * v[1]
    impulse = sol.y[12]
    mesh_impulse = 10.0 / P.pinion_base_radius * sol.t[-1]      # ∫F dt scale
    err = np.abs(p_lin - p_lin[0] + impulse)
    assert err.max() < 1e-6 * mesh_impulse


def test_angular_momentum_of_the_train_is_conserved(reference_run):
    # Generalised momentum along the free rotation: vᵀ M ẋ changes by the net
    # external torque (T_m/r_b1 − T_b/r_b2 = 0), for any mesh force.
    _, sol = reference_run
    L = rigid_mode(P) @ (np.diag(mass_matrix(P))[:, None] * sol.y[6:12])
    scale = P.motor_inertia * np.abs(sol.y[10]).max() / P.pinion_base_radius
    assert np.abs(L - L[0]).max() < 1e-6 * scale


def test_energy_balance_with_parametric_work(reference_run):
    # E(t) − E(0) = W_ext − D + ∫ ½ k̇ δ² dt, E = kinetic + bearing + coupling + ½ k δ².
    s, sol = reference_run
    x, v = sol.y[:6], sol.y[6:12]
    m = np.diag(mass_matrix(P))
    kin = 0.5 * np.sum(m[:, None] * v**2, axis=0)
    kb, kc = P.bearing_stiffness, P.coupling_stiffness
    pot = 0.5 * kb * (x[0] ** 2 + x[1] ** 2) + 0.5 * kc * ((x[4] - x[2]) ** 2 + (x[3] - x[5]) ** 2)
    k = s(TWO_PI * 1000 / 60 * sol.t)
    delta = mesh_vector(P) @ x
    mesh = 0.5 * k * delta**2
    E = kin + pot + mesh
    work, diss, param = sol.y[13], sol.y[14], sol.y[15]
    residual = (E - E[0]) - (work - diss + param)
    assert np.abs(param).max() > 1e-3 * np.abs(work).max()     # the term matters
    assert np.abs(residual).max() < 1e-6 * max(np.abs(work).max(), diss.max())


def test_production_solver_keeps_the_train_momentum_at_zero():
    # Runge–Kutta methods preserve linear invariants exactly: from rest, vᵀMẋ = 0.
    r = simulate_steady(P, tvms(0.3), 1000.0, 10.0, steps=3600)
    L = (r.v * np.diag(mass_matrix(P))) @ rigid_mode(P)
    scale = P.motor_inertia * np.abs(r.v[..., 4]).max() / P.pinion_base_radius
    assert np.abs(L).max() < 1e-9 * scale


# --------------------------------------------------------------------------- limits


def test_quasi_static_limit_mesh_deflection_is_F_over_k():
    # At 0.1 rpm a mesh period lasts 17 s against modal times below 3 ms: δ = (T/r_b1)/k(θ)
    # at every angle.  The residual bound: lag of the stiff modes behind the moving
    # equilibrium, ~ (Δk/k)/(h σ_min) with h σ_min ≈ 6e3 for the 2π/3600 step.
    s = tvms(dip=0.3)
    r = simulate_steady(P, s, 0.1, 10.0, steps=3600)
    expected = 10.0 / (P.pinion_base_radius * s.stiffness)
    np.testing.assert_allclose(r.mesh_deflection[0], expected, rtol=1e-4)


def test_healthy_spectrum_has_only_mesh_harmonics():
    # transient settled far below the floor the test looks at
    r = simulate_steady(P, tvms(), 1000.0, 10.0, steps=3600, settle_tol=1e-10)
    assert r.periodicity[0] < 1e-7
    spec = 2 * np.abs(r.harmonics("pinion_accel")[0, 1:])
    bins = np.arange(1, spec.size + 1)
    mesh = spec[bins % Z == 0]
    other = spec[bins % Z != 0]
    assert other.max() < 1e-9 * mesh.max()


def test_crack_sidebands_rise_monotonically_with_crack_level():
    levels = [0.0, 10.0, 20.0, 40.0, 50.0]
    curves = [tvms(dip=0.4 * lv / 50.0) for lv in levels]
    r = simulate_steady(P, curves, 1000.0, 10.0, steps=7200)
    spec = spectrum(r.a[..., 0])
    fam = family(spec)
    side = np.delete(fam, 3, axis=1).ravel()
    energy = np.sum(spec[:, side] ** 2, axis=1)
    assert energy[0] < 1e-15 * np.sum(spec[0, fam[:, 3]] ** 2)   # healthy: none
    assert np.all(np.diff(energy) > 0)


def test_once_per_revolution_impulse_in_the_time_signal():
    # The crack's signature is localised: the residual (cracked − healthy) peaks
    # while tooth 0 is engaged or within a few modal decay times after it.
    r = simulate_steady(P, [tvms(), tvms(0.4)], 1000.0, 10.0, steps=7200)
    res = r.a[1, :, 0] - r.a[0, :, 0]
    angle = TWO_PI * np.arange(res.size) / res.size
    peak = angle[np.argmax(np.abs(res))]
    assert peak < 2 * TWO_PI / Z + 0.005 * TWO_PI * 1000 / 60       # + 5 ms
    # second half-revolution, up to the TVMS sample before tooth 0 re-enters
    # (the interpolated stiffness ramps into the dip over that last sample)
    late = (angle > TWO_PI / 2) & (angle < TWO_PI * (1 - 1 / (Z * PER)))
    assert np.abs(res).max() > 100 * np.abs(res[late]).max()


def test_tooth_separation_never_pulls_and_changes_nothing_when_in_contact():
    a = TWO_PI * np.arange(Z * PER) / (Z * PER)
    strong = PeriodicStiffness(a, np.where(np.arange(a.size) % PER < PER // 2, 3.0e8, 0.6e8))
    sep = DynamicsParams(separation=True)
    with pytest.warns(RuntimeWarning, match="not periodic"):
        # separating at 1500 rpm is not periodic with the revolution: warned
        r = simulate_steady(sep, strong, 1500.0, 10.0, steps=7200)
    lost = r.mesh_deflection[0] <= 0
    assert lost.mean() > 0.1                                   # it does separate
    assert r.mesh_force.min() >= 0.0
    assert np.all(r.mesh_force[0][lost] == 0.0)
    # Healthy paper-like case: the force stays compressive without the
    # separation model, so switching it on changes nothing.
    a0 = simulate_steady(P, tvms(), 1000.0, 10.0, steps=3600, method="sdirk2")
    assert a0.mesh_force.min() > 0.0
    a1 = simulate_steady(sep, tvms(), 1000.0, 10.0, steps=3600)     # auto: SDIRK2
    np.testing.assert_array_equal(a1.a, a0.a)


# --------------------------------------------------------------------------- solvers


def test_production_matches_reference_on_one_healthy_mesh_period():
    # Healthy steady state is periodic with the mesh period: start solve_ivp from
    # the production's steady state and compare the first 10 mesh harmonics.
    s = tvms()
    r = simulate_steady(P, s, 1000.0, 10.0)
    n = r.time.shape[1] // Z
    t_eval = r.time[0, : n + 1]
    z0 = np.concatenate([r.x[0, 0], r.v[0, 0]])
    sol = solve_reference(P, s, 1000.0, 10.0, t_eval[-1], t_eval=t_eval, z0=z0, rtol=1e-10)
    from synth.dynamics import acceleration
    k = s(TWO_PI * 1000 / 60 * t_eval[:-1])
    a_ref = acceleration(P, k, sol.y[:6, :-1].T, sol.y[6:, :-1].T, 10.0)[:, 0]
    a_prod = r.a[0, :n, 0]
    A_ref, A_prod = spectrum(a_ref)[1:11], spectrum(a_prod)[1:11]
    np.testing.assert_allclose(A_prod, A_ref, rtol=0.01)


def test_production_matches_reference_with_crack_short():
    # Default-suite version of the slow study: 1500 rpm (shortest revolution),
    # cracked, steady state by both solvers, 10 mesh harmonics ± 3 sidebands.
    # The reference starts from the production's steady state at angle 0: if
    # that is not the steady orbit, the reference drifts away from it.
    s = tvms(dip=0.4, per=50)
    r = simulate_steady(P, s, 1500.0, 10.0)                   # default step choice
    n = r.time.shape[1]
    start = np.concatenate([r.x[0, 0], r.v[0, 0]])
    ref = reference_steady(P, s, 1500.0, 10.0, steps=n, rtol=1e-7, start=start)
    from synth.sensor import mesh_sidebands

    A, B = mesh_sidebands(r)["amp"], mesh_sidebands(ref)["amp"]
    dev = np.abs(A / B - 1)
    assert dev.max() < 0.01, dev.max()


# ------------------------------------------------------------------ ETD and exact harmonics


def test_phi_functions_match_their_closed_forms():
    from synth.integrators import phi1_matrix, phi_vectors

    lam = np.array([-3e4, -2.0, 0.0, 1e-3, 0.7])
    b = np.linspace(1.0, 2.0, lam.size)
    E, p1, p2, p3 = phi_vectors(np.diag(lam), b)
    z = lam.astype(complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        f1 = np.where(lam == 0, 1.0, (np.exp(z) - 1) / z).real
        f2 = np.where(lam == 0, 0.5, (np.exp(z) - 1 - z) / z**2).real
        f3 = np.where(lam == 0, 1 / 6, (np.exp(z) - 1 - z - z**2 / 2) / z**3).real
    # tiny |z| suffers cancellation in the closed form; use the series there
    small = np.abs(lam) < 1e-2
    ls = lam[small]
    f2[small] = 1 / 2 + ls / 6 + ls**2 / 24 + ls**3 / 120
    f3[small] = 1 / 6 + ls / 24 + ls**2 / 120 + ls**3 / 720
    np.testing.assert_allclose(np.diag(E), np.exp(lam), rtol=1e-12)
    np.testing.assert_allclose(p1, f1 * b, rtol=1e-9)
    np.testing.assert_allclose(p2, f2 * b, rtol=1e-9)
    np.testing.assert_allclose(p3, f3 * b, rtol=1e-9)
    np.testing.assert_allclose(np.diag(phi1_matrix(np.diag(lam))), f1, rtol=1e-9)


def smooth_tvms(amp=0.3):
    # a trigonometric polynomial, used as a Fourier series: truly band-limited
    # (linear interpolation of its samples would add kinks at every sample)
    a = TWO_PI * np.arange(Z * PER) / (Z * PER)
    k = 2.1e8 * (1 + amp * np.sin(Z * a) + 0.1 * amp * np.cos(2 * Z * a))
    return PeriodicStiffness(a, k, method="fourier", n_terms=2 * 2 * Z + 1)


def test_etd_and_sdirk_agree_on_a_smooth_stiffness():
    # Two independent integrators; on a smooth TVMS the only error is the time step.
    s = smooth_tvms()
    e = simulate_steady(P, s, 1000.0, 10.0, method="etdrk4", steps=7200)
    d = simulate_steady(P, s, 1000.0, 10.0, method="sdirk2", steps=28800)
    he, hd = e.harmonics("pinion_accel", 400)[0], d.harmonics("pinion_accel", 400)[0]
    lines = (np.arange(401) % Z == 0) & (np.abs(hd) > 1e-3 * np.abs(hd).max())
    assert lines.sum() >= 5
    # measured errors against ETD at 28800 steps/rev: ETD(7200) 4e-4, SDIRK2(28800) 5e-4
    np.testing.assert_allclose(np.abs(he[lines]), np.abs(hd[lines]), rtol=2e-3)


def test_exact_harmonics_equal_the_dft_when_nothing_can_alias():
    # A smooth TVMS makes the acceleration band-limited: the DFT of its grid
    # samples is then exact and must equal the convolution-based harmonics.
    r = simulate_steady(P, smooth_tvms(), 1000.0, 10.0, steps=7200)
    X = r.harmonics("pinion_accel", 700)[0]
    D = np.fft.rfft(r.a[0, :, 0])[:701] / r.samples
    np.testing.assert_allclose(X, D, atol=1e-7 * np.abs(D).max())
    F = r.harmonics("mesh_force", 700)[0]
    Df = np.fft.rfft(r.mesh_force[0])[:701] / r.samples
    np.testing.assert_allclose(F, Df, atol=1e-9 * np.abs(Df).max())


def test_piecewise_linearstiffness_coefficients_against_quadrature():
    from synth.dynamics import stiffness_coefficients

    s = tvms(dip=0.4, per=10)
    q = np.array([0, 1, 36, 37, 359, 360, 361, 1000, -36])
    fine = TWO_PI * (np.arange(360 * 200) + 0.5) / (360 * 200)      # midpoint rule
    k = s(fine)
    quad = np.array([np.mean(k * np.exp(-1j * m * fine)) for m in q])
    np.testing.assert_allclose(stiffness_coefficients(s, q), quad,
                               atol=1e-6 * abs(quad[0]))


def test_default_grid_harmonics_converge_to_a_fine_reference():
    # The default ETD grid with exact harmonics against a 2x finer SDIRK2 run
    # (independent method and grid), harsh cracked rectangular TVMS: within 1 %.
    s = tvms(dip=0.4)
    e = simulate_steady(P, s, 1500.0, 10.0)
    from synth.sensor import mesh_sidebands

    fine = simulate_steady(P, s, 1500.0, 10.0, method="sdirk2", steps=2 * e.samples)
    A, B = mesh_sidebands(e)["amp"], mesh_sidebands(fine)["amp"]
    assert np.abs(A / B - 1).max() < 0.01


def test_explicit_equations_equal_the_matrix_form():
    # acceleration() is written out per coordinate; check it against
    # M⁻¹ (f − C0 ẋ − K0 x − g F) assembled from the matrices.
    from synth.dynamics import acceleration, damping_matrix, mesh_force, stiffness_matrix

    rng = np.random.default_rng(5)
    p = DynamicsParams(gear_base_radius=1.3 * P.pinion_base_radius)
    x = rng.normal(size=(4, 6)) * 1e-5
    v = rng.normal(size=(4, 6)) * 1e-2
    k = rng.uniform(1e8, 3e8, 4)
    F = mesh_force(p, k, x, v)
    rhs = (external_force(p, 7.0) - v @ damping_matrix(p).T - x @ stiffness_matrix(p).T
           - F[:, None] * mesh_vector(p))
    np.testing.assert_allclose(acceleration(p, k, x, v, 7.0), rhs / np.diag(mass_matrix(p)),
                               rtol=1e-12, atol=1e-12 * np.abs(rhs).max())


def test_the_default_pair_and_its_rig_are_built_once_and_equal_a_fresh_build():
    """paper_pair() and DynamicsParams.from_pair(pair) without overrides return one shared
    (frozen) instance each, equal to what a build with the same values gives; overrides
    still build anew."""
    from synth.dynamics import DynamicsParams
    from synth.params import PAPER_BORE_RADIUS, Gear, GearPair, paper_pair

    kw = {"teeth": 36, "module": 1.5e-3, "face_width": 10e-3, "bore_radius": PAPER_BORE_RADIUS}
    pair = paper_pair()
    assert pair is paper_pair() and pair == GearPair(Gear(**kw), Gear(**kw))
    assert paper_pair(face_width=20e-3).pinion.face_width == 20e-3
    rig = DynamicsParams.from_pair(pair)
    assert rig is DynamicsParams.from_pair(pair)
    assert rig == DynamicsParams(pinion_base_radius=pair.pinion.base_radius,
                                 gear_base_radius=pair.gear.base_radius, pinion_teeth=36)
    assert DynamicsParams.from_pair(pair, pinion_mass=1.0).pinion_mass == 1.0
