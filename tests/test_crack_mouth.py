"""Crack-mouth compliance (synth.crack_mouth): closed forms, quadrature, limits and FE."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from synth.crack import Crack, place_crack
from synth.crack_mouth import (
    crack_geometry_near_mouth,
    crack_mouth_compliance,
    edge_crack_weight,
    flamant_stress,
    mouth_compliance,
    near_field_sif,
)
from synth.kinematics import load_point
from synth.params import Material, paper_pair
from synth.profile import tooth_profile

PAIR = paper_pair()
PROF = tooth_profile(PAIR.pinion)


def test_weight_function_gives_the_edge_crack_factor_for_uniform_faces():
    """Uniform crack-face traction: K = 1.1215 σ √(πa) (Tada et al., edge crack in a half-plane)."""
    a = 1e-3
    integral, _ = quad(lambda s: edge_crack_weight(s / a), 0, a, limit=200)
    k = 2 / math.sqrt(math.pi * a) * integral
    assert k / math.sqrt(math.pi * a) == pytest.approx(1.1215, rel=2e-3)


def test_flamant_field_balances_the_load_and_leaves_the_surface_free():
    # resultant of the tractions on a half circle of radius R around the load = −1 N/m
    r = 2e-3
    th = np.linspace(-math.pi / 2, math.pi / 2, 4001)
    x, z = r * np.sin(th), r * np.cos(th)
    sx, sz, txz = flamant_stress(x, z)
    nx, nz = np.sin(th), np.cos(th)
    fx = np.trapezoid(sx * nx + txz * nz, th) * r
    fz = np.trapezoid(txz * nx + sz * nz, th) * r
    assert fz == pytest.approx(-1.0, rel=1e-6)
    assert abs(fx) < 1e-9
    sx0, sz0, t0 = flamant_stress(np.array([1e-3, -2e-3]), 0.0)
    assert np.all(sz0 == 0) and np.all(t0 == 0)


def _traction(d, psi, s, mode):
    sx, sz, txz = flamant_stress(d + s * math.sin(psi), s * math.cos(psi))
    c, n = (math.sin(psi), math.cos(psi)), (math.cos(psi), -math.sin(psi))
    sig = np.array([[sx, txz], [txz, sz]], dtype=float)
    first = n if mode == 1 else c
    return float(np.array(first) @ sig @ np.array(n))


@pytest.mark.parametrize("d, a, psi", [(0.03e-3, 1.7e-3, 0.04), (0.13e-3, 1.5e-3, 0.04),
                                       (0.5e-3, 1.0e-3, 0.4), (2e-3, 0.3e-3, -0.2)])
def test_stress_intensity_factors_match_adaptive_quadrature(d, a, psi):
    k1, k2 = near_field_sif(d, a, psi)
    ref = []
    for mode in (1, 2):
        # s = a sin t takes the weight's 1/√(1 − (s/a)²) end singularity out
        val, _ = quad(lambda t, m=mode: _traction(d, psi, a * math.sin(t), m)
                      * (1.3 - 0.3 * math.sin(t) ** 1.25) * a, 0, math.pi / 2, limit=400,
                      epsabs=0, epsrel=1e-11)
        ref.append(2 / math.sqrt(math.pi * a) * val)
    assert float(k1) == pytest.approx(ref[0], rel=1e-6)
    assert float(k2) == pytest.approx(ref[1], rel=1e-6)


@pytest.mark.parametrize("d", [0.03e-3, 0.2e-3, 3e-3])
def test_compliance_matches_nested_quadrature_and_scales_with_modulus(d):
    a, psi = 1.2e-3, 0.05
    e_beam, w = 206e9, 16e-3

    def energy(ap):
        k1, k2 = near_field_sif(d, ap, psi)
        return max(float(k1), 0.0) ** 2 + float(k2) ** 2

    ref = 2 / (e_beam * w) * quad(energy, 0, a, points=[min(2 * d, a)], limit=200,
                                  epsrel=1e-10)[0]
    got = mouth_compliance(d, a, psi, e_beam, w)[0]
    assert got == pytest.approx(ref, rel=1e-6, abs=0)
    assert mouth_compliance(d, a, psi, 2 * e_beam, w)[0] == pytest.approx(got / 2, rel=1e-12, abs=0)


def test_limits_no_crack_far_load_and_growth_with_length():
    e_beam, w = 206e9, 16e-3
    assert mouth_compliance(0.2e-3, 0.0, 0.0, e_beam, w)[0] == 0.0
    near = mouth_compliance(0.2e-3, 1e-3, 0.0, e_beam, w)[0]
    far = mouth_compliance(20e-3, 1e-3, 0.0, e_beam, w)[0]
    assert far < 1e-3 * near
    lengths = np.linspace(0.1e-3, 2e-3, 8)
    c = [mouth_compliance(0.3e-3, a, 0.1, e_beam, w)[0] for a in lengths]
    assert np.all(np.diff(c) > 0)
    d = np.linspace(0.1e-3, 3e-3, 12)
    assert np.all(np.diff(mouth_compliance(d, 1e-3, 0.1, e_beam, w)) < 0)
    with pytest.raises(ValueError, match="d > 0"):
        mouth_compliance(np.array([0.0, 1e-4]), 1e-3, 0.0, e_beam, w)


def test_plane_strain_tooth_uses_the_plane_strain_modulus():
    """ΔC_m ∝ 1/E′: a plane-strain tooth's term is (1 − ν²) × the plane-stress one, and it
    scales as 1/W with the face width."""
    roll = np.array([PAIR.start_of_contact_roll, PAIR.start_of_contact_roll + 1e-3])

    def term(**gear):
        pinion = paper_pair(**gear).pinion
        prof = tooth_profile(pinion)
        return crack_mouth_compliance(place_crack(prof, Crack(40, 10)), load_point(pinion, roll))

    stress = term(material=Material(plane="stress"))
    strain = term(material=Material(plane="strain"))
    assert np.allclose(strain / stress, 1 - 0.3 ** 2, rtol=1e-12, atol=0)
    assert np.allclose(term(face_width=20e-3) / stress, 0.5, rtol=1e-12, atol=0)


def test_geometry_lean_is_the_crack_angle_from_the_flank_normal():
    roll = np.array([PAIR.start_of_contact_roll, PAIR.end_of_contact_roll - 1e-4])
    lp = load_point(PAIR.pinion, roll)
    # the flank's inclination to the u axis just above the form point, by differences
    fu, fy = PROF.flank_points(400)
    k = int(np.searchsorted(fu, PROF.form_point[0]))
    incline = math.degrees(math.atan2(-(fy[k + 1] - fy[k]), fu[k + 1] - fu[k]))
    for angle in (10, 20, 30):
        geom = place_crack(PROF, Crack(40, angle))
        d, a, lean = crack_geometry_near_mouth(geom, lp.u, lp.h)
        assert a == pytest.approx(geom.depth, rel=1e-12)
        assert d[0] == pytest.approx(math.hypot(lp.u[0] - geom.start_point[0],
                                                lp.h[0] - geom.start_point[1]), rel=1e-12)
        # ν is measured from the y axis, ψ from the flank's inward normal, which the
        # flank's inclination turns towards the root: ψ = ν − inclination
        assert math.degrees(lean[0]) == pytest.approx(angle - incline, abs=0.1)
        assert lean[1] == pytest.approx(lean[0], abs=1e-12)


def test_closed_form_matches_the_fe_local_part_near_the_mouth():
    """FE: compliance minus its plane-section part (synth.fe.tooth), cracked − healthy.

    The local part of the FE crack compliance at the first two contact points
    of a 10° crack (loads 0.13 and 0.27 mm above the mouth) against the
    closed form, which has no FE input: measured 0–13 % apart (20 % and 40 %
    cracks).  For steeper cracks the closed form is high (up to × 1.8 at 30°,
    README), which the calibrated θ absorbs.
    """
    from synth.fe.tooth import Body, gear_tooth_compliance

    roll = np.array([PAIR.start_of_contact_roll + 0.02e-3, PAIR.start_of_contact_roll + 0.6e-3])
    body = Body.rigid()
    healthy = gear_tooth_compliance(PAIR.pinion, roll, body=body)
    lp = load_point(PAIR.pinion, roll)
    for level in (20, 40):
        crack = Crack(level, 10)
        fe = gear_tooth_compliance(PAIR.pinion, roll, crack=crack, body=body)
        local_fe = fe.indentation - healthy.indentation
        closed = crack_mouth_compliance(place_crack(PROF, crack), lp)
        assert np.all(np.abs(closed / local_fe - 1) < 0.15), (level, closed / local_fe)


def test_a_load_at_the_mouth_is_taken_at_the_minimum_distance():
    """A pair whose contact starts at the crack's mouth must not fail or blow up."""
    from types import SimpleNamespace

    from synth.crack_mouth import MIN_LOAD_DISTANCE

    geom = place_crack(PROF, Crack(40, 10))
    us, ys = geom.start_point
    at_mouth = SimpleNamespace(u=np.array([us, us + 1e-6]), h=np.array([ys, ys]))
    c = crack_mouth_compliance(geom, at_mouth)
    d, a, lean = crack_geometry_near_mouth(geom, np.array([us + 1e-5]), np.array([ys]))
    ref = mouth_compliance(MIN_LOAD_DISTANCE, a, lean[0], PAIR.pinion.material.beam_modulus,
                           PAIR.pinion.face_width)[0]
    assert np.all(np.isfinite(c)) and c[0] == pytest.approx(ref, rel=1e-12, abs=0)
    assert c[1] == pytest.approx(ref, rel=1e-12, abs=0)


