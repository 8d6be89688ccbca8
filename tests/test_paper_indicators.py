"""gearcm paper indicators (Fig. 22), checked with an injected simulator of known structure.

The double's healthy record is a sum of mesh harmonics; a crack adds, once per
revolution, a decaying burst whose amplitude is proportional to the crack
level (each revolution's burst a little weaker, so the largest is the first).
Then the residual faulty − healthy is that burst train scaled by the level:
method-2 RMS must grow exactly in proportion to the crack level and the
method-2 shape indicators (skewness, kurtosis, crest factor) must not change
with it.  Method 1 and the raw indicators are checked against scipy.stats.
"""

import json

import numpy as np
import pandas as pd
import pytest
from scipy import stats

import features.paper_indicators as pi
from features.extract import record_features
from synth.app.cli import main
from synth.dataset import Record

Z = 36


def burst_simulate(scenario):
    fs, n = scenario.fs_hz, scenario.n_samples
    t = np.arange(n) / fs
    fr = scenario.rpm / 60.0
    healthy = sum(a * np.sin(2 * np.pi * h * Z * fr * t + 0.3 * h)
                  for h, a in ((1, 1.0), (2, 0.5), (3, 0.3), (7, 0.8)))
    burst = np.zeros(n)
    for k in range(int(scenario.duration_s * fr) + 1):
        tk = (k + 0.37) / fr
        d = t - tk
        on = d >= 0
        burst[on] += (1.0 - 0.05 * k) * np.exp(-d[on] / 4e-4) * np.sin(2 * np.pi * 3100 * d[on])
    x = healthy + scenario.crack_level_pct / 50.0 * burst
    tach = np.where((t * fr) % 1.0 < 0.02, 5.0, 0.0)
    return Record(fs, {"accel_y": x.astype(np.float32), "tach": tach.astype(np.float32)})


def not_wired_simulate(scenario):
    raise NotImplementedError("the physics chain has not landed")


def no_accel_simulate(scenario):
    rec = burst_simulate(scenario)
    return Record(rec.fs_hz, {"tach": rec.waveforms["tach"]})


@pytest.fixture(scope="module")
def study():
    scen = pi.study_scenarios(duration_s=0.3)
    return scen, pi.run_study(burst_simulate, scen)


def test_scenarios_follow_the_options():
    scen = pi.study_scenarios((0, 25, 50), crack_angle_deg=10, rpm=1200, torque_nm=5,
                              snr_db=30, duration_s=0.5, limiting_line="straight")
    assert [s.crack_level_pct for s in scen] == [0, 25, 50]
    assert {(s.crack_angle_deg, s.rpm, s.torque_nm, s.snr_db, s.duration_s, s.limiting_line)
            for s in scen} == {(10, 1200, 5, 30, 0.5, "straight")}
    assert len({s.seed for s in scen}) == 3
    # the paper's model on the paper's body unless asked otherwise
    assert {(s.limiting_line, s.body) for s in pi.study_scenarios((0, 25))} == {("mll", "rigid")}
    assert {s.body for s in pi.study_scenarios((0, 25), body="elastic")} == {"elastic"}
    with pytest.raises(ValueError, match="include 0"):
        pi.study_scenarios((10, 20))
    with pytest.raises(ValueError, match="crack_level_pct"):
        pi.study_scenarios((0, 60))


def test_raw_and_method1_equal_scipy_stats(study):
    scen, table = study
    recs = {s.crack_level_pct: burst_simulate(s).waveforms["accel_y"].astype(float)
            for s in scen}
    h = recs[0.0]

    def ind(x):
        n = x.size
        d = x - x.mean()
        return {"rms": np.std(x), "skewness": stats.skew(x) * np.sqrt((n - 1) / n),
                "kurtosis": stats.kurtosis(x, fisher=False),
                "crest_factor": np.max(np.abs(d)) / np.std(x)}

    ih = ind(h)
    for _, row in table.iterrows():
        i = ind(recs[row.crack_level_pct])
        for k in pi.INDICATORS:
            assert row[k] == pytest.approx(i[k], rel=1e-9, abs=0)
            assert row["m1_" + k] == pytest.approx(100 * (i[k] - ih[k]) / ih[k], rel=1e-7,
                                                   abs=1e-9)
    assert (table.loc[0, [f"m1_{k}" for k in pi.INDICATORS]] == 0).all()


