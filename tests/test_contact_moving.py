"""Tooth separation in non-stationary records (quasi-steady synthesis with the separated node
orbits, synth.quasi_steady, docs/realism.md §5.2): the steady limit between speed nodes
against the active-set harmonic balance at that speed, a speed-fluctuating record against
SDIRK2 with separation, the linear answer failing both, no effect where the teeth stay in
contact, batch independence and the realistic chain's metadata."""

import math
import warnings

import numpy as np
import pytest

from synth.chain import RecordRequest, run_chain
from synth.contact_balance import separated_balance
from synth.harmonic_balance import default_order
from synth.operating import OperatingPoint, SpeedProfile
from synth.quasi_steady import RPM_REF, node_position, output_filter, simulate_quasi_steady
from synth.realism import read_realism
from synth.realistic import ContactLossWarning, mesh_curve, realise
from synth.static_te import loaded_mesh

FS = 25600.0
FIELD = read_realism("field")


def _field(seed: int, rpm: float, duration: float):
    """A field-preset record's request, realisation and loaded mesh curve (grades 5-8 at
    10 N m: its linear mesh force goes negative)."""
    req = RecordRequest(rpm=rpm, seed=seed, duration_s=duration, realism=FIELD)
    real = realise(FIELD, seed, req.pair, req.dynamics, rpm, req.torque_nm, duration, None)
    curve = loaded_mesh(mesh_curve(req.pair, None, req.mesh_model, req.torque_nm,
                                   req.positions_per_period), real.errors).periodic()
    return req, real, curve


def _low(x: np.ndarray) -> np.ndarray:
    f = np.fft.rfftfreq(x.size, 1 / FS)
    return np.fft.irfft(np.fft.rfft(x) * (f <= FS / 2.56), x.size)


def _rel(a: np.ndarray, ref: np.ndarray, cut: int = 0) -> float:
    a, ref = _low(a), _low(ref)
    keep = slice(cut, a.size - cut)
    return float(np.linalg.norm((a - ref)[keep]) / np.linalg.norm(ref[keep]))


