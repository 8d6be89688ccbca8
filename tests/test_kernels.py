"""The compiled gathers of synth.kernels against their numpy oracle (synth.quasi_steady's
np.take path, COMPILED_GATHERS = False): the same bits on random tables and weights, and the
same record bytes through the quasi-steady synthesis with tooth separation."""

import math

import numpy as np
import pytest

import synth.quasi_steady as qs
from synth import kernels


def _stencil(rng, n: int, L: int, rows: int):
    """Angle indices i (slowly advancing, wrapped), first stencil rows and weights."""
    i = np.minimum((np.cumsum(rng.uniform(0.0, 3.0, n)) % L).astype(np.int64), L - 1)
    first = rng.integers(0, rows - 3, n)
    return i, first, rng.standard_normal((4, n)).astype(np.float32)


def test_linear_gather_is_the_numpy_gather_bit_for_bit():
    rng = np.random.default_rng(1)
    n, L, nodes = 5003, 97, 7
    stride = L + 3
    flat = (rng.standard_normal(nodes * stride) +
            1j * rng.standard_normal(nodes * stride)).astype(np.complex64)
    i, first, ta = _stencil(rng, n, L, nodes)
    wts = rng.standard_normal((4, n)).astype(np.float32)
    base = first * stride + i
    start = (rng.standard_normal(n) + 1j * rng.standard_normal(n)).astype(np.complex64)
    ref, got = start.copy(), start.copy()
    qs._add_lagrange_gather(ref, flat, base, stride, ta, wts, np.empty_like(ref),
                            np.empty_like(ref))
    kernels.linear_gather(kernels.as_pairs(got), kernels.as_pairs(flat), base, stride, ta, wts)
    assert got.tobytes() == ref.tobytes()
    # and it is the interpolation it claims (double precision, to float32 rounding)
    T = flat.astype(complex).reshape(nodes, stride)
    direct = start.astype(complex) + sum(
        wts[k] * sum(ta[j] * T[first + k, i + j] for j in range(4)) for k in range(4))
    np.testing.assert_allclose(got, direct, rtol=0, atol=2e-5 * np.abs(direct).max())


@pytest.mark.parametrize("points", [2, 3, 4])
def test_contact_gather_is_the_numpy_contact_part_bit_for_bit(points, monkeypatch):
    """_contact_part with the kernel and with np.take: the same float32 sums, for the
    stencil lengths the contact part allows."""
    rng = np.random.default_rng(points)
    n, L = 4001, 64
    t = np.linspace(0.0, 1.0, n)
    rpm = 1000.0 * qs.NODE_RATIO ** ((0.2 + 2.3 * t) / qs.CONTACT_SUBDIVISION)
    speed = rpm * 2 * math.pi / 60
    T = 10.0
    tau = T * qs.TORQUE_RATIO ** (-1.3 + 2.9 * np.sin(7 * t) ** 2)
    x = qs.node_position(rpm) * qs.CONTACT_SUBDIVISION
    xt = np.log(tau / T) / math.log(qs.TORQUE_RATIO)
    fine = qs.stencil_nodes(float(x.min()), float(x.max()), points)
    tidx = qs.stencil_nodes(float(xt.min()), float(xt.max()), points)
    parts = rng.standard_normal((fine.size, tidx.size, 9)) + \
        1j * rng.standard_normal((fine.size, tidx.size, 9))
    i = np.minimum((np.cumsum(rng.uniform(0.0, 2.0, n)) % L).astype(np.int64), L - 1)
    ta = qs.lagrange_weights(rng.uniform(0, 1, n)).astype(np.float32)
    monkeypatch.setattr(qs, "SPEED_POINTS", points)
    monkeypatch.setattr(qs, "TORQUE_POINTS", points)
    corr = (tidx, fine, parts, tau)
    got = qs._contact_part(corr, L, i, ta, speed, T)
    monkeypatch.setattr(qs, "COMPILED_GATHERS", False)
    ref = qs._contact_part(corr, L, i, ta, speed, T)
    assert got.tobytes() == ref.tobytes()
    assert np.abs(ref).max() > 0.1


def test_a_separating_record_has_the_numpy_gathers_bytes(monkeypatch):
    """A field-preset record at 10 N m (its linear mesh force negative: both gathers run)
    through the synthesis with the kernels and with np.take: the same bytes."""
    from test_contact_moving import FS, _field

    req, real, curve = _field(3, 1000.0, 0.08)
    kw = dict(fs=FS, duration=0.08, outputs=("mesh_force", "pinion_accel"),
              record_channels=[real.channels], separation="if-lost")
    got = qs.simulate_quasi_steady(req.dynamics, [curve], [real.operating], **kw)
    monkeypatch.setattr(qs, "COMPILED_GATHERS", False)
    ref = qs.simulate_quasi_steady(req.dynamics, [curve], [real.operating], **kw)
    assert ref.linear_mesh_force[0].min() < 0
    for name in kw["outputs"]:
        assert got.signals[name][0].tobytes() == ref.signals[name][0].tobytes()
    for ch, (gear, shaft) in ref.channel_signals[0].items():
        assert got.channel_signals[0][ch][0].tobytes() == gear.tobytes()
        assert got.channel_signals[0][ch][1].tobytes() == shaft.tobytes()


