"""The detectability map's alarm threshold and what its records resolve (learn.shift)."""

import numpy as np
import pandas as pd
import pytest
from scipy.special import expit, logit
from scipy.stats import binom

from learn.data import SeverityBins
from learn.shift import (
    alarm_threshold,
    detectability,
    detectability_markdown,
    false_alarm_resolution,
    plot_detectability,
    rate_bounds,
)

Z99 = 2.3263478740408408   # z_0.99, written out: the test does not call the module's NormalDist


def _forest_vote_table() -> tuple[pd.DataFrame, np.ndarray]:
    """36 healthy records whose crack probability is a 100-tree vote spread over
    0.22-0.90 (as the `gearcm run` forest's: a healthy record is often called 10 %),
    and at each of 4 operating points 6 records of 10 % (votes 0.60-0.85) and of 20 %
    (votes 0.95-1.00): a 20 % crack is above every healthy record."""
    rows, score = [], []
    healthy = np.round(np.linspace(0.22, 0.90, 36), 2)
    ops = [(800.0, 6.0), (800.0, 14.0), (1500.0, 6.0), (1500.0, 14.0)]
    for i, v in enumerate(healthy):
        rpm, tq = ops[i % 4]
        rows.append(dict(crack_level_pct=0.0, rpm=rpm, torque_nm=tq))
        score.append(v)
    for rpm, tq in ops:
        for q, votes in ((10.0, np.linspace(0.60, 0.85, 6)), (20.0, np.linspace(0.95, 1.0, 6))):
            for v in np.round(votes, 2):
                rows.append(dict(crack_level_pct=q, rpm=rpm, torque_nm=tq))
                score.append(v)
    t = pd.DataFrame(rows).assign(snr_db=20.0)
    return t, np.asarray(score)


BINS = SeverityBins((0, 10, 20))


def test_a_probability_is_thresholded_on_its_log_odds(tmp_path):
    t, s = _forest_vote_table()
    h = s[t.crack_level_pct.to_numpy() == 0]
    # on the linear scale the Gaussian 1 % threshold of these votes lies above 1: no
    # score can pass it, and a 20 % crack above every healthy record is "not detected"
    assert h.mean() + Z99 * h.std(ddof=1) > 1.0
    old = detectability(t, s, bins=BINS)
    assert [c["smallest_detected_pct"] for c in old["cells"]] == [None] * 4
    # told the score's bound, the linear rule says so instead of "none"
    bounded = detectability(t, s, bins=BINS, upper=1.0)
    assert not bounded["thresholds"]["20.0"]["resolvable"]
    assert all(not c["resolvable"] for c in bounded["cells"])
    assert "not resolvable" in detectability_markdown(bounded)
    assert plot_detectability(bounded, tmp_path / "bounded.png").stat().st_size > 0
    # on the log-odds (the scale a probability's tail can be Gaussian on) the same
    # rule sets the threshold between the healthy votes and the 20 % ones
    new = detectability(t, s, bins=BINS, probability=True)
    lh = logit(h)
    want = max(expit(lh.mean() + Z99 * lh.std(ddof=1)), np.quantile(h, 0.99))
    thr = new["thresholds"]["20.0"]["threshold"]
    assert thr == pytest.approx(want, rel=1e-12)
    assert h.max() < thr < 0.95
    assert [c["smallest_detected_pct"] for c in new["cells"]] == [20.0] * 4
    assert all(c["pod"] == {10.0: 0.0, 20.0: 1.0} for c in new["cells"])
    assert new["scale"] == "log-odds" and "log-odds" in new["rule"]


def test_log_odds_threshold_of_votes_at_the_bounds_stays_finite():
    # a healthy vote of 0 or 1 would be an infinite log-odds: it is read at the clip, so a
    # healthy record all trees call cracked pulls the threshold to the bound (and the map
    # then says the records cannot resolve the rate) rather than to NaN
    h = np.r_[np.zeros(10), np.ones(3), np.full(20, 0.5)]
    thr = alarm_threshold(h, 0.01, probability=True)
    assert np.isfinite(thr) and 0.99 < thr <= 1.0


