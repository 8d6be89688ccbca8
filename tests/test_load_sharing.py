"""Load sharing: compatibility root solve vs the paper's SQP vs Xie's energy split."""

import numpy as np
import pytest

from synth.crack import Crack
from synth.load_sharing import (
    equivalent_stiffness,
    pair_deflection,
    share_load_direct,
    share_load_energy,
    share_load_sqp,
)
from synth.params import paper_pair
from synth.stiffness import (
    hertz_deflection_coefficient,
    hertz_stiffness_constant,
    hertz_stiffness_load_dependent,
)
from synth.tvms import MeshModel, crack_geometry, mesh_stiffness, period_compliances

PAIR = paper_pair()
F = PAIR.contact_force(10.0)
KAPPA = hertz_deflection_coefficient(PAIR.pinion.material, PAIR.pinion.face_width)


def _double_contact(crack=None, n=60):
    phase = np.linspace(0, 2 * np.pi / 36, n, endpoint=False)
    geom = crack_geometry(PAIR, crack) if crack else None
    pc = period_compliances(PAIR, phase, MeshModel(), geom)
    rows = pc.engaged.all(axis=1)
    pin = pc.cracked if geom is not None else pc.pinion
    comp = np.column_stack([pin[rows, 0] + pc.gear[rows, 0], pc.pinion[rows, 1] + pc.gear[rows, 1]])
    return comp


@pytest.mark.parametrize("crack", [None, Crack(50, 20)])
def test_sqp_equals_direct_solve(crack):
    comp = _double_contact(crack)
    direct, delta = share_load_direct(comp, F, hertz_coefficient=KAPPA)
    sqp = share_load_sqp(comp, F, hertz_coefficient=KAPPA)
    assert np.allclose(sqp, direct, rtol=1e-9, atol=0)
    # the direct solution satisfies compatibility and equilibrium to round-off
    d = pair_deflection(direct, comp, KAPPA)
    assert np.allclose(d, delta[:, None], rtol=1e-13, atol=0)
    # compatibility, Eq. (25), written with the secant Hertz stiffness of Eq. (4) (not with
    # pair_deflection): F_i c_i + F_i / k_h(F_i) is the same for both pairs
    k_h = hertz_stiffness_load_dependent(PAIR.pinion.material, PAIR.pinion.face_width, direct)
    assert np.allclose(direct * comp + direct / k_h, delta[:, None], rtol=1e-12, atol=0)
    assert np.allclose(direct.sum(axis=1), F, rtol=1e-14)
    lsr = direct / F
    assert np.allclose(lsr.sum(axis=1), 1.0, rtol=1e-14)


def test_bracketed_fallback_agrees_with_newton():
    from synth import load_sharing as ls

    comp = _double_contact()
    engaged = np.ones(comp.shape, bool)
    newton, _ = ls._newton_compatibility(comp, np.full(len(comp), F), engaged, KAPPA)

    def total(delta):
        return ls._force_at_deflection(delta[:, None], comp, KAPPA)

    bracketed, _ = ls._bracketed_compatibility(comp, np.full(len(comp), F), engaged, KAPPA, total)
    assert np.allclose(newton, bracketed, rtol=1e-12)


def test_linear_split_gives_sum_of_pair_stiffnesses():
    """Constant Hertz: lsr_i ∝ k_i and Eq. (19) reduces to k1 + k2."""
    comp = _double_contact() + 1 / hertz_stiffness_constant(PAIR.pinion.material, 10e-3)
    forces, _ = share_load_direct(comp, F)
    k1, k2 = 1 / comp[:, 0], 1 / comp[:, 1]
    assert np.allclose(forces[:, 0] / F, k1 / (k1 + k2), rtol=1e-14, atol=0)
    assert np.allclose(equivalent_stiffness(forces, comp), k1 + k2, rtol=1e-13)
    # Eq. (19) written out for two pairs
    lsr1, lsr2 = forces[:, 0] / F, forces[:, 1] / F
    assert np.allclose(equivalent_stiffness(forces, comp), k1 * k2 / (k2 * lsr1**2 + k1 * lsr2**2),
                       rtol=1e-13)


def test_energy_minimisation_reported_beside():
    """Xie's energy split (global optimiser): equals the compatibility split for linear contact;
    with the load-dependent contact it differs a little (it ignores compatibility)."""
    comp = _double_contact(n=8)
    lin = comp + 1 / hertz_stiffness_constant(PAIR.pinion.material, 10e-3)
    de = share_load_energy(lin, F)
    direct, _ = share_load_direct(lin, F)
    assert np.allclose(de, direct, rtol=1e-6)
    de_nl = share_load_energy(comp, F, hertz_coefficient=KAPPA)
    direct_nl, _ = share_load_direct(comp, F, hertz_coefficient=KAPPA)
    assert np.allclose(de_nl.sum(axis=1), F, rtol=1e-12)
    rel = np.max(np.abs(de_nl / direct_nl - 1))
    assert 1e-6 < rel < 0.05


def test_cracked_tooth_carries_less_and_more_so_when_deeper():
    """In both double-contact periods of the cracked tooth its share drops below the
    healthy share at the same position, monotonically with crack level."""
    shares = {}
    for level in (0, 10, 20, 40, 50):
        c = mesh_stiffness(PAIR, Crack(level, 20) if level else None, positions_per_period=40)
        lsr = c.load_share
        on = (c.tooth == 0) & (c.n_engaged[:, None] == 2)
        shares[level] = lsr[on]
    for lo, hi in zip((0, 10, 20, 40), (10, 20, 40, 50), strict=True):
        assert np.all(shares[hi] < shares[lo])
    # the partner carries the rest, so it carries more than in the healthy mesh
    assert np.all(1 - shares[50] > 1 - shares[0])


def test_bad_load_sharing_input():
    with pytest.raises(ValueError, match="no engaged pair"):
        share_load_direct(np.ones((2, 2)), F, np.array([[True, False], [False, False]]))
    with pytest.raises(ValueError, match="positive"):
        share_load_direct(np.array([[1e-9, -1e-9]]), F)
    with pytest.raises(ValueError, match="total force"):
        share_load_direct(np.array([[1e-9, 1e-9]]), 0.0)
