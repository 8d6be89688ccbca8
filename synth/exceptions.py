"""The kinds of exception gearcm tells apart: bad input against a bug.

:class:`InputError` (a ``ValueError``) is raised for what the user gave: an
option value, a spec key, a file that is missing, damaged or of the wrong
kind, an output folder that holds something else, a job larger than its
documented cap.  Its message names the option, key or file.  The command
line (:func:`synth.app.cli.main`) prints it as one line and exits with
status 2; any other exception is a bug and is reported as one (status 1,
with the traceback kept).

Self-validating parameter classes raise it through
:func:`synth.params.check_range`; a plain ``ValueError`` from deep inside a
computation is therefore never mistaken for the user's fault.
"""

from __future__ import annotations

import errno
import warnings


class InputError(ValueError):
    """Bad input (an option, value or file); the message names it."""


class ReportedFailure(InputError):
    """A check that ran to the end and failed: ``result`` is still the command's result.

    ``gearcm inspect --validate --json`` prints the report and then fails.
    """

    def __init__(self, message: str, result: dict):
        super().__init__(message)
        self.result = result


#: errno values that mean the environment, not gearcm, stopped an I/O operation.
ENVIRONMENT_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EACCES,
                                errno.EPERM, errno.ENOENT, errno.ENOTDIR, errno.EISDIR,
                                errno.EEXIST, errno.ENOTEMPTY, errno.EXDEV, errno.ENAMETOOLONG,
                                errno.ELOOP, errno.EMFILE, errno.ENFILE, errno.EIO,
                                errno.EBUSY, errno.ETXTBSY, errno.EFBIG, errno.EADDRINUSE})


def is_environment_error(exc: BaseException) -> bool:
    """True for an OSError caused by the file system or the machine (full disk, no permission,
    a missing or wrongly typed path), which the user can act on."""
    return isinstance(exc, OSError) and (exc.errno in ENVIRONMENT_ERRNOS
                                         or isinstance(exc, PermissionError | FileNotFoundError
                                                       | FileExistsError | IsADirectoryError
                                                       | NotADirectoryError))


def describe_os_error(exc: OSError) -> str:
    """One line: the file(s) and the system's reason, e.g. ``out/x: Permission denied``."""
    reason = exc.strerror or str(exc)
    if exc.errno == errno.ENOSPC:
        reason = "no space left on the device"
    names = [n for n in (exc.filename, getattr(exc, "filename2", None)) if n]
    return f"{' -> '.join(str(n) for n in names)}: {reason}" if names else reason


_python_formatwarning = warnings.formatwarning


def format_warning(message, category, filename, lineno, line=None) -> str:
    """gearcm's own warnings (classes of synth, features, learn) as one line, as its errors
    are: ``gearcm: warning: TEXT [Class]``; any other as Python shows it (file, line, source)."""
    if category.__module__.split(".")[0] in ("synth", "features", "learn"):
        text = " ".join(str(message).split())
        return f"gearcm: warning: {text} [{category.__name__}]\n"
    return _python_formatwarning(message, category, filename, lineno, line)


def one_line_warnings() -> None:
    """Show warnings with :func:`format_warning` in this process (the CLI and its workers)."""
    warnings.formatwarning = format_warning
