"""``gearcm paper fourier``: Fig. 18, TVMS and its FFT Fourier fit (:mod:`synth.paper.fourier`).

Writes ``fig18_fourier.png``, ``fourier.csv`` and ``fourier_terms.csv`` in ``--out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from synth.app.cli import (
    UserError,
    add_crack_options,
    bounded_float,
    crack_mouth_term,
    ranged_float,
)
from synth.choices import PAPER_CRACK_MODEL

NAME = "fourier"
HELP = "Fig. 18: mesh stiffness over a revolution and its FFT Fourier-series fit"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    # the paper's model on the paper's (rigid) body
    add_crack_options(parser, level_default=50.0, angle_default=10.0,
                      model_default=PAPER_CRACK_MODEL)
    parser.add_argument("--theta", type=bounded_float("--theta", 0.0, 90.0), default=None,
                        help="MLL orientation θ [deg] (default: the calibration table)")
    parser.add_argument("--terms", type=int, default=2401,
                        help="Fourier terms 2H+1 (paper: about 2401)")
    parser.add_argument("--torque", type=ranged_float("torque_nm", "--torque"), default=10.0,
                        help="pinion torque [N m]")
    parser.add_argument("--positions-per-period", type=int, default=100,
                        help="TVMS positions per mesh period (n = 36 × this samples)")
    parser.add_argument("--out", type=Path, default=Path("gearcm-out/paper-fourier"),
                        help="output folder")
    parser.add_argument("--no-figure", action="store_true",
                        help="write the tables only, no figure")


def run(args: argparse.Namespace) -> dict:
    # before the work: its tables never land in another command's folder
    from synth.folders import check_folder, prepare_folder

    check_folder(args.out, "paper", allow_unmarked=True,
                 writes=("fourier.csv", "fourier_terms.csv")
                 + (() if args.no_figure else ("fig18_fourier.png",)))
    from synth.crack import Crack
    from synth.paper.fourier import fourier_study, plot_fig18, write_tables
    from synth.params import paper_pair

    try:
        crack = None if args.crack_level == 0 else Crack(
            float(args.crack_level), float(args.crack_angle), args.limiting_line,
            theta_deg=args.theta, mouth_term=crack_mouth_term(args))
        res = fourier_study(paper_pair(), crack, torque_nm=args.torque,
                            positions_per_period=args.positions_per_period,
                            n_terms=args.terms)
    except ValueError as exc:
        raise UserError(str(exc)) from exc
    out: Path = args.out
    prepare_folder(out, "paper", allow_unmarked=True)
    fit = res["fit"]
    files = write_tables(res, out)
    if not args.no_figure:
        plot_fig18(res, out / "fig18_fourier.png",
                   f"{args.crack_level:g} % crack, {args.crack_angle:g}°, "
                   f"{args.limiting_line} limiting line")
        files["figure"] = str(out / "fig18_fourier.png")
    chosen = next(s for s in res["study"] if s["n_terms"] == args.terms)
    if not args.json:
        print(f"Fourier fit with {args.terms} terms: RMS error {100 * chosen['rms_error_rel']:.3f} "
              f"%, max {100 * chosen['max_error_rel']:.2f} % of the mean stiffness; "
              f"wrote {', '.join(files.values())}")
    return {"n_terms": args.terms, "samples": fit.samples, "mean_stiffness_N_per_m": fit.mean,
            "rms_error_rel": chosen["rms_error_rel"], "max_error_rel": chosen["max_error_rel"],
            "terms_study": res["study"], "files": files}
