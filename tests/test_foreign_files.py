"""A gearcm command never replaces a file it did not write (synth.folders, synth.files).

Commands that may write into a user's own non-empty folder (``allow_unmarked``:
stiffness, evaluate, predict, paper, ...) use fixed file names; one that exists
there already is the user's and is refused with exit 2, before the work where
the command names its files and at the write otherwise."""

from __future__ import annotations

from pathlib import Path

import pytest

from synth.app.cli import main
from synth.exceptions import InputError
from synth.files import atomic_write_bytes
from synth.folders import MARKER, prepare_folder


def test_stiffness_refuses_to_replace_a_users_file(tmp_path, capsys):
    folder = tmp_path / "x"
    folder.mkdir()
    (folder / "tvms.csv").write_text("mine\n")
    assert main(["stiffness", "--no-figure", "--out", str(folder)]) == 2
    err = capsys.readouterr().err
    assert "tvms.csv" in err and "did not write" in err
    assert (folder / "tvms.csv").read_text() == "mine\n"
    assert not (folder / MARKER).exists()


def test_stiffness_adds_beside_a_users_other_files(tmp_path):
    folder = tmp_path / "x"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine\n")
    assert main(["stiffness", "--no-figure", "--out", str(folder)]) == 0
    assert (folder / "tvms.csv").is_file() and (folder / "notes.txt").read_text() == "mine\n"
    # the folder stays the user's: unmarked, so no later --overwrite can wipe notes.txt
    assert not (folder / MARKER).exists()


def test_a_write_into_a_users_folder_is_refused_at_the_file(tmp_path):
    """The guard under every writer (names a command does not declare up front)."""
    folder = tmp_path / "x"
    folder.mkdir()
    (folder / "report.md").write_text("mine\n")
    assert prepare_folder(folder, "paper", allow_unmarked=True) == "existing"
    with pytest.raises(InputError, match="did not write"):
        atomic_write_bytes(folder / "report.md", b"gearcm's")
    assert (folder / "report.md").read_text() == "mine\n"
    atomic_write_bytes(folder / "new.md", b"1")   # its own files: written and rewritten
    atomic_write_bytes(folder / "new.md", b"2")
    assert (folder / "new.md").read_bytes() == b"2"


def test_overwrite_lets_the_command_replace_its_names(tmp_path):
    folder = tmp_path / "x"
    folder.mkdir()
    (folder / "report.md").write_text("mine\n")
    prepare_folder(folder, "run", allow_unmarked=True, overwrite=True)
    atomic_write_bytes(folder / "report.md", b"gearcm's")
    assert (folder / "report.md").read_bytes() == b"gearcm's"


def test_a_gearcm_folder_is_rewritten_freely(tmp_path):
    assert main(["stiffness", "--no-figure", "--out", str(tmp_path / "s")]) == 0
    assert main(["stiffness", "--no-figure", "--out", str(tmp_path / "s")]) == 0
    assert (Path(tmp_path / "s") / MARKER).is_file()


def test_a_gearcm_folder_inside_a_users_folder_is_its_own(tmp_path):
    """Protection stops at a folder gearcm owns, even inside a protected one."""
    user = tmp_path / "x"
    user.mkdir()
    (user / "notes.txt").write_text("mine\n")
    prepare_folder(user, "paper", allow_unmarked=True)
    prepare_folder(user / "ds", "dataset")
    atomic_write_bytes(user / "ds" / "a.json", b"1")
    prepare_folder(user / "ds", "dataset")  # a later command in the same process
    (user / "ds" / "b.json").write_bytes(b"from an earlier gearcm run")
    atomic_write_bytes(user / "ds" / "b.json", b"2")
    assert (user / "ds" / "b.json").read_bytes() == b"2"


# --- refused before the work: the commands name their files up front (synth.folders.check_folder)


class _WorkStarted(Exception):
    """Raised by a command's work function in the tests: the refusal must come before it."""


def _no_work(*args, **kwargs):
    raise _WorkStarted


