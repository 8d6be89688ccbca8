"""The ``gearcm`` console command.

Subcommands are discovered through the ``gearcm.commands`` entry-point group:
each entry names a module with ``NAME``, ``HELP``, ``add_arguments(parser)``
and ``run(args) -> dict``.  ``synth`` owns this dispatcher but never imports
``features`` or ``learn``; those packages register their commands the same way.

Every command accepts ``--json``: the dict returned by ``run`` is then printed
as one JSON object on standard output (and nothing else is).  Shared option
names mean the same thing everywhere; use :func:`add_operating_options` and
:func:`add_crack_options` so they do.

Start-up stays fast (``gearcm --help`` and ``gearcm COMMAND --help`` well
under a second) because only the command named on the command line is
imported, the listing reads the others' ``HELP`` from their source, and a
command module imports at module level only what its parser needs: the
standard library and dependency-free modules of choices and defaults
(:mod:`synth.choices`, :mod:`learn.choices`, :mod:`features.options`,
:mod:`synth.calibration_settings`); numpy, scipy, scikit-learn, pyarrow, dask
and the like are imported inside ``run``.  tests/test_cli_help.py checks it.
"""

from __future__ import annotations

import argparse
import ast
import copy
import json
import math
import os
import sys
from importlib import import_module
from importlib.util import find_spec
from typing import Any

from synth import __version__
from synth.choices import (
    BODY_MODELS,
    CRACK_MODELS,
    CRACK_MOUTH_CHOICES,
    DEFAULT_BODY,
    DEFAULT_CRACK_MODEL,
)
from synth.conventions import DEFAULT_FS_HZ
from synth.exceptions import (
    InputError,
    ReportedFailure,
    describe_os_error,
    is_environment_error,
    one_line_warnings,
)

# Nothing heavy at module level (see the module docstring): numpy only where it computes.


class UserError(InputError):
    """Bad input from the user: reported as a one-line message, exit code 2."""


def gearbox_option(value: str):
    """The :class:`synth.gearbox.Gearbox` of a ``--gearbox PRESET|FILE`` value (simulate,
    stiffness, calibrate, ingest): an unknown preset or a bad file is a one-line error
    naming the option."""
    from synth.gearbox import load_gearbox

    try:
        return load_gearbox(value)
    except ValueError as exc:
        raise UserError(f"--gearbox: {exc}") from None


class HelpFormatter(argparse.HelpFormatter):
    """Help text that shows every option's default.

    An option whose help does not say its default gets ``(default X)``
    appended (lists as space-separated values, an empty one as "none"); flags
    (``store_true``) are off by default and required options have none, so
    they say nothing.  A help that mentions "default" already explains it
    (e.g. ``default: cores`` for a None default).
    """

    def _get_help_string(self, action: argparse.Action) -> str:
        text = action.help or ""
        if (not action.option_strings or action.nargs == 0 or action.required
                or action.default is argparse.SUPPRESS or "default" in text):
            return text
        return f"{text} (default %(default)s)" if text else "default %(default)s"

    def _expand_help(self, action: argparse.Action) -> str:
        if isinstance(action.default, list | tuple):
            action = copy.copy(action)
            action.default = " ".join(map(str, action.default)) or "none"
        return super()._expand_help(action)


def add_crack_options(parser: argparse.ArgumentParser, *, level_default: float | None = 50.0,
                      angle_default: float = 20.0, multi_level: bool = False,
                      level_default_text: str | None = None,
                      model_default: str = DEFAULT_CRACK_MODEL) -> None:
    """Crack options shared by every command: level [%], angle [deg], crack model
    (``--limiting-line``: a limiting line or the FE map) and the crack-mouth term.

    With ``multi_level``, ``level_default=None`` leaves the levels to the command,
    which says what they are in ``level_default_text``.
    """
    if multi_level:
        parser.add_argument("--crack-level", type=ranged_float("crack_level_pct", "--crack-level"),
                            nargs="+",
                            default=None if level_default is None else [level_default],
                            help="crack level(s) in percent of the full crack"
                                 + (f" (default: {level_default_text})"
                                    if level_default_text else ""))
    else:
        parser.add_argument("--crack-level", type=ranged_float("crack_level_pct", "--crack-level"),
                            default=level_default,
                            help="crack level in percent of the full crack")
    parser.add_argument("--crack-angle", type=ranged_float("crack_angle_deg", "--crack-angle"),
                        default=angle_default,
                        help="crack angle from the tooth's y axis in degrees")
    parser.add_argument("--limiting-line", choices=CRACK_MODELS, default=model_default,
                        help="crack model: a limiting line of the cracked section or the FE "
                             "map (fe-map, the most accurate calibrated model; mll is the "
                             "paper's)")
    add_crack_mouth_option(parser)


