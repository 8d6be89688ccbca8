"""Writing files so that an interruption never leaves a half-written one."""

from __future__ import annotations

import os
import secrets
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from synth.exceptions import InputError


def _new_temporary(path: Path) -> Path:
    """A new empty file beside ``path``, created exclusively with mode 0666 less the umask.

    Not :func:`tempfile.mkstemp`: its files are private (0600), and the rename
    would hand that mode to the result; files written here get the user's
    umask like any other new file (and like the dataset shards).
    """
    for _ in range(100):
        tmp = path.with_name(f".{path.stem}.{secrets.token_hex(4)}.tmp{path.suffix}")
        try:
            fd = os.open(tmp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except FileExistsError:
            continue
        os.close(fd)
        return tmp
    raise FileExistsError(f"no free temporary name beside {path}")


#: Output folders of this process -> True when gearcm writes into it without owning it (a
#: user's non-empty unmarked folder, synth.folders), False when it owns it; and the files this
#: process wrote.  In a folder whose nearest listed ancestor is foreign, only files this
#: process wrote may be replaced.
_FOLDERS: dict[Path, bool] = {}
_WRITTEN: set[Path] = set()
#: How many :func:`command_scope` blocks are open (only the outermost starts and ends clean).
_SCOPE_DEPTH = 0
#: Other per-command state to forget where a command starts (:func:`forget_per_command`).
_PER_COMMAND_RESETS: list[Callable[[], None]] = []


def forget_per_command(reset: Callable[[], None]) -> None:
    """Have ``reset()`` called where the outermost :func:`command_scope` starts: state a
    module keeps for one command (:mod:`synth.parallel`'s registry of the workers'
    warnings, each shown once per command) then starts clean for the next command in the
    same process."""
    _PER_COMMAND_RESETS.append(reset)


@contextmanager
def command_scope() -> Iterator[None]:
    """One command's view of the guard: it starts with no folder marked and nothing
    written, and its marks are forgotten when it ends.

    Without it, two commands in one process (the tests, a notebook calling
    :func:`synth.app.cli.main` twice) shared the guard: a file the first wrote in a user's
    folder was "written by this process" for the second, which then replaced it where a
    second ``gearcm`` process refuses, and the first's marks kept refusing the library's
    later writes into that folder.  Nested scopes (``gearcm run`` calling the writers of
    ``gearcm evaluate``) share the outermost one's state.
    """
    global _SCOPE_DEPTH
    if _SCOPE_DEPTH == 0:
        _FOLDERS.clear()
        _WRITTEN.clear()
        for reset in _PER_COMMAND_RESETS:
            reset()
    _SCOPE_DEPTH += 1
    try:
        yield
    finally:
        _SCOPE_DEPTH -= 1
        if _SCOPE_DEPTH == 0:
            _FOLDERS.clear()
            _WRITTEN.clear()


class ForeignFileError(InputError):
    """Refused: the file exists in a folder gearcm does not own and gearcm did not write it."""


def protect_foreign_files(folder: str | Path, protect: bool = True) -> None:
    """Mark ``folder`` as a user's (``protect``: a file in it that this process did not write
    is never replaced) or as gearcm's own (synth.folders.prepare_folder)."""
    _FOLDERS[Path(folder).resolve()] = protect


def _refuse_foreign(path: Path) -> None:
    """Refuse to replace a file gearcm did not write in a folder it does not own: the fixed
    names of a command (tvms.csv, report.json) must never destroy a user's file."""
    if not any(_FOLDERS.values()) or not path.exists():
        return
    real = path.resolve()
    if real in _WRITTEN:
        return
    folder = next((f for f in real.parents if f in _FOLDERS), None)
    if folder is not None and _FOLDERS[folder]:
        raise ForeignFileError(f"{path} exists and gearcm did not write it: refusing to replace "
                               f"it in {folder}, a folder that is not gearcm's; give a new or "
                               "empty folder, or move the file away")


def atomic_write(path: str | Path, write: Callable[[Path], Any]) -> Path:
    """Call ``write(tmp)`` on a temporary file beside ``path``, fsync it, then rename.

    The temporary name ends with ``path``'s suffix, so writers that choose the
    format from it (``savefig``, ``np.savez``) work unchanged.  It is removed
    if anything fails; readers see either the old file or the whole new one.
    The file's mode follows the user's umask, as for any new file.
    """
    path = Path(path)
    _refuse_foreign(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _new_temporary(path)
    try:
        write(tmp)
        fd = os.open(tmp, os.O_RDONLY)
        try:
            os.fsync(fd)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    if any(_FOLDERS.values()):
        _WRITTEN.add(path.resolve())
    return path


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """:func:`atomic_write` of ``data``."""
    return atomic_write(path, lambda tmp: tmp.write_bytes(data))


def atomic_write_text(path: str | Path, text: str) -> Path:
    """:func:`atomic_write_bytes` of UTF-8 text."""
    return atomic_write_bytes(path, text.encode())


def save_figure(fig, path: str | Path, *, dpi: int = 130) -> Path:
    """Save a matplotlib figure atomically (format from the suffix) and close it."""
    import matplotlib.pyplot as plt

    try:
        return atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=dpi))
    finally:
        plt.close(fig)


def write_csv(frame, path: str | Path, **to_csv) -> Path:
    """``frame.to_csv`` (a pandas DataFrame) atomically; ``index=False`` unless given."""
    to_csv.setdefault("index", False)
    return atomic_write(path, lambda tmp: frame.to_csv(tmp, **to_csv))
