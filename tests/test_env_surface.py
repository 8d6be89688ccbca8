"""The fast-mode response surface of gearcm/GearCrack-v0 against exact records between its nodes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from learn.env import RecordSettings, ResponseSurface, SurfaceGrid
from learn.env import surface as surf_mod
from learn.env.surface import DEFAULT_REPEATS, build_surface, simulate_features

# The claim of the surface module doc, at the default record settings.
MAX_ERR_SIGMA, RMS_ERR_SIGMA = 1.0, 0.35
M = 48  # exact records per checked level


def _errors(mu, x):
    """|μ_fast - mean(x)| / σ per feature, σ the exact records' scatter."""
    return np.abs(mu - x.mean(axis=0)) / x.std(axis=0, ddof=1)


@pytest.fixture(scope="module")
def deep_surface():
    """The default level step (2 %) and repeats over 40-50 % at one operating point."""
    grid = SurfaceGrid(levels_pct=(40.0, 42.0, 44.0, 46.0, 48.0, 50.0), rpms=(1000.0,),
                       torques=(10.0,), record=RecordSettings(), repeats=DEFAULT_REPEATS)
    return build_surface(grid)


def test_surface_matches_exact_records_between_nodes(deep_surface):
    """Off-node levels (where the old 5 % grid was 1.6 σ off) against new exact records."""
    rec = RecordSettings()
    errs = []
    for q in (45.0, 49.0):
        x = simulate_features([q] * M, [1000.0] * M, [10.0] * M, rec,
                              seeds=range(10_000, 10_000 + M))
        errs.append(_errors(deep_surface.mean_at(q, 1000.0, 10.0), x))
        if q == 45.0:
            # the same records against a 10 % step (nodes 40 and 50, linear): must fail
            coarse = np.interp(q, [40.0, 50.0], [0, 1])
            mu = (1 - coarse) * deep_surface.mean[0, 0, 0] + coarse * deep_surface.mean[-1, 0, 0]
            assert _errors(mu, x).max() > MAX_ERR_SIGMA
    errs = np.array(errs)
    assert errs.max() <= MAX_ERR_SIGMA, dict(zip(rec.features, errs.max(axis=0), strict=True))
    assert math.sqrt(np.mean(errs ** 2)) <= RMS_ERR_SIGMA
    # the scatter too: the surface's σ within 30 % of the exact records' (48 records: ~10 %)
    sd_fast = np.sqrt(np.einsum("ij,ij->i", *(2 * [deep_surface.root_at(49.0, 1000.0, 10.0)])))
    assert np.all(np.abs(sd_fast / x.std(axis=0, ddof=1) - 1) < 0.3)


def test_log_and_trilinear_interpolation_are_exact_for_their_fields():
    grid = SurfaceGrid(levels_pct=(0.0, 20.0, 50.0), rpms=(800.0, 1200.0),
                       torques=(5.0, 10.0, 15.0),
                       record=RecordSettings(features=("skewness", "fm4")), repeats=2)
    q, n, t = np.meshgrid(grid.levels_pct, grid.rpms, grid.torques, indexing="ij")
    mean = np.stack([-40.0 + 0.3 * q - 0.01 * n + 2.0 * t,  # negative: linear
                     np.exp(1.0 + 0.05 * q)], axis=-1)  # positive: log-linear in level
    root = np.zeros(mean.shape + (2,))
    root[..., 0, 0] = 0.1 + 0.02 * q
    root[..., 1, 1] = 0.5
    s = ResponseSurface(grid, mean, root)
    assert s.mean_at(33.0, 950.0, 7.5)[0] == pytest.approx(-40 + 9.9 - 9.5 + 15.0)
    assert s.mean_at(33.0, 800.0, 10.0)[1] == pytest.approx(math.exp(1 + 0.05 * 33))
    f = s.node_sampler(800.0, 10.0)
    z = np.array([0.3, -1.2])
    expected = s.sample(33.0, 800.0, 10.0, np.random.default_rng(5))
    assert f(33.0, np.random.default_rng(5).standard_normal(2)) == pytest.approx(expected)
    assert f(33.0, z)[0] == pytest.approx(s.mean_at(33.0, 800.0, 10.0)[0] + 0.3 * (0.1 + 0.66))
    x = np.array([s.sample(35.0, 1000.0, 10.0, np.random.default_rng(i))[0]
                  for i in range(4000)])
    assert x.std() == pytest.approx(0.1 + 0.02 * 35.0, rel=0.05)  # 4000 samples: ~1.1 % sd
    with pytest.raises(ValueError, match="rpm"):
        s.mean_at(10.0, 1500.0, 10.0)
    with pytest.raises(ValueError, match="not a node"):
        s.node_sampler(900.0, 10.0)


