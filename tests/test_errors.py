"""Manufacturing errors: ISO 1328-1:1995 tolerances, seeded draws, flank gaps, load sharing
with gaps and the loaded static transmission error (synth.errors, synth.static_te)."""

import math

import numpy as np
import pytest

from synth.errors import (
    GearErrors,
    MeshErrors,
    TipRelief,
    draw_gear_errors,
    hunting_revolutions,
    iso1328_tolerances,
    pair_gaps,
)
from synth.load_sharing import share_load_direct
from synth.params import Gear, GearPair, paper_pair
from synth.static_te import loaded_mesh
from synth.stiffness import hertz_deflection_coefficient
from synth.tvms import mesh_stiffness

PAIR = paper_pair()


@pytest.fixture(scope="module")
def healthy_curve():
    return mesh_stiffness(PAIR, None, positions_per_period=40)


def test_iso_1995_formulas_by_hand_for_the_paper_gear():
    # m = 1.5 mm, d = 54 mm, grade 5 (the base grade), written out from the
    # ISO 1328-1:1995 formulas: f_pt = 0.3(m + 0.4√d) + 4 etc. [µm]
    t = iso1328_tolerances(PAIR.pinion, 5).as_dict_um()
    rd, rm = math.sqrt(54.0), math.sqrt(1.5)
    assert t["f_pt_um"] == pytest.approx(0.3 * (1.5 + 0.4 * rd) + 4, rel=1e-12)
    assert t["F_p_um"] == pytest.approx(0.45 + 1.25 * rd + 7, rel=1e-12)
    assert t["F_alpha_um"] == pytest.approx(3.2 * rm + 0.22 * rd + 0.7, rel=1e-12)
    assert t["f_f_alpha_um"] == pytest.approx(2.5 * rm + 0.17 * rd + 0.5, rel=1e-12)
    assert t["f_H_alpha_um"] == pytest.approx(2 * rm + 0.14 * rd + 0.5, rel=1e-12)
    assert t["F_r_um"] == pytest.approx(0.8 * t["F_p_um"], rel=1e-12)
    assert t["f_pt_um"] == pytest.approx(5.3318, abs=1e-4)


def test_grade_steps_are_root_two_and_sizes_are_checked():
    t5 = iso1328_tolerances(PAIR.pinion, 5)
    for q in (0, 3, 6.5, 12):
        tq = iso1328_tolerances(PAIR.pinion, q)
        assert tq.single_pitch / t5.single_pitch == pytest.approx(2 ** ((q - 5) / 2), rel=1e-12)
        assert tq.profile_form / t5.profile_form == pytest.approx(2 ** ((q - 5) / 2), rel=1e-12)
    with pytest.raises(ValueError, match="grade"):
        iso1328_tolerances(PAIR.pinion, 13)
    with pytest.raises(ValueError, match="module_mm"):
        iso1328_tolerances(Gear(teeth=40, module=0.3e-3), 6)


def test_draws_have_the_documented_statistics():
    """σ of single pitch deviations = f_pt cos α / 3, eccentricity within F_r / 2, seeded."""
    gear = PAIR.pinion
    tol = iso1328_tolerances(gear, 7)
    rng = np.random.default_rng(11)
    draws = [draw_gear_errors(gear, 7, rng) for _ in range(400)]
    fpt = np.concatenate([d.pitch - np.roll(d.pitch, 1) for d in draws])
    target = tol.single_pitch * math.cos(gear.pressure_angle) / 3
    # 14400 samples: the sample σ is within ±3 % of σ with overwhelming probability
    assert np.std(fpt) == pytest.approx(target, rel=0.03)
    ecc = np.array([d.eccentricity for d in draws])
    assert ecc.max() <= tol.runout / 2 and ecc.mean() == pytest.approx(tol.runout / 4, rel=0.1)
    slope = np.concatenate([d.profile_slope for d in draws])
    assert np.percentile(np.abs(slope), 99) < 1.2 * tol.profile_slope
    # same seed, same gear; scale 0 is a perfect gear
    a = draw_gear_errors(gear, 7, np.random.default_rng(5))
    b = draw_gear_errors(gear, 7, np.random.default_rng(5))
    assert np.array_equal(a.pitch, b.pitch) and a.eccentricity == b.eccentricity
    z = draw_gear_errors(gear, 7, np.random.default_rng(5), scale=0.0)
    assert not np.any(z.pitch) and z.eccentricity == 0 and not np.any(z.profile_form)