def test_rate_bounds_match_closed_forms_and_the_binomial_tail():
    # no event in n: upper bound 1 − (1 − c)^(1/n); all n: lower bound (1 − c)^(1/n)
    assert rate_bounds(0, 36)[1] == pytest.approx(1 - 0.05 ** (1 / 36), rel=1e-9)   # 8.0 %
    assert rate_bounds(6, 6)[0] == pytest.approx(0.05 ** (1 / 6), rel=1e-9)         # 0.61
    assert rate_bounds(0, 36)[0] == 0.0 and rate_bounds(6, 6)[1] == 1.0
    # Clopper-Pearson: at the upper bound p, seeing <= k of n has probability 1 − c
    lo, up = rate_bounds(3, 40)
    assert binom.cdf(3, 40, up) == pytest.approx(0.05, rel=1e-6)
    assert binom.sf(2, 40, lo) == pytest.approx(0.05, rel=1e-6)


def test_false_alarm_resolution_of_36_healthy_records():
    r = false_alarm_resolution(36, 0, 0.01)
    # ln 0.05 / ln 0.99 = 298.07: 299 healthy records without an alarm show 1 %
    assert r["records_for_empirical"] == 299 and r["basis"] == "tail model"
    assert r["smallest_empirical_rate"] == pytest.approx(1 / 36)
    assert r["false_alarm_upper"] == pytest.approx(0.0799, abs=1e-4)
    assert false_alarm_resolution(299, 0, 0.01)["basis"] == "empirical"


def test_crossfit_counts_alarms_of_a_speed_against_the_other_speeds_threshold():
    # healthy scores ~ N(0, 1) at two speeds, N(3, 1) at a third: pooled, the third
    # speed widens the threshold it is tested against; against the other two speeds'
    # threshold its records alarm
    rng = np.random.default_rng(1)
    rows, s = [], []
    for rpm, mu in ((800.0, 0.0), (1000.0, 0.0), (1200.0, 3.0)):
        for v in rng.normal(mu, 1.0, 30):
            rows.append(dict(crack_level_pct=0.0, rpm=rpm, torque_nm=10.0))
            s.append(v)
        rows.append(dict(crack_level_pct=10.0, rpm=rpm, torque_nm=10.0))
        s.append(10.0)
    t = pd.DataFrame(rows).assign(snr_db=20.0)
    s = np.asarray(s)
    det = detectability(t, s, bins=SeverityBins((0, 10)))
    th = det["thresholds"]["20.0"]
    h = t.crack_level_pct.to_numpy() == 0
    want = 0
    for rpm in (800.0, 1000.0, 1200.0):
        own, rest = h & (t.rpm == rpm).to_numpy(), h & (t.rpm != rpm).to_numpy()
        r = s[rest]
        thr = max(np.quantile(r, 0.99), r.mean() + Z99 * r.std(ddof=1))
        want += int((s[own] > thr).sum())
    assert th["crossfit"]["false_alarms"] == want and th["crossfit"]["healthy_records"] == 90
    assert want > th["false_alarms"] + 5


def test_detectability_refuses_bad_input():
    t, s = _forest_vote_table()
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        detectability(t, s * 2, probability=True)
    with pytest.raises(ValueError, match="shape"):
        detectability(t, s[:-1])
    with pytest.raises(ValueError, match="far must be"):
        detectability(t, s, far=0.0)
    with pytest.raises(ValueError, match="far must be"):
        detectability(t, s, pod=1.5)


