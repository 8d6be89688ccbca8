"""``gearcm calibrate``: the crack-model calibration tables, from the FE reference.

For the gear pair (the paper's by default; the pair options of ``gearcm
stiffness``, or ``--gearbox PRESET|FILE``'s pair) and each ``--body``
(rigid, elastic): FE crack compliance over
crack level × angle × load position, the limiting lines' θ on the strict
metric, the FE map's and every model's errors, leave-one-out
(:func:`synth.calibration.build_table`).

Writes one table per body, atomically, with its provenance, to ``--out``
(default: the user's calibration folder, :func:`synth.crack_tables.user_table_dir`,
where the lookup finds it); the tables shipped with gearcm are replaced only
with ``--replace-shipped``.  Nothing is written if any configuration fails.
"""

from __future__ import annotations

import argparse
import shlex
import sys
import time
from pathlib import Path

from synth.app.cli import UserError, ranged_float
from synth.app.commands.stiffness import (
    add_pair_arguments,
    build_pair,
    gearbox_beside_pair_options,
)
from synth.calibration_settings import CalibrationSettings
from synth.choices import BODY_MODELS

#: Most FE configurations (bodies x levels x angles; the default grid is 2 x 10 x 7 = 140) without
#: --force: each is a full FE run over --n-positions load points (minutes on two cores), so a
#: long --levels list ran for days.
MAX_CONFIGS = 400

NAME = "calibrate"
HELP = "calibrate the crack models (FE map, limiting lines' θ) against the FE, per body"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    d = CalibrationSettings()
    parser.add_argument("--body", choices=BODY_MODELS, nargs="+", default=list(BODY_MODELS),
                        help="body models to calibrate (default: both)")
    parser.add_argument("--levels", type=float, nargs="+", default=list(d.levels),
                        help="crack levels [%%] (default 5..50 step 5)")
    parser.add_argument("--angles", type=float, nargs="+", default=list(d.angles),
                        help="crack angles [deg] (default 10..40 step 5)")
    parser.add_argument("--n-positions", type=int, default=d.n_positions,
                        help="FE load points over the cracked tooth's engagement")
    parser.add_argument("--refine", type=float, default=d.refine, help="FE mesh size factor")
    parser.add_argument("--crack-faces", choices=("contact", "free"), default=d.crack_faces,
                        help="FE crack faces: frictionless contact (default) or free")
    parser.add_argument("--torque", type=ranged_float("torque_nm", "--torque"), default=d.torque,
                        help="pinion torque [N m]")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: cores)")
    where = parser.add_mutually_exclusive_group()
    where.add_argument("--out", type=Path, default=None,
                       help="folder for the tables (default: the user's calibration folder, "
                            "where the lookup finds them)")
    where.add_argument("--replace-shipped", action="store_true",
                       help="replace the tables shipped with gearcm (for maintainers)")
    parser.add_argument("--gearbox", default=None, metavar="PRESET|FILE",
                        help="calibrate this gearbox's pair instead of the pair options "
                             "(default: none, the pair options)")
    parser.add_argument("--force", action="store_true",
                        help="run above the size caps (--refine below 0.25, more than 100 "
                             "positions, more than 400 body x level x angle configurations)")
    add_pair_arguments(parser)


def _progress(label: str):
    from tqdm import tqdm

    bar = {"bar": None}

    def update(done: int, total: int) -> None:
        if bar["bar"] is None:
            bar["bar"] = tqdm(total=total, desc=label, file=sys.stderr, unit="config")
        bar["bar"].update(done - bar["bar"].n)
        if done == total:
            bar["bar"].close()

    return update


#: CalibrationSettings field -> the option that sets it (its errors name the option).
_OPTIONS = {"levels": "--levels", "angles": "--angles", "n_positions": "--n-positions",
            "refine": "--refine", "torque": "--torque", "crack_faces": "--crack-faces",
            "body": "--body"}


def _option_names(message: str) -> str:
    """A CalibrationSettings error in the command's terms: ``CalibrationSettings.levels = 70``
    becomes ``--levels = 70``."""
    for field, option in _OPTIONS.items():
        message = message.replace(f"CalibrationSettings.{field}", option)
    return message.replace("CalibrationSettings: ", "")


