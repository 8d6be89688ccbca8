"""Gear geometry, rack generation and contact kinematics against independent facts."""

import math

import numpy as np
import pytest

from synth.kinematics import contact_zones, load_point, slot_rolls
from synth.params import Gear, GearPair, Material, paper_pair
from synth.profile import generated_profile, paper_profile, rack_corner_centre, tian_profile


def test_paper_pair_reconstruction():
    """docs/physics.md §2.2: ε = 1.6924, r_b = 25.372 mm, F = 394.14 N at 10 N m."""
    pair = paper_pair()
    assert pair.contact_ratio == pytest.approx(1.6924, abs=5e-4)
    assert pair.pinion.base_radius == pytest.approx(25.372e-3, abs=5e-7)
    assert pair.contact_force(10.0) == pytest.approx(394.14, abs=0.01)


def test_contact_ratio_62_teeth_published():
    """62:62, m = 2 mm, 20°: ε = 1.78978 (published, e.g. ROSS's GearElementTVMS test)."""
    g = Gear(62, 2e-3, face_width=20e-3)
    assert GearPair(g, g).contact_ratio == pytest.approx(1.78978, abs=5e-4)


def test_contact_ratio_closed_form_with_profile_shift():
    """With x1 = −x2 the centre distance is standard and ε follows the textbook formula."""
    p, g = Gear(20, 2e-3, profile_shift=0.3), Gear(40, 2e-3, profile_shift=-0.3)
    pair = GearPair(p, g)
    assert pair.working_pressure_angle == pytest.approx(math.radians(20), abs=1e-12)
    ra1, ra2 = 20e-3 + 1.3 * 2e-3, 40e-3 + 0.7 * 2e-3
    rb1, rb2 = 20e-3 * math.cos(math.radians(20)), 40e-3 * math.cos(math.radians(20))
    path = math.sqrt(ra1**2 - rb1**2) + math.sqrt(ra2**2 - rb2**2) - 60e-3 * math.sin(
        math.radians(20))
    assert pair.contact_ratio == pytest.approx(path / (math.pi * 2e-3 * math.cos(math.radians(20))),
                                               rel=1e-12)


def test_working_pressure_angle_and_centre_distance_published():
    """x1 + x2 ≠ 0: inv α_w = inv α0 + 2 tan α0 (x1 + x2)/(z1 + z2).  KHK Gear Technical
    Reference, worked example of a profile-shifted spur pair (m = 3 mm, 20°, z = 12 / 24,
    x = +0.6 / +0.36): α_w = 26.0886°, a = 56.4999 mm."""
    pair = GearPair(Gear(12, 3e-3, profile_shift=0.6), Gear(24, 3e-3, profile_shift=0.36))
    assert math.degrees(pair.working_pressure_angle) == pytest.approx(26.0886, abs=1e-4)
    assert pair.centre_distance == pytest.approx(56.4999e-3, abs=1e-7)


@pytest.mark.parametrize("teeth, module, shift", [(36, 1.5e-3, 0.0), (62, 2e-3, 0.0),
                                                  (20, 3e-3, 0.2), (18, 1e-3, 0.0)])
def test_generated_profile_geometry(teeth, module, shift):
    gear = Gear(teeth, module, profile_shift=shift)
    prof = generated_profile(gear)
    fillet, inv = prof.segments
    # the fillet starts on the root circle and joins the involute with a common tangent
    assert math.hypot(*prof.root_point) == pytest.approx(gear.root_radius, rel=1e-12)
    pf, pi_ = np.array(fillet.point(fillet.p1)), np.array(inv.point(inv.p0))
    assert np.allclose(pf, pi_, atol=1e-12 * gear.pitch_radius)
    tf, ti = np.array(fillet.tangent(fillet.p1)), np.array(inv.tangent(inv.p0))
    assert abs(tf[0] * ti[1] - tf[1] * ti[0]) / np.linalg.norm(tf) / np.linalg.norm(ti) < 1e-9
    # involute: polar half-angle psi(R) = s/(2r) + inv a0 - inv a_R (independent textbook form)
    r = np.linspace(np.hypot(*pi_), gear.tip_radius, 9)
    u, y = inv.point(inv.param_at_radius(r))
    a_r = np.arccos(gear.base_radius / r)
    s = module * (math.pi / 2 + 2 * shift * math.tan(math.radians(20)))
    psi = s / (2 * gear.pitch_radius) + (math.tan(math.radians(20)) - math.radians(20)) - (
        np.tan(a_r) - a_r)
    assert np.allclose(np.arctan2(y, u), psi, atol=1e-13)
    assert np.allclose(np.hypot(u, y), r, rtol=1e-13, atol=0)
    # tangents are the derivatives of the points
    for seg in prof.segments:
        p = np.linspace(seg.p0, seg.p1, 7)[1:-1]
        step = 1e-6 * (seg.p1 - seg.p0)
        fd = (np.array(seg.point(p + step)) - np.array(seg.point(p - step))) / (2 * step)
        assert np.allclose(fd, np.array(seg.tangent(p)), rtol=1e-6, atol=1e-9 * module)


