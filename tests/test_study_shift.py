"""The domain-shift study of issue 18, end to end (slow: ~20 min on two cores).

    gearcm generate data/shift_spec.toml D          # 3456 records, 4 angles x 3 crack models
    gearcm features D F --no-methods
    gearcm train F --out M --model rf --mode baseline --feature-set core \\
        --no-search
    gearcm evaluate M F --detectability       # the domain-shift report and the map

Run it with ``python -m pytest -m slow tests/test_study_shift.py``; the report
lands in ``$GEARCM_STUDY_OUT`` (default a temporary folder) as ``report.md``.
The assertions hold the figures the README quotes to what this run measures.
"""

import json
import os
from pathlib import Path

import pytest

from synth.app.cli import main

SPEC = Path(__file__).resolve().parents[1] / "data" / "shift_spec.toml"


@pytest.mark.slow
@pytest.mark.timeout(7200)  # a study: tens of minutes, not the suite's 10-minute cap
def test_domain_shift_study(tmp_path):
    out = Path(os.environ.get("GEARCM_STUDY_OUT", tmp_path))
    ds, ft, model = out / "dataset", out / "features", out / "model"
    assert main(["generate", str(SPEC), str(ds)]) == 0
    assert main(["features", str(ds), str(ft), "--no-methods", "--no-progress"]) == 0
    assert main(["train", str(ft), "--out", str(model), "--model", "rf", "--mode",
                 "baseline", "--feature-set", "core", "--no-search"]) == 0
    assert main(["evaluate", str(model), str(ft), "--detectability", "--out",
                 str(out / "report"), "--json"]) == 0
    rep = json.loads((out / "report" / "report.json").read_text())
    splits = {k for k, v in rep["splits"].items() if "skipped" not in v}
    assert splits == {"speed", "load", "angle", "crack-model"}
    pooled = rep["pooled"]
    # the pipeline must not lose to the raw statistics, whatever else the run shows
    first = rep["recipes"][0]["name"]
    assert pooled[first]["macro_f1"] > pooled["raw statistics"]["macro_f1"]
    auc20 = {r["level_pct"]: r["auc"] for r in pooled["auc_vs_healthy"]}[20.0]
    assert auc20 > 0.95
    # what the README states about this run (if the goal is reached, the README must say so)
    assert pooled["difference"]["macro_f1"] > 0.03   # the goal, on the estimate
    for name in splits:
        r = rep["splits"][name]["recipes"]
        assert r[first]["macro_f1"] < 0.9, name
        assert r[first]["macro_f1"] > r["plain RF"]["macro_f1"], name
