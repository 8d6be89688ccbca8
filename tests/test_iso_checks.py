"""Geometry and stiffness of gearcm's pairs against ISO 21771 and ISO 6336-1 (method B)."""

import math

import pytest

from synth.gearbox import load_gearbox, preset_names
from synth.gearbox_check import (
    SWEEP_SHIFTS,
    SWEEP_TEETH,
    geometry_table,
    stiffness_table,
    sweep_pair,
    sweep_table,
)
from synth.iso6336 import flexibility_q, iso_stiffness
from synth.iso21771 import inv, inv_inverse, pair_geometry
from synth.params import Gear, GearPair


def test_inv_inverse():
    for a in (0.1, 0.35, 0.6):
        assert inv_inverse(inv(a)) == pytest.approx(a, abs=1e-14)


@pytest.mark.parametrize("name", preset_names())
def test_preset_geometry_matches_iso_21771(name):
    geo = geometry_table(load_gearbox(name).pair)
    # base, tip, root, form circles, start of active profile, tip thickness, ε_α
    assert geo["max_rel_diff"] < 1e-12, geo
    assert not geo["problems"]
    assert geo["pinion"]["form_margin_mm"] > 0 and geo["gear"]["form_margin_mm"] > 0


def test_paper_anchor_numbers():
    geo = geometry_table(load_gearbox("paper").pair)
    assert geo["contact_ratio"]["iso"] == pytest.approx(1.6924, abs=5e-5)   # README anchor
    # q' by hand for 36:36, x = 0: 0.04723 + (0.15551 + 0.25791)/36
    q = 0.04723 + (0.15551 + 0.25791) / 36
    assert flexibility_q(36, 36) == pytest.approx(q, rel=1e-15)
    iso = iso_stiffness(36, 36, 10.0, geo["contact_ratio"]["iso"])
    c_b = 1 + 0.5 * (1.2 - 1.25)                     # α_P = 20°
    expect = 0.8 * c_b / q * (0.75 * 1.6924465 + 0.25) * 10.0 * 1e6
    assert iso.mesh_stiffness == pytest.approx(expect, rel=1e-6)
    assert iso.mesh_stiffness == pytest.approx(2.018e8, rel=1e-3)


def test_iso_6336_method_b_terms_of_an_unequal_shifted_pair():
    """ISO 6336-1 method B written out for z = 20 / 50, x = +0.3 / −0.2 (the pinion and gear
    terms differ: 0.15551/z1 but 0.25791/z2), and the rack limit z1 → ∞ keeping only the gear
    terms; C_B's pressure-angle factor 1 − 0.02(20° − α_P) stiffens a 25° rack by 10 %."""
    z1, z2, x1, x2 = 20, 50, 0.3, -0.2
    q = (0.04723 + 0.15551 / z1 + 0.25791 / z2 - 0.00635 * x1 - 0.11654 * x1 / z1
         - 0.00193 * x2 - 0.24188 * x2 / z2 + 0.00529 * x1**2 + 0.00182 * x2**2)
    assert flexibility_q(z1, z2, x1, x2) == pytest.approx(q, rel=1e-14)
    assert flexibility_q(1e15, z2) == pytest.approx(0.04723 + 0.25791 / z2, rel=1e-12)
    assert flexibility_q(z1, 1e15) == pytest.approx(0.04723 + 0.15551 / z1, rel=1e-12)
    c20 = iso_stiffness(z1, z2, 10.0, 1.6, x1=x1, x2=x2)
    c25 = iso_stiffness(z1, z2, 10.0, 1.6, x1=x1, x2=x2, pressure_angle_deg=25.0)
    assert c25.c_prime / c20.c_prime == pytest.approx(1.1, rel=1e-12)
    assert c20.c_prime == pytest.approx(0.8 * (1 + 0.5 * (1.2 - 1.25)) / q, rel=1e-12)


def test_sweep_geometry_and_refusals_agree_with_iso():
    rows = sweep_table(stiffness=False)
    assert len(rows) == len(SWEEP_TEETH) * len(SWEEP_SHIFTS)
    assert all(r["agree"] for r in rows), [r for r in rows if not r["agree"]]
    refused = [r for r in rows if r["refused"]]
    assert refused and all("undercut" in r["refused"] for r in refused)
    for r in rows:
        if r["refused"] is None:
            geo = geometry_table(sweep_pair(r["z1"], r["x1"]))
            assert geo["max_rel_diff"] < 1e-12, (r["z1"], r["x1"], geo)


def test_ignoring_the_profile_shift_would_fail_the_geometry_check():
    # the check can tell: ISO geometry without x disagrees with gearcm's shifted pair
    pair = sweep_pair(25, 0.45)
    wrong = pair_geometry(25, 50, 2.0)
    assert abs(wrong.epsilon_alpha / pair.contact_ratio - 1) > 1e-3
    assert abs(wrong.pinion.s_a / (2e3 * pair.pinion.tip_radius * pair.pinion.tip_half_angle)
               - 1) > 0.1


def test_undercut_and_pointed_teeth_are_refused_clearly():
    assert pair_geometry(15, 40, 2.0).pinion.undercut
    with pytest.raises(ValueError, match="undercut .*needs z >= 17.1"):
        Gear(15, 2e-3)
    iso = pair_geometry(12, 40, 2.0, x1=1.0)
    assert iso.pinion.pointed and not iso.pinion.undercut
    with pytest.raises(ValueError, match="pointed"):
        Gear(12, 2e-3, profile_shift=1.0)
    # just shy of pointed: accepted, and ISO agrees the top land is positive
    assert pair_geometry(17, 40, 2.0, x1=1.0).pinion.s_a > 0
    GearPair(Gear(17, 2e-3, profile_shift=1.0), Gear(40, 2e-3))


@pytest.mark.parametrize("name", preset_names())
def test_mean_mesh_stiffness_against_iso_6336(name):
    st = stiffness_table(load_gearbox(name).pair)
    assert st["load_n_per_mm"] == pytest.approx(100.0)
    # the rigid-body PE model is stiffer than ISO method B; the Sainsot foundation
    # brings it closer (softer than ISO, within 20 % for every preset)
    assert st["ratio_rigid"] > 1.5
    assert abs(st["ratio_foundation"] - 1) < abs(st["ratio_rigid"] - 1)
    assert 0.8 < st["ratio_foundation"] < 1.0


def test_sweep_stiffness_follows_iso_trends():
    rows = [r for r in sweep_table(teeth=(20, 40, 100), shifts=(0.0, 0.3))
            if r["refused"] is None]
    for r in rows:
        assert abs(r["ratio_foundation"] - 1) < abs(r["ratio_rigid"] - 1)
    # more teeth: stiffer, in both (ISO's q' falls with z; so does the PE compliance)
    by_z = {r["z1"]: r for r in rows if r["x1"] == 0.0}
    assert by_z[20]["iso_mesh_stiffness"] < by_z[40]["iso_mesh_stiffness"] \
        < by_z[100]["iso_mesh_stiffness"]
    assert by_z[20]["k_mean_foundation"] < by_z[40]["k_mean_foundation"] \
        < by_z[100]["k_mean_foundation"]
    assert math.isfinite(by_z[20]["ratio_rigid"])