def test_rack_never_cuts_into_the_generated_tooth():
    """Envelope check: for every rack position the corner circle stays outside the tooth.

    Independent of the envelope formula: the corner circle centre path is mapped
    into the tooth frame for many rack positions and its distance to the flank
    polyline must never be less than ρ (and equals ρ where it generates).
    """
    gear = Gear(36, 1.5e-3)
    prof = generated_profile(gear)
    xi_c, eta_c = rack_corner_centre(gear)
    rho, r = gear.tip_radius_coef * gear.module, gear.pitch_radius
    u_f, y_f = prof.flank_points(4000)
    frame = math.pi / 2 - math.pi / gear.teeth
    dmin = []
    for phi in np.linspace(-0.05, 0.3, 500):
        x, y = xi_c - r * phi, r + eta_c
        gx, gy = math.cos(phi) * x + math.sin(phi) * y, -math.sin(phi) * x + math.cos(phi) * y
        cu = math.cos(-frame) * gx - math.sin(-frame) * gy
        cy = math.sin(-frame) * gx + math.cos(-frame) * gy
        dmin.append(np.min(np.hypot(u_f - cu, y_f - cy)))
    dmin = np.array(dmin)
    assert dmin.min() >= rho * (1 - 1e-4)
    assert np.sum(np.abs(dmin - rho) < 1e-3 * rho) > 10  # it touches along the fillet


def test_half_thickness_monotone_and_inverse():
    prof = generated_profile(Gear(36, 1.5e-3))
    u = np.linspace(prof.clamp_u, prof.tip_point[0], 2001)
    h = prof.half_thickness(u)
    assert np.all(np.diff(h) < 0)
    idx, p = prof.locate(u)
    back = np.array([prof.segments[i].point(pp)[0] for i, pp in zip(idx, p, strict=True)])
    assert np.allclose(back, u, rtol=1e-14, atol=0)


def test_paper_profile_refused_where_impossible():
    with pytest.raises(ValueError, match="too close to the base circle"):
        paper_profile(Gear(36, 1.5e-3))
    with pytest.raises(ValueError, match="not below the base circle"):
        paper_profile(Gear(62, 2e-3))


def test_paper_profile_where_possible_is_smooth():
    prof = paper_profile(Gear(22, 2e-3))
    for a, b in zip(prof.segments[:-1], prof.segments[1:], strict=True):
        pa, pb = np.array(a.point(a.p1)), np.array(b.point(b.p0))
        assert np.allclose(pa, pb, atol=1e-12)
        # the involute's parametric derivative vanishes on the base circle: compare directions
        # just inside each joint
        eps = 1e-8
        ta = np.array(a.tangent(a.p1 - eps * (a.p1 - a.p0)))
        tb = np.array(b.tangent(b.p0 + eps * (b.p1 - b.p0)))
        assert abs(ta[0] * tb[1] - ta[1] * tb[0]) / np.linalg.norm(ta) / np.linalg.norm(tb) < 1e-6
    assert math.hypot(*prof.root_point) == pytest.approx(prof.gear.root_radius, rel=1e-12)


def test_tian_profile_starts_on_base_circle():
    gear = Gear(36, 1.5e-3)
    prof = tian_profile(gear)
    assert math.hypot(*prof.root_point) == pytest.approx(gear.base_radius, rel=1e-14)
    assert prof.clamp == "base"


def test_load_point_on_flank_and_load_angle():
    """The load point lies on the involute; the force (−sin α1, −cos α1) is the involute normal
    and points at the base-circle tangent point T (independent geometric check)."""
    pair = paper_pair()
    gear = pair.pinion
    roll = np.linspace(pair.start_of_contact_roll, pair.end_of_contact_roll, 11)
    lp = load_point(gear, roll)
    prof = generated_profile(gear)
    assert np.allclose(prof.half_thickness(lp.u), lp.h, rtol=1e-12, atol=0)
    direction = np.stack([-np.sin(lp.load_angle), -np.cos(lp.load_angle)])
    tu, ty = prof.involute.tangent(lp.load_angle)
    assert np.allclose(direction[0] * tu + direction[1] * ty, 0, atol=1e-15)
    # moving roll distance along the force from the load point reaches the base circle tangentially
    end_u, end_y = lp.u + roll * direction[0], lp.h + roll * direction[1]
    assert np.allclose(np.hypot(end_u, end_y), gear.base_radius, rtol=1e-12, atol=0)


def test_zones_single_and_double_contact():
    pair = paper_pair()
    z = contact_zones(pair)
    phase = np.linspace(0, z["period"], 1000, endpoint=False)
    _, engaged = slot_rolls(pair, phase)
    n = engaged.sum(axis=1)
    assert set(np.unique(n)) == {1, 2}
    assert np.mean(n == 2) == pytest.approx(pair.contact_ratio - 1, abs=2e-3)
    assert np.all(n[phase < z["multi_end"] * 0.999] == 2)


