"""Quasi-steady synthesis (synth.quasi_steady): the steady limit against the harmonic balance,
a smooth run-up and a resonance crossing against the time integrator within and beyond the
stated sweep limits, the limits' closed form and their enforcement, batch independence."""

import math

import numpy as np
import pytest

from synth.dynamics import DynamicsParams
from synth.exceptions import InputError
from synth.harmonic_balance import simulate_harmonic
from synth.mesh_input import PeriodicStiffness
from synth.operating import OperatingPoint, RealisedFluctuation, SpeedProfile
from synth.params import paper_pair
from synth.quasi_steady import (
    MAX_SWEEP,
    MAX_SWEEP_RESONANT,
    quasi_steady_check,
    simulate_quasi_steady,
    sweep_limit,
    sweep_per_mesh_period,
    validity,
)
from synth.sensor import measure
from synth.transient import MAX_STEP, simulate_transient
from synth.tvms import mesh_stiffness

PAIR = paper_pair()
P = DynamicsParams.from_pair(PAIR)
FS = 25600.0


@pytest.fixture(scope="module")
def stiff():
    return PeriodicStiffness.from_curve(mesh_stiffness(PAIR, None, positions_per_period=20))


def _low(x: np.ndarray) -> np.ndarray:
    """The ideal low-pass to fs/2.56 (the two solvers' FIR transition bands differ above)."""
    f = np.fft.rfftfreq(x.size, 1 / FS)
    return np.fft.irfft(np.fft.rfft(x) * (f <= FS / 2.56), x.size)


def _rel(a: np.ndarray, ref: np.ndarray) -> float:
    a, ref = _low(a), _low(ref)
    return float(np.linalg.norm(a - ref) / np.linalg.norm(ref))


def test_sweep_of_a_ramp_is_its_closed_form():
    """η = 2πΩ̇/(z₁Ω²) on a ramp, largest at its slowest point."""
    op = OperatingPoint(SpeedProfile("ramp", 900.0, 1100.0, 0.0, 0.1), 10.0)
    w0 = 900 * 2 * math.pi / 60
    acc = 200 * 2 * math.pi / 60 / 0.1
    expected = 2 * math.pi * acc / (P.pinion_teeth * w0**2)
    assert validity(op, P.pinion_teeth, 0.1) == pytest.approx(expected, rel=1e-6)
    assert sweep_per_mesh_period(op, P.pinion_teeth, np.array([0.2]))[0] == 0.0
    # a load fluctuation counts by its relative rate: u = a cos(2πft) gives
    # max |u̇|/(1 + u) = 2πfa/√(1 − a²) (at cos 2πft = −a)
    fl = RealisedFluctuation(freq=np.array([5.0]), amp=np.array([0.04]), phase=np.array([0.0]))
    op = OperatingPoint(SpeedProfile.constant(1000.0), 10.0, torque_fluctuation=fl)
    t_mesh = 2 * math.pi / (P.pinion_teeth * 1000 * 2 * math.pi / 60)
    eta = validity(op, P.pinion_teeth, 1.0)
    assert eta == pytest.approx(2 * math.pi * 5.0 * 0.04 / math.sqrt(1 - 0.04**2) * t_mesh,
                                rel=1e-5)


def test_constant_speed_is_the_harmonic_balance(stiff):
    op = OperatingPoint(SpeedProfile.constant(1000.0), 10.0)
    q = simulate_quasi_steady(P, [stiff], [op], duration=0.1)
    hb = measure(simulate_harmonic(P, stiff, 1000.0, 10.0), fs=FS, duration=0.1).signal[0]
    assert _rel(q.signals["pinion_accel"][0], hb) < 1e-4


def _wander(rpm: float, amp: float, freq: float, phase: float) -> OperatingPoint:
    """Speed and load u = amp cos(2π freq t + phase) around rpm (smooth: no profile corners)."""
    fl = RealisedFluctuation(freq=np.array([freq]), amp=np.array([amp]),
                             phase=np.array([phase]))
    return OperatingPoint(SpeedProfile.constant(rpm), 10.0, speed_fluctuation=fl,
                          torque_fluctuation=fl)


def _versus_integrator(stiff, op, duration, outputs=("pinion_accel",)):
    """(quasi-steady, reference) with the reference the time integrator at a third of its
    default step (0.003 % from half its step on these cases)."""
    q = simulate_quasi_steady(P, [stiff], [op], duration=duration, outputs=outputs,
                              check=False)
    ref = simulate_transient(P, [stiff], [op], duration=duration, max_step=MAX_STEP / 3,
                             outputs=outputs)
    return q, ref


