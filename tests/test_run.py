"""gearcm run: the main job end to end on tiny specs (the real chain, no doubles)."""

import json

from learn.commands.run import main_job

TINY = """
[dataset]
name = "tiny-run"
seed = 7
design = "grid"
repeats = 2
records_per_shard = 8

[parameters]
crack_level_pct = [0, 50]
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
mcap_block = 1024
parquet_compression = "zstd"

# The paper's model on its rigid body: this tests the pipeline, whose tiny grid (4 records
# per class and speed) held out at the slowest speed is learnable there (measured 1.0 at
# every condition).  On the chain's default elastic body the same grid scores 0.33 at
# 900 rpm when trained on 1100 and 1300 rpm (the softer mesh moves the response with
# speed); the main job's own numbers are in the README.
[model]
body = "rigid"
"""


def test_main_job_quick(tmp_path):
    """`gearcm run --quick`: the default job's chain (realism on two machines, crack
    angles, baseline-referenced pipeline, domain-shift report) on 16 short records."""
    out = tmp_path / "run"
    summary = main_job(None, out, workers=1, progress=False, quick=True)
    assert summary["records"] == 16 and summary["realism"]["preset"] == "test-bench"
    # one healthy record per machine and operating point is the baseline, never scored
    assert summary["baseline_records"] == 4 and summary["scored_records"] == 12
    scores = summary["scores"]
    assert {"speed", "angle", "machine", "pooled"} <= set(scores)
    assert "skipped" in scores["load"]           # one load in the quick spec
    pooled = scores["pooled"]
    assert 0.0 <= pooled["macro_f1"] <= 1.0 and set(pooled["recipes"]) >= {"plain RF",
                                                                           "raw statistics"}
    # What these 12 scored records can measure is the detection statistic, trained on
    # nothing: healthy against 50 % measured 1.00 (0.95 before the tachometer's pulses were
    # fitted at these speeds, 900 and 1300 rpm, which are not whole numbers of samples a
    # revolution); one blind to the crack gives 0.5 in expectation.  The model's skill is
    # not: each fold trains on 6 records (pooled macro-F1 0.49-0.56 over the chain's
    # versions, a model that ignored the crack giving 0.5); it is measured on the full
    # run (tests/test_study_run.py) and on synthetic tables (tests/test_learn_baseline.py).
    det = json.loads((out / "evaluation" / "report.json").read_text())["detector"]
    (row,) = [r for r in det["auc_vs_healthy"] if r["level_pct"] == 50.0]
    assert row["auc"] > 0.9, det
    report = (out / "report.md").read_text()
    assert "## Headline" in report and "| speed |" in report and "| angle |" in report
    assert "| pooled |" in report and "shift.png" in report
    # the run's own design, not the shipped spec's words (0-50 % in six classes)
    assert "pinion acceleration" in report and "crack levels 0-50 % in 2 classes" in report
    for key in ("dataset", "features", "model", "report", "figure", "detectability"):
        assert (tmp_path / summary["files"][key]).exists(), key
    assert json.loads((out / "report.json").read_text())["records"] == 16
    # the files checked before the work in a user's folder are the ones written
    from learn.commands.run import RUN_FILES
    from synth.folders import MARKER

    written = {p.relative_to(out).as_posix() for p in [*out.iterdir(),
                                                       *(out / "evaluation").iterdir()]
               if p.is_file() and p.name != MARKER}
    assert written == set(RUN_FILES)


def test_run_cli_quick_refuses_a_spec_too(tmp_path, capsys):
    from synth.app.cli import main

    assert main(["run", "--quick", "--spec", str(tmp_path / "x.toml"), "--out",
                 str(tmp_path / "o")]) == 2
    assert "--quick" in capsys.readouterr().err


def test_run_realism_option_replaces_the_preset_and_keeps_the_machines(tmp_path):
    from learn.commands.run import run_spec
    from synth.resources import QUICK_RUN_SPEC, data_path

    quick = data_path(QUICK_RUN_SPEC)
    spec = run_spec(quick, realism="field")
    assert spec.config["realism"]["machines"] == 2 and spec.n_scenarios == 16
    assert spec.config["realism"]["transfer"]["channels"] == 2
    assert "realism" not in run_spec(quick, realism="ideal").config


def test_main_job_on_another_gearbox(tmp_path):
    """`gearcm run --gearbox PRESET`: the tiny run on each shipped preset with the spec's
    own crack model (the MLL, from the preset's shipped calibration table); a pair without
    a table is refused with the command that makes one (see test_calibration_cache)."""
    import pytest

    from synth.gearbox import preset_dir, preset_names

    spec = tmp_path / "spec.toml"
    spec.write_text(TINY.replace("rpm = [900, 1100, 1300]", "rpm = [900, 1300]")
                    .replace("torque_nm = [8.0, 12.0]", "torque_nm = [10.0]"))
    for name in preset_names():
        out = tmp_path / name
        summary = main_job(spec, out, workers=1, progress=False, gearbox=name,
                           detectability=False)
        assert summary["gearboxes"] == [name] and summary["records"] == 8
        assert (out / "report.md").is_file()
    # wu2008 with m = 3 mm: no table; the scenario is named, then the command
    text = (preset_dir() / "wu2008.toml").read_text()
    assert text.count("module_mm = 3.2") == 1
    other = tmp_path / "wu-m3.toml"
    other.write_text(text.replace("module_mm = 3.2", "module_mm = 3.0"))
    with pytest.raises(ValueError, match="scenario .* no crack calibration table for the 19:48 "
                                         "pair .*gearcm calibrate --gearbox"):
        main_job(spec, tmp_path / "mll", workers=1, progress=False, gearbox=str(other))