@pytest.mark.parametrize("d_over_a", [0.1, 0.3, 1.0])
def test_closed_form_matches_fe_of_its_own_half_plane_problem(d_over_a):
    """Edge crack normal to a half-plane's surface, load at d: the closed form's own
    problem, solved by FE (synth.fe.half_plane, discretisation and domain checked in the
    next test).  Measured within 0.5 %."""
    from synth.fe.half_plane import edge_crack_near_load_fe

    a, mat = 1e-3, Material()
    d = d_over_a * a
    fe = edge_crack_near_load_fe(d, a, 0.0, material=mat)
    closed = mouth_compliance(d, a, 0.0, mat.beam_modulus, 1.0)[0]
    assert closed == pytest.approx(fe, rel=0.02, abs=0)


def test_half_plane_fe_is_converged_and_the_domain_large_enough():
    """Measured: 0.05 % for half the element size, 0.01 % for twice the block, 0.1 % for
    half the patch."""
    from synth.fe.half_plane import edge_crack_near_load_fe

    a, d = 1e-3, 0.3e-3
    base = edge_crack_near_load_fe(d, a)
    assert edge_crack_near_load_fe(d, a, refine=0.5) == pytest.approx(base, rel=3e-3, abs=0)
    assert edge_crack_near_load_fe(d, a, domain=60) == pytest.approx(base, rel=3e-3, abs=0)
    assert edge_crack_near_load_fe(d, a, patch_half_width=a / 80) == pytest.approx(base,
                                                                                   rel=5e-3, abs=0)


def test_half_plane_fe_lean_and_free_faces():
    """A leaning crack: the closed form (weight function of a normal crack) is high by
    7-14 % (measured); free faces interpenetrate and double the FE value, which is why
    the closed form keeps only sliding for a closed crack."""
    from synth.fe.half_plane import edge_crack_near_load_fe

    a, mat, d, lean = 1e-3, Material(), 0.3e-3, math.radians(20)
    fe = edge_crack_near_load_fe(d, a, lean, material=mat)
    closed = mouth_compliance(d, a, lean, mat.beam_modulus, 1.0)[0]
    assert 1.0 < closed / fe < 1.2
    free = edge_crack_near_load_fe(d, a, 0.0, material=mat, crack_faces="free")
    contact = edge_crack_near_load_fe(d, a, 0.0, material=mat)
    assert free > 1.5 * contact
    with pytest.raises(ValueError, match="distance"):
        edge_crack_near_load_fe(1e-6, a)