def test_smooth_run_up_matches_the_integrator(stiff):
    """Run-up 915 → 1092 rpm in 0.2 s with the load rising with it (u = 0.15 sin(2πt − 0.6)):
    η = 0.0015, inside the limit."""
    op = _wander(1000.0, 0.15, 1.0, -math.pi / 2 - 0.6)
    ok, why, eta = quasi_steady_check(P, stiff.mean, op, 0.2, lead=0.2)
    assert ok, why
    assert op.speed(np.array([0.2]))[0] / op.speed(np.array([0.0]))[0] > 1.18
    q, ref = _versus_integrator(stiff, op, 0.2, ("pinion_accel", "mesh_force"))
    err = _rel(q.signals["pinion_accel"][0], ref.signals["pinion_accel"][0])
    force = [s.signals["mesh_force"][0] for s in (q, ref)]
    err_f = _rel(force[0] - force[0].mean(), force[1] - force[1].mean())
    print(f"quasi-steady vs integrator, run-up (eta {eta:.4f}): accel {err:.4f}, "
          f"mesh force {err_f:.4f}")
    assert err <= 0.01 and err_f <= 0.01, (err, err_f)
    # the run-up matters: the steady record at the mean speed is far from it
    steady = simulate_quasi_steady(P, [stiff], [OperatingPoint(SpeedProfile.constant(1000.0),
                                                               10.0)], duration=0.2)
    assert _rel(steady.signals["pinion_accel"][0], ref.signals["pinion_accel"][0]) > 0.3


def test_at_the_mesh_resonance_the_stricter_limit_holds(stiff):
    """Mesh fundamental on the 1719 Hz mode (2865 rpm): within MAX_SWEEP_RESONANT the error is
    ≤ 1 %; at twice that η (still under MAX_SWEEP) it is not, hence the second limit."""
    assert sweep_limit(P, stiff.mean, _wander(2865.0, 0.01, 1.0, 0.0), 0.1) == \
        MAX_SWEEP_RESONANT
    assert sweep_limit(P, stiff.mean, _wander(1000.0, 0.01, 1.0, 0.0), 0.1) == MAX_SWEEP
    inside = _wander(2865.0, 0.02, 10.0, 0.3)
    assert quasi_steady_check(P, stiff.mean, inside, 0.1)[0]
    q, ref = _versus_integrator(stiff, inside, 0.1)
    err = _rel(q.signals["pinion_accel"][0], ref.signals["pinion_accel"][0])
    beyond = _wander(2865.0, 0.02, 21.0, 0.3)
    eta = validity(beyond, P.pinion_teeth, 0.1)
    assert MAX_SWEEP_RESONANT < eta < MAX_SWEEP
    q2, ref2 = _versus_integrator(stiff, beyond, 0.1)
    err2 = _rel(q2.signals["pinion_accel"][0], ref2.signals["pinion_accel"][0])
    print(f"at the resonance: inside the limit {err:.4f}, at eta {eta:.4f} {err2:.4f}")
    assert err <= 0.01 < err2, (err, err2)


def test_ramp_run_up_matches_the_integrator(stiff):
    """Run-up 1000 → 1100 rpm in 0.1 s, both corners inside the record (inertial torque
    step γ|J|/T = 0.11, under MAX_CORNER_STEP): ≤ 1 % over the record and next to each
    corner."""
    op = OperatingPoint(SpeedProfile("ramp", 1000.0, 1100.0, 0.0, 0.1), 10.0)
    assert quasi_steady_check(P, stiff.mean, op, 0.15, lead=0.2)[0]
    q, ref = _versus_integrator(stiff, op, 0.15)
    a, b = _low(q.signals["pinion_accel"][0]), _low(ref.signals["pinion_accel"][0])
    t = np.arange(a.size) / FS
    total = np.linalg.norm(a - b) / np.linalg.norm(b)
    near = [(t > tc - 0.002) & (t < tc + 0.02) for tc in (0.0, 0.1)]
    local = [np.linalg.norm((a - b)[m]) / np.linalg.norm(b[m]) for m in near]
    print(f"ramp run-up: record {total:.4f}, next to the corners {local}")
    assert total <= 0.01 and max(local) <= 0.01, (total, local)