def run(args: argparse.Namespace) -> dict:
    from synth.calibration import MODELS, build_table, provenance, write_table
    from synth.crack_tables import check_replaceable, shipped_table_dir, table_name, user_table_dir

    t0 = time.perf_counter()
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers must be >= 1, got {args.workers}")
    bodies = tuple(dict.fromkeys(args.body))
    try:  # only validates the options: their ValueErrors are the user's
        settings_of = {body: CalibrationSettings(
            levels=tuple(args.levels), angles=tuple(args.angles), n_positions=args.n_positions,
            body=body, refine=args.refine, torque=args.torque, crack_faces=args.crack_faces)
            for body in bodies}
    except ValueError as exc:
        raise UserError(_option_names(str(exc))) from None
    from synth.app.commands.fe import MAX_POSITIONS, MIN_REFINE
    from synth.checks import check_count

    check_count("--body x --levels x --angles", len(bodies) * len(args.levels) * len(args.angles),
                MAX_CONFIGS, "calibrate.MAX_CONFIGS", args.force)

    if not args.force and (args.refine < MIN_REFINE or args.n_positions > MAX_POSITIONS):
        raise UserError(f"--refine {args.refine:g} / --n-positions {args.n_positions} are above "
                        f"the caps (refine >= {MIN_REFINE}, at most {MAX_POSITIONS} positions); "
                        "use --force to run it anyway")
    # pair options beside --gearbox were silently ignored: the tables would be another pair's
    gearbox = gearbox_beside_pair_options(args)
    pair = build_pair(args) if gearbox is None else gearbox.pair
    if "elastic" in bodies and pair.pinion.bore_radius is None:
        raise UserError("the elastic body needs the pinion's bore radius (the gearbox's "
                        "pinion bore); calibrate --body rigid, or give the bore")
    folder = shipped_table_dir() if args.replace_shipped else (args.out or user_table_dir())
    if Path(folder).exists() and not Path(folder).is_dir():
        raise UserError(f"--out {folder} is a file; give the folder for the tables")
    if args.out is not None:
        # the tables never land in another command's folder (a feature table, a dataset);
        # a folder of tables or the user's own takes them, unmarked (the lookup reads it)
        from synth.folders import check_folder

        check_folder(args.out, "calibration", allow_unmarked=True)
    paths = {body: Path(folder) / table_name(pair, body) for body in bodies}
    for path in paths.values():  # a user's file of a table's name: refused before the FE work
        check_replaceable(path)
    command = "gearcm calibrate " + " ".join(shlex.quote(a) for a in sys.argv[2:])
    tables = {}
    for body, settings in settings_of.items():
        # the options are checked above: a failure inside the FE is a bug (exit 1)
        table = build_table(settings, pair, workers=args.workers,
                            progress=_progress(f"FE + fits, {body} body"))
        table["provenance"] = provenance(settings, pair, command)
        table["provenance"]["seconds"] = time.perf_counter() - t0
        if gearbox is not None:
            table["provenance"]["gearbox"] = {"id": gearbox.id,
                                              "fingerprint": gearbox.fingerprint}
        tables[body] = table
    # every table computed before any is written; the names checked again (the work took
    # minutes or hours) before any is
    for path in paths.values():
        check_replaceable(path)
    out = {}
    for body, table in tables.items():
        path = paths[body]
        digest = write_table(table, path)
        out[body] = {"file": str(path), "sha256": digest,
                     "n_configurations": len(table["entries"]),
                     "summary": table["summary"]}
        if not args.json:
            s = table["summary"]
            print(f"wrote {path} ({len(table['entries'])} configurations, {body} body)")
            for m in MODELS:
                if m in s:
                    loo = (f", leave-one-out {100 * s[m]['loo_e_delta_c']:.2f} / "
                           f"{100 * s[m]['loo_e_delta_k']:.2f} %" if "loo_e_delta_c" in s[m]
                           else "")
                    print(f"  {m:>17}: max e_ΔC {100 * s[m]['e_delta_c']:6.2f} %, e_Δk "
                          f"{100 * s[m]['e_delta_k']:6.2f} %{loo}")
    return {"tables": out, "gearbox": None if gearbox is None else gearbox.id,
            "seconds": time.perf_counter() - t0}
