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
