"""The held-out study of ``benchmarks/held_out.py`` (issue #18): its sets differ from the
run's spec only in the conditions they name, every record is at a condition the run never
saw, the "own" draw is the run's machines and the "new" one others.  The study itself on
``gearcm run --quick``'s model is marked slow (about a minute and a half)."""

import importlib.util
import tomllib
from pathlib import Path

import pytest

from synth.dataset.spec import parse_spec
from synth.resources import QUICK_RUN_SPEC, RUN_SPEC, data_path

ROOT = Path(__file__).resolve().parents[1]


def _study():
    path = ROOT / "benchmarks" / "held_out.py"
    spec = importlib.util.spec_from_file_location("held_out", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _base(name=RUN_SPEC) -> tuple[dict, Path]:
    path = data_path(name)
    return tomllib.loads(Path(path).read_text(encoding="utf-8")), Path(path).resolve().parent


@pytest.mark.parametrize("quick", [False, True])
def test_sets_change_only_the_named_conditions(quick):
    study = _study()
    base, base_dir = _base()
    run = parse_spec(base, base_dir)
    seeds, sets = study.read_sets(quick=quick)
    draws = study.machine_draws(base, seeds)
    assert draws["own"] == run.seed and draws["new"] != run.seed
    assert {s["name"] for s in sets} >= {"between", "speed-extremes", "load-extremes",
                                         "angles", "snr", "crack-model"}
    run_ids = {(sc.scenario_id, sc.seed) for sc in run.scenarios()}
    run_params = run.config["parameters"]
    for s in sets:
        for draw, seed in draws.items():
            spec = parse_spec(study.set_spec(base, s["parameters"], name="x", seed=seed),
                              base_dir)
            cfg = spec.config
            # only the named parameters and the dataset's name and seed differ
            for section in set(cfg) | set(run.config):
                if section not in ("parameters", "dataset"):
                    assert cfg.get(section) == run.config.get(section), (s["name"], section)
            assert {k: v for k, v in cfg["dataset"].items() if k not in ("name", "seed")} == \
                {k: v for k, v in run.config["dataset"].items() if k not in ("name", "seed")}
            changed = {k for k in cfg["parameters"] if cfg["parameters"][k] != run_params[k]}
            assert changed and changed <= set(s["parameters"]), (s["name"], changed)
            # held out: some named condition takes only values the run never had
            assert any(not set(cfg["parameters"][k]["values"])
                       & set(run_params[k]["values"]) for k in changed), s["name"]
            scen = spec.scenarios()
            # no record is a repeat of a training record (same scenario id and seed)
            assert not {(sc.scenario_id, sc.seed) for sc in scen} & run_ids
            # every record passes the physical checks generation makes (1700 rpm at the
            # run's 25.6 kHz would not: its set is sampled at 28 kHz)
            from synth.dataset.execute import check_scenarios

            check_scenarios(scen)
            # the own draw holds the run's machines, the new one others
            own = {sc.machine_seed for sc in run.scenarios()}
            assert ({sc.machine_seed for sc in scen} == own) == (draw == "own")


def test_a_run_of_another_spec_is_refused(tmp_path):
    study = _study()
    base, base_dir = _base()
    quick, _ = _base(QUICK_RUN_SPEC)
    (tmp_path / "dataset").mkdir()
    import json

    (tmp_path / "dataset" / "manifest.json").write_text(
        json.dumps({"spec": parse_spec(quick, base_dir).config}), encoding="utf-8")
    with pytest.raises(SystemExit, match="--spec"):
        study.check_run_spec(base, base_dir, tmp_path)


def test_sets_file_refuses_unknown_keys(tmp_path):
    bad = tmp_path / "sets.toml"
    bad.write_text('[[set]]\nname = "x"\nrmp = [900]\n', encoding="utf-8")
    with pytest.raises(ValueError, match="rmp"):
        _study().read_sets(bad)


@pytest.mark.slow
@pytest.mark.timeout(1800)
def test_quick_study_on_the_quick_run(tmp_path):
    from learn.commands.run import main_job

    main_job(None, tmp_path / "run", quick=True, progress=False, detectability=False)
    study = _study()
    res = study.study(tmp_path / "run", spec=data_path(QUICK_RUN_SPEC), quick=True,
                      say=lambda m: None)
    assert set(res["sets"]) >= {"between", "speed-extremes", "angles", "snr", "crack-model"}
    assert not res["warnings"]
    for name, s in res["sets"].items():
        for label, sc in s["scores"].items():
            if "skipped" in sc or "run's baseline" in label:
                continue
            # a healthy record against its own machine's baseline at its operating point
            # reads the detection statistic near 1 whatever the condition
            assert 0.5 < sc["statistic_healthy_median"] < 2.0, (name, label, sc)
    text = study.markdown(res)
    assert "**pooled**" in text and "new machines" in text


def _pred(level, cls, statistic):
    import numpy as np
    import pandas as pd

    n = len(level)
    proba = np.zeros((n, 6))
    proba[np.arange(n), cls] = 1.0
    return {"level": np.asarray(level, float), "cls": np.asarray(cls), "proba": proba,
            "plain": np.zeros(n, dtype=int), "out_of_envelope": np.arange(n) % 2 == 0,
            "features_flag": np.zeros(n, dtype=bool), "statistic": np.asarray(statistic, float),
            "table": pd.DataFrame({"machine_id": ["m0", "m1"] * (n // 2),
                                   "rpm": [900.0] * n, "split_group": ["g"] * n}),
            "n_baseline": 2}


def test_scores_read_the_predictions():
    import warnings

    import numpy as np

    from learn.data import SeverityBins

    study, bins = _study(), SeverityBins()
    level = [0, 0, 20, 20, 50, 50]
    pred = _pred(level, bins.classes(np.asarray(level, float)), [0.9, 1.1, 3, 4, 9, 8])
    sc = study.scores(pred, bins, study._groups(pred["table"]), ("rpm",))
    assert sc["macro_f1"] == 1.0 and sc["auc_20"] == 1.0 and sc["statistic_auc_20"] == 1.0
    assert sc["statistic_healthy_median"] == pytest.approx(1.0)
    assert sc["statistic_healthy_median_by_machine"] == {"m0": 0.9, "m1": 1.1}
    assert sc["out_of_envelope"] == 0.5 and sc["features_outside"] == 0.0
    assert sc["plain_rf"] < 1.0 and sc["by_value"] == {"rpm": {"900.0": 1.0}}
    # a set whose healthy records are all baseline: NaN, not numpy's warning
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        sc = study.scores(_pred([20, 20], [2, 1], [3, 4]), bins, np.array(["a", "b"]))
    assert np.isnan(sc["statistic_healthy_median"]) and np.isnan(sc["auc_20"])
    assert sc["most_confused"] == ["20 %->10 % 1"]