def test_the_model_map_thresholds_its_crack_probability_on_its_log_odds(tmp_path):
    # the map `gearcm evaluate --detectability` writes for a model: its score is a
    # probability, so the caller must ask for the log-odds
    from learn.commands.evaluate import detectability_files
    from learn.models import train
    from learn.synthetic import feature_table

    table = feature_table(rpm=(800, 1000, 1200), repeats=3, n_noise=0, sigma=0.05)
    model = train(table, kind="rf", search=False, fit_regressor=False)
    det = detectability_files(model, table, tmp_path, workers=1)
    assert det["scale"] == "log-odds" and det["upper"] == 1.0
    assert det["clip"] == 0.005     # half a vote of the 100-tree forest
    assert (tmp_path / "detectability.png").exists()
    assert "fitted tail" in (tmp_path / "detectability.md").read_text()


def test_a_vote_of_no_tree_is_read_at_half_a_vote():
    # 12 healthy votes of a 100-tree forest, one of them 0 (no tree voted crack), the
    # others 0.01-0.58 (as `gearcm run --realism ideal`'s: median 0.14); 10 % cracks at
    # 0.90.  Read at 1e-6, the zero's log-odds (-13.8) widens the Gaussian tail until its
    # 1 % point is ~1 (0.995) and the cracks are missed; read at the votes' resolution,
    # half a vote (0.005: log-odds -5.3), it is 0.80 and they are detected.
    h = np.array([0.0, 0.01, 0.02, 0.04, 0.05, 0.1, 0.12, 0.15, 0.2, 0.25, 0.3, 0.58])
    rows = [dict(crack_level_pct=0.0) for _ in h] + [dict(crack_level_pct=10.0)] * 6
    t = pd.DataFrame(rows).assign(rpm=1000.0, torque_nm=10.0, snr_db=20.0)
    s = np.r_[h, np.full(6, 0.90)]
    bins = SeverityBins((0, 10))
    fine = detectability(t, s, bins=bins, probability=True, clip=1e-6)
    coarse = detectability(t, s, bins=bins, probability=True, clip=0.005)
    for det, eps in ((fine, 1e-6), (coarse, 0.005)):
        lh = logit(np.clip(h, eps, 1 - eps))
        want = max(expit(lh.mean() + Z99 * lh.std(ddof=1)), np.quantile(h, 0.99))
        assert det["thresholds"]["20.0"]["threshold"] == pytest.approx(want, rel=1e-12)
    assert fine["thresholds"]["20.0"]["threshold"] > 0.95
    assert fine["cells"][0]["smallest_detected_pct"] is None
    assert coarse["thresholds"]["20.0"]["threshold"] < 0.85
    assert coarse["cells"][0]["smallest_detected_pct"] == 10.0


def test_probability_step_of_the_model_kinds():
    from sklearn.ensemble import HistGradientBoostingClassifier, RandomForestClassifier
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    from learn.models import probability_step
    from learn.ordinal import OrdinalClassifier

    assert probability_step(RandomForestClassifier(n_estimators=100)) == 0.005
    assert probability_step(make_pipeline(StandardScaler(),
                                          RandomForestClassifier(n_estimators=250))) == 0.002
    assert probability_step(HistGradientBoostingClassifier()) is None
    assert probability_step(OrdinalClassifier()) is None   # calibrated: no vote steps


def test_shift_report_says_why_the_detector_has_no_auc():
    """With every healthy record in the baseline (gearcm generate default) no healthy record is
    scored: the report says so instead of ending its AUC sentence on a bare colon."""
    from learn.shift import shift_markdown

    report = {"recipes": [{"name": "model"}], "n_scored": 24, "n_baseline": 6,
              "baseline_select": "one", "baseline_scope": "all", "interval": "bootstrap",
              "goal": {"macro_f1": 0.9, "snr_db": 20.0, "pipeline_over_rf": 0.03},
              "splits": {}, "detector": {"statistic": "b_resid_band_snr", "what": "residual",
                                         "n": 12, "auc_vs_healthy": []}}
    line = next(x for x in shift_markdown(report).splitlines() if "Detection statistic" in x)
    assert not line.rstrip().endswith(":") and "no healthy record" in line
