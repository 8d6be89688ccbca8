"""The CLI's one error boundary: bad input exits 2 with one line; a bug exits 1 and keeps
its traceback (in a file, or on stderr with --debug)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import synth.app.commands.stiffness as stiffness
from synth.app.cli import main
from synth.exceptions import InputError


def _boom(exc):
    def run(args):
        raise exc
    return run


@pytest.mark.parametrize("exc", [ValueError("internal invariant broken"),
                                 TypeError("unsupported operand"), KeyError("x"),
                                 RecursionError("deep"), ZeroDivisionError("division")])
def test_a_bug_is_not_passed_off_as_bad_input(monkeypatch, capsys, tmp_path, exc):
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)
    monkeypatch.setattr(stiffness, "run", _boom(exc))
    assert main(["stiffness"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "internal error" in err[0] and type(exc).__name__ in err[0]
    path = Path(err[0].split("full traceback in ")[1].split(" (or rerun")[0])
    text = path.read_text()
    assert "Traceback" in text and "raise exc" in text and path.parent == tmp_path


def test_debug_shows_the_traceback(monkeypatch, capsys):
    monkeypatch.setattr(stiffness, "run", _boom(ValueError("internal")))
    for argv in (["--debug", "stiffness"], ["stiffness", "--debug"]):
        assert main(argv) == 1
        err = capsys.readouterr().err
        assert "Traceback" in err and "traceback shown above" in err


@pytest.mark.parametrize("exc, says", [
    (InputError("--torque = -1 is outside"), "--torque = -1"),
    (PermissionError(13, "Permission denied", "/x/out"), "/x/out: Permission denied"),
    (FileNotFoundError(2, "No such file or directory", "spec.toml"), "spec.toml"),
    (IsADirectoryError(21, "Is a directory", "out"), "out: Is a directory"),
    (OSError(28, "No space left on device", "big.parquet"), "no space left"),
    (MemoryError("Unable to allocate 224. GiB"), "not enough memory"),
])
def test_expected_errors_are_one_line_with_exit_2(monkeypatch, capsys, exc, says):
    monkeypatch.setattr(stiffness, "run", _boom(exc))
    assert main(["stiffness"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("gearcm stiffness: error: ") and says in err[0]


def test_keyboard_interrupt(monkeypatch, capsys):
    monkeypatch.setattr(stiffness, "run", _boom(KeyboardInterrupt()))
    assert main(["stiffness"]) == 130
    assert "interrupted" in capsys.readouterr().err


def test_a_failed_check_still_prints_its_json_report(tmp_path, capsys):
    from mcap.writer import Writer

    path = tmp_path / "bad.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("s", "jsonschema", b'{"type": "string"}')
        ch = w.register_channel("/x", "json", sid)
        w.add_message(ch, log_time=1, publish_time=1, data=b"1")
        w.finish()
    assert main(["inspect", str(path), "--validate", "--json"]) == 2
    out, err = capsys.readouterr()
    report = json.loads(out)["validation"]
    assert json.loads(out)["error"]["exit_status"] == 2
    assert report["ok"] is False and report["checks"]["json_payloads"] == "failed"
    assert len(err.strip().splitlines()) == 1 and "fails validation" in err


def _one_json_line(out: str) -> dict:
    assert out.endswith("\n") and out.count("\n") == 1, out[:300]
    obj = json.loads(out)
    assert isinstance(obj, dict)
    return obj


@pytest.mark.parametrize("exc, status, kind", [
    (InputError("--torque = -1 is outside"), 2, "input"),
    (FileNotFoundError(2, "No such file or directory", "spec.toml"), 2, "input"),
    (ValueError("internal invariant broken"), 1, "internal"),
    (KeyboardInterrupt(), 130, "interrupted"),
])
def test_json_failure_is_still_one_json_object(monkeypatch, capsys, tmp_path, exc, status,
                                               kind):
    """A script reading --json gets one object on failure too: the error line and the exit
    status, so that it never parses an empty stdout; stderr keeps its one line."""
    monkeypatch.setenv("TMPDIR", str(tmp_path))
    import tempfile
    monkeypatch.setattr(tempfile, "tempdir", None)
    monkeypatch.setattr(stiffness, "run", _boom(exc))
    assert main(["stiffness", "--json"]) == status
    out, err = capsys.readouterr()
    obj = _one_json_line(out)
    assert obj["error"]["exit_status"] == status and obj["error"]["kind"] == kind
    assert obj["error"]["command"] == "gearcm stiffness"
    line = err.strip().splitlines()
    assert len(line) == 1 and obj["error"]["message"] in line[0]


@pytest.mark.parametrize("argv", [["stiffness", "--json", "--bogus"],
                                  ["stiffness", "--json", "--torque", "x"],
                                  ["--json", "stiffness"],
                                  ["paper", "--json", "fourier", "--terms", "x"]])
def test_json_usage_error_is_one_json_object(capsys, argv):
    with pytest.raises(SystemExit) as info:
        main(argv)
    assert info.value.code == 2
    out, err = capsys.readouterr()
    obj = _one_json_line(out)
    assert obj["error"]["exit_status"] == 2 and obj["error"]["kind"] == "usage"
    assert len(err.strip().splitlines()) == 1 and obj["error"]["message"] in err


def test_help_with_json_is_not_an_error(capsys):
    with pytest.raises(SystemExit) as info:
        main(["stiffness", "--json", "--help"])
    assert info.value.code == 0
    assert "usage:" in capsys.readouterr().out



def test_gearcm_warnings_are_one_line_without_source(tmp_path):
    """A gearcm warning on the command line reads as the errors do: one line naming it, not
    Python's file path and source line (gearcm run --quick showed two such pairs)."""
    import os
    import subprocess
    import sys

    argv = [sys.executable, "-c", "from synth.app.cli import main; raise SystemExit(main())",
            "stiffness", "--body", "rigid", "--crack-level", "50", "--crack-angle", "40",
            "--limiting-line", "mll", "--no-figure", "--out", str(tmp_path / "st")]
    env = dict(os.environ, MPLBACKEND="Agg")
    done = subprocess.run(argv, capture_output=True, text=True, env=env, timeout=300)
    assert done.returncode == 0, done.stderr
    lines = [x for x in done.stderr.splitlines() if x.strip()]
    assert len(lines) == 1, done.stderr
    assert lines[0].startswith("gearcm: warning: ") and "rigid" in lines[0]
    assert "CrackIntoRigidBodyWarning" in lines[0] and ".py:" not in lines[0]