def test_steady_between_nodes_is_the_separated_balance():
    """Constant 800 rpm (between the speed grid's nodes): the synthesis with separation
    reproduces the active-set balance solved at 800 rpm itself; the linear synthesis and a
    contact part interpolated on the coarse speed grid alone would not."""
    req, _, curve = _field(0, 800.0, 0.15)
    assert abs(node_position(800.0) - round(float(node_position(800.0)))) > 0.2
    op = OperatingPoint(SpeedProfile.constant(800.0), req.torque_nm)
    dyn = req.dynamics
    sep = simulate_quasi_steady(dyn, [curve], [op], fs=FS, duration=0.15, separation=True)
    lin = simulate_quasi_steady(dyn, [curve], [op], fs=FS, duration=0.15)
    assert sep.separation == ("",)
    K = default_order(800.0 / curve.revolutions, dyn.pinion_teeth * curve.revolutions, FS / 2)
    sol = separated_balance(dyn, curve, 800.0, req.torque_nm, order=K)
    assert sol.converged and (~sol.contact).mean() > 0.01          # it does separate
    # the orbit's pinion acceleration at the samples (0.15 s: two revolutions, every
    # harmonic on a bin), through the synthesis' output FIR
    n = int(round(0.15 * FS))
    q = np.arange(1, K + 1)
    w = q * (800.0 * 2 * math.pi / 60) / curve.revolutions
    bins = np.rint(w / (2 * math.pi) * 0.15).astype(int)
    spec = np.zeros(n // 2 + 1, dtype=complex)
    inside = bins < n // 2
    spec[bins[inside]] = -(w[inside] ** 2) * sol.coefficients[1:, 0][inside] * n
    ref = np.fft.irfft(spec * output_filter(FS, n // 2 + 1), n)
    err = _rel(sep.signals["pinion_accel"][0], ref)
    err_lin = _rel(lin.signals["pinion_accel"][0], ref)
    print(f"separated synthesis vs balance {err:.2%}, linear {err_lin:.2%}")
    assert err <= 0.01
    assert err_lin > 0.2


def test_where_the_teeth_stay_in_contact_separation_changes_nothing():
    """The paper's error-free pair keeps its teeth in contact: every node's contact set is
    full and the excitation is the linear one — exactly (to the solves' 1e-9) at a speed
    node at constant speed and load; with a speed and load fluctuation around 800 rpm to
    the linear synthesis' own speed interpolation error (~5e-4 at NODE_RATIO, which the
    finer contact grid replaces by its own)."""
    from synth.dynamics import DynamicsParams
    from synth.mesh_input import PeriodicStiffness
    from synth.operating import RealisedFluctuation
    from synth.params import paper_pair
    from synth.tvms import mesh_stiffness

    pair = paper_pair()
    dyn = DynamicsParams.from_pair(pair)
    curve = PeriodicStiffness.from_curve(mesh_stiffness(pair, None, positions_per_period=20))
    fl = RealisedFluctuation(freq=np.array([3.0]), amp=np.array([0.01]), phase=np.array([0.3]))
    op = OperatingPoint(SpeedProfile.constant(800.0), 10.0, speed_fluctuation=fl,
                        torque_fluctuation=fl)
    kw = dict(fs=FS, duration=0.1, outputs=("pinion_accel", "mesh_force"), hb_tol=1e-9)
    lin = simulate_quasi_steady(dyn, [curve], [op], **kw)
    assert lin.signals["mesh_force"][0].min() > 0
    sep = simulate_quasi_steady(dyn, [curve], [op], separation=True, **kw)
    assert sep.separation == ("",)
    assert _rel(sep.signals["pinion_accel"][0], lin.signals["pinion_accel"][0]) < 1e-3
    op = OperatingPoint(SpeedProfile.constant(RPM_REF), 10.0)           # a node
    lin = simulate_quasi_steady(dyn, [curve], [op], **kw)
    sep = simulate_quasi_steady(dyn, [curve], [op], separation=True, **kw)
    assert _rel(sep.signals["pinion_accel"][0], lin.signals["pinion_accel"][0]) < 1e-6


def _sdirk(dyn, curve, op, duration: float, sub: int) -> np.ndarray:
    """Pinion acceleration at fs by SDIRK2 with tooth separation, the stiffness and the
    error at the prescribed angle θ(t), ``sub`` steps per sample, below fs/2.56."""
    from synth.transient import separated_sdirk_reference

    a = separated_sdirk_reference(dyn, curve, op, duration, fs=FS, sub=sub)
    f = np.fft.rfftfreq(a.size, 1 / (FS * sub))
    return np.fft.irfft(np.fft.rfft(a) * (f <= FS / 2.56), a.size)[::sub]


@pytest.mark.slow
def test_speed_fluctuation_with_separation_matches_sdirk():
    """A field record at 800 rpm with its speed fluctuation (load constant) against SDIRK2
    with separation, Richardson-extrapolated from 16 and 32 steps per sample (the angle's
    kinks fall inside steps: first order): within a few per cent, the linear synthesis
    tens of per cent off."""
    duration = 0.06
    req, real, curve = _field(0, 800.0, max(duration, 0.08))
    op = OperatingPoint(SpeedProfile.constant(800.0), req.torque_nm,
                        speed_fluctuation=real.operating.speed_fluctuation)
    dyn = req.dynamics
    kw = dict(fs=FS, duration=duration)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        lin = simulate_quasi_steady(dyn, [curve], [op], **kw).signals["pinion_accel"][0]
    sep = simulate_quasi_steady(dyn, [curve], [op], separation=True, **kw)
    assert sep.separation == ("",)
    coarse, fine = (_sdirk(dyn, curve, op, duration, m) for m in (16, 32))
    ref = 2 * fine - coarse
    cut = ref.size // 10                  # the reference's FFT low-pass at the edges
    err = _rel(sep.signals["pinion_accel"][0], ref, cut)
    err_lin = _rel(lin, ref, cut)
    print(f"separated synthesis vs SDIRK2 {err:.2%} (reference's own spread "
          f"{_rel(fine, ref, cut):.2%}), linear {err_lin:.2%}")
    assert err <= 0.03
    assert err_lin > 0.2


def test_moving_records_that_separate_are_modelled_and_batch_independent():
    """field-preset records at 10 N m through the chain: separation modelled (metadata,
    no ContactLossWarning), the same bytes alone and in a batch."""
    reqs = [RecordRequest(rpm=1000.0, seed=s, duration_s=0.08, realism=FIELD) for s in (1, 2)]
    with warnings.catch_warnings():
        warnings.simplefilter("error", ContactLossWarning)
        together = run_chain(reqs)
    alone = run_chain(reqs[1:])[0]
    m = together[1].record.metadata
    assert m["realism.solver"] == "quasi-steady"
    assert m["realism.mesh.contact_loss"] and m["realism.mesh.separation_modelled"]
    assert m["realism.mesh.separation_solver"] == "quasi-steady-balance"
    assert m["realism.mesh.min_force_ratio"] < 0               # of the linear synthesis
    for name, wave in alone.record.waveforms.items():
        assert together[1].record.waveforms[name].tobytes() == wave.tobytes()


def test_if_lost_is_the_linear_synthesis_and_the_separated_one_in_one_pass():
    """separation="if-lost": a record whose linear force goes negative gets the samples of
    separation=True and the linear call's mesh force as its test signal; one that keeps
    contact (the error-free pair) the linear call's samples, not tried (None)."""
    from synth.dynamics import DynamicsParams
    from synth.mesh_input import PeriodicStiffness
    from synth.operating import RealisedFluctuation
    from synth.params import paper_pair
    from synth.tvms import mesh_stiffness

    req, real, curve = _field(3, 1000.0, 0.08)
    pair = paper_pair()
    smooth = PeriodicStiffness.from_curve(mesh_stiffness(pair, None, positions_per_period=20))
    assert DynamicsParams.from_pair(pair) == req.dynamics
    fl = RealisedFluctuation(freq=np.array([3.0]), amp=np.array([0.01]), phase=np.array([0.3]))
    ops = [real.operating,
           OperatingPoint(SpeedProfile.constant(900.0), 10.0, speed_fluctuation=fl)]
    curves = [curve, smooth]
    chans = [real.channels, real.channels]
    kw = dict(fs=FS, duration=0.08, outputs=("mesh_force", "pinion_accel"),
              record_channels=chans)
    lin = simulate_quasi_steady(req.dynamics, curves, ops, **kw)
    sep = simulate_quasi_steady(req.dynamics, curves, ops, separation=True, **kw)
    one = simulate_quasi_steady(req.dynamics, curves, ops, separation="if-lost", **kw)
    assert lin.signals["mesh_force"][0].min() < 0 < lin.signals["mesh_force"][1].min()
    assert one.separation == ("", None)
    for b, ref in ((0, sep), (1, lin)):
        assert one.linear_mesh_force[b].tobytes() == lin.signals["mesh_force"][b].tobytes()
        for name in kw["outputs"]:
            assert one.signals[name][b].tobytes() == ref.signals[name][b].tobytes()
        for ch, (gear, shaft) in ref.channel_signals[b].items():
            assert one.channel_signals[b][ch][0].tobytes() == gear.tobytes()
            assert one.channel_signals[b][ch][1].tobytes() == shaft.tobytes()
    with pytest.raises(ValueError, match="if-lost"):
        simulate_quasi_steady(req.dynamics, curves, ops, separation="always", **kw)


@pytest.mark.parametrize("policy", ["warn"])
def test_warn_policy_keeps_moving_records_linear(policy):
    """contact_loss = 'warn': the non-stationary record stays linear, warned."""
    from synth.realism import parse_realism

    spec = parse_realism({"preset": "field", "operating": {"contact_loss": policy}})
    req = RecordRequest(rpm=1000.0, seed=1, duration_s=0.08, realism=spec)
    with pytest.warns(ContactLossWarning, match="teeth separate"):
        rec = run_chain([req])[0].record
    assert not rec.metadata["realism.mesh.separation_modelled"]


@pytest.mark.slow
def test_one_and_two_workers_give_the_same_separated_records(tmp_path):
    """A field dataset whose non-stationary records lose contact, on one machine with two
    repeats per point (records that share node solves): the same bytes whatever the
    number of workers (a node's solve is a function of its key, whichever record made it)."""
    import json

    import pyarrow.parquet as pq

    from synth.dataset import generate, loads_spec

    spec = loads_spec("""
[dataset]
seed = 5
records_per_shard = 1
repeats = 2
[parameters]
crack_level_pct = [0, 50]
rpm = [1000]
duration_s = [0.08]
fs_hz = [25600]
[output]
channels = ["accel_y", "accel_2", "tach"]
[realism]
preset = "field"
machines = 1
""")
    with warnings.catch_warnings():
        warnings.simplefilter("error", ContactLossWarning)
        generate(spec, tmp_path / "one", workers=1)
        generate(spec, tmp_path / "two", workers=2)
    files = {p.relative_to(tmp_path / "one"): p.read_bytes()
             for p in sorted((tmp_path / "one").rglob("*.parquet"))}
    assert files
    for rel, data in files.items():
        assert (tmp_path / "two" / rel).read_bytes() == data
    realised = [json.loads(v) for p in sorted((tmp_path / "one").rglob("*.parquet"))
                for v in pq.read_table(p).column("realised").to_pylist()]
    assert all(r["realism.mesh.separation_modelled"] for r in realised)


def test_a_node_whose_neighbours_orbit_stalls_is_solved_again_from_the_linear_one():
    """Near 1530 rpm a field machine's separated orbit has two branches: continued from the
    1551 rpm anchor's orbit, the 1532 rpm solve at 10 N m wanders into one whose linear
    solves stall (35 % of the span out of contact); retried from the linear solution it
    settles (21 %), and the node table holds exactly that solve."""
    import synth.contact_balance as cb
    from synth.contact_balance import linear_deflection, speed_grid
    from synth.crack import Crack
    from synth.harmonic_balance import excitation_harmonics
    from synth.quasi_steady import (
        FIXED_POINT,
        LINEAR_START_LOOSE_TOL,
        NEIGHBOUR_MATVECS,
        SEPARATED_TOL_FACTOR,
        clear_node_cache,
        contact_node_order,
        contact_node_rpm,
        separated_node_excitation,
    )
    from synth.realistic import _prepare

    req = RecordRequest(crack=Crack(25.0, 20.0, "straight"), rpm=1500.0, seed=10,
                        snr_db=30.0, duration_s=1.0, realism=FIELD)
    curve = _prepare(req, FIELD).stiff
    dyn, m = req.dynamics, 35
    K = contact_node_order(dyn, curve, m, FS / 2)
    rpm = float(contact_node_rpm(m))
    clear_node_cache()
    tries = []
    solve = cb.separated_balance

    def logged(*args, **kw):
        sol = solve(*args, **kw)
        tries.append((round(args[2], 1), kw.get("max_matvecs", 400), sol.converged))
        return sol

    cb.separated_balance = logged
    try:
        W, ok = separated_node_excitation(dyn, curve, [m], 10.0, [0], K)
    finally:
        cb.separated_balance = solve
        clear_node_cache()
    assert ok
    # continued: it did not settle within the neighbour start's budget
    assert (round(rpm, 1), NEIGHBOUR_MATVECS, False) in tries
    assert tries[-1] == (round(rpm, 1), 1500, True)    # from the linear solution it did
    grid = speed_grid(dyn, curve, rpm, order=K)
    ex = excitation_harmonics(dyn, [curve], [rpm], order=K, tol=1e-6)
    start = linear_deflection(dyn, grid, 10.0, 10.0 * ex.torque[0] + ex.error[0])
    # the node solves' tolerance (hb_tol 1e-6 × SEPARATED_TOL_FACTOR) and linear solver
    direct = solve(dyn, curve, rpm, 10.0, order=K, start=start, tol=1e-6 * SEPARATED_TOL_FACTOR,
                   max_matvecs=1500, band_products=True, fixed_point=FIXED_POINT,
                   loose_tol=LINEAR_START_LOOSE_TOL)
    assert direct.converged
    np.testing.assert_array_equal(W[0, 0], direct.excitation)


def test_shared_separated_nodes_give_the_same_bytes_in_any_record_order():
    """Records of one machine (same gears, crack, load) at one speed share their separated
    node solves: fewer solves for the batch than for the records one by one from an empty
    cache, and every record's bytes the same alone, first, last, or after the others."""
    import synth.contact_balance as cb
    from synth.quasi_steady import clear_node_cache
    from synth.realism import machine_seed

    ms = machine_seed(0, 0)
    reqs = [RecordRequest(rpm=1000.0, seed=s, duration_s=0.08, realism=FIELD, machine_seed=ms)
            for s in (1, 2, 3)]
    solve = cb.separated_balance
    count = [0]

    def counted(*args, **kw):
        count[0] += 1
        return solve(*args, **kw)

    def waves(out):
        return [{k: v.tobytes() for k, v in o.record.waveforms.items()} for o in out]

    cb.separated_balance = counted
    try:
        alone, solves_alone = [], 0
        for r in reqs:
            clear_node_cache()
            count[0] = 0
            alone += waves(run_chain([r]))
            solves_alone += count[0]
        clear_node_cache()
        count[0] = 0
        forward = waves(run_chain(reqs))
        solves_shared = count[0]
        backward = waves(run_chain(reqs[::-1]))[::-1]          # from the warm cache
        clear_node_cache()
        one_by_one = [waves(run_chain([r]))[0] for r in (reqs[2], reqs[0], reqs[1])]
    finally:
        cb.separated_balance = solve
        clear_node_cache()
    assert solves_shared < solves_alone
    assert forward == alone == backward
    assert one_by_one == [alone[2], alone[0], alone[1]]


def test_linear_deflection_is_the_harmonic_balance():
    """δ from the linear mesh excitation through the mean-stiffness structure (the separated
    solves' linear start) against simulate_harmonic's own δ = gᵀX (another solver: the
    δ system's GMRES with the full structure)."""
    from synth.contact_balance import linear_deflection, speed_grid
    from synth.dynamics import mesh_vector
    from synth.harmonic_balance import excitation_harmonics, simulate_harmonic

    _, _, curve = _field(0, 1000.0, 0.1)
    req = RecordRequest(rpm=1000.0, seed=0, duration_s=0.1, realism=FIELD)
    dyn = req.dynamics
    for rpm, T in ((1000.0, 10.0), (1234.0, 13.0)):
        K = default_order(rpm / curve.revolutions, dyn.pinion_teeth * curve.revolutions,
                          FS / 2)
        ref = np.einsum("qi,i->q", simulate_harmonic(dyn, curve, rpm, T, order=K,
                                                     tol=1e-11).coefficients[0],
                        mesh_vector(dyn))
        ex = excitation_harmonics(dyn, [curve], [rpm], order=K, tol=1e-11)
        d = linear_deflection(dyn, speed_grid(dyn, curve, rpm, order=K), T,
                              T * ex.torque[0] + ex.error[0])
        assert np.linalg.norm(d - ref) <= 1e-9 * np.linalg.norm(ref)
        assert abs(d[0] - ref[0]) <= 1e-9 * abs(ref[0])


@pytest.mark.parametrize("lo, hi", [(0.43, 0.67), (-0.36, 0.47), (-1.25, 1.11), (2.0, 2.0),
                                    (13.17, 15.87), (-19.71, -17.45)])
def test_stencil_nodes_bracket_the_range_with_at_least_four(lo, hi):
    """The range stencil's nodes bracket [lo, hi] (no sample extrapolates), are at least
    the 4 of one cubic, never more than every sample's centred stencil needs, and reach
    beyond the range by no more than the widening to four takes."""
    from synth.quasi_steady import stencil_nodes

    nodes = stencil_nodes(lo, hi)
    assert np.array_equal(nodes, np.arange(nodes[0], nodes[-1] + 1))
    assert nodes[0] <= lo and nodes[-1] >= hi and nodes.size >= 4
    centred = np.arange(math.floor(lo) - 1, math.floor(hi) + 3)
    assert nodes.size <= centred.size
    assert nodes.size == max(4, math.ceil(hi) - math.floor(lo) + 1) or hi == lo


def test_a_stalled_linear_solve_ends_the_node_solve_and_only_that():
    """The one-linear-solve budget (SOLVE_MATVECS) stops a node solve whose contact set has
    wandered into one whose linear problem stalls — near the mesh resonance of a 1500 rpm
    field machine (the speed benchmark's record 11), the 1477 rpm node at T/1.04 started
    from the linear solution does not settle in 1500 applications; capped, it says so
    sooner — and leaves a solve that settles (the same node at T, 20-odd contact sets)
    bit for bit as it was."""
    import synth.quasi_steady as qs
    from synth.crack import Crack
    from synth.realistic import _prepare

    req = RecordRequest(crack=Crack(50.0, 20.0, "straight"), rpm=1500.0, seed=11,
                        snr_db=30.0, duration_s=1.0, realism=FIELD)
    curve = _prepare(req, FIELD).stiff
    dyn, m = req.dynamics, 32
    solver = qs._NodeSolver(dyn, curve, 10.0, 1e-6,
                            lambda i: qs.contact_node_order(dyn, curve, i, FS / 2))
    grid = solver.grid(m)
    kw = dict(order=grid.K, grid=grid, tol=1e-6 * qs.SEPARATED_TOL_FACTOR, band_products=True,
              fixed_point=qs.FIXED_POINT, loose_tol=qs.LINEAR_START_LOOSE_TOL,
              max_matvecs=qs.RETRY_MATVECS)
    runs = {}
    for j in (-1, 0):
        T = float(qs.torque_nodes(10.0, j))
        start = solver.linear_start(m, j)
        runs[j] = [separated_balance(dyn, curve, grid.rpm, T, start=start, **kw,
                                     max_solve_matvecs=cap)
                   for cap in (None, qs.SOLVE_MATVECS)]
    free, capped = runs[-1]
    assert not free.converged and free.matvecs >= qs.RETRY_MATVECS
    assert not capped.converged and capped.matvecs < 0.7 * qs.RETRY_MATVECS
    free, capped = runs[0]
    assert free.converged and capped.converged
    np.testing.assert_array_equal(free.excitation, capped.excitation)


def _polynomial(points: int, a, b):
    """A polynomial of degree points − 1 in a and b (mixed terms included)."""
    if points == 2:
        return 0.3 + 0.2 * a + 0.1 * b + 0.03 * a * b
    if points == 3:
        return 0.3 + 0.2 * a - 0.05 * a**2 + 0.1 * b - 0.02 * b**2 + 0.03 * a * b
    return 0.3 + 0.2 * a - 0.05 * a**2 + 0.01 * a**3 + 0.1 * b - 0.02 * b**3 + 0.03 * a * b**2


@pytest.mark.parametrize("points", [2, 3, 4])
def test_stencils_reproduce_polynomials_of_their_degree(points, monkeypatch):
    """_contact_part with the range stencil (the points-point Lagrange stencil sliding
    inwards at the ends of the node range; 4, the default, and the 2- and 3-point variants
    of benchmarks/contact_dense_reference.py) reproduces a contact part that is a polynomial
    of degree points − 1 in ln Ω and ln τ to float32 rounding everywhere in the range, the
    outermost intervals included (an independent closed form: Lagrange interpolation is
    exact for polynomials of its degree)."""
    import synth.quasi_steady as qs

    L, n = 64, 4001
    t = np.linspace(0.0, 1.0, n)
    rpm = 1000.0 * qs.NODE_RATIO ** ((0.2 + 2.3 * t) / qs.CONTACT_SUBDIVISION)
    speed = rpm * 2 * math.pi / 60
    T = 10.0
    tau = T * qs.TORQUE_RATIO ** (-1.3 + 2.9 * np.sin(7 * t) ** 2)
    x = node_position(rpm) * qs.CONTACT_SUBDIVISION
    xt = np.log(tau / T) / math.log(qs.TORQUE_RATIO)
    fine = qs.stencil_nodes(float(x.min()), float(x.max()), points)
    tidx = qs.stencil_nodes(float(xt.min()), float(xt.max()), points)
    assert fine.size >= points and tidx.size >= points
    assert fine[0] <= x.min() and fine[-1] >= x.max()

    # the contact part's mean harmonic alone: a constant in angle, the polynomial across nodes
    parts = np.zeros((fine.size, tidx.size, 3), dtype=complex)
    parts[:, :, 0] = _polynomial(points, fine[:, None].astype(float),
                                 tidx[None, :].astype(float))
    ta = qs.lagrange_weights(np.zeros(n)).astype(np.float32)
    monkeypatch.setattr(qs, "SPEED_POINTS", points)
    monkeypatch.setattr(qs, "TORQUE_POINTS", points)
    got = qs._contact_part((tidx, fine, parts, tau), L, np.zeros(n, dtype=np.int64), ta,
                           speed, T)
    np.testing.assert_allclose(got, _polynomial(points, x, xt), rtol=0, atol=2e-6)