def test_single_pitch_and_slope_deviations_by_definition():
    """ISO 1328-1 definitions: f_pt,j is the position of flank j less that of flank j − 1
    (one displaced tooth gives +e then −e); run-out E sin(φ + ψ) gives
    f_pt,j = 2E sin(π/z) cos(2π(j − ½)/z + ψ) and F_p = 2E when the teeth sit at the
    extremes; f_Hα is the excess at the tip end minus the root end of the active profile."""
    z, e, ecc, psi = 36, 4e-6, 3e-6, 0.4
    pitch = np.zeros(z)
    pitch[3] = e
    fpt = GearErrors(pitch=pitch).single_pitch_deviations()
    expect = np.zeros(z)
    expect[3], expect[4] = e, -e
    np.testing.assert_array_equal(fpt, expect)
    runout = GearErrors(pitch=np.zeros(z), eccentricity=ecc, eccentricity_phase=psi)
    j = np.arange(z)
    np.testing.assert_allclose(runout.single_pitch_deviations(),
                               2 * ecc * math.sin(math.pi / z)
                               * np.cos(2 * math.pi * (j - 0.5) / z + psi), rtol=0, atol=1e-18)
    no_phase = GearErrors(pitch=np.zeros(z), eccentricity=ecc)   # teeth 9 and 27 at ±E
    assert no_phase.summary()["F_p_um"] == pytest.approx(2 * ecc * 1e6, rel=1e-12)
    slope = np.linspace(-2e-6, 3e-6, z)
    sloped = GearErrors(pitch=pitch, profile_slope=slope)
    np.testing.assert_allclose(sloped.flank_excess(j, 1.0) - sloped.flank_excess(j, -1.0), slope,
                               rtol=1e-12, atol=1e-20)
    np.testing.assert_allclose(sloped.flank_excess(j, 0.0), pitch, rtol=0, atol=1e-20)


def test_form_deviation_is_free_of_slope():
    """The P2–P4 form shapes have no least-squares straight-line part (ISO: slope and form
    are separated by the mean profile line)."""
    d = draw_gear_errors(PAIR.pinion, 8, np.random.default_rng(2))
    xi = np.linspace(-1, 1, 2001)
    zero = GearErrors(pitch=np.zeros(36), profile_form=d.profile_form)
    for j in range(5):
        dev = zero.flank_excess(j, xi)
        line = np.polyfit(xi, dev, 1)
        assert abs(line[0]) < 1e-3 * np.ptp(dev)


def test_pair_gaps_closed_form():
    """Gap = −(excess of both flanks) + relief; tooth indices (c − s) mod z; run-out by angle."""
    z = 36
    pitch = np.zeros(z)
    pitch[3] = 4e-6
    pin = GearErrors(pitch=pitch, eccentricity=2e-6, eccentricity_phase=0.3)
    relief = TipRelief(10e-6, 0.5e-3, "parabolic")
    err = MeshErrors(pinion=pin, pinion_relief=relief)
    l_s, l_e = PAIR.start_of_contact_roll, PAIR.end_of_contact_roll
    roll = np.array([l_s + 0.2e-3, l_e - 0.25e-3, l_e])
    gap = pair_gaps(PAIR, err, roll, cycle=np.array([3, 4, 5]), slot=np.array([0, 1, 2]))
    phi1 = 2 * np.pi * 3 / z + (roll - l_s) / PAIR.pinion.base_radius
    expect = -4e-6 - 2e-6 * np.sin(phi1 + 0.3)
    expect = expect + 10e-6 * np.clip((0.5e-3 - (l_e - roll)) / 0.5e-3, 0, 1) ** 2
    np.testing.assert_allclose(gap, expect, rtol=1e-12, atol=1e-18)
    assert relief.removal(0.0) == pytest.approx(10e-6) and relief.removal(0.6e-3) == 0
    assert TipRelief(10e-6, 0.5e-3).removal(0.25e-3) == pytest.approx(5e-6)
    with pytest.raises(ValueError, match="teeth"):
        MeshErrors(pinion=GearErrors(pitch=np.zeros(20))).check_pair(PAIR)
    with pytest.raises(ValueError, match="shape"):
        TipRelief(1e-6, 1e-3, "cubic")


def test_gap_load_sharing_linear_closed_form():
    """Two linear pairs with gaps e1, e2: F1 − F2 balance closed form, and contact loss."""
    c = np.array([[2e-9, 3e-9]])
    F = 400.0
    for e1, e2 in ((0.0, 0.3e-6), (0.5e-6, 0.0), (0.0, 2e-6)):
        forces, delta = share_load_direct(c, F, gap=np.array([[e1, e2]]))
        # both loaded: (δ − e1)/c1 + (δ − e2)/c2 = F
        d2 = (F + e1 / c[0, 0] + e2 / c[0, 1]) / (1 / c[0, 0] + 1 / c[0, 1])
        if d2 > max(e1, e2):
            assert delta[0] == pytest.approx(d2, rel=1e-14, abs=0)
            assert forces[0, 0] == pytest.approx((d2 - e1) / c[0, 0], rel=1e-13)
        else:              # the pair with the large gap is not reached
            lo = int(np.argmin([e1, e2]))
            assert forces[0, 1 - lo] == 0.0 and forces[0, lo] == pytest.approx(F, rel=1e-14)
            assert delta[0] == pytest.approx(min(e1, e2) + F * c[0, lo], rel=1e-14, abs=0)
        assert forces.sum() == pytest.approx(F, rel=1e-14)