def add_body_option(parser, *, default: str = DEFAULT_BODY) -> None:
    """``--body``: the gear body of the stiffness model (rigid: the paper's; elastic)."""
    parser.add_argument("--body", choices=BODY_MODELS, default=default,
                        help="gear body: elastic (the gear blank: Sainsot fillet foundation, "
                             "crack models calibrated on the elastic-body FE) or rigid (the "
                             "paper's)")


def add_crack_mouth_option(parser) -> None:
    """``--crack-mouth``: the crack-mouth compliance term (synth.crack_mouth)."""
    parser.add_argument("--crack-mouth", choices=CRACK_MOUTH_CHOICES, default="auto",
                        help="crack-mouth compliance term of a limiting line: on adds it (the "
                             "MLL then takes the θ fitted with it); auto = off (the lines as "
                             "published; superseded by fe-map)")


def crack_mouth_term(args) -> bool | None:
    """``Crack.mouth_term`` from ``--crack-mouth`` (None for the FE map, which has none)."""
    from synth.crack import mouth_term

    if getattr(args, "limiting_line", None) == "fe-map":
        if getattr(args, "crack_mouth", "auto") == "on":
            raise UserError("--crack-mouth on has no meaning with --limiting-line fe-map "
                            "(the FE map is the whole crack compliance)")
        return None
    return mouth_term(getattr(args, "crack_mouth", "auto"))


def add_operating_options(parser: argparse.ArgumentParser, *, rpm: bool = True,
                          torque: bool = True, signal: bool = False) -> None:
    """Options --rpm, --torque [N m]; with signal=True also --fs, --snr-db, --duration."""
    if rpm:
        parser.add_argument("--rpm", type=str, default="1000",
                            help="pinion speed in rpm, a value or a range START:STOP:STEP")
    if torque:
        parser.add_argument("--torque", type=ranged_float("torque_nm", "--torque"),
                            default=10.0, help="pinion torque in N m")
    if signal:
        # range-checked as they are read: a bad value is the option's error, never the
        # error of the spec field or dataclass it becomes (parameters.fs_hz[0], ...)
        parser.add_argument("--fs", type=ranged_float("fs_hz", "--fs"), default=DEFAULT_FS_HZ,
                            help="sampling rate in Hz")
        parser.add_argument("--snr-db", type=ranged_float("snr_db", "--snr-db"), default=None,
                            help="signal-to-noise ratio in dB (default: no noise)")
        parser.add_argument("--duration", type=ranged_float("duration_s", "--duration"),
                            default=1.0, help="record length in s")


#: Most speeds a --rpm range may give.
MAX_RPM_VALUES = 100_000


def parse_rpm(text: str):
    """Parse ``--rpm``: ``1000`` or ``800:1500:50`` (inclusive of STOP when on the grid)."""
    import numpy as np

    try:
        parts = [float(p) for p in str(text).split(":")]
    except ValueError as exc:
        raise UserError(f"--rpm: cannot read {text!r}; give a number or START:STOP:STEP") from exc
    if not all(np.isfinite(parts)):
        raise UserError(f"--rpm {text!r}: every number must be finite")
    if len(parts) == 1:
        values = np.array(parts)
    elif len(parts) == 3:
        start, stop, step = parts
        if step <= 0 or stop < start:
            raise UserError(f"--rpm: range {text!r} needs STEP > 0 and STOP >= START")
        count = int((stop - start) / step + 1e-9) + 1
        if count > MAX_RPM_VALUES:
            raise UserError(f"--rpm {text!r} gives {count} speeds; at most {MAX_RPM_VALUES} "
                            "(use a larger STEP)")
        values = np.arange(start, stop + step * 1e-9, step)
    else:
        raise UserError(f"--rpm: cannot read {text!r}; give a number or START:STOP:STEP")
    if np.any(values <= 0):
        raise UserError(f"--rpm must be positive, got {text!r}")
    return values