def test_corner_jumps_of_the_slow_forcing_are_exact(stiff):
    """Nearly constant stiffness (the mesh excitation ~0): what is left is the structure's
    response to the slow forcing, whose Ω̇ jumps at the ramp's corners.  Sampled naively
    this was 21 % off next to the corners; the split jump is exact to 1e-3."""
    flat = PeriodicStiffness(stiff.pinion_angle, np.full(stiff.stiffness.shape, stiff.mean)
                             * (1 + 1e-3 * np.cos(P.pinion_teeth * stiff.pinion_angle)))
    op = OperatingPoint(SpeedProfile("ramp", 4000.0, 5000.0, 0.0, 0.08), 10.0)
    q, ref = _versus_integrator(flat, op, 0.1)
    assert _rel(q.signals["pinion_accel"][0], ref.signals["pinion_accel"][0]) < 1e-3


def test_outside_the_validity_it_is_refused(stiff):
    """Refused: large corners (the same run-up in 0.03 s: γ|J|/T = 0.37) and a fast sweep
    (η = 0.066, whose error, forced, exceeds 1 %)."""
    ramp = OperatingPoint(SpeedProfile("ramp", 1000.0, 1100.0, 0.0, 0.03), 10.0)
    with pytest.raises(InputError, match="corner limit"):
        simulate_quasi_steady(P, [stiff], [ramp], duration=0.1)
    fast = _wander(1000.0, 0.15, 40.0, 0.3)
    assert validity(fast, P.pinion_teeth, 0.1) > 10 * MAX_SWEEP
    with pytest.raises(InputError, match="quasi-steady limit"):
        simulate_quasi_steady(P, [stiff], [fast], duration=0.1)
    q = simulate_quasi_steady(P, [stiff], [fast], duration=0.1, check=False)
    ref = simulate_transient(P, [stiff], [fast], duration=0.1)
    assert _rel(q.signals["pinion_accel"][0], ref.signals["pinion_accel"][0]) > 0.01


def test_batch_members_equal_their_runs_alone(stiff):
    ops = [_wander(1000.0 + 20 * i, 0.01 * (i + 1), 2.0, 0.1 * i) for i in range(3)]
    both = simulate_quasi_steady(P, [stiff] * 3, ops, duration=0.05)
    alone = simulate_quasi_steady(P, [stiff], [ops[1]], duration=0.05)
    assert both.signals["pinion_accel"][1].tobytes() == alone.signals["pinion_accel"][0].tobytes()


def test_shared_node_solves_leave_the_bits_alone(stiff):
    """A record whose node solves come from the cache (another record of the same machine at
    the same speeds made them) has the bytes of the same record solved afresh."""
    from synth.quasi_steady import clear_node_cache, node_cache_size

    ops = [_wander(1000.0, 0.01, 2.0, 0.1 * i) for i in range(2)]
    clear_node_cache()
    first = simulate_quasi_steady(P, [stiff], [ops[0]], duration=0.05)
    shared = simulate_quasi_steady(P, [stiff], [ops[1]], duration=0.05)
    nodes = len(first.nodes[0])                     # one kept solve per node
    assert first.nodes == shared.nodes and node_cache_size() == nodes
    clear_node_cache()
    fresh = simulate_quasi_steady(P, [stiff], [ops[1]], duration=0.05)
    assert fresh.signals["pinion_accel"].tobytes() == shared.signals["pinion_accel"].tobytes()
    # a different curve (another machine) is not served another's solves
    other = PeriodicStiffness(stiff.pinion_angle, stiff.stiffness * 1.01)
    simulate_quasi_steady(P, [other], [ops[1]], duration=0.05)
    assert node_cache_size() == 2 * nodes


def test_fractional_fold_is_the_fs_samples_spectrum():
    """_fold with a fractional factor (1.5: the fine grid at 1.5 fs) maps the rfft of the
    fine samples of a periodic signal band-limited below 0.75 fs — tones above fs/2
    included — onto the rfft of its fs samples (the aliasing sum, closed form): exactly,
    to rounding."""
    from synth.quasi_steady import _fold

    n, fs = 400, 1000.0
    bins = np.array([0, 3, 57, 180, 199, 200, 230, 299])      # up to 0.7475 fs; 200 = fs/2
    amp = np.linspace(1.0, 0.3, bins.size)
    phase = np.linspace(0.1, 2.9, bins.size)

    def samples(rate, m):
        t = np.arange(m) / rate
        return sum(a * np.cos(2 * math.pi * b * fs / n * t + p)
                   for a, b, p in zip(amp, bins, phase, strict=True))

    fine = np.fft.rfft(samples(1.5 * fs, 600))
    np.testing.assert_allclose(_fold(fine, 1.5, n), np.fft.rfft(samples(fs, n)),
                               rtol=0, atol=1e-10 * n)


