"""A newcomer's first hour: the README chain on defaults, NaN features, one JSON object per --json.

The chain ``gearcm generate SPEC D && gearcm features D F && gearcm train F --out
M && gearcm evaluate M F`` runs through :func:`synth.app.cli.main`
on a tiny spec with every other option at its default (the README runs it on
``default``); its outputs feed the other tests here.
"""

from __future__ import annotations

import contextlib
import io
import json
import shutil
from importlib.metadata import entry_points

import pytest

from synth.app.cli import main

TINY = """
[dataset]
name = "first-hour"
seed = 3
design = "grid"
repeats = 1
records_per_shard = 6

[parameters]
crack_level_pct = [0, 20, 50]
crack_angle_deg = [20]
limiting_line = ["mll"]
rpm = [900, 1100, 1300]
torque_nm = [8.0, 12.0]
snr_db = [20.0]
duration_s = [0.5]
fs_hz = [25600.0]

[split]
by = ["rpm", "torque_nm"]

[output]
channels = ["accel_y", "tach"]
"""
METHOD2_SHAPE = ["m2_skewness", "m2_kurtosis", "m2_crest_factor"]


def gearcm(argv: list[str]) -> tuple[int, str, str]:
    """Run ``gearcm ARGV`` in this process: (exit code, stdout, stderr)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main([str(a) for a in argv])
    return code, out.getvalue(), err.getvalue()


def one_json_object(stdout: str) -> dict:
    """The single JSON object that is the whole of ``stdout`` (one line)."""
    assert stdout.endswith("\n") and stdout.count("\n") == 1, stdout[:500]
    obj = json.loads(stdout)
    assert isinstance(obj, dict)
    return obj


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    """The README chain on defaults (plus --json), each step's (code, stdout, stderr)."""
    root = tmp_path_factory.mktemp("first-hour")
    spec = root / "spec.toml"
    spec.write_text(TINY)
    d, f, m = root / "D", root / "F", root / "M"
    steps = {"generate": ["generate", spec, d, "--workers", "1"],
             "features": ["features", d, f, "--workers", "1"],
             "train": ["train", f, "--out", m],
             "evaluate": ["evaluate", m, f]}
    results = {name: gearcm([*argv, "--json"]) for name, argv in steps.items()}
    return {"root": root, "spec": spec, "D": d, "F": f, "model": m, "results": results}


def test_readme_chain_runs_on_defaults(chain):
    res = chain["results"]
    for name, (code, _, err) in res.items():
        assert code == 0, f"gearcm {name} failed: {err}"
    feats = one_json_object(res["features"][1])
    assert feats["rows"] == 18 and feats["rows_without_healthy"] == 0
    trained = one_json_object(res["train"][1])
    # The healthy-relative methods are in the table but not in the model (see below).
    assert not [n for n in trained["features"] if n.startswith(("m1_", "m2_"))]
    assert trained["n_records"] == 18 and trained["dropped_nan_features"] == []
    report = one_json_object(res["evaluate"][1])
    # The default evaluation is the domain-shift report: every held-out-condition split the
    # table can make, the model's recipe beside the contrasts.
    assert report["evaluation"]["split"] == "shift" and report["n_scored"] > 0
    assert report["splits"] and all("skipped" in s or s for s in report["splits"].values())
    assert (chain["model"] / "model.skops").is_file()
    assert (chain["model"] / "model-report-shift" / "report.json").is_file()


def test_nan_features_are_named_with_the_switch(chain, tmp_path):
    """With the methods' columns, the self-paired healthy records carry NaN method-2 shape
    indicators: training stops naming them and the switch; the switch leaves them out."""
    code, out, err = gearcm(["train", chain["F"], "--out", tmp_path / "m",
                             "--healthy-relative", "--no-search"])
    assert code == 2 and out == ""
    assert "--drop-nan-features" in err and all(c in err for c in METHOD2_SHAPE)
    assert "Traceback" not in err
    code, out, err = gearcm(["train", chain["F"], "--out", tmp_path / "m",
                             "--healthy-relative", "--drop-nan-features", "--no-search",
                             "--json"])
    assert code == 0, err
    trained = one_json_object(out)
    assert sorted(trained["dropped_nan_features"]) == sorted(METHOD2_SHAPE)
    assert "m1_rms" in trained["features"] and "m2_rms" in trained["features"]
    assert all(c in err for c in METHOD2_SHAPE)  # said on stderr too