def non_negative_int(option: str):
    """An argparse ``type`` for whole numbers >= 0 whose error names ``option``."""
    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{option} must be a whole number >= 0, "
                                             f"got {text!r}") from None
        if value < 0:
            raise argparse.ArgumentTypeError(f"{option} must be a whole number >= 0, "
                                             f"got {text!r}")
        return value
    return parse


def ranged_float(name: str, option: str):
    """An argparse ``type`` for a number inside ``synth.checks.RANGES[name]`` whose error names
    ``option`` (``--crack-level``), not the dataclass field it becomes."""
    def parse(text: str) -> float:
        from synth.checks import check_value  # here: --help must not import numpy
        from synth.exceptions import InputError

        try:
            return check_value(name, text, option)
        except InputError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return parse


def bounded_float(option: str, low: float, high: float):
    """An argparse ``type`` for a finite number in [low, high] whose error names ``option``."""
    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and low <= value <= high):
            raise argparse.ArgumentTypeError(f"{option} = {text!r} must be a number in "
                                             f"[{low:g}, {high:g}]")
        return value
    return parse


def positive_number(option: str, *, whole: bool = False):
    """An argparse ``type`` for a finite number > 0 (``whole``: a whole number >= 1) whose
    error names ``option``."""
    def parse(text: str) -> float | int:
        kind = "whole number >= 1" if whole else "positive number"
        try:
            value = int(text) if whole else float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{option} must be a {kind}, got {text!r}") \
                from None
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"{option} must be a {kind}, got {text!r}")
        return value
    return parse


def options_in_errors(fields: dict[str, str], si: tuple[str, ...] = ()):
    """Decorate a command's ``run(args)`` so that an error of a dataclass built from its
    options names the option: ``Gear.module = -0.001 is outside ...`` becomes
    ``--module-mm -1.0: Gear.module = -0.001 is outside ... (in SI units)``.

    ``fields``: ``"Class.field"`` -> option (its value read from ``args``); ``si``: the
    fields whose messages quote SI units (m, rad, Pa) where the option takes mm, deg, GPa.
    """
    import functools

    def wrap(run):
        @functools.wraps(run)
        def named(args: argparse.Namespace):
            try:
                return run(args)
            except InputError as exc:
                text = str(exc)
                field = next((f for f in fields if f"{f} =" in text), None)
                if field is None:
                    raise
                option = fields[field]
                value = getattr(args, option.lstrip("-").replace("-", "_"), None)
                if isinstance(value, list | tuple):
                    value = " ".join(map(str, value))
                raise UserError(f"{option} {value}: {text}"
                                + (" (in SI units)" if field in si else "")) from None
        return named
    return wrap


def add_force_option(parser: argparse.ArgumentParser) -> None:
    """``--force``: run a job above the documented size caps (:mod:`synth.checks`)."""
    parser.add_argument("--force", action="store_true",
                        help="run a job above the size caps (see synth.checks)")


def _to_jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_to_jsonable(v) for v in obj]
    if type(obj).__module__ == "numpy":
        import numpy as np

        if isinstance(obj, np.ndarray):
            return _to_jsonable(obj.tolist())
        if isinstance(obj, np.generic):
            return _to_jsonable(obj.item())
    if isinstance(obj, float) and (obj != obj or obj in (float("inf"), float("-inf"))):
        return None
    return obj


def _chosen(argv: list[str] | None, names: set[str]) -> tuple[str | None, list[str]]:
    """The command named in ``argv`` (the first word that is not an option) and what follows."""
    for i, word in enumerate(argv or []):
        if not word.startswith("-"):
            return (word, list(argv[i + 1:])) if word in names else (None, [])
    return None, []