@pytest.mark.parametrize("kwargs, field", [
    ({"teeth": 0, "module": 1e-3}, "teeth"),
    ({"teeth": -3, "module": 1e-3}, "teeth"),
    ({"teeth": 30.5, "module": 1e-3}, "teeth"),
    ({"teeth": 30, "module": 0.0}, "module"),
    ({"teeth": 30, "module": -1e-3}, "module"),
    ({"teeth": 30, "module": 1e-3, "face_width": 0.0}, "face_width"),
    ({"teeth": 12, "module": 1e-3}, "undercut"),
    ({"teeth": 30, "module": 1e-3, "tip_radius_coef": 0.6}, "tip_radius_coef"),
    ({"teeth": 16, "module": 1e-3, "profile_shift": 1.4}, "pointed"),
    ({"teeth": 30, "module": 1e-3, "pressure_angle": math.radians(50)}, "pressure_angle"),
])
def test_bad_gear_input(kwargs, field):
    with pytest.raises(ValueError, match=field):
        Gear(**kwargs)


def test_bad_material_and_pair():
    with pytest.raises(ValueError, match="poisson_ratio"):
        Material(poisson_ratio=0.6)
    with pytest.raises(ValueError, match="plane"):
        Material(plane="axisymmetric")
    with pytest.raises(ValueError, match="contact ratio"):
        g = Gear(30, 1e-3, addendum_coef=0.3)
        GearPair(g, g)
    with pytest.raises(ValueError, match="module"):
        GearPair(Gear(30, 1e-3), Gear(30, 2e-3))
    with pytest.raises(ValueError, match="torque"):
        paper_pair().contact_force(-1.0)


@pytest.mark.parametrize("gear, model", [(Gear(36, 1.5e-3), "generated"),
                                         (Gear(19, 3e-3, profile_shift=0.3), "generated"),
                                         (Gear(22, 2e-3), "paper"), (Gear(62, 2e-3), "tian")])
def test_param_in_segment_is_the_root(gear, model):
    """The vectorised Newton inverse of u(p) agrees with brentq on each segment and puts
    u(p) within the rounding of u, from the segment's ends to its middle."""
    from scipy.optimize import brentq

    from synth.profile import tooth_profile

    prof = tooth_profile(gear, model)
    for k, seg in enumerate(prof.segments):
        u0, u1 = float(seg.point(seg.p0)[0]), float(seg.point(seg.p1)[0])
        u = np.concatenate([[u0, u1], np.linspace(u0, u1, 97)[1:-1],
                            u0 + (u1 - u0) * np.array([1e-9, 1e-6, 1 - 1e-9])])
        p = prof.param_in_segment(k, u)
        back = seg.point(p)[0]
        assert np.max(np.abs(back - u) / u) <= 4 * np.finfo(float).eps
        for uu, pp in zip(u[5:95:9], p[5:95:9], strict=True):
            ref = brentq(lambda t, uu=uu, seg=seg: float(seg.point(t)[0]) - uu, seg.p0, seg.p1,
                         xtol=1e-16, rtol=4 * np.finfo(float).eps)
            du = float(seg.tangent(pp)[0])
            # the root is known to the rounding of u divided by du/dp
            assert abs(pp - ref) <= 8 * np.finfo(float).eps * uu / abs(du) + 1e-15


@pytest.mark.parametrize("slope_deg", [0.0, 10.0, 45.0, 80.0])
def test_line_crossing_against_brentq(slope_deg):
    """The flank crossing of a rising line equals brentq's root of L(u) - h(u)."""
    from scipy.optimize import brentq

    prof = generated_profile(Gear(36, 1.5e-3))
    u_lo, u_hi = prof.clamp_u, prof.tip_point[0]
    slope = math.tan(math.radians(slope_deg))
    checked = 0
    for frac in (0.05, 0.3, 0.6, 0.9):
        u0 = u_lo + frac * (u_hi - u_lo)
        h0 = float(prof.half_thickness(np.array([u0]))[0])
        y0 = 0.3 * h0 if slope_deg else 0.5 * (h0 + prof.tip_point[1])

        def gap(u, u0=u0, y0=y0):
            return y0 + slope * (u - u0) - float(prof.half_thickness(np.array([u]))[0])

        if gap(u_hi) <= 0:
            continue
        got = prof.line_crossing(u0, y0, slope, u0, u_hi)
        ref = brentq(gap, u0, u_hi, xtol=1e-16, rtol=4 * np.finfo(float).eps)
        assert got == pytest.approx(ref, rel=1e-13, abs=0)
        assert abs(gap(got)) <= 1e-16
        checked += 1
    assert checked >= 2