#: command line, the user's file, the work function the refusal must come before
BEFORE_THE_WORK = [
    (["simulate"], "signals.parquet", "synth.app.commands.simulate.compute"),
    (["simulate", "--rpm", "900:1000:100"], "waterfall.png",
     "synth.app.commands.simulate.compute"),
    (["simulate", "--no-figure"], "signals.parquet", "synth.app.commands.simulate.compute"),
    (["fe"], "tooth_compliance.csv", "synth.app.commands.fe._compliance_study"),
    (["fe", "--study", "patch"], "tooth_patch.csv", "synth.app.commands.fe._patch_study"),
    (["fe", "--problem", "cantilever", "--study", "convergence"],
     "cantilever_convergence.csv", "synth.app.commands.fe._cantilever_convergence"),
    (["paper", "cantilever"], "fig2.png", "synth.paper.cantilever.cantilever_study"),
    (["paper", "fourier"], "fourier_terms.csv", "synth.paper.fourier.fourier_study"),
    (["paper", "indicators"], "indicators.csv", "features.paper_indicators.run_study"),
    (["paper", "stiffness", "--levels", "20", "--angles", "30", "40"],
     "angles_elastic_20pct.png", "synth.paper.stiffness.study"),
    (["paper", "stiffness", "--body", "rigid"], "crack_mouth.csv",
     "synth.paper.stiffness.study"),
]


@pytest.mark.parametrize("argv, name, work", BEFORE_THE_WORK,
                         ids=[f"{' '.join(a)}:{n}" for a, n, _ in BEFORE_THE_WORK])
def test_a_users_file_is_refused_before_the_work(tmp_path, monkeypatch, capsys, argv, name,
                                                 work):
    """Before: the simulation or FE ran (minutes for fe and paper stiffness), then the write
    was refused.  Now the names are checked first: exit 2, the work never starts."""
    module, attr = work.rsplit(".", 1)
    monkeypatch.setattr(__import__(module, fromlist=[attr]), attr, _no_work)
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / name).write_text("mine\n")
    assert main([*argv, "--out", str(folder)]) == 2
    err = capsys.readouterr().err
    assert name in err and "did not write" in err and len(err.strip().splitlines()) == 1
    # no command that writes into a user's folder replaces its files with --overwrite (run's
    # means "another spec's data"): the message offered it all the same
    assert "--overwrite" not in err and "move the file away" in err
    assert (folder / name).read_text() == "mine\n" and not (folder / MARKER).exists()


def test_a_users_other_files_let_the_work_start(tmp_path, monkeypatch):
    """The check refuses the command's own names only: beside notes.txt the work starts."""
    from synth.app.commands import simulate

    monkeypatch.setattr(simulate, "compute", _no_work)
    folder = tmp_path / "mine"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine\n")
    (folder / "waterfall.png").write_text("mine\n")  # one speed: no waterfall written
    with pytest.raises(_WorkStarted):
        simulate.run(simulate_args(folder))


def simulate_args(folder: Path, *extra: str):
    from synth.app.cli import build_parser

    argv = ["simulate", "--out", str(folder), *extra]
    return build_parser(argv).parse_args(argv)


@pytest.mark.parametrize("extra", [(), ("--rpm", "900:1000:100"), ("--no-figure",)])
def test_simulate_writes_the_names_it_declares(tmp_path, extra):
    """The pre-flight's list is the command's: a name missing from it would be refused only
    after the work again, a name too many refuses a file the command would not touch."""
    from synth.app.commands.simulate import output_names

    out = tmp_path / "s"
    argv = ["simulate", "--duration", "0.1", "--crack-level", "0", "50", *extra]
    assert main([*argv, "--out", str(out)]) == 0
    written = {p.name for p in out.iterdir()} - {MARKER}
    assert written == set(output_names(simulate_args(out, "--duration", "0.1", *extra)))


def test_paper_fourier_writes_the_names_it_declares(tmp_path):
    out = tmp_path / "f"
    assert main(["paper", "fourier", "--positions-per-period", "20", "--terms", "101",
                 "--out", str(out)]) == 0
    assert {p.name for p in out.iterdir()} - {MARKER} == {
        "fourier.csv", "fourier_terms.csv", "fig18_fourier.png"}


def test_fe_writes_the_name_it_declares(tmp_path):
    from synth.app.cli import build_parser
    from synth.app.commands.fe import output_name

    out = tmp_path / "fe"
    argv = ["fe", "--positions", "1", "--refine", "3", "--crack-level", "0", "--out", str(out)]
    assert main(argv) == 0
    assert {p.name for p in out.iterdir()} - {MARKER} == {
        output_name(build_parser(argv).parse_args(argv))}


# --- calibrate --out: its fixed table names in a folder that may be the user's