def listed_help(module_name: str) -> str:
    """A command module's ``HELP``, read from its source without importing the module.

    Listing the commands (``gearcm --help``, ``gearcm paper --help``) then
    costs no import of what they need to run.  A module whose ``HELP`` is not
    a string literal (or that has no source) is imported for it; one that
    cannot be found is listed as unavailable (a broken plug-in does not break
    the listing; naming it reports the import error).
    """
    try:
        spec = find_spec(module_name)
    except ImportError as exc:
        return f"(unavailable: {exc})"
    if spec is None:
        return f"(unavailable: no module {module_name!r})"
    origin = spec.origin or ""
    if origin.endswith(".py"):
        with open(origin, encoding="utf-8") as f:
            lines = f.read().splitlines()
        start = next((i for i, line in enumerate(lines) if line.startswith("HELP =")), None)
        # Parse only the assignment (it may continue over a few lines), not the module.
        for end in range(start + 1, min(start + 8, len(lines)) + 1) if start is not None else ():
            try:
                node = ast.parse("\n".join(lines[start:end])).body[0]
            except SyntaxError:
                continue
            if isinstance(node, ast.Assign) and isinstance(node.value, ast.Constant) \
                    and isinstance(node.value.value, str):
                return node.value.value
            break
    return str(getattr(import_module(module_name), "HELP", ""))


def add_command_parsers(sub: argparse._SubParsersAction, group: str,
                        argv: list[str] | None = None, *, nested: bool = False) -> None:
    """Add one sub-parser per command of the entry-point ``group`` (each gets ``--json``).

    Only the command that ``argv`` names is imported and built in full (its
    module's ``add_arguments``); the others are listed by name, and with no
    command named (``--help``) with their :func:`listed_help`.  A command
    module whose ``add_arguments`` takes a second parameter receives the words
    after its name (``gearcm paper ITEM``: nested commands).  ``nested`` marks
    a command level below the first, whose ``--json`` must not reset the one
    given above it (``gearcm paper --json ITEM``).
    """
    from importlib.metadata import entry_points  # ~35 ms, after generate's early start

    eps = sorted(entry_points(group=group), key=lambda e: e.name)
    chosen, rest = _chosen(argv, {ep.name for ep in eps})
    for ep in eps:
        if chosen is None:
            sub.add_parser(ep.name, help=listed_help(ep.value))
            continue
        if ep.name != chosen:
            sub.add_parser(ep.name, help=f"(see gearcm {ep.name} --help)")
            continue
        module = import_module(ep.value)
        text = getattr(module, "HELP", "")
        p = sub.add_parser(ep.name, help=text, description=text, formatter_class=HelpFormatter)
        p.set_defaults(_run=module.run)
        p.add_argument("--json", action="store_true",
                       default=argparse.SUPPRESS if nested else False,
                       help="print one JSON object with the results on stdout (and nothing "
                            "else there)")
        if module.add_arguments.__code__.co_argcount > 1:
            module.add_arguments(p, rest)
        else:
            module.add_arguments(p)


class OneLineErrorParser(argparse.ArgumentParser):
    """An ArgumentParser whose usage errors are one line naming the option (exit 2), like
    every other gearcm error; sub-parsers inherit the class."""

    def error(self, message: str):
        line = f"{self.prog}: error: {_one_line(message)} (see {self.prog} --help)"
        if _json_requested:
            _print_json_error(self.prog, 2, "usage", line)
        self.exit(2, line + "\n")


#: Set by :func:`main` when its argv asks for --json: a usage error then prints its JSON too.
_json_requested = False


def _wants_json(argv: list[str]) -> bool:
    end = argv.index("--") if "--" in argv else len(argv)
    return "--json" in argv[:end]


