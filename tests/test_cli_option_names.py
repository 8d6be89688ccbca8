"""CLI errors name the option, not the dataclass field it becomes; one option means one thing
everywhere (ingest's --crack-level stops at 50 % like every other command's); and a command
reports only the project's input errors as bad input (exit 2), a bug as a bug (exit 1)."""

from __future__ import annotations

import pytest
from test_ingest import Z, recording, write

from synth.app.cli import main


def gearcm(argv: list[str]) -> int:
    """The exit status of ``gearcm ARGV`` (argparse's refusals exit through SystemExit)."""
    try:
        return main(argv)
    except SystemExit as exc:
        return exc.code


@pytest.mark.parametrize("argv, option, field", [
    (["stiffness", "--no-figure", "--crack-level", "80"], "--crack-level", "Crack."),
    (["stiffness", "--no-figure", "--crack-angle", "90"], "--crack-angle", "Crack."),
    (["simulate", "--crack-level", "60"], "--crack-level", "Crack."),
    (["ingest", "a.csv", "--out", "x", "--rpm", "-5"], "--rpm", "IngestOptions"),
    (["ingest", "a.csv", "--out", "x", "--torque", "nan"], "--torque", "IngestOptions"),
    (["ingest", "a.csv", "--out", "x", "--record-s", "0"], "--record-s", "IngestOptions"),
    (["ingest", "a.csv", "--out", "x", "--pulses-per-rev", "0"], "--pulses-per-rev",
     "IngestOptions"),
])
def test_errors_name_the_option(argv, option, field, tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    write("csv", tmp_path / "a.csv", *recording(0.0, seconds=2.0))
    assert gearcm([*argv, "--out", str(tmp_path / "o")] if argv[0] != "ingest" else argv) == 2
    err = capsys.readouterr().err
    assert option in err and field not in err, err


def test_ingest_crack_level_has_every_commands_range(tmp_path, capsys):
    path = write("csv", tmp_path / "a.csv", *recording(0.0, seconds=2.0))
    argv = ["ingest", str(path), "--teeth", str(Z), "--out"]
    assert gearcm([*argv, str(tmp_path / "a"), "--crack-level", "80"]) == 2
    assert "--crack-level" in capsys.readouterr().err
    assert main([*argv, str(tmp_path / "b"), "--crack-level", "50"]) == 0


@pytest.mark.parametrize("command, target", [("ingest", "features.ingest.ingest"),
                                             ("predict", "learn.commands.predict.predict_files")])
def test_a_bug_is_not_reported_as_bad_input(command, target, tmp_path, monkeypatch, capsys):
    """A plain ValueError inside the work is a bug (exit 1), not the user's input (exit 2)."""
    def broken(*args, **kwargs):
        raise ValueError("operands could not be broadcast together")

    monkeypatch.setattr(target, broken)
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))
    path = write("csv", tmp_path / "a.csv", *recording(0.0, seconds=2.0))
    argv = {"ingest": ["ingest", str(path), "--out", str(tmp_path / "o")],
            "predict": ["predict", str(tmp_path / "m"), str(path), "--out", str(tmp_path / "o")]}
    assert main(argv[command]) == 1
    assert "internal error" in capsys.readouterr().err


# --- every command's operating and crack options, bad values: exit 2, one line, the option

#: command -> the words before the options (no work starts: every value below is refused)
BASES = {
    "simulate": ["simulate", "--no-figure"],
    "stiffness": ["stiffness", "--no-figure"],
    "fe": ["fe"],
    "paper fourier": ["paper", "fourier", "--no-figure"],
    "paper indicators": ["paper", "indicators", "--no-figure"],
    "env": ["env", "evaluate", "--episodes", "2"],
    "ingest": ["ingest", "@CSV", "--out", "@OUT/i"],
    "calibrate": ["calibrate", "--body", "rigid", "--levels", "20", "--angles", "20"],
    "run": ["run", "--quick"],
}
#: option -> bad values, and the commands that have the option
BAD = {
    "--torque": (["0", "-1", "nan", "inf", "x"],
                 ["simulate", "stiffness", "paper fourier", "paper indicators", "env", "ingest",
                  "calibrate"]),
    "--fs": (["0", "nan", "inf"], ["simulate", "paper indicators", "env", "ingest"]),
    "--snr-db": (["nan", "inf", "x"], ["simulate", "paper indicators", "env"]),
    "--duration": (["0", "-1", "nan", "inf"], ["simulate", "paper indicators", "env"]),
    "--rpm": (["0", "nan", "x"], ["simulate", "paper indicators", "env", "ingest"]),
    "--crack-level": (["101", "-1", "nan"],
                      ["simulate", "stiffness", "fe", "paper fourier", "paper indicators",
                       "ingest"]),
    "--crack-angle": (["95", "nan"],
                      ["simulate", "stiffness", "fe", "paper fourier", "paper indicators"]),
    "--limiting-line": (["bogus"], ["simulate", "stiffness", "fe", "paper fourier",
                                    "paper indicators", "run"]),
    "--out": (["@FILE"], ["simulate", "stiffness", "fe", "paper fourier", "paper indicators",
                          "calibrate", "run"]),
}
OPTION_CASES = [(c, o, v) for o, (values, commands) in BAD.items() for c in commands
                for v in values]
