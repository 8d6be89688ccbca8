"""Crack-face contact (synth.fe.crack_contact): the seam's faces may not interpenetrate."""

import numpy as np
import pytest
from scipy.optimize import nnls
from scipy.sparse import csr_matrix, diags
from scipy.sparse import random as sprandom
from scipy.sparse.linalg import splu

from synth.calibration import engagement_rolls
from synth.crack import Crack
from synth.fe.crack_contact import SchurColumns, crack_faces, solve_lcp
from synth.fe.elasticity import PatchLoad, solve
from synth.fe.mesh import Chain, MeshSizes, Region, mesh_planar, open_crack
from synth.fe.tooth import gear_tooth_compliance
from synth.params import Material, paper_pair

MAT = Material()

# A 4 x 1 mm bar clamped at x = 0 with a 0.5 mm transverse edge crack at x = 2 mm.
L, D, XC, A = 4e-3, 1e-3, 2e-3, 0.5e-3
START, TIP = np.array([XC, D / 2]), np.array([XC, D / 2 - A])


@pytest.fixture(scope="module")
def bar():
    h = D / 2
    chains = [Chain(np.array([[0, -h], [L, -h]])), Chain(np.array([[L, -h], [L, h]]), "load"),
              Chain(np.array([[L, h], [XC, h]])), Chain(np.array([[XC, h], [0, h]])),
              Chain(np.array([[0, h], [0, -h]]), "clamp"), Chain(np.stack([START, TIP]), "crack")]
    reg = Region(tuple((i, True) for i in range(5)))
    closed = mesh_planar(chains, [reg], MeshSizes(0.2e-3, 0.02e-3, 0.1e-3), embedded=[(5, 0)],
                         refine=[(TIP, 0.02e-3)])
    return closed, open_crack(closed, [5], START, TIP)


def end_load(sign):
    return PatchLoad("load", (sign, 0.0), (L, 0.0), D / 2, "uniform")


def test_face_pairs_coincide_and_the_normal_points_into_the_twins(bar):
    _, m = bar
    sol = solve(m, MAT, 1e-3, clamp="clamp", loads=[end_load(1.0)])
    faces = crack_faces(m, sol.basis)
    loc = sol.basis.doflocs
    assert np.allclose(loc[:, faces.plus_dofs], loc[:, faces.minus_dofs], atol=1e-15)
    # vertices (all but the tip) and the midpoints of every crack edge
    n_vert = m.crack_nodes.shape[1]
    assert faces.distance.size == 2 * n_vert
    assert faces.length == pytest.approx(A, rel=1e-12)
    assert faces.distance[0] == pytest.approx(0.0, abs=1e-15)
    assert np.all(np.diff(faces.distance) > 0)
    # crack S -> T runs along -y; the twins are on its left, x > XC
    assert faces.normal == pytest.approx([1.0, 0.0], abs=1e-12)
    # tension opens the crack everywhere, most at the mouth
    g = sol.crack_opening.gap[:, 0]
    assert np.all(g > 0)
    assert np.argmax(g) == 0


def test_inactive_contact_is_exactly_the_free_faces(bar):
    _, m = bar
    loads = [end_load(1.0), PatchLoad("load", (1.0, 0.0), (L, 0.0), D / 2, "bending")]
    free = solve(m, MAT, 1e-3, clamp="clamp", loads=loads, crack_faces="free")
    cont = solve(m, MAT, 1e-3, clamp="clamp", loads=loads, crack_faces="contact")
    assert np.all(free.crack_opening.gap > 0)  # both open the crack
    assert np.array_equal(cont.compliance, free.compliance)
    assert np.array_equal(cont.displacement, free.displacement)
    assert np.all(cont.crack_opening.iterations == 0)
    assert np.all(cont.crack_opening.force == 0)


def test_compressed_bar_with_closed_crack_equals_the_uncracked_bar(bar):
    # Under end compression the uncracked bar's stress is (nearly) uniaxial: no
    # shear on the crack line, so with frictionless contact the closed crack
    # transmits it unchanged and the cracked bar is the uncracked one.  Free
    # faces pass through each other and are as compliant as in tension.
    closed, m = bar
    uncracked = solve(closed, MAT, 1e-3, clamp="clamp", loads=[end_load(-1.0)]).compliance[0]
    free = solve(m, MAT, 1e-3, clamp="clamp", loads=[end_load(-1.0)], crack_faces="free")
    cont = solve(m, MAT, 1e-3, clamp="clamp", loads=[end_load(-1.0)], crack_faces="contact")
    assert np.all(free.crack_opening.gap < 0)
    assert free.compliance[0] > 1.5 * uncracked
    # measured: equal to 1e-9
    assert cont.compliance[0] == pytest.approx(uncracked, rel=1e-6, abs=0)
    op = cont.crack_opening
    scale = np.abs(free.crack_opening.gap).max()
    assert np.all(op.gap >= -1e-12 * scale)
    assert np.all(op.force >= 0)
    # uniform stress: the closed crack carries its share a/d of the load
    # (measured 0.4966; the shared tip node's share is not a contact force)
    assert op.force.sum() == pytest.approx(A / D, rel=0.02)


