"""Potential-energy tooth compliance against independent formulas and a second quadrature."""

import math
from dataclasses import dataclass

import numpy as np
import pytest
from scipy.integrate import quad

from synth.crack import Crack, place_crack
from synth.kinematics import LoadPoint, load_point
from synth.params import Gear, Material, paper_pair
from synth.profile import ToothProfile, generated_profile, tian_profile
from synth.stiffness import (
    axial_compliance,
    bending_compliance,
    hertz_deflection_coefficient,
    hertz_stiffness_constant,
    hertz_stiffness_load_dependent,
    section_integrals,
    shear_compliance,
    tooth_compliance,
    tooth_on_body_compliance,
)


def tian_closed_form(gear: Gear, alpha1: float) -> tuple[float, float, float]:
    """Tian (2004) / Wu et al. (2008) angle integrals, written from the papers' formulas.

    Contact at load angle α1, half tooth angle on the base circle α2, tooth
    clamped on the base circle, L = face width:

    1/k_b = ∫_{-α1}^{α2} 3{1 + cos α1[(α2 − α) sin α − cos α]}² (α2 − α) cos α
            / (2 E L [sin α + (α2 − α) cos α]³) dα
    1/k_s = ∫ 1.2 (1 + ν)(α2 − α) cos α cos² α1 / (E L [sin α + (α2 − α) cos α]) dα
    1/k_a = ∫ (α2 − α) cos α sin² α1 / (2 E L [sin α + (α2 − α) cos α]) dα
    """
    e, nu, w = gear.material.youngs_modulus, gear.material.poisson_ratio, gear.face_width
    a2 = math.pi / (2 * gear.teeth) + math.tan(gear.pressure_angle) - gear.pressure_angle

    def den(a):
        return math.sin(a) + (a2 - a) * math.cos(a)

    def kb(a):
        return 3 * (1 + math.cos(alpha1) * ((a2 - a) * math.sin(a) - math.cos(a))) ** 2 * (
            a2 - a) * math.cos(a) / (2 * e * w * den(a) ** 3)

    def ks(a):
        return 1.2 * (1 + nu) * (a2 - a) * math.cos(a) * math.cos(alpha1) ** 2 / (e * w * den(a))

    def ka(a):
        return (a2 - a) * math.cos(a) * math.sin(alpha1) ** 2 / (2 * e * w * den(a))

    opts = {"epsabs": 0, "epsrel": 1e-13, "limit": 200}
    return tuple(quad(f, -alpha1, a2, **opts)[0] for f in (kb, ks, ka))


def test_tian_variant_equals_tian_closed_form():
    pair = paper_pair()
    gear = pair.pinion
    prof = tian_profile(gear)
    roll = np.linspace(pair.start_of_contact_roll, pair.end_of_contact_roll, 25)
    lp = load_point(gear, roll)
    c = tooth_compliance(prof, lp)
    ref = np.array([tian_closed_form(gear, a) for a in lp.load_angle])
    assert np.allclose(c.bending, ref[:, 0], rtol=1e-6, atol=0)
    assert np.allclose(c.shear, ref[:, 1], rtol=1e-6, atol=0)
    assert np.allclose(c.axial, ref[:, 2], rtol=1e-6, atol=0)


@dataclass(frozen=True)
class _FlatFlank:
    """A constant-thickness 'tooth' flank y = h0 for u in [p0, p1] (test geometry)."""

    h0: float
    p0: float
    p1: float
    name: str = "flat"

    def point(self, p):
        p = np.asarray(p, float)
        return p, np.full_like(p, self.h0)

    def tangent(self, p):
        p = np.asarray(p, float)
        return np.ones_like(p), np.zeros_like(p)


