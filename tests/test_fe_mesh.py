"""Generic FE pieces: gmsh meshing, the crack seam, P2 plane elasticity."""

import gmsh
import numpy as np
import pytest

from synth.fe.elasticity import PatchLoad, lame, solve
from synth.fe.mesh import (
    Chain,
    MeshSizes,
    Region,
    mesh_planar,
    open_crack,
    triangle_areas,
)
from synth.params import Material


def rectangle(l, d, *, crack_x=None):
    """Clamp at x = 0, load chain at x = l; the top split at crack_x."""
    h = d / 2
    chains = [Chain(np.array([[0, -h], [l, -h]])), Chain(np.array([[l, -h], [l, h]]), "load")]
    if crack_x is None:
        chains.append(Chain(np.array([[l, h], [0, h]])))
    else:
        chains += [Chain(np.array([[l, h], [crack_x, h]])), Chain(np.array([[crack_x, h], [0, h]]))]
    chains.append(Chain(np.array([[0, h], [0, -h]]), "clamp"))
    return chains, Region(tuple((i, True) for i in range(len(chains))))


def test_mesh_covers_the_domain_counter_clockwise():
    chains, reg = rectangle(2.0, 1.0)
    m = mesh_planar(chains, [reg], MeshSizes(0.2, 0.05, 0.05))
    area = triangle_areas(m.points, m.triangles)
    assert np.all(area > 0)
    assert area.sum() == pytest.approx(2.0, rel=1e-12)
    assert m.edges("clamp").shape[1] >= 5
    assert not gmsh.isInitialized()


def test_refinement_point_gets_small_elements():
    chains, reg = rectangle(2.0, 1.0)
    m = mesh_planar(chains, [reg], MeshSizes(0.2, 0.01, 0.05), refine=[(np.array([1.0, 0.0]),
                                                                         0.01)])
    c = m.points[:, m.triangles].mean(axis=1)
    near = np.hypot(c[0] - 1.0, c[1]) < 0.03
    far = np.hypot(c[0] - 1.0, c[1]) > 0.8
    a = triangle_areas(m.points, m.triangles)
    assert np.sqrt(a[near].mean()) < 0.2 * np.sqrt(a[far].mean())


def test_uniaxial_tension_is_exact():
    # ν = 0: the clamp does not restrain any contraction, so the stress is
    # uniform and P2 is exact: C = l / (E b d).
    mat = Material(poisson_ratio=0.0)
    chains, reg = rectangle(3e-3, 1e-3)
    m = mesh_planar(chains, [reg], MeshSizes(0.4e-3, 0.1e-3, 0.1e-3))
    for plane in ("stress", "strain"):
        sol = solve(m, Material(poisson_ratio=0.0, plane=plane), 2e-3, clamp="clamp",
                    loads=[PatchLoad("load", (1.0, 0.0), (3e-3, 0.0), 0.5e-3)])
        assert sol.compliance[0] == pytest.approx(3e-3 / (mat.youngs_modulus * 2e-6), rel=1e-9,
                                                  abs=0)


def test_plane_strain_lame_constants():
    lam, mu = lame(Material(plane="strain"))
    e, nu = 206e9, 0.3
    assert lam == pytest.approx(e * nu / ((1 + nu) * (1 - 2 * nu)))
    lam_s, mu_s = lame(Material())
    assert lam_s == pytest.approx(2 * lam * mu / (lam + 2 * mu))  # plane-stress reduction
    assert mu == mu_s


def test_region_modulus_factor_scales_compliance():
    chains, reg = rectangle(2e-3, 1e-3)
    load = PatchLoad("load", (0.0, -1.0), (2e-3, 0.0), 0.5e-3, "parabolic")
    c = []
    for f in (1.0, 4.0):
        m = mesh_planar(chains, [Region(reg.loop, f)], MeshSizes(0.3e-3, 0.1e-3, 0.1e-3))
        c.append(solve(m, Material(), 1e-3, clamp="clamp", loads=[load]).compliance[0])
    assert c[0] / c[1] == pytest.approx(4.0, rel=1e-10)