#: what a message must not name: the dataclass fields and spec keys the options become
FIELDS = ("torque_nm", "fs_hz", "snr_db", "duration_s", "crack_level_pct", "crack_angle_deg",
          "parameters.", "CalibrationSettings", "GearPair", "Crack.", "IngestOptions")


@pytest.mark.parametrize("command, option, value", OPTION_CASES,
                         ids=[f"{c}{o}={v}" for c, o, v in OPTION_CASES])
def test_every_bad_operating_option_names_itself(command, option, value, tmp_path, monkeypatch,
                                                 capsys):
    """Before: paper fourier's --torque was "GearPair.contact_force.torque = -1", paper
    indicators' --fs "spec: parameters.fs_hz[0] = 0" (--snr-db inf ran), calibrate's
    --torque "CalibrationSettings.torque", a file given as --out did not say --out, and
    paper's errors said "gearcm paper" without the item."""
    import json

    monkeypatch.chdir(tmp_path)
    (tmp_path / "a_file").write_text("not a folder\n")
    csv = write("csv", tmp_path / "a.csv", *recording(0.0, seconds=2.0))

    def fill(words):
        return [str(csv) if w == "@CSV" else str(tmp_path / "a_file") if w == "@FILE"
                else w.replace("@OUT", str(tmp_path)) for w in words]

    argv = fill([*BASES[command], option, value])
    if option != "--out" and "--out" not in argv and command != "env":
        argv += ["--out", str(tmp_path / "o")]
    assert gearcm([*argv, "--json"]) == 2
    out, err = capsys.readouterr()
    lines = [line for line in err.splitlines() if line.strip()]
    assert len(lines) == 1, err
    assert lines[0].startswith(f"gearcm {command}: error: ") and option in lines[0], lines[0]
    assert not any(f in lines[0] for f in FIELDS), lines[0]
    error = json.loads(out)["error"]
    assert error["exit_status"] == 2 and option in error["message"]
    assert error["command"] == f"gearcm {command}"


# --- the other value options whose errors were the dataclass's (found by trying nan and -1
#     on every value option of every command)
MORE = [
    (["simulate", "--no-figure", "--theta", "-1"], "--theta"),
    (["paper", "fourier", "--no-figure", "--theta", "nan"], "--theta"),
    (["fe", "--bore-mm", "-1"], "--bore-mm"),
    (["fe", "--teeth", "-1"], "--teeth"),
    (["fe", "--face-width-mm", "nan"], "--face-width-mm"),
    (["fe", "--module-mm", "-1"], "--module-mm"),
    (["fe", "--body-modulus-factor", "nan"], "--body-modulus-factor"),
    (["paper", "stiffness", "--no-figure", "--levels", "-1", "--angles", "20"], "--levels"),
    (["paper", "stiffness", "--no-figure", "--levels", "20", "--angles", "nan"], "--angles"),
    (["paper", "stiffness", "--no-figure", "--levels", "20", "--angles", "20", "--refine",
      "nan"], "--refine"),
    (["paper", "indicators", "--no-figure", "--duration", "0.2", "--teeth", "-1"], "--teeth"),
    (["train", "@TABLE", "--edges", "nan"], "--edges"),
    (["train", "@TABLE", "--levels", "-1"], "--levels"),
    (["env", "evaluate", "--episodes", "2", "--revenue", "-1"], "--revenue"),
    (["env", "evaluate", "--episodes", "2", "--failure-cost", "nan"], "--failure-cost"),
    (["env", "evaluate", "--episodes", "2", "--surface-repeats", "-1"], "--surface-repeats"),
]


@pytest.mark.parametrize("argv, option", MORE, ids=[" ".join(a) for a, _ in MORE])
def test_other_value_options_name_themselves(argv, option, tmp_path, monkeypatch, capsys):
    """Before: "Gear.bore_radius = -0.001 is outside ..." (in metres, for --bore-mm -1),
    "Crack.theta_deg = nan", "SeverityBins.edges_pct = (nan,)", "GearCrackEnv.revenue =
    -1.0", "Crack.level_percent = -1.0", "FeatureOptions.teeth = -1": the field, not the
    option.  Now the line starts with the option and its value."""
    from learn.synthetic import feature_table

    monkeypatch.chdir(tmp_path)
    table = tmp_path / "t.parquet"
    feature_table(rpm=(800, 1000), torque_nm=(10.0,), repeats=2).to_parquet(table)
    argv = [str(table) if a == "@TABLE" else a for a in argv]
    if argv[0] != "env":
        argv += ["--out", str(tmp_path / "o")]
    assert gearcm(argv) == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1 and ": error: " in lines[0], lines
    assert lines[0].split(": error: ", 1)[1].removeprefix(f"argument {option}: ").startswith(
        option), lines[0]