# -- every --json path prints exactly one JSON object -------------------------------------

# Commands whose --json output another test already parses as a whole (json.loads of all
# of stdout) with its expensive study; not run twice.
COVERED_ELSEWHERE = {
    "fe": "test_fe_tooth.py", "env": "test_env.py", "simulate": "test_dynamics_cli.py",
    "stiffness": "test_tvms.py", "inspect": "test_inspect.py",
    "paper cantilever": "test_cantilever.py", "paper stiffness": "test_paper_stiffness.py",
    "paper indicators": "test_paper_indicators.py",
}


def _shard(chain):
    return sorted((chain["D"] / "mcap").glob("*.mcap"))[0]


def _csv_recording(tmp_path):
    """Two seconds of a 317 Hz tone as a one-column CSV (a measured recording stand-in)."""
    import numpy as np

    path = tmp_path / "rec.csv"
    t = np.arange(2 * 25600) / 25600
    np.savetxt(path, np.sin(2 * np.pi * 316.67 * t)[:, None], header="accel_y", comments="")
    return path


def _run_resumed(chain, tmp_path):
    out = tmp_path / "run"
    shutil.copytree(chain["D"], out / "dataset")  # gearcm run resumes instead of simulating
    return ["run", "--spec", chain["spec"], "--out", out, "--kind", "logreg", "--workers", "1"]


CASES = {
    "generate": None, "features": None, "train": None, "evaluate": None,  # the chain's own
    "evaluate --split": lambda c, t: ["evaluate", c["model"], c["F"], "--split", "speed",
                                      "--no-search", "--importance-repeats", "0",
                                      "--out", t / "rep"],
    "run": _run_resumed,
    "replay": lambda c, t: ["replay", _shard(c), "--port", "0", "--no-wait", "--exit-at-end",
                            "--rate", "1000"],
    "calibrate": lambda c, t: ["calibrate", "--levels", "50", "--angles", "20",
                               "--out", t / "tables"],
    "gearbox list": lambda c, t: ["gearbox", "list"],
    "gearbox show": lambda c, t: ["gearbox", "show", "paper"],
    "gearbox check": lambda c, t: ["gearbox", "check", "--preset", "paper"],
    "predict": lambda c, t: ["predict", c["model"], c["F"], "--out", t / "pred"],
    "ingest": lambda c, t: ["ingest", _csv_recording(t), "--fs", "25600", "--rpm", "1000",
                            "--out", t / "ingested"],
    "paper fourier": lambda c, t: ["paper", "fourier", "--limiting-line", "straight",
                                   "--positions-per-period", "20", "--terms", "101",
                                   "--no-figure", "--out", t / "fourier"],
}


def test_every_command_has_a_json_case():
    names = {ep.name for ep in entry_points(group="gearcm.commands")} - {"paper", "gearbox"}
    names |= {f"paper {ep.name}" for ep in entry_points(group="gearcm.paper")}
    names |= {"gearbox list", "gearbox show", "gearbox check"}
    assert names <= set(CASES) | set(COVERED_ELSEWHERE), names - set(CASES) - set(
        COVERED_ELSEWHERE)


