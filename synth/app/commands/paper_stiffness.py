"""``gearcm paper stiffness``: every crack model against FE on the strict metric, both
bodies (:mod:`synth.paper.stiffness`, figures :mod:`synth.paper.stiffness_figures`).

Writes ``errors.csv``, ``errors_positions.csv``, ``healthy.csv``,
``crack_mouth.csv`` and the figures in ``--out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from synth.app.cli import add_force_option, options_in_errors
from synth.choices import BODY_MODELS, PAPER_STUDY_ANGLES, PAPER_STUDY_LEVELS

NAME = "stiffness"
HELP = "validation study: every crack model against FE on the strict metric, both bodies"
#: Most FE configurations (bodies x levels x angles; the paper's grid is 2 x 4 x 3 = 24) without
#: --force: each is an FE run over --positions load points, so a long --levels list ran for days.
MAX_CONFIGS = 200


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--levels", type=float, nargs="+", default=list(PAPER_STUDY_LEVELS),
                        help="crack levels [%%] (default: the paper's grid)")
    parser.add_argument("--angles", type=float, nargs="+", default=list(PAPER_STUDY_ANGLES),
                        help="crack angles [deg] (default: the paper's grid)")
    parser.add_argument("--body", choices=BODY_MODELS, nargs="+", default=list(BODY_MODELS),
                        help="body models to study (default: both)")
    parser.add_argument("--positions", type=int, default=17,
                        help="FE load points over the cracked tooth's engagement (>= 9)")
    parser.add_argument("--refine", type=float, default=1.0, help="FE mesh size factor")
    parser.add_argument("--workers", type=int, default=None,
                        help="processes (default: usable cores)")
    parser.add_argument("--out", type=Path, default=Path("gearcm-out/paper-stiffness"),
                        help="output folder")
    parser.add_argument("--no-figure", action="store_true",
                        help="write the tables only, no figure")
    add_force_option(parser)


@options_in_errors({"Crack.level_percent": "--levels", "Crack.angle_deg": "--angles",
                    "CalibrationSettings.refine": "--refine",
                    "CalibrationSettings.n_positions": "--positions"})
def run(args: argparse.Namespace) -> dict:
    # before the work: its tables never land in another command's folder
    from synth.checks import check_count
    from synth.folders import check_folder, prepare_folder

    check_count("--body x --levels x --angles",
                len(set(args.body)) * len(args.levels) * len(args.angles), MAX_CONFIGS,
                "paper_stiffness.MAX_CONFIGS", args.force)
    from synth.paper.stiffness import output_names, study, summary, write_tables

    check_folder(args.out, "paper", allow_unmarked=True,
                 writes=tuple(output_names(args.levels, args.angles, args.body,
                                           not args.no_figure)))

    res = study(args.levels, args.angles, args.positions, args.refine, args.workers,
                tuple(dict.fromkeys(args.body)))
    out: Path = args.out
    prepare_folder(out, "paper", allow_unmarked=True)
    files = write_tables(res, out)
    if not args.no_figure:
        from synth.paper.stiffness_figures import write_figures

        files.update(write_figures(res, out))
    result = {"summary": summary(res), "files": files}
    if not args.json:
        for body, rec in result["summary"].items():
            for m in res["models"]:
                if m in rec:
                    r = rec[m]
                    print(f"{body:>8} {m:>17}: max e_ΔC {100 * r['e_delta_c']:6.2f} %, "
                          f"e_Δk {100 * r['e_delta_k']:6.2f} % (diluted "
                          f"{100 * r['pair_stiffness']:5.2f} %)")
    return result