def test_surface_cache_is_reused_and_keyed(tmp_path, monkeypatch):
    rec = RecordSettings(duration_s=0.2, fs_hz=12800.0, features=("rms", "fm4"))
    grid = SurfaceGrid(levels_pct=(0.0, 50.0), rpms=(1000.0,), torques=(10.0,), record=rec,
                       repeats=2)
    surface = surf_mod.load_surface(grid, tmp_path)
    path = surf_mod.surface_path(grid, tmp_path)
    assert path.is_file()
    monkeypatch.setattr(surf_mod, "build_surface", lambda *a, **k: pytest.fail("rebuilt"))
    again = surf_mod.load_surface(grid, tmp_path)
    np.testing.assert_array_equal(again.mean, surface.mean)
    other = SurfaceGrid(levels_pct=grid.levels_pct, rpms=grid.rpms, torques=grid.torques,
                        record=rec, repeats=3)
    assert surf_mod.surface_path(other, tmp_path) != path
    named = SurfaceGrid(levels_pct=grid.levels_pct, rpms=grid.rpms, torques=grid.torques,
                        record=rec, repeats=2, simulator="realistic")
    assert surf_mod.surface_path(named, tmp_path) != path


def test_a_surface_build_reports_its_nodes_and_a_cached_one_nothing(tmp_path):
    """GearCrackEnv(surface_progress=...) sees (done, total) after each node of a surface
    it builds (the command's bar), and no call when the surface is cached."""
    from learn.env import GearCrackEnv

    rec = RecordSettings(duration_s=0.2, fs_hz=12800.0, features=("rms", "fm4"))
    seen: list = []
    kw = dict(rpms=(1000.0,), torques=(10.0, 15.0), record=rec, surface_levels=(0.0, 50.0),
              surface_repeats=2, cache_dir=tmp_path)
    GearCrackEnv(surface_progress=lambda d, t: seen.append((d, t)), **kw)
    assert seen == [(i, 4) for i in range(1, 5)]
    seen.clear()
    GearCrackEnv(surface_progress=lambda d, t: seen.append((d, t)), **kw)
    assert seen == []


def test_a_record_simulator_callable_drives_the_build_and_the_exact_mode():
    """The switch to another chain (e.g. with nuisance) is the simulator argument."""
    from learn.env import GearCrackEnv

    calls = []

    def sim(levels, rpms, torques, settings, seeds):
        calls.append(len(seeds))
        n = int(settings.duration_s * settings.fs_hz)
        t = np.arange(n) / settings.fs_hz
        tach = (np.sin(2 * np.pi * np.asarray(rpms)[0] / 60 * t) > 0.999).astype(float)
        sig = [np.sin(2 * np.pi * 600 * t) * (1 + q / 100) +
               0.1 * np.random.default_rng(s).standard_normal(n) for q, s in zip(levels, seeds,
                                                                                 strict=True)]
        return sig, [tach] * len(sig)

    rec = RecordSettings(duration_s=0.2, fs_hz=12800.0, features=("rms",))
    grid = SurfaceGrid(levels_pct=(0.0, 50.0), rpms=(1000.0,), torques=(10.0,), record=rec,
                       repeats=3, simulator="toy")
    s = build_surface(grid, sim)
    assert calls == [3, 3] and s.mean[1, 0, 0, 0] > 1.4 * s.mean[0, 0, 0, 0]
    env = GearCrackEnv("exact", rpms=(1000.0,), torques=(10.0,), record=rec, simulator=sim)
    obs, _ = env.reset(seed=0)
    assert calls[-1] == 1 and obs[0] == pytest.approx(np.sqrt(0.5) * 1.04, rel=0.05)


def test_exact_mode_record_lattice_interpolation_error():
    """Deterministic records between lattice levels 0.5 % apart vs simulated directly."""
    from learn.env.surface import ChainRecords

    rec = RecordSettings()
    q = [47.25, 49.75]
    direct, _ = ChainRecords(lattice_pct=None).noiseless(q, [1000.0] * 2, [10.0] * 2, rec)
    fine, _ = ChainRecords(lattice_pct=0.5).noiseless(q, [1000.0] * 2, [10.0] * 2, rec)
    coarse, _ = ChainRecords(lattice_pct=5.0).noiseless(q[:1], [1000.0], [10.0], rec)
    rel = [np.sqrt(np.mean((a - b) ** 2)) / np.std(b) for a, b in zip(fine, direct,
                                                                      strict=True)]
    assert max(rel) < 1e-4, rel  # module doc: about 2e-5 of the signal rms
    assert np.sqrt(np.mean((coarse[0] - direct[0]) ** 2)) / np.std(direct[0]) > 1e-4


