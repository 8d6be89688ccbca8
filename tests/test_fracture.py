"""Edge-crack closed form (synth.fracture) against quadrature, limits and FE."""

import math

import numpy as np
import pytest
from scipy.integrate import quad

from synth.fe.cantilever import cantilever_compliance_fe
from synth.fracture import (
    edge_crack_bending_factor,
    edge_crack_rotational_compliance,
    edge_crack_tip_compliance,
)
from synth.params import Material

D, B = 5e-3, 10e-3


def test_shallow_crack_limit_is_the_free_edge_factor():
    # a/d -> 0: an edge crack in a half plane, F = 1.122 in both fits.
    for model in ("tada", "brown-srawley"):
        assert edge_crack_bending_factor(0.0, model) == pytest.approx(1.122, abs=1e-12)


def test_the_two_published_fits_agree_within_their_spread():
    s = np.linspace(0.0, 0.6, 13)
    ratio = edge_crack_bending_factor(s, "brown-srawley") / edge_crack_bending_factor(s, "tada")
    assert np.all(np.abs(ratio - 1) < 0.023)  # measured spread: 2.2 % at s ≈ 0.3


def test_rotational_compliance_matches_adaptive_quadrature():
    mat = Material()
    for alpha in (0.05, 0.3, 0.55):
        ref = quad(lambda s: s * edge_crack_bending_factor(s) ** 2, 0, alpha,
                   epsabs=0, epsrel=1e-13)[0]
        expected = 72 * math.pi * ref / (mat.beam_modulus * B * D**2)
        got = edge_crack_rotational_compliance(alpha * D, D, B, mat)
        assert got == pytest.approx(expected, rel=1e-10, abs=0)


def test_small_crack_grows_as_depth_squared_and_plane_strain_is_stiffer():
    mat = Material()
    a = np.array([1e-3, 2e-3]) * D
    c = edge_crack_rotational_compliance(a, D, B, mat)
    # c ≈ 72π/(E b d²) · 1.122² s²/2 for s -> 0
    s = a / D
    assert c == pytest.approx(36 * math.pi * 1.122**2 * s**2 / (206e9 * B * D**2), rel=5e-3)
    strain = edge_crack_rotational_compliance(a, D, B, Material(plane="strain"))
    assert strain == pytest.approx(c * (1 - 0.3**2), rel=1e-12, abs=0)
    assert edge_crack_tip_compliance(a, 2e-3, D, B, mat) == pytest.approx(c * 4e-6, rel=1e-12,
                                                                         abs=0)


def test_bad_input_is_a_clear_value_error():
    with pytest.raises(ValueError, match="relative_depth"):
        edge_crack_bending_factor(0.7, "brown-srawley")
    with pytest.raises(ValueError, match="model"):
        edge_crack_bending_factor(0.1, "nasgro")
    with pytest.raises(ValueError, match="crack_depth"):
        edge_crack_rotational_compliance(D, D, B, Material())


@pytest.mark.parametrize("ratio", [0.3, 0.5])
def test_fe_pure_bending_crack_compliance_matches_brown_srawley(ratio):
    # Beam 4 depths long, crack at mid-span, end couple: pure bending at the
    # crack, the closed form's own assumption.  Converged FE (see
    # test_fe_cantilever) against Brown–Srawley: 0.36 % at a/d = 0.5.
    mat = Material()
    c0 = cantilever_compliance_fe(4 * D, D, B, 2 * D, 0.0, mat, load="moment").compliance
    c = cantilever_compliance_fe(4 * D, D, B, 2 * D, ratio * D, mat, load="moment").compliance
    closed = edge_crack_rotational_compliance(ratio * D, D, B, mat)
    assert (c - c0) / closed == pytest.approx(1.0, abs=0.01)