def test_method2_rms_proportional_to_crack_level_shape_constant(study):
    _, table = study
    f = table[table.crack_level_pct > 0]
    q = f.crack_level_pct.to_numpy()
    # float32 records: the residual is the burst up to float32 rounding of the sum
    np.testing.assert_allclose(f.m2_rms / f.m2_rms.iloc[0], q / q[0], rtol=1e-4)
    for k in ("skewness", "kurtosis", "crest_factor"):
        np.testing.assert_allclose(f["m2_" + k], f["m2_" + k].iloc[0], rtol=1e-3)
    assert table.m2_rms.iloc[0] == 0.0


def test_method2_zone_is_the_first_burst(study):
    scen, table = study
    s = scen[-1]
    r = (burst_simulate(s).waveforms["accel_y"].astype(float)
         - burst_simulate(scen[0]).waveforms["accel_y"].astype(float))
    zone = int(round(2.0 * 60.0 / s.rpm / Z * s.fs_hz))
    peak = int(np.argmax(np.abs(r)))
    assert abs(peak / s.fs_hz - 0.37 * 60 / s.rpm) < 1e-3  # the first burst
    seg = r[peak - zone // 2: peak - zone // 2 + zone]
    assert table.m2_rms.iloc[-1] == pytest.approx(np.std(seg), rel=1e-9)
    assert table.m2_kurtosis.iloc[-1] == pytest.approx(stats.kurtosis(seg, fisher=False),
                                                       rel=1e-9)


def test_summary_by_hand():
    table = pd.DataFrame({
        "crack_level_pct": [0, 10, 20, 50],
        "rms": [1, 1, 1, 1], "skewness": [0] * 4, "kurtosis": [3] * 4, "crest_factor": [2] * 4,
        "m1_rms": [0, 1, 2, 5], "m1_skewness": [0, -10, -30, -80],
        "m1_kurtosis": [0, 2, 1, 3], "m1_crest_factor": [0, 5, 10, 20],
        "m2_rms": [0, 1, 2, 4], "m2_skewness": [np.nan, 0.1, 0.1, 0.1],
        "m2_kurtosis": [np.nan, 4, 3, 2], "m2_crest_factor": [np.nan, 3, 3.5, 3.2]})
    s = pi.indicator_summary(table)
    m1, m2 = s["method1"], s["method2"]
    assert m1["rms"]["monotonic"] == "increasing" and m1["rms"]["change_pct"] == 5
    assert m1["skewness"]["monotonic"] == "decreasing" and m1["skewness"]["spearman"] == -1
    assert m1["kurtosis"]["monotonic"] is None
    assert s["ranking"]["method1"] == ["skewness", "crest_factor", "rms", "kurtosis"]
    assert m2["rms"]["change_pct"] == pytest.approx(300.0)
    assert m2["kurtosis"]["change_pct"] == pytest.approx(-50.0)
    assert m2["skewness"]["monotonic"] is None and np.isnan(m2["skewness"]["spearman"])
    assert s["ranking"]["method2"][:2] == ["rms", "kurtosis"]


def test_cli_writes_figure_table_and_json(tmp_path, capsys):
    out = tmp_path / "fig"
    code = main(["paper", "indicators", "--simulator", "test_paper_indicators:burst_simulate",
                 "--duration", "0.3", "--out", str(out), "--json"])
    assert code == 0
    res = json.loads(capsys.readouterr().out)
    png = (out / "fig22.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 20_000
    csv = pd.read_csv(out / "indicators.csv")
    assert list(csv.columns) == list(pi.COLUMNS) and len(csv) == 6
    np.testing.assert_allclose(csv.m2_rms, res["table"]["m2_rms"], rtol=1e-9)
    assert res["summary"]["ranking"]["method2"][0] == "rms"
    assert res["operating_point"]["rpm"] == 1000 and res["operating_point"]["crack_angle_deg"] == 20
    assert not list(out.glob("*.tmp*"))


@pytest.mark.parametrize("argv, message", [
    (["--rpm", "800:1200:100"], "one speed"),
    (["--crack-level", "10", "20"], "include 0"),
    (["--simulator", "test_paper_indicators:not_wired_simulate"], "not available"),
    (["--simulator", "test_paper_indicators:no_accel_simulate"], "no channel 'accel_y'"),
])
def test_cli_bad_input(tmp_path, capsys, argv, message):
    args = ["paper", "indicators", "--out", str(tmp_path / "x"), "--duration", "0.2"]
    if "--simulator" not in argv:
        args += ["--simulator", "test_paper_indicators:burst_simulate"]
    assert main(args + argv) == 2
    assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()


# --- the default simulator (the dataset stage's physics chain) ---------------------------------

class CountingBurst:
    """burst_simulate with a batch method that records its calls."""

    def __init__(self):
        self.batches = []

    def __call__(self, scenario):
        raise AssertionError("run_study must use batch when there is one")

    def batch(self, scenarios):
        self.batches.append(len(scenarios))
        return [burst_simulate(s) for s in scenarios]


def test_a_batch_simulator_gets_all_levels_at_once():
    sim = CountingBurst()
    table = pi.run_study(sim, pi.study_scenarios(duration_s=0.2))
    assert sim.batches == [6] and len(table) == 6


def test_physics_records_fit_the_study():
    """Records of the physics chain: tachometer at the nominal speed; a healthy pinion (all
    teeth alike) is tooth-periodic, so it has no sidebands at mesh ± shaft orders, while a
    50 % crack on one tooth makes them; the noise has the SNR asked for."""
    from synth.dataset.simulate import simulate_scenario

    scen = pi.study_scenarios((0, 50), limiting_line="straight", duration_s=0.2)
    noisy = pi.study_scenarios((0,), limiting_line="straight", duration_s=0.2, snr_db=10.0)
    recs = simulate_scenario.batch(scen + noisy)
    feats = []
    for s, r in zip(scen, recs, strict=False):
        assert list(r.waveforms) == ["accel_y", "tach"] and r.n_samples == s.n_samples
        feats.append(record_features(r.waveforms["accel_y"], r.fs_hz, r.waveforms["tach"], Z,
                                     tach_kind="signal"))
    healthy, cracked = feats
    for f in feats:
        assert f["shaft_frequency"] == pytest.approx(1000 / 60, rel=1e-9)
    for n in (1, 2, 3):
        assert healthy[f"sb_h1_p{n}"] < 1e-5 * healthy["mesh_h1"]
        assert cracked[f"sb_h1_p{n}"] > 1e-3 * cracked["mesh_h1"]
    clean = recs[0].waveforms["accel_y"].astype(float)
    noise = recs[2].waveforms["accel_y"].astype(float) - clean
    snr = 10 * np.log10(np.var(clean) / np.mean(noise ** 2))
    # noise power from 5120 samples: relative sd sqrt(2/N) = 2 %, 0.09 dB; 3 sd = 0.26 dB
    assert snr == pytest.approx(10.0, abs=0.26)
    # the study on them: method 1 is 0 for the healthy record, method-2 RMS grows with the crack
    table = pi.run_study(simulate_scenario, scen)
    assert (table.loc[0, [f"m1_{k}" for k in pi.INDICATORS]] == 0).all()
    assert table.m2_rms.iloc[0] == 0 and table.m2_rms.iloc[1] > 0
