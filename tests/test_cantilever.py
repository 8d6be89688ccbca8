"""Appendix A cantilever: beam model (synth.cantilever) against closed forms,
quadrature and the FE reference; the paper reproduction on its own numbers."""

import json
import math

import numpy as np
import pytest
from scipy.integrate import quad

from synth.app.cli import main
from synth.cantilever import (
    crack_compliance,
    fit_oblique_angle,
    straight_line_crack_compliance,
    timoshenko_compliance,
)
from synth.fe.cantilever import cantilever_compliance_fe, default_sizes
from synth.fracture import edge_crack_tip_compliance
from synth.paper.cantilever import cantilever_study
from synth.params import Material

L, B, D, L1 = 10e-3, 10e-3, 5e-3, 8.5e-3
MAT = Material()


def test_timoshenko_is_bending_plus_shear():
    e, g = 206e9, 206e9 / 2.6
    assert timoshenko_compliance(L, B, D, MAT) == pytest.approx(
        4 * L**3 / (e * B * D**3) + 1.2 * L / (g * B * D), rel=1e-14, abs=0)
    # slender limit: shear share ∝ (d/l)²
    share = [1 - 4 * x**3 / (e * B * D**3) / timoshenko_compliance(x, B, D, MAT)
             for x in (50e-3, 100e-3)]
    assert share[0] / share[1] == pytest.approx(4.0, rel=0.01)


def test_theta_zero_is_the_straight_line_closed_form():
    a = np.array([0.5e-3, 1.5e-3, 3e-3])
    assert crack_compliance(a, L1, B, D, MAT, 0.0) == pytest.approx(
        straight_line_crack_compliance(a, L1, B, D, MAT), rel=1e-12, abs=0)


@pytest.mark.parametrize("a, theta", [(1e-3, 0.1), (2.5e-3, 0.6), (3e-3, 1.4), (0.5e-3, 0.03)])
def test_oblique_line_matches_adaptive_quadrature(a, theta):
    e, g = MAT.beam_modulus, MAT.shear_modulus
    xk = min(a / math.tan(theta), L1)

    def integrand(x):
        h = min(D - a + x * math.tan(theta), D)
        return (12 * (L1 - x)**2 / (e * B) * (1 / h**3 - 1 / D**3)
                + 1.2 / (g * B) * (1 / h - 1 / D))

    ref = quad(integrand, 0, xk, epsabs=0, epsrel=1e-12, limit=200)[0]
    assert float(crack_compliance(a, L1, B, D, MAT, theta)) == pytest.approx(ref, rel=1e-9, abs=0)


def test_crack_compliance_limits_and_monotonicity():
    th = np.linspace(0, math.pi / 2, 40)
    dc = crack_compliance(2e-3, L1, B, D, MAT, th)
    assert np.all(np.diff(dc) < 0)
    assert dc[-1] < 1e-12 * dc[0]  # θ = 90°: no dead zone
    assert float(crack_compliance(0.0, L1, B, D, MAT, 0.3)) == 0.0


def test_root_and_slsqp_give_the_same_theta():
    for a, frac in [(0.5e-3, 0.1), (2.5e-3, 0.5), (3e-3, 0.03)]:
        target = frac * float(straight_line_crack_compliance(a, L1, B, D, MAT))
        t_root = fit_oblique_angle(target, a, L1, B, D, MAT)
        t_sqp = fit_oblique_angle(target, a, L1, B, D, MAT, method="slsqp")
        assert abs(t_root - t_sqp) < 1e-6
        assert float(crack_compliance(a, L1, B, D, MAT, t_root)) == pytest.approx(target,
                                                                                  rel=1e-10, abs=0)