def test_run_takes_the_fe_map_as_the_other_commands_do(tmp_path, capsys):
    """`--limiting-line fe-map` was a usage error for run alone; it now means what it means
    in simulate, stiffness and fe (the calibrated FE map).  On the rigid body the FE map
    refuses cracks whose tip is below the root circle (the quick spec's 50 % at 40 deg): the
    refusal comes before any record is made and names --body elastic, which run now has."""
    from learn.commands.run import run_spec
    from synth.app.cli import build_parser, main
    from synth.resources import QUICK_RUN_SPEC, data_path

    argv = ["run", "--quick", "--limiting-line", "fe-map", "--body", "elastic"]
    args = build_parser(argv).parse_args(argv)
    assert (args.limiting_line, args.body) == ("fe-map", "elastic")
    spec = run_spec(data_path(QUICK_RUN_SPEC), limiting_line="fe-map", body="elastic")
    assert {(s.limiting_line, s.body) for s in spec.scenarios()} == {("fe-map", "elastic")}
    out = tmp_path / "rigid"
    assert main(["run", "--quick", "--limiting-line", "fe-map", "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "rigid body" in err and "--body elastic" in err
    assert not (out / "dataset").exists()


def test_a_run_refused_at_the_spec_check_leaves_no_folder_it_made(tmp_path, capsys):
    """Before: `gearcm run --limiting-line fe-map` on the rigid body was refused at the
    dataset's check and left OUT behind holding only gearcm-folder.json.  The folders the
    run made (OUT and its missing parents) go; a folder the user had stays, an empty one
    without the marker the run wrote (it kept it before)."""
    from synth.app.cli import main

    out = tmp_path / "new" / "run"
    argv = ["run", "--quick", "--limiting-line", "fe-map", "--no-progress", "--out"]
    assert main([*argv, str(out)]) == 2
    assert "--body elastic" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
    mine = tmp_path / "mine"
    mine.mkdir()
    assert main([*argv, str(mine)]) == 2
    assert mine.is_dir() and list(mine.iterdir()) == []   # as empty as it was, no marker
    (mine / "notes.txt").write_text("the user's\n")       # a folder holding a user's file
    assert main([*argv, str(mine)]) == 2
    assert [p.name for p in mine.iterdir()] == ["notes.txt"]   # kept, nothing added


def test_remove_unused_removes_only_a_marker_and_the_empty_folders_made(tmp_path):
    from synth.folders import MARKER, missing_folders, prepare_folder, remove_unused

    out = tmp_path / "a" / "b"
    made = missing_folders(out)
    assert made == [out, tmp_path / "a"]
    prepare_folder(out, "run")
    (out / "x.txt").write_text("kept\n")          # something else: nothing removed
    assert not remove_unused(made) and (out / "x.txt").exists()
    (out / "x.txt").unlink()
    (tmp_path / "a" / "other").mkdir()            # a parent that now holds more: kept
    assert remove_unused(made) and not out.exists()
    assert (tmp_path / "a" / "other").is_dir()
    assert not remove_unused([]) and not (tmp_path / "a" / MARKER).exists()


def test_run_refuses_a_users_file_before_the_work(tmp_path, monkeypatch, capsys):
    """Before: a run into a user's folder holding report.md generated, extracted, trained
    and evaluated (30-90 s), then was refused at the report."""
    import synth.dataset.execute
    from synth.app.cli import main

    def no_work(*args, **kwargs):
        raise AssertionError("the work started")

    monkeypatch.setattr(synth.dataset.execute, "generate", no_work)
    folder = tmp_path / "mine"
    (folder / "evaluation").mkdir(parents=True)
    (folder / "evaluation" / "shift.png").write_text("mine\n")
    assert main(["run", "--quick", "--out", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "shift.png" in err and "did not write" in err
    assert (folder / "evaluation" / "shift.png").read_text() == "mine\n"


def test_run_report_names_its_own_sensor_and_levels():
    """My run (a gear-side accelerometer, cracks 0-30 %) read "pinion acceleration ... crack
    levels 0-50 % in six classes" in its report.md, the shipped spec's words."""
    from learn.commands.run import _levels_text, _signal_text

    mine = {"sensors": ["gear"], "crack_levels_pct": [0.0, 15.0, 30.0]}
    assert _signal_text(mine).startswith("gear acceleration")
    assert _levels_text(mine, {"n_classes": 3}) == "crack levels 0-30 % in 3 classes"
    assert _signal_text({}).startswith("pinion acceleration")       # a summary from before