def test_record_cache_overflow_keeps_serving(monkeypatch):
    """A full cache is cleared without losing the records of the call that overflowed it."""
    from learn.env import surface as sm

    def fake(levels, rpms, torques, settings):
        return ([np.full(4, q) for q in levels], [np.zeros(4) for _ in levels])

    monkeypatch.setattr(sm, "_noiseless_records", fake)
    c = sm.ChainRecords(lattice_pct=1.0, cache_size=3)
    rec = RecordSettings()
    c.noiseless([1.0, 2.0], [1000.0] * 2, [10.0] * 2, rec)
    sig, _ = c.noiseless([1.0, 3.0, 4.0], [1000.0] * 3, [10.0] * 3, rec)  # overflows
    assert [s[0] for s in sig] == [1.0, 3.0, 4.0]
    sig, _ = c.noiseless([2.5], [1000.0], [10.0], rec)  # between lattice levels 2 and 3
    assert sig[0][0] == pytest.approx(2.5)


@pytest.mark.parametrize("kw,field", [({"features": ("nope",)}, "features"),
                                      ({"snr_db": float("inf")}, "snr_db"),
                                      ({"limiting_line": "curvy"}, "limiting_line")])
def test_record_settings_are_validated(kw, field):
    with pytest.raises(ValueError, match=f"RecordSettings.{field}"):
        RecordSettings(**kw)


@pytest.mark.slow
def test_default_surface_matches_exact_records_at_off_node_levels_everywhere():
    """The full default surface (built once into the user cache) at every operating point."""
    from learn.env import GearCrackEnv

    env = GearCrackEnv()
    rec = env.record
    errs = []
    for n, t in env.operating_points:
        for q in (7.0, 23.0, 37.0, 47.0):
            x = simulate_features([q] * M, [n] * M, [t] * M, rec,
                                  seeds=range(20_000, 20_000 + M))
            errs.append(_errors(env.surface.mean_at(q, n, t), x))
    errs = np.array(errs)
    assert errs.max() <= MAX_ERR_SIGMA and math.sqrt(np.mean(errs ** 2)) <= RMS_ERR_SIGMA


def test_realistic_records_come_from_the_realistic_chain_of_one_machine():
    """RecordSettings(realism=...): observations through synth.chain with the realism
    nuisances; one machine's records share its nuisances, records differ by their own
    (ignoring the realism would give the ideal chain's record: checked against it)."""
    import numpy as np

    from learn.env.surface import (
        ChainRecords,
        RealisticRecords,
        RecordSettings,
        default_simulator,
        simulate_features,
    )

    rec = RecordSettings(duration_s=0.35, fs_hz=12800.0, realism="test-bench",
                         machine_seed=3)
    ideal = RecordSettings(duration_s=0.35, fs_hz=12800.0)
    assert isinstance(default_simulator(rec), RealisticRecords)
    assert isinstance(default_simulator(ideal), ChainRecords)
    sim = RealisticRecords()
    (a, b), _ = sim([0.0, 0.0], [1000.0] * 2, [10.0] * 2, rec, [1, 2])
    (c,), _ = sim([0.0], [1000.0], [10.0], rec, [1])
    assert np.array_equal(a, c)                       # seeded
    assert not np.array_equal(a, b)                   # records draw their own nuisances
    (i,), _ = ChainRecords()([0.0], [1000.0], [10.0], ideal, [1])
    assert a.shape == i.shape and np.abs(a - i).max() > 0.1 * np.abs(i).max()
    # the same machine: the housing modes (transfer path) are the same for both records
    from synth.chain import RecordRequest, run_chain

    outs = run_chain([RecordRequest(rpm=1000.0, torque_nm=10.0, fs_hz=12800.0,
                                    duration_s=0.35, snr_db=20.0, seed=s,
                                    realism=rec.spec, machine_seed=3) for s in (1, 2)])
    m = [o.record.metadata for o in outs]
    key = "realism.transfer.ch1.mode1.frequency_hz"
    assert m[0][key] == m[1][key]
    x = simulate_features([0.0, 30.0], [1000.0] * 2, [10.0] * 2, rec, [5, 6])
    assert x.shape == (2, len(rec.features)) and np.isfinite(x).all()


def test_realistic_surface_key_differs_and_ideal_key_is_unchanged():
    from learn.env.surface import RecordSettings, SurfaceGrid

    # the ideal grid's key (and so its cache files) is the one before realism existed
    assert SurfaceGrid().key() == SurfaceGrid(record=RecordSettings()).key()
    assert SurfaceGrid(record=RecordSettings(realism="test-bench")).key() != SurfaceGrid().key()
    assert SurfaceGrid(record=RecordSettings(realism="test-bench", machine_seed=1)).key() != \
        SurfaceGrid(record=RecordSettings(realism="test-bench")).key()
    import pytest

    from synth.exceptions import InputError
    with pytest.raises(InputError, match="RecordSettings.realism"):
        RecordSettings(realism="nope")
    with pytest.raises(InputError, match="RecordSettings.machine_seed"):
        RecordSettings(realism="test-bench", machine_seed=-1)
