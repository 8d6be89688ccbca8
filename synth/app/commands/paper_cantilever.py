"""``gearcm paper cantilever``: Appendix A / Fig. 2 (:mod:`synth.paper.cantilever`).

Writes ``cantilever.csv`` and ``fig2.png`` in ``--out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from synth.app.cli import add_force_option
from synth.app.commands.fe import check_refine

NAME = "cantilever"
HELP = "Appendix A / Fig. 2: cracked cantilever, straight vs oblique limiting line vs FE"


#: Most crack depths without --force (the paper's are 6): each is an FE solve of the
#: cantilever, so a long --depth-ratio list ran for hours.
MAX_DEPTHS = 50


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("gearcm-out/paper-cantilever"),
                        help="output folder")
    parser.add_argument("--depth-ratio", type=float, nargs="+", default=None,
                        help="crack depths a/d (default: the paper's 0.1 ... 0.6, "
                             "synth.paper.cantilever.DEPTH_RATIOS)")
    parser.add_argument("--refine", type=float, default=1.0,
                        help="mesh size factor (1: converged default; 0.5: twice as fine)")
    parser.add_argument("--plane", choices=("stress", "strain"), default="stress",
                        help="plane stress or plane strain")
    parser.add_argument("--no-figure", action="store_true", help="write the table only")
    add_force_option(parser)


def run(args: argparse.Namespace) -> dict:
    # the mesh's cap, before gmsh starts (as gearcm fe's: elements grow as 1/refine^2)
    check_refine(args.refine, "--refine", force=args.force)
    from synth.checks import check_count

    check_count("--depth-ratio", len(args.depth_ratio or ()), MAX_DEPTHS,
                "paper_cantilever.MAX_DEPTHS", args.force)
    # before the work: its tables never land in another command's folder
    from synth.folders import check_folder, prepare_folder

    check_folder(args.out, "paper", allow_unmarked=True,
                 writes=("cantilever.csv",) + (() if args.no_figure else ("fig2.png",)))
    from synth.paper.cantilever import (
        DEPTH_RATIOS,
        LOAD,
        cantilever_study,
        plot_fig2,
        write_table,
    )
    from synth.params import Material

    result = cantilever_study(args.depth_ratio or DEPTH_RATIOS, material=Material(plane=args.plane),
                              refine=args.refine)
    out: Path = args.out
    prepare_folder(out, "paper", allow_unmarked=True)
    result["table"] = str(write_table(result, out / "cantilever.csv"))
    if not args.no_figure:
        result["figure"] = str(plot_fig2(result, out / "fig2.png"))
    if not args.json:
        print(f"healthy: FE {result['k_fe_healthy'] * 1e-6:.3f} N/µm, Timoshenko "
              f"{result['k_timoshenko'] * 1e-6:.3f} N/µm")
        print(" a/d   k_FE[N/µm] err_straight% err_oblique% err_poly%  θ_root°  θ_SLSQP°")
        for i, r in enumerate(result["a_over_d"]):
            row = (r, result["k_fe"][i] * 1e-6, result["error_straight_pct"][i],
                   result["error_oblique_pct"][i], result["error_oblique_poly_pct"][i],
                   result["theta_root_deg"][i], result["theta_slsqp_deg"][i])
            print("{:5.2f} {:10.3f} {:13.2f} {:12.3f} {:9.3f} {:8.3f} {:9.3f}".format(*row))
        print(f"wrote {result['table']}" + (f" and {result['figure']}" if "figure" in result
                                            else ""))
    result["load_N"] = LOAD
    return result