def test_fit_rejects_unreachable_targets():
    straight = float(straight_line_crack_compliance(1e-3, L1, B, D, MAT))
    with pytest.raises(ValueError, match="exceeds the straight"):
        fit_oblique_angle(1.01 * straight, 1e-3, L1, B, D, MAT)
    with pytest.raises(ValueError, match="target"):
        fit_oblique_angle(-1e-9, 1e-3, L1, B, D, MAT)
    with pytest.raises(ValueError, match="method"):
        fit_oblique_angle(1e-9, 1e-3, L1, B, D, MAT, method="ga")
    with pytest.raises(ValueError, match="theta"):
        crack_compliance(1e-3, L1, B, D, MAT, 2.0)
    with pytest.raises(ValueError, match="crack_depth"):
        crack_compliance(D, L1, B, D, MAT)


@pytest.mark.parametrize("plane", ["stress", "strain"])
def test_fe_healthy_within_2_percent_of_timoshenko(plane):
    mat = Material(plane=plane)
    fe = cantilever_compliance_fe(L, D, B, L1, 0.0, mat).compliance
    ratio = fe / timoshenko_compliance(L, B, D, mat)
    # The fully clamped face is stiffer than the beam's 1.2 shear energy
    # assumption (complementary energy); measured -1.05 % (stress), -1.78 %
    # (strain, E' = E/(1-ν²) in the beam).
    assert 0.98 < ratio < 1.0


@pytest.mark.parametrize("ratio", [0.2, 0.4, 0.5])
def test_fe_crack_compliance_matches_closed_form_one_depth_from_both_ends(ratio):
    # l = 10 mm, crack at 5 mm = one depth from the clamp and from the load.
    c0 = cantilever_compliance_fe(L, D, B, 5e-3, 0.0, MAT).compliance
    c = cantilever_compliance_fe(L, D, B, 5e-3, ratio * D, MAT).compliance
    closed = edge_crack_tip_compliance(ratio * D, 5e-3, D, B, MAT)
    assert (c - c0) / closed == pytest.approx(1.0, abs=0.03)


def test_fe_converged_at_the_papers_crack():
    a = 0.5 * D
    out = []
    for refine in (1.0, 0.5):
        s = default_sizes(D, refine)
        c0 = cantilever_compliance_fe(L, D, B, L1, 0.0, MAT, sizes=s).compliance
        c = cantilever_compliance_fe(L, D, B, L1, a, MAT, sizes=s).compliance
        out.append((c, c - c0))
    assert out[1][0] / out[0][0] - 1 == pytest.approx(0.0, abs=0.005)
    assert out[1][1] / out[0][1] - 1 == pytest.approx(0.0, abs=0.005)


@pytest.fixture(scope="module")
def study():
    return cantilever_study()


def test_paper_study_straight_error_grows_oblique_within_1_percent(study):
    err_straight = study["error_straight_pct"]
    assert np.all(np.diff(err_straight) < 0)  # more negative with depth
    assert err_straight[-1] < -20
    assert np.all(np.abs(study["error_oblique_pct"]) <= 1.0)
    # θ from the cubic fit over depths, used back: still within 1 %
    assert np.all(np.abs(study["error_oblique_poly_pct"]) <= 1.0)
    assert study["max_theta_disagreement_rad"] < 1e-6


def test_closed_form_does_not_hold_next_to_the_clamp(study):
    # 1.5 mm from the clamp the clamp stiffens the cracked section: the
    # closed form over-predicts the FE crack compliance by 5–14 %.
    ratio = study["closed_form_over_fe"]
    assert np.all((ratio > 1.03) & (ratio < 1.16))


def test_gearcm_paper_cantilever_writes_table_figure_and_json(tmp_path, capsys):
    rc = main(["paper", "cantilever", "--json", "--out", str(tmp_path), "--refine", "2",
               "--depth-ratio", "0.2", "0.4", "0.6"])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["k_fe"]) == 3
    assert (tmp_path / "cantilever.csv").read_text().startswith("a_over_d,")
    assert (tmp_path / "fig2.png").stat().st_size > 10_000
    assert not list(tmp_path.glob("*.tmp*"))


def test_gearcm_paper_cantilever_bad_depth_is_a_clear_error(tmp_path, capsys):
    rc = main(["paper", "cantilever", "--out", str(tmp_path), "--depth-ratio", "1.2"])
    assert rc == 2
    assert "depth_ratios" in capsys.readouterr().err
