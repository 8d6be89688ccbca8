"""``gearcm paper indicators``: Fig. 22, methods 1 and 2 (:mod:`features.paper_indicators`).

Writes ``fig22.png`` and ``indicators.csv`` in ``--out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from synth.app.cli import (
    UserError,
    add_body_option,
    add_crack_options,
    add_operating_options,
    options_in_errors,
    parse_rpm,
)
from synth.choices import PAPER_BODY, PAPER_CRACK_MODEL

NAME = "indicators"
HELP = "Fig. 22: methods 1 and 2 (RMS, skewness, kurtosis, crest factor) vs crack level"
DEFAULT_SIMULATOR = "synth.dataset.simulate:simulate_scenario"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--out", type=Path, default=Path("gearcm-out/paper-indicators"),
                        help="output folder (default %(default)s)")
    # the paper's model on the paper's (rigid) body, as every ``gearcm paper`` command
    add_crack_options(parser, multi_level=True, angle_default=20.0, level_default=None,
                      level_default_text="the paper's 0 10 20 30 40 50",
                      model_default=PAPER_CRACK_MODEL)
    add_body_option(parser, default=PAPER_BODY)
    add_operating_options(parser, signal=True)
    parser.add_argument("--seed", type=int, default=22, help="seed of the records' noise")
    parser.add_argument("--teeth", type=int, default=None,
                        help="pinion teeth (default: the paper's pinion)")
    parser.add_argument("--zone-mesh-periods", type=float, default=2.0,
                        help="method-2 zone length in mesh periods (default %(default)s)")
    parser.add_argument("--simulator", metavar="MODULE:FUNCTION", default=DEFAULT_SIMULATOR,
                        help="record simulator scenario -> Record (default %(default)s)")
    parser.add_argument("--no-figure", action="store_true", help="write the table only")


@options_in_errors({"FeatureOptions.teeth": "--teeth",
                    "FeatureOptions.zone_duration": "--zone-mesh-periods"})
def run(args: argparse.Namespace) -> dict:
    # before the work: its tables never land in another command's folder
    from synth.folders import check_folder, prepare_folder

    check_folder(args.out, "paper", allow_unmarked=True,
                 writes=("indicators.csv",) + (() if args.no_figure else ("fig22.png",)))
    from features.paper_indicators import (
        INDICATORS,
        LEVELS_PCT,
        indicator_summary,
        plot_fig22,
        run_study,
        study_scenarios,
        write_table,
    )
    from synth.app.commands.generate import load_simulator

    rpm = parse_rpm(args.rpm)
    if rpm.size != 1:
        raise UserError(f"--rpm {args.rpm}: Fig. 22 is at one speed; give one value")
    try:
        scenarios = study_scenarios(args.crack_level or LEVELS_PCT,
                                    crack_angle_deg=args.crack_angle,
                                    limiting_line=args.limiting_line, body=args.body,
                                    rpm=float(rpm[0]),
                                    torque_nm=args.torque, fs_hz=args.fs,
                                    duration_s=args.duration, snr_db=args.snr_db,
                                    seed=args.seed)
    except ValueError as exc:
        raise UserError(str(exc)) from None
    simulate, sim_name = load_simulator(args.simulator), args.simulator
    try:
        table = run_study(simulate, scenarios, teeth=args.teeth,
                          zone_mesh_periods=args.zone_mesh_periods)
    except NotImplementedError as exc:
        raise UserError(f"the simulator {sim_name} is not available: {exc}") from None
    out: Path = args.out
    prepare_folder(out, "paper", allow_unmarked=True)
    result = {"operating_point": {"rpm": float(rpm[0]), "torque_nm": args.torque,
                                  "crack_angle_deg": args.crack_angle,
                                  "limiting_line": args.limiting_line, "body": args.body,
                                  "fs_hz": args.fs,
                                  "duration_s": args.duration, "snr_db": args.snr_db},
              "simulator": sim_name,
              "table": {c: table[c].tolist() for c in table.columns},
              "summary": indicator_summary(table),
              "csv": str(write_table(table, out / "indicators.csv"))}
    if not args.no_figure:
        result["figure"] = str(plot_fig22(
            table, out / "fig22.png", title=f"{rpm[0]:g} rpm, {args.torque:g} N m, crack angle "
                                            f"{args.crack_angle:g}°, {args.limiting_line}"))
    if not args.json:
        s = result["summary"]
        print("level %" + "".join(f"{p + k[:5]:>11}" for p in ("m1_", "m2_")
                                  for k in INDICATORS))
        for _, r in table.iterrows():
            print(f"{r.crack_level_pct:7.0f}" + "".join(
                f"{r[p + k]:11.4g}" for p in ("m1_", "m2_") for k in INDICATORS))
        for m in ("method1", "method2"):
            print(f"{m}: " + ", ".join(
                f"{k} ({s[m][k]['monotonic'] or 'not monotonic'}, "
                f"{s[m][k]['change_pct']:.3g} %)" for k in s["ranking"][m]))
        print(f"wrote {result['csv']}" + (f" and {result['figure']}" if "figure" in result
                                          else ""))
    return result