def test_other_warnings_keep_pythons_format():
    from synth.exceptions import format_warning

    text = format_warning(DeprecationWarning("old"), DeprecationWarning, "/x/y.py", 3)
    assert "/x/y.py:3: DeprecationWarning: old" in text


def _gearcm_argv(*args: str) -> list[str]:
    import sys

    return [sys.executable, "-c", "from synth.app.cli import main; raise SystemExit(main())",
            *args]


@pytest.mark.parametrize("args", [("gearbox", "show", "wu2008"),
                                  ("gearbox", "show", "wu2008", "--json")])
def test_a_reader_that_stops_reading_is_not_a_bug(args):
    """``gearcm gearbox show wu2008 --json | head -c 100``: the reader closes the pipe before
    gearcm writes.  That printed "internal error (a bug in gearcm ...): BrokenPipeError" and,
    with --json, a raw traceback (the error's JSON object failed on the same pipe)."""
    import subprocess

    proc = subprocess.Popen(_gearcm_argv(*args), stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()               # the reader is gone before anything is written
    err = proc.stderr.read().decode()
    proc.wait(timeout=120)
    proc.stderr.close()
    assert proc.returncode == 141, err           # as a command ended by SIGPIPE
    assert err == "", err                        # no traceback, no "internal error"


def test_a_broken_pipe_elsewhere_stays_an_error(monkeypatch, capsys):
    """Only the reader of stdout going away is quiet: a BrokenPipeError from anything else
    (a socket, a child's pipe) is reported as the bug it may be."""
    import synth.app.cli as cli

    monkeypatch.setattr(cli, "_stdout_gone", lambda: False)
    monkeypatch.setattr(stiffness, "run", _boom(BrokenPipeError(32, "Broken pipe")))
    assert main(["stiffness"]) == 1
    assert "BrokenPipeError" in capsys.readouterr().err


def test_stdout_gone_tells_a_closed_pipe_from_an_open_one(monkeypatch):
    import os
    import sys

    import synth.app.cli as cli

    read, write = os.pipe()
    with os.fdopen(write, "w") as out:
        monkeypatch.setattr(sys, "stdout", out)
        assert not cli._stdout_gone()      # the reader is there
        os.close(read)
        assert cli._stdout_gone()          # the reader went away
        monkeypatch.undo()


def test_ctrl_c_while_the_commands_load_is_an_interruption(monkeypatch, capsys):
    """Ctrl-C while the plug-ins are imported (before any command runs) printed Python's
    KeyboardInterrupt traceback; it is the one-line interruption, exit 130, and with --json
    one JSON object."""
    import synth.app.cli as cli

    def interrupted(argv=None):
        raise KeyboardInterrupt

    monkeypatch.setattr(cli, "build_parser", interrupted)
    assert main(["features", "D", "F"]) == 130
    assert capsys.readouterr().err.strip() == "gearcm features: interrupted"
    assert main(["features", "D", "F", "--json"]) == 130
    captured = capsys.readouterr()
    assert json.loads(captured.out)["error"]["kind"] == "interrupted"
    assert captured.err.strip() == "gearcm features: interrupted"
