"""Output folders that know what they hold, so that ``--overwrite`` never hits the wrong one.

Every folder a gearcm command writes carries a kind marker, ``gearcm-folder.json``
(``{"kind": "dataset"}``, byte-identical for every folder of a kind).  The
kinds: ``dataset`` (``gearcm generate``), ``features`` (``gearcm features``),
``report`` (``gearcm evaluate``), ``run`` (``gearcm run``) and the folders of
``stiffness``, ``simulate``, ``fe`` and ``paper`` (every ``gearcm paper`` item).
Folders written before the marker existed are recognised by their
``manifest.json`` format.

Rules (:func:`prepare_folder`):

- a new or empty folder is claimed for the kind;
- a folder of another kind is refused, with ``--overwrite`` too;
- a non-empty folder without a marker is refused (unless the command only
  adds its own fixed file names, ``allow_unmarked``); such a folder stays the
  user's: it is not marked, and a file in it that the command did not write is
  never replaced (refused, exit 2; :func:`synth.files.protect_foreign_files`)
  unless ``overwrite``;
- ``--overwrite`` on a folder of the same kind replaces all of its contents
  at once: the old folder is renamed aside (one atomic rename), a fresh one
  made in its place, and only then is the old one deleted.  If the rename is
  not possible the command refuses rather than delete file by file.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from pathlib import Path

from synth.exceptions import InputError
from synth.files import atomic_write_bytes, protect_foreign_files

MARKER = "gearcm-folder.json"
#: ``calibration`` (``gearcm calibrate --out``) is only checked, never marked: its folders are
#: the lookup's, the shipped tables' among them.
KINDS = ("dataset", "features", "report", "run", "stiffness", "simulate", "fe", "paper",
         "calibration", "model", "policy", "predictions")
#: manifest.json format -> kind, for folders written before the marker.
_MANIFEST_KINDS = {"gearcm-dataset/1": "dataset", "gearcm-dataset/2": "dataset",
                   "gearcm-features/1": "features"}
_WHAT = {"dataset": "dataset (gearcm generate)", "features": "feature table (gearcm features)",
         "report": "evaluation report (gearcm evaluate)", "run": "gearcm run folder",
         "stiffness": "gearcm stiffness folder", "simulate": "gearcm simulate folder",
         "fe": "gearcm fe folder", "paper": "gearcm paper folder",
         "calibration": "folder of calibration tables (gearcm calibrate)",
         "model": "gearcm train model folder", "policy": "gearcm env train policy folder",
         "predictions": "gearcm predict folder"}


class FolderKindError(InputError):
    """An output folder that holds something other than what the command writes."""


def marker_bytes(kind: str) -> bytes:
    return (json.dumps({"kind": kind}, sort_keys=True) + "\n").encode()


def folder_kind(path: str | Path) -> str | None:
    """The kind of gearcm folder ``path`` is, or None (not a folder, or not a gearcm one)."""
    path = Path(path)
    if not path.is_dir():
        return None
    for name, key in ((MARKER, "kind"), ("manifest.json", "format")):
        try:
            data = json.loads((path / name).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            continue
        value = data.get(key) if isinstance(data, dict) else None
        kind = value if key == "kind" else _MANIFEST_KINDS.get(value)
        if kind in KINDS:
            return kind
    return None


def describe(kind: str | None) -> str:
    return _WHAT.get(kind, "folder that gearcm did not write")


def _check_writable_target(out: Path) -> None:
    if out.exists() and not out.is_dir():
        # every command names its output folder --out (generate and features also OUT)
        raise FolderKindError(f"--out {out} exists and is not a folder; give a folder for the "
                              "output")
    if out.is_symlink():
        raise FolderKindError(f"--out {out} is a symbolic link; give the real folder")


def replace_folder(out: Path, kind: str) -> None:
    """Replace ``out`` by an empty folder of ``kind`` at once (see the module doc)."""
    trash = out.with_name(f".{out.name}.gearcm-replaced-{uuid.uuid4().hex[:8]}")
    try:
        os.rename(out, trash)
    except OSError as exc:
        raise FolderKindError(f"{out}: --overwrite cannot replace the folder in one step "
                              f"({exc.strerror}); delete it yourself or give another folder") \
            from None
    try:
        out.mkdir()
        atomic_write_bytes(out / MARKER, marker_bytes(kind))
    except OSError:
        if not out.exists():
            os.rename(trash, out)  # put the old folder back: nothing lost
        raise
    shutil.rmtree(trash, ignore_errors=True)


def prepare_folder(out: str | Path, kind: str, *, overwrite: bool = False,
                   allow_unmarked: bool = False) -> str:
    """Make ``out`` ready for a command writing a ``kind`` folder (rules: module doc).

    Returns ``"new"`` (created or was empty), ``"existing"`` (a folder of this
    kind, kept) or ``"replaced"`` (``overwrite``: its old contents are gone).

    Raises
    ------
    FolderKindError
        ``out`` is a file, a folder of another kind, or a non-empty folder
        gearcm did not write.
    OSError
        The folder cannot be created (permissions, a full disk).
    """
    if kind not in KINDS:
        raise ValueError(f"kind = {kind!r}; allowed: {KINDS}")
    out = Path(out)
    _check_writable_target(out)
    protect_foreign_files(out, False)
    if not out.exists():
        out.mkdir(parents=True)
        atomic_write_bytes(out / MARKER, marker_bytes(kind))
        return "new"
    have = folder_kind(out)
    if have is None:
        if not any(out.iterdir()):
            atomic_write_bytes(out / MARKER, marker_bytes(kind))
            return "new"
        if not allow_unmarked:
            raise FolderKindError(
                f"{out} is not empty and is not a gearcm {describe(kind)}; "
                + ("--overwrite replaces only a folder of the same kind, so " if overwrite
                   else "") + "give a new or empty folder")
        # Not marked: the folder stays the user's (a marker would let a later --overwrite
        # delete the user's files); its files are protected from the fixed names written.
        protect_foreign_files(out, not overwrite)
        return "existing"
    if have != kind:
        raise FolderKindError(f"{out} holds a {describe(have)}, not a {describe(kind)}; "
                              + ("--overwrite replaces only a folder of the same kind; "
                                 if overwrite else "") + "give another folder")
    if overwrite:
        replace_folder(out, kind)
        return "replaced"
    if not (out / MARKER).exists():
        atomic_write_bytes(out / MARKER, marker_bytes(kind))
    return "existing"


def check_folder(out: str | Path, kind: str, *, allow_unmarked: bool = False,
                 writes: tuple[str, ...] = (), overwrite: bool = False) -> None:
    """The refusals of :func:`prepare_folder` without touching anything: call it before
    long work whose results go to ``out``, so that a wrong folder is refused first.

    ``writes``: file names the command will write into ``out``; in a folder gearcm does not
    own, one that exists already is refused here, before the work (unless ``overwrite``)."""
    out = Path(out)
    _check_writable_target(out)
    if not out.is_dir():
        return
    have = folder_kind(out)
    taken = [n for n in writes if (out / n).exists()]
    if have is None and taken and not overwrite:
        raise FolderKindError(f"{out / taken[0]} exists and gearcm did not write it: refusing "
                              f"to replace it in {out}, a folder that is not gearcm's; give a "
                              "new or empty folder, or move the file away")
    if have is None and any(out.iterdir()) and not allow_unmarked:
        raise FolderKindError(f"{out} is not empty and is not a gearcm {describe(kind)}; give "
                              "a new or empty folder")
    if have is not None and have != kind:
        raise FolderKindError(f"{out} holds a {describe(have)}, not a {describe(kind)}; give "
                              "another folder")


def refuse_file_form(out: str | Path, suffix: str, example: str) -> None:
    """Refuse an ``--out`` given in the old file form (``m.skops``, ``p.npz``).

    ``--out`` is a folder for every gearcm command; a name ending in ``suffix`` is
    almost surely the old form, so it is refused rather than made a folder of that name."""
    if str(out).lower().endswith(suffix):
        folder = Path(out).with_suffix("")
        raise InputError(f"--out {out}: --out is a folder, not a {suffix} file; give e.g. "
                         f"--out {folder} (the command writes {folder / example})")


def remove_folder(out: Path) -> None:
    """Delete a folder this run created (a run that failed and left nothing of value)."""
    if folder_kind(out) is not None or not any(out.iterdir()):
        shutil.rmtree(out, ignore_errors=True)


def inside(folder: str | Path, *parts: str) -> Path:
    """``folder / parts``, refusing a result outside ``folder`` (``..``, absolute parts or a
    symbolic link that leads out): a path read from a data file stays in its folder."""
    base = Path(folder).resolve()
    path = Path(folder).joinpath(*parts)
    target = path.resolve()
    if not target.is_relative_to(base) or target == base:
        raise InputError(f"{path}: a path taken from a data file leads outside its folder "
                         f"{base}; refused")
    return path


def missing_folders(out: str | Path) -> list[Path]:
    """``out`` and those of its parents that do not exist yet, ``out`` first: what making
    it will create (for :func:`remove_unused`)."""
    out = Path(out)
    return [p for p in (out, *out.parents) if not os.path.lexists(p)]


def remove_unused(created: list[Path]) -> bool:
    """Remove the folders a command created (:func:`missing_folders`, taken before it made
    them) when it stopped before writing anything but gearcm's marker: a run refused at
    the spec check left a folder holding only ``gearcm-folder.json``.  Only the marker
    and empty folders are removed (``unlink`` and ``rmdir``, never a tree): a folder the
    user had, or one holding anything else, is left as it is.  Returns whether ``out``
    was removed."""
    if not created or created[0].is_symlink():
        return False
    out = created[0]
    drop_lone_marker(out)
    try:
        for folder in created:   # out, then each parent made for it while it is empty
            folder.rmdir()
    except OSError:         # gone, not ours to list, or not empty: leave it
        pass
    return not os.path.lexists(out)


def drop_lone_marker(out: Path) -> bool:
    """Unlink gearcm's marker from ``out`` when it is all the folder holds: a command
    refused before any work leaves a user's empty folder as empty as it found it (and a
    folder it made ready for :func:`remove_unused`).  Returns whether it unlinked it."""
    try:
        if out.is_symlink() or [p.name for p in out.iterdir()] != [MARKER]:
            return False
        (out / MARKER).unlink()
    except OSError:         # gone or not ours to list: leave it
        return False
    return True