def _print_json_error(command: str, status: int, kind: str, line: str,
                      result: dict | None = None) -> None:
    """With --json, a failure is still one JSON object on stdout: the command's partial
    ``result`` if any, and ``error`` (the stderr line, its kind and the exit status), so that
    a script never has to parse an empty stdout."""
    obj = dict(_to_jsonable(result or {}))
    obj["error"] = {"command": command, "kind": kind, "exit_status": status,
                    "message": line.split(": error: ", 1)[-1]}
    json.dump(obj, sys.stdout)
    sys.stdout.write("\n")
    sys.stdout.flush()


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The ``gearcm`` parser for ``argv`` (only the command it names is built in full)."""
    parser = OneLineErrorParser(
        prog="gearcm", formatter_class=HelpFormatter,
        description="gear condition monitoring: a cracked spur gear simulator, vibration "
                    "features and fault-severity diagnostics",
        epilog="`gearcm COMMAND --help` shows a command's options and their defaults.")
    parser.add_argument("--debug", action="store_true",
                        help="on an error, show the full traceback (any position works)")
    parser.add_argument("--version", action="version", version=f"gearcm {__version__}",
                        help="print gearcm's version and exit")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    add_command_parsers(sub, "gearcm.commands", argv)
    return parser


def _take_debug(argv: list[str]) -> bool:
    """Remove ``--debug`` (wherever it is, before a ``--``) from ``argv``; True if it was there."""
    end = argv.index("--") if "--" in argv else len(argv)
    found = "--debug" in argv[:end]
    argv[:end] = [a for a in argv[:end] if a != "--debug"]
    return found or os.environ.get("GEARCM_DEBUG", "") not in ("", "0")


def _one_line(text: str) -> str:
    return " ".join(str(text).split()) or "(no message)"


def _write_traceback(exc: BaseException, command: str, argv: list[str]) -> str | None:
    """Write the traceback of an unexpected error to a file; its path, or None if that fails."""
    import tempfile
    import traceback

    text = (f"gearcm {' '.join(argv)}\ngearcm {__version__}, Python "
            f"{sys.version.split()[0]}\n\n"
            + "".join(traceback.format_exception(type(exc), exc, exc.__traceback__)))
    try:
        fd, name = tempfile.mkstemp(prefix="gearcm-error-", suffix=".txt")
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
    except OSError:
        return None
    return name


def report_error(exc: BaseException, command: str, argv: list[str], debug: bool,
                 json_result: dict | None = None) -> int:
    """The CLI's one error boundary: print one line for ``exc`` and return the exit status.

    Expected errors (exit 2): :class:`synth.exceptions.InputError` (bad options, specs,
    damaged or wrongly typed files, jobs over their cap) and errors of the file
    system or machine (permissions, a full disk, missing paths, out of memory).
    Anything else is a bug (exit 1): a short line, and the full traceback in a
    file (or on stderr with ``--debug``).  Ctrl-C exits with 130.  With
    ``json_result`` (the command ran with --json) the line is also printed as one
    JSON object on stdout, holding ``json_result`` and ``error``.
    """
    status, kind, line = _classify(exc, command, argv, debug)
    print(line, file=sys.stderr)
    if json_result is not None:
        _print_json_error(command, status, kind, line, json_result)
    return status


def _classify(exc: BaseException, command: str, argv: list[str],
              debug: bool) -> tuple[int, str, str]:
    """(exit status, kind, the one line) of an error; writes a bug's traceback."""
    if isinstance(exc, KeyboardInterrupt):
        return 130, "interrupted", f"{command}: interrupted"
    if debug:
        import traceback  # here: every command would pay its import (~5 ms) at start-up

        traceback.print_exception(type(exc), exc, exc.__traceback__, file=sys.stderr)
    if isinstance(exc, InputError):
        return 2, "input", f"{command}: error: {_one_line(exc)}"
    if is_environment_error(exc):
        return 2, "input", f"{command}: error: {_one_line(describe_os_error(exc))}"
    if isinstance(exc, MemoryError):
        return 2, "input", (f"{command}: error: not enough memory for this job "
                            f"({_one_line(exc) or 'no detail'}); make it smaller")
    if debug:
        where = "traceback shown above"
    else:
        path = _write_traceback(exc, command, argv)
        where = (f"full traceback in {path} (or rerun with --debug)" if path else
                 "rerun with --debug to see the traceback")
    return 1, "internal", (f"{command}: internal error (a bug in gearcm, not in your input): "
                           f"{type(exc).__name__}: {_one_line(exc)[:300]}; {where}")


