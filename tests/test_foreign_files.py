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