def test_constant_thickness_tooth_is_a_timoshenko_cantilever():
    """l³/(3EI) + 1.2 l/(GA) for a tip load across the beam; plus the closed form of the
    inclined load (moment arm (l − u) cos α − h sin α, axial l sin²α/(EA))."""
    gear = Gear(36, 1.5e-3, face_width=10e-3)
    h0, length, u0 = 1.5e-3, 4e-3, 20e-3
    prof = ToothProfile(gear, (_FlatFlank(h0, u0, u0 + length),), "flat", "root")
    e, g, w = 206e9, 206e9 / 2.6, 10e-3
    inertia, area = (2 / 3) * w * h0**3, 2 * w * h0
    tip = LoadPoint(u=np.array([u0 + length]), h=np.array([h0]), load_angle=np.array([0.0]),
                    radius=np.array([np.nan]))
    c = tooth_compliance(prof, tip)
    assert c.bending[0] == pytest.approx(length**3 / (3 * e * inertia), rel=1e-13, abs=0)
    assert c.shear[0] == pytest.approx(1.2 * length / (g * area), rel=1e-13, abs=0)
    assert c.axial[0] == 0.0
    a = 0.3
    inclined = LoadPoint(u=np.array([u0 + length]), h=np.array([h0]), load_angle=np.array([a]),
                         radius=np.array([np.nan]))
    c = tooth_compliance(prof, inclined)
    ca, sa = math.cos(a), math.sin(a)
    bend = (ca**2 * length**3 / 3 - ca * sa * h0 * length**2 + sa**2 * h0**2 * length) / (
        e * inertia)
    assert c.bending[0] == pytest.approx(bend, rel=1e-13, abs=0)
    assert c.shear[0] == pytest.approx(1.2 * ca**2 * length / (g * area), rel=1e-13, abs=0)
    assert c.axial[0] == pytest.approx(sa**2 * length / (e * area), rel=1e-13, abs=0)


def test_plane_strain_uses_reduced_modulus():
    gear_s = Gear(36, 1.5e-3)
    gear_e = Gear(36, 1.5e-3, material=Material(plane="strain"))
    lp = load_point(gear_s, np.array([10e-3]))
    cs = tooth_compliance(generated_profile(gear_s), lp)
    ce = tooth_compliance(generated_profile(gear_e), lp)
    assert ce.bending[0] == pytest.approx(cs.bending[0] * (1 - 0.3**2), rel=1e-12, abs=0)
    assert ce.shear[0] == pytest.approx(cs.shear[0], rel=1e-12, abs=0)


@pytest.mark.parametrize("line", ["straight", "parabolic", "mll"])
@pytest.mark.parametrize("level, angle", [(20, 10), (50, 30), (40, 20)])
def test_quadrature_equals_adaptive_quad_on_u(line, level, angle):
    """Second method: scipy.quad over u with h(u) from the inverse profile map."""
    pair = paper_pair()
    gear = pair.pinion
    prof = generated_profile(gear)
    crack = place_crack(prof, Crack(level, angle, line, theta_deg=35.0))
    lp = load_point(gear, np.array([0.6 * pair.start_of_contact_roll
                                    + 0.4 * pair.end_of_contact_roll]))
    c = tooth_compliance(prof, lp, crack)
    e, g, w = gear.material.youngs_modulus, gear.material.shear_modulus, gear.face_width
    uf, hf, a = lp.u[0], lp.h[0], lp.load_angle[0]

    def section(u):
        h = prof.half_thickness(np.array([u]))
        return h[0], crack.effective_half_width(np.array([u]), h)[0]

    def fb(u):
        h, ee = section(u)
        return (math.cos(a) * (uf - u) - math.sin(a) * hf) ** 2 * 12 / (e * w * (h + ee) ** 3)

    def fs(u):
        h, ee = section(u)
        return 1.2 * math.cos(a) ** 2 / (g * w * (h + ee))

    def fa(u):   # the axial term keeps the healthy area A_0 = 2 W h (docs/physics.md §5.2)
        return math.sin(a) ** 2 / (e * 2 * w * section(u)[0])

    pts = sorted(b for b in list(prof.u_breaks) + crack.breakpoints if prof.clamp_u < b < uf)
    kw = {"points": pts or None, "epsabs": 0, "epsrel": 1e-11, "limit": 400}
    assert c.bending[0] == pytest.approx(quad(fb, prof.clamp_u, uf, **kw)[0], rel=1e-9, abs=0)
    assert c.shear[0] == pytest.approx(quad(fs, prof.clamp_u, uf, **kw)[0], rel=1e-9, abs=0)
    assert c.axial[0] == pytest.approx(quad(fa, prof.clamp_u, uf, **kw)[0], rel=1e-9, abs=0)