def test_a_fractional_fine_grid_gives_the_integral_grids_record():
    """A field record (Butterworth anti-alias: its mesh harmonics above fs/2 synthesised)
    on the fine grid at 1.5 fs or 1.375 fs (FINE_STEPS = 4 or 8: the smallest multiple of
    fs/4 or fs/8 above twice the highest harmonic) is the record of the whole factor 2
    (FINE_STEPS = 1) to the error sources either
    grid has on its own — the angle tables' 4-point interpolation and the single-precision
    gathers (each ~1e-7 of w, docs/realism.md §4.2) and the linear interpolation of the
    fluctuation's angle and speed between fs samples (~1e-6 of w for these fluctuations) —
    bounded at 1e-5 of the record's rms."""
    import warnings

    import synth.quasi_steady as qs
    from synth.chain import RecordRequest, run_chain
    from synth.realism import read_realism

    req = RecordRequest(rpm=1000.0, torque_nm=200.0, seed=3, snr_db=None, duration_s=0.3,
                        realism=read_realism("field"))
    out = {}
    saved = qs.FINE_STEPS
    try:
        for steps in (1, 4, 8):
            qs.FINE_STEPS = steps
            qs.clear_node_cache()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                out[steps] = run_chain([req])[0].record.waveforms
    finally:
        qs.FINE_STEPS = saved
        qs.clear_node_cache()
    for name in ("accel_y", "accel_2"):
        a = np.asarray(out[1][name], dtype=float)
        for steps in (4, 8):
            b = np.asarray(out[steps][name], dtype=float)
            assert not np.array_equal(a, b)             # the grids did differ
            assert np.sqrt(np.mean((a - b) ** 2)) <= 1e-5 * np.sqrt(np.mean(a ** 2))


def _complex_tables(parts: np.ndarray, L: int) -> np.ndarray:
    """The linear node tables as the synthesis made them before _gather_tables: a complex128
    table torque part + i · error part, wrapped for the 4-point stencil, rounded."""
    tables = np.zeros((parts.shape[0] // 2, L + 3), dtype=complex)
    tables[:, 1:L + 1] = parts[0::2] + 1j * parts[1::2]
    tables[:, 0] = tables[:, L]
    tables[:, L + 1:] = tables[:, 1:3]
    return tables.astype(np.complex64).ravel()


def test_the_gather_tables_are_the_complex_tables_rounded():
    """_gather_tables against the complex128 table rounded to complex64, on node parts like
    the synthesis' (an inverse FFT of a few harmonics) and on random parts: the same bytes."""
    from scipy.fft import irfft

    import synth.quasi_steady as qs

    rng = np.random.default_rng(5)
    L = 360
    spec = np.zeros((6, L // 2 + 1), dtype=complex)
    spec[:, :20] = rng.standard_normal((6, 20)) + 1j * rng.standard_normal((6, 20))
    for parts in (irfft(spec, n=L, axis=-1), rng.standard_normal((4, L)) * 1e3):
        assert qs._gather_tables(parts, L).tobytes() == _complex_tables(parts, L).tobytes()


def test_the_gather_tables_differ_only_in_zero_signs_and_the_gathers_not_at_all():
    """Parts with exact zeros of both signs: the complex sum turns −0 into +0, the direct
    rounding keeps it; equal values, and the gathers' sums (which start from +0, and +0 +
    −0 = +0) the same bytes."""
    import synth.quasi_steady as qs

    rng = np.random.default_rng(8)
    L, n = 64, 2000
    parts = rng.standard_normal((4, L))
    parts[rng.random(parts.shape) < 0.3] = 0.0
    parts[rng.random(parts.shape) < 0.3] = -0.0
    new, old = qs._gather_tables(parts, L), _complex_tables(parts, L)
    assert np.array_equal(new, old) and new.tobytes() != old.tobytes()   # signed zeros met
    stride = L + 3
    i = rng.integers(0, L, n)
    base = i                          # 2 node rows and 2 rows of zeros: stencil rows 0 … 3
    ta = qs.lagrange_weights(rng.uniform(0, 1, n)).astype(np.float32)
    wts = np.zeros((4, n), dtype=np.float32)
    wts[:2] = qs.lagrange_weights(rng.uniform(0, 1, n))[:2].astype(np.float32)
    got = []
    for flat in (new, old):
        flat = np.concatenate([flat, np.zeros(2 * stride, dtype=flat.dtype)])
        acc = np.zeros(n, dtype=np.complex64)
        qs._add_lagrange_gather(acc, flat, base, stride, ta, wts, np.empty_like(acc),
                                np.empty_like(acc))
        got.append(acc)
    assert got[0].tobytes() == got[1].tobytes()
    assert np.count_nonzero(got[0]) > n // 2