def _calibrate_table_name(body: str) -> str:
    from synth.crack_tables import table_name
    from synth.params import paper_pair

    return table_name(paper_pair(), body)


def test_calibrate_refuses_a_users_file_of_a_tables_name_before_the_fe(tmp_path, monkeypatch,
                                                                     capsys):
    """Before: the FE ran (minutes to hours), then the user's file was replaced."""
    import synth.calibration

    monkeypatch.setattr(synth.calibration, "build_table", _no_work)
    folder = tmp_path / "mine"
    folder.mkdir()
    name = _calibrate_table_name("rigid")
    (folder / name).write_text('{"mine": 1}\n')
    argv = ["calibrate", "--body", "rigid", "--levels", "20", "--angles", "20", "--out",
            str(folder)]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert name in err and "not a gearcm crack calibration table" in err
    assert (folder / name).read_text() == '{"mine": 1}\n'


def test_calibrate_replaces_its_own_table(tmp_path, monkeypatch):
    """An older gearcm table of that name is the command's to replace (a recalibration)."""
    import json

    import synth.calibration

    monkeypatch.setattr(synth.calibration, "build_table",
                        lambda *a, **k: {"schema": "gearcm.crack-calibration/1", "entries": [],
                                         "summary": {}})
    monkeypatch.setattr(synth.calibration, "provenance", lambda *a, **k: {})
    folder = tmp_path / "tables"
    folder.mkdir()
    name = _calibrate_table_name("rigid")
    (folder / name).write_text('{"schema": "gearcm.crack-calibration/0", "old": true}')
    assert main(["calibrate", "--body", "rigid", "--levels", "20", "--angles", "20",
                 "--out", str(folder)]) == 0
    assert "old" not in json.loads((folder / name).read_text())


# --- the guard's state is one command's (synth.files.command_scope)


def test_a_later_writer_in_the_process_sees_what_a_new_process_sees(tmp_path):
    """Before: the command's tvms.csv stayed "written by this process", so library code run
    after it (a writer into the same user's folder) replaced it where a new process refuses."""
    folder = tmp_path / "x"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine\n")
    assert main(["stiffness", "--no-figure", "--out", str(folder)]) == 0
    assert main(["stiffness", "--no-figure", "--out", str(folder)]) == 2  # as in a new process
    prepare_folder(folder, "paper", allow_unmarked=True)
    with pytest.raises(InputError, match="did not write"):
        atomic_write_bytes(folder / "tvms.csv", b"a later writer's")


def test_a_command_leaves_no_guard_behind(tmp_path):
    """Before: the folder a command protected stayed protected for the library code that
    ran after it in the process (a notebook writing its own file there was refused)."""
    folder = tmp_path / "x"
    folder.mkdir()
    (folder / "notes.txt").write_text("mine\n")
    assert main(["stiffness", "--no-figure", "--out", str(folder)]) == 0
    atomic_write_bytes(folder / "notes.txt", b"the user's own write")
    assert (folder / "notes.txt").read_bytes() == b"the user's own write"


def test_scopes_start_clean_and_nest(tmp_path):
    from synth.files import command_scope

    user = tmp_path / "x"
    user.mkdir()
    (user / "a.txt").write_text("mine\n")
    prepare_folder(user, "paper", allow_unmarked=True)    # outside a scope: a library caller
    with command_scope():
        atomic_write_bytes(user / "a.txt", b"1")          # the outer marks are not this scope's
        prepare_folder(user, "paper", allow_unmarked=True)
        with command_scope():                              # nested (run -> evaluate): shared
            with pytest.raises(InputError, match="did not write"):
                atomic_write_bytes(user / "a.txt", b"2")
            atomic_write_bytes(user / "b.txt", b"1")
        atomic_write_bytes(user / "b.txt", b"2")           # written in this scope: its own
        with pytest.raises(InputError, match="did not write"):
            atomic_write_bytes(user / "a.txt", b"3")
    atomic_write_bytes(user / "a.txt", b"4")               # the scope left nothing behind


def test_every_paper_item_writes_to_gearcm_out_paper_item_by_default():
    """fourier's default was gearcm-out/paper/fourier beside the others' gearcm-out/paper-ITEM."""
    from synth.app.cli import build_parser

    for item in ("cantilever", "fourier", "stiffness", "indicators"):
        argv = ["paper", item]
        assert build_parser(argv).parse_args(argv).out == Path(f"gearcm-out/paper-{item}")