def _let_workers_start() -> None:
    """Wait for the workers a command started ahead of its work to be up: at exit,
    concurrent.futures stops its pools before any atexit hook runs, and a worker still
    starting then printed a traceback (``gearcm features`` with nothing left to do)."""
    parallel = sys.modules.get("synth.parallel")  # not imported: no worker was started
    if parallel is not None:
        parallel.wait_for_prestarts()


def _nested_item(args: argparse.Namespace) -> list[str]:
    """The item of a command with items (``gearcm paper fourier``): its errors name it."""
    item = getattr(args, "paper_item", None)
    return [item] if isinstance(item, str) else []


#: Exit status when the reader of gearcm's output went away (``gearcm ... | head``): the
#: shell's 128 + SIGPIPE, what a command killed by the signal would give.
EXIT_OUTPUT_CLOSED = 141


def _output_closed() -> int:
    """The reader of stdout went away (``gearcm inspect F --json | head -c 100``): stop
    quietly, as a command ended by SIGPIPE does.  stdout is pointed at the null device so
    that the interpreter's last flush at exit has nowhere to fail (it printed "Exception
    ignored ... BrokenPipeError")."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        os.close(devnull)
    except (OSError, ValueError):   # no real stdout (a test's capture): nothing to flush
        pass
    return EXIT_OUTPUT_CLOSED


def _stdout_gone() -> bool:
    """Whether stdout is a pipe whose reader has closed it (poll reports an error on it):
    a BrokenPipeError from elsewhere (a socket, a child's pipe) stays an error."""
    import select

    try:
        poller = select.poll()
        poller.register(sys.stdout.fileno(), select.POLLOUT)
        return any(event & select.POLLERR for _, event in poller.poll(0))
    except (AttributeError, OSError, ValueError):  # no poll (Windows), no real stdout
        return True


def main(argv: list[str] | None = None) -> int:
    try:
        return _main(sys.argv[1:] if argv is None else list(argv))
    except BrokenPipeError:
        # the reader of the output went away: not a bug, not bad input, no traceback (an
        # error line written to stdout would fail the same way)
        return _output_closed()


def _parse(argv: list[str]) -> argparse.Namespace:
    global _json_requested
    if argv[:1] == ["generate"]:
        # before the plug-ins' discovery (importlib.metadata and the entry points, ~60 ms):
        # the fork server's imports are the first shard's critical path
        from synth.app.commands.generate import start_workers_early

        start_workers_early(argv[1:])
    _json_requested = _wants_json(argv)
    try:
        return build_parser(argv).parse_args(argv)
    finally:
        _json_requested = False


def _main(argv: list[str]) -> int:
    debug = _take_debug(argv)
    if not debug:
        one_line_warnings()
    try:
        args = _parse(argv)
    except KeyboardInterrupt as exc:
        # Ctrl-C while the plug-ins are imported (a second or more on a busy machine) is
        # an interruption like any other, not a KeyboardInterrupt traceback
        name = " ".join(["gearcm", *argv[:1]]) if argv[:1] and argv[0][:1] != "-" \
            else "gearcm"
        return report_error(exc, name, argv, debug, {} if _wants_json(argv) else None)
    command = " ".join(["gearcm", args.command, *_nested_item(args)])
    try:
        from synth.files import command_scope  # the guard of one command (synth.files)

        with command_scope():
            try:
                result = args._run(args)
            finally:
                _let_workers_start()
        if args.json:
            json.dump(_to_jsonable(result or {}), sys.stdout)
            sys.stdout.write("\n")
        return 0
    except BrokenPipeError as exc:
        if _stdout_gone():
            raise      # main: the reader of stdout went away
        return report_error(exc, command, argv, debug, {} if args.json else None)
    except ReportedFailure as exc:
        return report_error(exc, command, argv, debug,
                            (exc.result or {}) if args.json else None)
    except (Exception, KeyboardInterrupt) as exc:  # the one boundary: never a raw traceback
        return report_error(exc, command, argv, debug, {} if args.json else None)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