def test_gap_load_sharing_hertz_agrees_with_the_reference_solve():
    from synth import load_sharing as ls

    kappa = hertz_deflection_coefficient(PAIR.pinion.material, PAIR.pinion.face_width)
    rng = np.random.default_rng(4)
    c = rng.uniform(1.5e-9, 4e-9, (500, 2))
    gap = rng.normal(0, 1.5e-6, (500, 2))
    F = np.full(500, PAIR.contact_force(10.0))
    eng = np.ones(c.shape, bool)
    f_newton, d_newton = ls._newton_gaps(c, F, eng, kappa, gap)
    f_ref, d_ref = ls._bracketed_gaps(c, F, eng, kappa, gap)
    assert f_newton is not None
    np.testing.assert_allclose(f_newton, f_ref, rtol=1e-10, atol=1e-10 * F[0])
    assert np.any(f_ref == 0)                                  # some pairs lost contact
    # the compatibility with gaps holds for every loaded pair
    on = f_ref > 0
    d = ls.pair_deflection(f_ref, c, kappa)
    np.testing.assert_allclose(d[on], (d_ref[:, None] - gap)[on], rtol=1e-10)
    np.testing.assert_allclose(f_ref.sum(axis=1), F, rtol=1e-12)
    # zero gaps: the ordinary compatibility split
    f0, d0 = share_load_direct(c, F, hertz_coefficient=kappa)
    fz, dz = share_load_direct(c, F, hertz_coefficient=kappa, gap=np.zeros_like(c))
    np.testing.assert_allclose(fz, f0, rtol=1e-11)


def test_loaded_mesh_without_errors_is_the_tvms(healthy_curve):
    lm = loaded_mesh(healthy_curve, MeshErrors())
    np.testing.assert_allclose(lm.stiffness, healthy_curve.stiffness, rtol=1e-12)
    assert np.max(np.abs(lm.error)) < 1e-18
    zero = MeshErrors(draw_gear_errors(PAIR.pinion, 6, np.random.default_rng(1), scale=0),
                      draw_gear_errors(PAIR.gear, 6, np.random.default_rng(2), scale=0))
    np.testing.assert_allclose(loaded_mesh(healthy_curve, zero).stiffness,
                               healthy_curve.stiffness, rtol=1e-12)


def test_loaded_mesh_single_contact_error_is_the_gap(healthy_curve):
    """Where one pair is engaged, e is that pair's gap and the LSTE is F/k + gap."""
    err = MeshErrors(draw_gear_errors(PAIR.pinion, 6, np.random.default_rng(7)),
                     draw_gear_errors(PAIR.gear, 6, np.random.default_rng(8)))
    lm = loaded_mesh(healthy_curve, err)
    single = lm.engaged.sum(axis=1) == 1
    gap = np.nansum(np.where(lm.engaged, lm.gap, 0.0), axis=1)
    np.testing.assert_allclose(lm.error[single], gap[single], rtol=1e-9, atol=1e-15)
    np.testing.assert_allclose(lm.stiffness[single], healthy_curve.stiffness[single], rtol=1e-12)
    np.testing.assert_allclose(lm.static_te, lm.force / lm.stiffness + lm.error, rtol=1e-14)
    # k (δ − e) = F everywhere (the linearisation reproduces the static load)
    assert lm.forces.sum(axis=1) == pytest.approx(lm.force, rel=1e-12)
    ps = lm.periodic()
    assert ps.revolutions == 1 and ps.error is not None


def test_hunting_period_of_a_non_integer_ratio():
    pair = GearPair(Gear(teeth=19, module=3.2e-3, face_width=16e-3),
                    Gear(teeth=48, module=3.2e-3, face_width=16e-3))
    assert hunting_revolutions(pair) == 48
    assert hunting_revolutions(PAIR) == 1
    curve = mesh_stiffness(pair, None, positions_per_period=8)
    err = MeshErrors(draw_gear_errors(pair.pinion, 6, np.random.default_rng(1)),
                     draw_gear_errors(pair.gear, 6, np.random.default_rng(2)))
    lm = loaded_mesh(curve, err)
    assert lm.revolutions == 48 and lm.stiffness.size == 48 * 19 * 8
    # the gear's run-out repeats once per gear revolution (19/48 of a pinion revolution
    # per gear tooth period): its line sits at span harmonic 19 (= 1 gear order)
    gear_only = MeshErrors(gear=GearErrors(pitch=np.zeros(48), eccentricity=3e-6))
    e = loaded_mesh(curve, gear_only).error
    spec = np.abs(np.fft.rfft(e)) / e.size * 2
    assert np.argmax(spec[1:200]) + 1 == 19
    assert spec[19] == pytest.approx(3e-6, rel=0.02)