@pytest.mark.parametrize("case", sorted(CASES))
def test_json_prints_one_object(case, chain, tmp_path, monkeypatch):
    if CASES[case] is None:
        code, out, err = chain["results"][case]
    else:
        argv = CASES[case](chain, tmp_path)
        if case == "calibrate":
            # The JSON path with the FE fit replaced by the shipped table (the fit is tested
            # in test_calibration.py; here only what reaches stdout is).
            from synth import calibration
            from synth.crack_tables import shipped_table_dir, table_name
            from synth.params import paper_pair

            def canned(settings, pair=None, **kwargs):
                name = table_name(paper_pair(), settings.body)
                return json.loads((shipped_table_dir() / name).read_text())

            monkeypatch.setattr(calibration, "build_table", canned)
        code, out, err = gearcm([*argv, "--json"])
    assert code == 0, err
    one_json_object(out)


def test_json_given_before_a_nested_action_counts():
    """``gearcm gearbox --json ACTION`` as ``gearcm gearbox ACTION --json``."""
    code, out, err = gearcm(["gearbox", "--json", "show", "paper"])
    assert code == 0, err
    assert one_json_object(out) == one_json_object(gearcm(["gearbox", "show", "paper",
                                                           "--json"])[1])


def test_json_given_before_a_nested_item_counts(tmp_path):
    """``gearcm paper --json ITEM``: the flag of the paper level is not reset by the item's."""
    argv = ["--limiting-line", "straight", "--positions-per-period", "20", "--terms", "101",
            "--no-figure", "--out", tmp_path]
    code, out, err = gearcm(["paper", "--json", "fourier", *argv])
    assert code == 0, err
    assert one_json_object(out)["n_terms"] == 101
    code, out, _ = gearcm(["paper", "fourier", *argv])
    assert code == 0 and not out.startswith("{")


def test_run_console_prints_default_snr_scores_per_split_and_the_verdict():
    from learn.commands.run import console_summary

    def split(f1):
        return {"macro_f1": f1, "macro_f1_ci95": [f1 - 0.05, f1 + 0.05],
                "recipes": {"pipeline": f1, "plain RF": 0.5, "raw statistics": 0.2}}

    summary = {"records": 10, "features": 3, "model_kind": "rf",
               "goal": {"macro_f1": 0.9, "snr_db": 20.0, "pipeline_over_rf": 0.03,
                        "auc_20pct": 0.95},
               "files": {"report": "r.md"},
               "scores": {"speed": split(0.91), "load": split(0.95),
                          "angle": {"skipped": "only one crack_angle_deg value"},
                          "pooled": {**split(0.93), "over_plain_rf": 0.43, "auc_20pct": 0.99}}}
    text = "\n".join(console_summary(summary))
    assert "speed" in text and "0.910 [0.860, 0.960]" in text and "plain RF 0.500" in text
    assert "load" in text and "0.950" in text and "angle          skipped" in text
    assert text.rstrip().endswith("report: r.md")
    assert "20 dB): met" in text and "+0.430" in text and "0.990" in text
    summary["scores"]["load"] = split(0.89)
    assert "20 dB): NOT met" in "\n".join(console_summary(summary))


def test_evaluate_prints_a_summary_and_names_the_full_report(chain, tmp_path):
    """`gearcm evaluate MODEL FEATURES` printed the whole Markdown report (tables per held-out
    condition, some hundred lines) on the console.  It prints the headline: the model's
    macro-F1 per split beside the contrasts, the pooled difference to the plain RF, the
    AUCs, and the report's path; the report on disk keeps everything."""
    out = tmp_path / "rep"
    code, text, err = gearcm(["evaluate", chain["model"], chain["F"], "--out", out])
    assert code == 0, err
    lines = text.strip().splitlines()
    assert len(lines) <= 16, text
    assert "|---" not in text and "## " not in text and "Per held-out condition" not in text
    assert "macro-F1 on held-out conditions at 20 dB [95 % CI]" in lines[0]
    assert any(x.lstrip().startswith("speed ") and "plain RF" in x for x in lines)
    assert any(x.lstrip().startswith("pooled ") for x in lines)
    assert any(" - plain RF pooled: " in x for x in lines)
    assert any(x.startswith("AUC healthy vs each level") for x in lines)
    assert lines[-1].startswith(f"report: {out / 'report.md'}")
    assert "Per held-out condition" in (out / "report.md").read_text()