def test_penalty_converges_to_the_active_set_like_one_over_kappa(bar):
    _, m = bar
    exact = solve(m, MAT, 1e-3, clamp="clamp", loads=[end_load(-1.0)],
                  crack_faces="contact").compliance[0]
    err = []
    for kappa in (1e2, 2e2, 4e2):
        c = solve(m, MAT, 1e-3, clamp="clamp", loads=[end_load(-1.0)], crack_faces="contact",
                  contact_method="penalty", penalty=kappa).compliance[0]
        err.append(c / exact - 1)
    err = np.array(err)
    assert np.all(err > 0)  # a penalty lets the faces overlap a little: softer
    assert err[1:] / err[:-1] == pytest.approx(0.5, abs=0.05)
    # the default penalty: doubling it changes the compliance far below 0.1 %
    c1, c2 = (solve(m, MAT, 1e-3, clamp="clamp", loads=[end_load(-1.0)], crack_faces="contact",
                    contact_method="penalty", penalty=k).compliance[0] for k in (1e6, 2e6))
    assert abs(c2 / c1 - 1) < 1e-5
    assert c1 == pytest.approx(exact, rel=1e-5)


def test_active_set_solves_the_lcp_like_lawson_hanson():
    # Random SPD K and gap rows B: the active-set λ must minimise
    # ½ λᵀSλ + g₀ᵀλ over λ ≥ 0, which NNLS solves independently.
    rng = np.random.default_rng(3)
    n, m = 60, 15
    r = sprandom(n, n, density=0.1, random_state=4)
    k = (r @ r.T + diags(np.full(n, 2.0))).tocsc()
    b = csr_matrix(rng.normal(size=(m, n)))
    schur = SchurColumns(splu(k), b)
    s = b @ np.linalg.solve(k.toarray(), b.T.toarray())
    chol = np.linalg.cholesky(s)
    fallbacks = 0
    for _ in range(5):
        g0 = rng.normal(size=m)
        lam, it = solve_lcp(schur, g0)
        ref, _ = nnls(chol.T, -np.linalg.solve(chol, g0))
        assert it >= 1
        assert lam == pytest.approx(ref, abs=1e-9 * np.abs(ref).max())
        g = g0 + s @ lam
        assert np.all(g >= -1e-10) and np.all(lam >= 0)
        assert np.abs(lam * g).max() < 1e-10
        # the NNLS fallback (taken when the primal-dual iteration does not settle)
        lam, it = solve_lcp(schur, g0, max_iter=1)
        fallbacks += it == 2
        assert lam == pytest.approx(ref, abs=1e-9 * np.abs(ref).max())
    assert fallbacks > 0


def test_bad_options_are_clear_errors(bar):
    _, m = bar
    with pytest.raises(ValueError, match="crack_faces"):
        solve(m, MAT, 1e-3, clamp="clamp", loads=[end_load(1.0)], crack_faces="closed")
    with pytest.raises(ValueError, match="method"):
        solve(m, MAT, 1e-3, clamp="clamp", loads=[end_load(-1.0)], crack_faces="contact",
              contact_method="newton")
    with pytest.raises(ValueError, match="penalty"):
        solve(m, MAT, 1e-3, clamp="clamp", loads=[end_load(-1.0)], crack_faces="contact",
              contact_method="penalty", penalty=0.0)


# -- the seed paper's pinion: a shallow crack at the start of contact ----------------

def test_paper_tooth_start_of_contact_closes_a_shallow_crack():
    # Crack 50 %, 10°: the load patch sits 0.13 mm above the mouth and pushes
    # almost along the crack; free faces interpenetrate over most of the crack
    # (measured: min gap = -18.6 x the largest opening).  Contact makes the
    # tooth stiffer (measured -3.2 % in C, -6.3 % in ΔC at the default mesh).
    pair = paper_pair()
    roll = engagement_rolls(pair, 13)[:1]
    kw = dict(crack=Crack(50, 10), refine=2.0)
    free = gear_tooth_compliance(pair.pinion, roll, crack_faces="free", **kw)
    cont = gear_tooth_compliance(pair.pinion, roll, **kw)  # contact is the default
    g_free = free.crack_opening.gap[:, 0]
    assert g_free.min() < -5 * g_free.max()
    op = cont.crack_opening
    assert op.crack_faces == "contact" and op.iterations[0] >= 1
    assert np.all(op.gap >= -1e-12 * np.abs(g_free).max())
    assert np.all(op.force >= 0) and op.force.sum() > 0
    assert 0.95 * free.compliance[0] < cont.compliance[0] < 0.99 * free.compliance[0]
