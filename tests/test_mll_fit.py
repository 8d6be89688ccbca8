"""θ fitting: the paper's SQP against the 1-D root solve, on references of known θ."""

import math

import numpy as np
import pytest

from synth.crack import Crack
from synth.mll import (
    FEReference,
    PEModel,
    fit_theta_least_squares,
    fit_theta_root,
    fit_theta_sqp,
)
from synth.params import paper_pair

PAIR = paper_pair()
MID = 0.5 * (PAIR.start_of_contact_roll + PAIR.end_of_contact_roll) + 0.3e-3


def reference_at(crack, theta, roll):
    """A reference whose cracked compliance is the PE model's at a known θ, plus a
    crack-independent offset (as the FE's local indentation), which ΔC must cancel."""
    m = PEModel(PAIR, crack, roll)
    offset = 0.3 * m.healthy
    return FEReference(np.asarray(roll), m.healthy + offset + m.delta_c(theta),
                       m.healthy + offset, m.gear)


@pytest.mark.parametrize("level, angle, theta", [(40, 20, 35.0), (10, 10, 20.0), (50, 30, 45.0)])
def test_sqp_and_root_solve_agree(level, angle, theta):
    crack = Crack(level, angle)
    ref = reference_at(crack, theta, [MID])
    root = fit_theta_root(PAIR, crack, ref)
    sqp = fit_theta_sqp(PAIR, crack, ref)
    assert math.radians(abs(root.theta_deg - sqp.theta_deg)) < 1e-6
    assert root.theta_deg == pytest.approx(theta, abs=1e-9)   # ΔC cancels the offset exactly
    assert not root.clamped and not sqp.clamped
    # SQP's α_s is where the fitted line meets the involute
    inv = PEModel(PAIR, crack, [MID]).profile.involute
    assert sqp.alpha_s is not None and inv.p0 <= sqp.alpha_s


def test_sqp_constraint_jacobian_is_the_derivative_of_the_constraint():
    """Eq. (18)'s intersection constraint and the Jacobian given to SLSQP: the Jacobian equals
    central differences of the constraint (a second method).  SLSQP reaches the same θ with
    a wrong one (the objective's minimum is 0, where its gradient vanishes whatever the
    constraint's), so only this test sees a wrong derivative."""
    from synth.mll import _rejoin_constraint

    model = PEModel(PAIR, Crack(40, 20, "mll"), np.array([MID]))
    inv = model.profile.involute
    geom = model.geometry(0.0)
    ut, yt = geom.tip_point
    fun, jac = _rejoin_constraint(inv, ut, yt, geom.start_point[1])
    h = 1e-6
    for theta in (0.2, 0.7, 1.2):
        for a_s in (0.3 * inv.p0 + 0.7 * inv.p1, inv.p1):
            x = np.array([theta, a_s])
            fd = [(fun(x + dx)[0] - fun(x - dx)[0]) / (2 * h) for dx in np.eye(2) * h]
            np.testing.assert_allclose(jac(x)[0], fd, rtol=1e-6, atol=1e-9)


def test_pair_matching_absorbs_the_offset():
    """Matching the total pair stiffness (the paper) must bend θ to absorb a
    crack-independent FE offset: θ is then far from the true one."""
    crack = Crack(40, 20)
    ref = reference_at(crack, 35.0, [MID])
    root = fit_theta_root(PAIR, crack, ref, match="pair")
    sqp = fit_theta_sqp(PAIR, crack, ref, match="pair")
    assert math.radians(abs(root.theta_deg - sqp.theta_deg)) < 1e-6 or root.clamped
    assert abs(root.theta_deg - 35.0) > 5.0


def test_clamped_when_fe_is_outside_the_model_range():
    crack = Crack(30, 20)
    m = PEModel(PAIR, crack, [MID])
    straight = m.delta_c(0.0)
    too_soft = FEReference(np.array([MID]), m.healthy + 2 * straight, m.healthy, m.gear)
    fit = fit_theta_root(PAIR, crack, too_soft)
    assert fit.clamped and fit.theta_deg == 0.0 and fit.residual < 0
    too_stiff = FEReference(np.array([MID]), m.healthy - 1e-15, m.healthy, m.gear)
    fit = fit_theta_root(PAIR, crack, too_stiff)
    assert fit.clamped and fit.theta_deg == 90.0


def test_least_squares_over_positions_recovers_a_common_theta():
    crack = Crack(40, 20)
    rolls = np.linspace(PAIR.start_of_contact_roll + 1e-4, PAIR.end_of_contact_roll - 1e-4, 7)
    ref = reference_at(crack, 28.0, rolls)
    fit = fit_theta_least_squares(PAIR, crack, ref)
    assert fit.theta_deg == pytest.approx(28.0, abs=1e-5)
    assert fit.residual < 1e-7


def test_bad_match_mode():
    crack = Crack(40, 20)
    ref = reference_at(crack, 30.0, [MID])
    with pytest.raises(ValueError, match="match"):
        fit_theta_root(PAIR, crack, ref, match="total")
    with pytest.raises(ValueError, match="gear"):
        fit_theta_root(PAIR, crack, FEReference(ref.roll, ref.cracked, ref.healthy), match="pair")