def test_crack_seam_duplicates_nodes_and_faces_open():
    l, d, xc, a = 4e-3, 1e-3, 2e-3, 0.5e-3
    chains, reg = rectangle(l, d, crack_x=xc)
    start, tip = np.array([xc, d / 2]), np.array([xc, d / 2 - a])
    chains.append(Chain(np.stack([start, tip]), "crack"))
    sizes = MeshSizes(0.2e-3, 0.02e-3, 0.1e-3)
    closed = mesh_planar(chains, [reg], sizes, embedded=[(5, 0)], refine=[(tip, 0.02e-3)])
    n_crack = len(np.unique(closed.chain_edges[5]))
    m = open_crack(closed, [5], start, tip)
    assert m.n_nodes == closed.n_nodes + n_crack - 1  # all but the tip
    assert np.all(triangle_areas(m.points, m.triangles) > 0)
    # Each face of the seam is a boundary edge of exactly one side.
    load = PatchLoad("load", (1.0, 0.0), (l, 0.0), d / 2, "bending")
    sol = solve(m, Material(), 1e-3, clamp="clamp", loads=[load])
    ref = solve(closed, Material(), 1e-3, clamp="clamp", loads=[load])
    assert sol.compliance[0] > 1.05 * ref.compliance[0]
    # The mouth opens under tension: the twin of the mouth node moves apart.
    basis = sol.basis
    u = sol.displacement[:, 0]
    mouth = np.argmin(np.hypot(*(m.points[:, m.crack_nodes[0]] - start[:, None])))
    i, j = m.crack_nodes[:, mouth]
    ux = u[basis.nodal_dofs[0]]
    assert abs(ux[j] - ux[i]) > 1e-3 * abs(ux).max()


def test_bad_geometry_is_a_clear_error_and_gmsh_is_finalised():
    sizes = MeshSizes(0.2, 0.05, 0.05)

    def loop(pts):
        chains = [Chain(np.array([pts[i], pts[(i + 1) % len(pts)]])) for i in range(len(pts))]
        return chains, Region(tuple((i, True) for i in range(len(pts))))

    chains, reg = loop([(0, 0), (2, 1), (2, 0), (0, 1.5)])  # self-crossing
    with pytest.raises(ValueError, match="crosses itself"):
        mesh_planar(chains, [reg], sizes)
    chains, reg = loop([(0, 0), (1, 0), (1, 1), (0, 1)])
    with pytest.raises(ValueError, match="crosses the boundary"):
        mesh_planar(chains + [Chain(np.array([[0.5, 0.5], [1.5, 0.5]]))], [reg], sizes,
                    embedded=[(4, 0)])
    with pytest.raises(ValueError, match="leaves region"):
        mesh_planar(chains + [Chain(np.array([[1.5, 0.5], [2.5, 0.5]]))], [reg], sizes,
                    embedded=[(4, 0)])
    with pytest.raises(ValueError, match="do not join"):
        mesh_planar(chains[:3], [Region(((0, True), (1, True), (2, True)))], sizes)
    with pytest.raises(ValueError, match="repeated"):
        Chain(np.array([[0, 0], [0, 0], [1, 0]]))
    with pytest.raises(ValueError, match="MeshSizes.tip_size"):
        MeshSizes(0.1, 0.2, 0.05)
    with pytest.raises(ValueError, match="PatchLoad.profile"):
        PatchLoad("load", (1, 0), (0, 0), 1.0, "hertzian")
    m = mesh_planar(chains, [reg], sizes)
    with pytest.raises(ValueError, match="labelled 'clamp'"):
        solve(m, Material(), 1.0, clamp="clamp",
              loads=[PatchLoad("free", (1, 0), (0, 0), 1.0)])
    assert not gmsh.isInitialized()


def test_grid_crossing_search_finds_what_the_all_pairs_test_finds():
    """The self-crossing check compares only segments sharing a grid cell (a gear blank's
    outline has ~3000 segments); on random polygons it finds exactly the all-pairs crossings."""
    from synth.fe.mesh import _proper_crossings, _self_crossings

    rng = np.random.default_rng(1)
    found = 0
    for _ in range(30):
        pts = rng.random((int(rng.integers(3, 60)), 2))
        a, b = pts, np.roll(pts, -1, axis=0)
        every = {tuple(p) for p in np.argwhere(np.triu(_proper_crossings(a, b, a, b, 1e-12)))}
        fast = {tuple(p) for p in _self_crossings(a, b, 1e-12)}
        assert fast == every
        found += len(every)
    assert found > 100  # the polygons do cross


def test_region_with_a_hole():
    """An annulus (Region.holes): its area is the ring's, and a crack may not enter the hole."""
    from synth.fe.body import arc

    r0, r1 = 1.0, 2.0
    outer = [Chain(arc(r1, q * np.pi / 2, (q + 1) * np.pi / 2)) for q in range(4)]
    inner = [Chain(arc(r0, q * np.pi / 2, (q + 1) * np.pi / 2), "clamp") for q in range(4)]
    reg = Region(tuple((i, True) for i in range(4)), holes=(tuple((i, True) for i in range(4, 8)),))
    m = mesh_planar(outer + inner, [reg], MeshSizes(0.2, 0.05, 0.05))
    from synth.fe.mesh import triangle_areas

    area = triangle_areas(m.points, m.triangles).sum()
    assert area == pytest.approx(np.pi * (r1**2 - r0**2), rel=2e-3)  # chords of the arcs
    with pytest.raises(ValueError, match="crosses the boundary"):
        mesh_planar(outer + inner + [Chain(np.array([[1.5, 0.01], [0.5, 0.01]]))], [reg],
                    MeshSizes(0.2, 0.05, 0.05), embedded=[(8, 0)])