def test_section_integrals_are_the_integrals_on_u():
    """Each of the five section integrals against scipy.quad on u (a second method), for a
    cracked tooth at three load points; for the healthy tooth A′ = A_0 (the limiting case)."""
    pair = paper_pair()
    prof = generated_profile(pair.pinion)
    w = pair.pinion.face_width
    crack = place_crack(prof, Crack(40, 20, "mll", theta_deg=20.0))
    lp = load_point(pair.pinion, np.linspace(pair.start_of_contact_roll,
                                             pair.end_of_contact_roll, 3))
    s = section_integrals(prof, lp, crack)

    def section(u):
        h = prof.half_thickness(np.array([u]))
        return h[0], crack.effective_half_width(np.array([u]), h)[0]

    terms = {"m0": lambda u, h, e: 12 / (w * (h + e) ** 3),
             "m1": lambda u, h, e: 12 * (u - prof.clamp_u) / (w * (h + e) ** 3),
             "m2": lambda u, h, e: 12 * (u - prof.clamp_u) ** 2 / (w * (h + e) ** 3),
             "inv_area": lambda u, h, e: 1 / (w * (h + e)),
             "inv_area_healthy": lambda u, h, e: 1 / (2 * w * h)}
    for i, uf in enumerate(lp.u):
        pts = sorted(b for b in list(prof.u_breaks) + crack.breakpoints
                     if prof.clamp_u < b < uf)
        kw = {"points": pts or None, "epsabs": 0, "epsrel": 1e-11, "limit": 400}
        for name, f in terms.items():
            ref = quad(lambda u, f=f: f(u, *section(u)), prof.clamp_u, uf, **kw)[0]
            assert getattr(s, name)[i] == pytest.approx(ref, rel=1e-9), (name, i)
    healthy = section_integrals(prof, lp)
    assert np.allclose(healthy.inv_area, healthy.inv_area_healthy, rtol=1e-13)
    assert np.all(s.inv_area > healthy.inv_area) and np.all(s.m0 > healthy.m0)


def test_tooth_compliance_is_the_sum_of_its_pieces():
    """tooth_compliance composes the pieces; the tooth on its body adds the fillet
    foundation on the elastic body and nothing on the rigid one."""
    from synth.foundation import foundation_compliance

    pair = paper_pair()
    prof = generated_profile(pair.pinion)
    lp = load_point(pair.pinion, np.linspace(pair.start_of_contact_roll,
                                             pair.end_of_contact_roll, 5))
    for crack in (None, place_crack(prof, Crack(30, 25, "parabolic")),
                  place_crack(prof, Crack(30, 25, "mll", theta_deg=15.0, mouth_term=True))):
        s = section_integrals(prof, lp, crack)
        whole = tooth_compliance(prof, lp, crack)
        assert np.array_equal(whole.bending, bending_compliance(prof, lp, s))
        assert np.array_equal(whole.shear, shear_compliance(prof, lp, s))
        assert np.array_equal(whole.axial, axial_compliance(prof, lp, s))
        rigid = tooth_on_body_compliance(prof, lp, crack, body="rigid")
        elastic = tooth_on_body_compliance(prof, lp, crack, body="elastic")
        assert np.array_equal(rigid, whole.total)
        assert np.allclose(elastic - rigid, foundation_compliance(prof, lp), rtol=1e-12, atol=0)
    assert np.all(np.asarray(whole.crack_mouth) > 0)       # the last crack has the term
    with pytest.raises(ValueError, match="body"):
        tooth_on_body_compliance(prof, lp, body="soft")


def test_hertz_models():
    mat = Material()
    w = 10e-3
    assert hertz_stiffness_constant(mat, w) == pytest.approx(
        math.pi * 206e9 * w / (4 * 0.91), rel=1e-15)
    f = np.array([10.0, 394.14])
    k = hertz_stiffness_load_dependent(mat, w, f)
    # secant stiffness of δ = κ F^0.9 (Eq. 24)
    assert np.allclose(f / k, hertz_deflection_coefficient(mat, w) * f**0.9, rtol=1e-14, atol=0)
    assert k[1] / k[0] == pytest.approx((394.14 / 10) ** 0.1, rel=1e-14)