def test_as_pairs_refuses_what_it_cannot_view():
    with pytest.raises(ValueError, match="complex64"):
        kernels.as_pairs(np.zeros(4, dtype=complex))
    with pytest.raises(ValueError, match="complex64"):
        kernels.as_pairs(np.zeros(8, dtype=np.complex64)[::2])


def test_the_compiled_weights_are_numpys_bit_for_bit(monkeypatch):
    """The angle and node weights of the gathers (quasi_steady.lagrange_weights in double,
    rounded to float32; the contact part's clipped float32 stencil) from the kernels and
    from numpy, over several periods and node ranges, integers and ends included."""
    rng = np.random.default_rng(11)
    n = 20001
    pos = np.concatenate([rng.uniform(0, 5000, n), np.arange(0.0, 50.0), [4999.999999]])
    i = np.minimum(pos.astype(np.int64), 4999)
    ta = np.empty((4, pos.size), dtype=np.float32)
    kernels.angle_weights(pos, i, ta)
    assert ta.tobytes() == qs.lagrange_weights(pos - i).astype(np.float32).tobytes()
    x = np.concatenate([rng.uniform(-1.5, 9.5, n), np.arange(-1.0, 10.0, 0.5)])
    n0 = np.empty(x.size, dtype=np.int64)
    wts = np.empty((4, x.size), dtype=np.float32)
    kernels.floor_weights(x, n0, wts)
    ref0 = np.floor(x).astype(np.int64)
    assert n0.tobytes() == ref0.tobytes()
    assert wts.tobytes() == qs.lagrange_weights(x - ref0).astype(np.float32).tobytes()
    got = qs._stencil_weights(x, 9, 4, np.float32)
    monkeypatch.setattr(qs, "COMPILED_GATHERS", False)
    ref = qs._stencil_weights(x, 9, 4, np.float32)
    assert got[0].tobytes() == ref[0].tobytes() and got[1].tobytes() == ref[1].tobytes()
    assert got[1].dtype == np.float32 and ref[0].min() == 0 and ref[0].max() == 5


def test_the_gather_tables_are_the_complex_tables_rounded():
    """_gather_tables against the complex128 table rounded to complex64 (what the synthesis
    made before), on node parts like the synthesis' (an inverse FFT of a few harmonics) and
    on random parts: the same bytes."""
    from scipy.fft import irfft

    rng = np.random.default_rng(5)
    L = 360
    spec = np.zeros((6, L // 2 + 1), dtype=complex)
    spec[:, :20] = rng.standard_normal((6, 20)) + 1j * rng.standard_normal((6, 20))
    for parts in (irfft(spec, n=L, axis=-1), rng.standard_normal((4, L)) * 1e3):
        tables = np.zeros((parts.shape[0] // 2, L + 3), dtype=complex)
        tables[:, 1:L + 1] = parts[0::2] + 1j * parts[1::2]
        tables[:, 0] = tables[:, L]
        tables[:, L + 1:] = tables[:, 1:3]
        ref = tables.astype(np.complex64).ravel()
        assert qs._gather_tables(parts, L).tobytes() == ref.tobytes()


def test_a_short_run_gathers_in_numpy_and_a_long_one_compiled(monkeypatch):
    """Without synth.kernels loaded, the first COMPILE_AFTER records of a process keep the
    numpy gathers (no numba import for a short run), the later ones get the kernels;
    loaded already, the kernels at once; COMPILED_GATHERS = False, never."""
    import sys

    monkeypatch.delitem(sys.modules, "synth.kernels")
    monkeypatch.setattr(qs, "COMPILE_AFTER", 5)
    monkeypatch.setattr(qs, "_records_synthesised", [4])
    assert qs._compiled_gathers() is None
    qs._records_synthesised[0] = 5
    assert qs._compiled_gathers() is kernels
    qs._records_synthesised[0] = 0
    monkeypatch.setitem(sys.modules, "synth.kernels", kernels)
    assert qs._compiled_gathers() is kernels                   # loaded: at once
    monkeypatch.setattr(qs, "COMPILED_GATHERS", False)
    assert qs._compiled_gathers() is None


def test_compiled_in_one_worker_and_numpy_in_two_give_the_same_dataset(tmp_path, monkeypatch):
    """A field dataset whose records lose contact, generated in this process with the
    kernels (loaded here) and by two spawned workers (whose few records stay below
    COMPILE_AFTER: numpy's gathers): the same bytes."""
    import sys
    import warnings

    from synth.dataset import generate, loads_spec

    spec = loads_spec("""
[dataset]
seed = 5
records_per_shard = 1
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
    monkeypatch.setitem(sys.modules, "synth.kernels", kernels)
    assert qs._compiled_gathers() is kernels
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        generate(spec, tmp_path / "one", workers=1)
        generate(spec, tmp_path / "two", workers=2)
    files = {p.relative_to(tmp_path / "one"): p.read_bytes()
             for p in sorted((tmp_path / "one").rglob("*.parquet"))}
    assert len(files) == 2
    for rel, data in files.items():
        assert (tmp_path / "two" / rel).read_bytes() == data
