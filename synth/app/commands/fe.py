"""``gearcm fe``: the finite-element reference on its own (docs/physics.md §9).

Studies (``--study``):

- ``compliance``: FE compliance of the pinion tooth (healthy and cracked) at
  load points spread over the path of contact, with ΔC = cracked − healthy,
  and the healthy compliance split into the load section's rigid motion
  (beam-like) and the local indentation under the patch;
- ``convergence``: the same on meshes scaled by ``--factors``, with the
  relative change at each refinement (the < 0.5 % criterion);
- ``patch``: compliance against the load-patch half-width, i.e. the local
  indentation that beam theory lacks (2-D half-plane: + 2 ln2 / (π E W) per
  halving);
- ``body``: the healthy tooth on the elastic gear blank against the rigid
  body: the FE body term C_elastic − C_rigid against the Sainsot
  fillet-foundation compliance, and the FE against the PE model with that
  body term;

for ``--problem tooth`` (the paper's pair by default, docs/physics.md §2) or
``--problem cantilever`` (Appendix A; convergence only).  Writes a CSV table
to ``--out``.
"""

from __future__ import annotations

import argparse
import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from synth.app.cli import UserError, add_crack_options, add_force_option, options_in_errors
from synth.choices import CRACK_STARTS, RIGID_BODY_MODULUS_FACTOR
from synth.files import write_csv
from synth.params import PAPER_BORE_RATIO, paper_pair

#: default tooth count of the pair options: the paper's pinion
PAPER_TEETH = int(paper_pair().pinion.teeth)
NAME = "fe"
HELP = "finite-element reference: tooth compliance, mesh convergence, load-patch study"
STUDIES = ("compliance", "convergence", "patch", "body")
FE_BODIES = ("elastic", "rigid", "clamped")


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--study", choices=STUDIES, default="compliance",
                        help="compliance of the cracked tooth, mesh convergence or "
                             "load-patch size study")
    parser.add_argument("--problem", choices=("tooth", "cantilever"), default="tooth",
                        help="the gear tooth, or the Appendix-A cantilever")
    add_crack_options(parser, level_default=50.0, angle_default=20.0)
    parser.add_argument("--crack-start", choices=CRACK_STARTS, default="form",
                        help="crack start point on the fillet (default %(default)s)")
    g = parser.add_argument_group("gear (defaults: the paper's pinion, docs/physics.md §2)")
    g.add_argument("--teeth", type=int, default=PAPER_TEETH, help="tooth number")
    g.add_argument("--module-mm", type=float, default=1.5, help="module [mm]")
    g.add_argument("--face-width-mm", type=float, default=10.0, help="face width [mm]")
    g.add_argument("--plane", choices=("stress", "strain"), default="stress",
                   help="plane stress or plane strain")
    g.add_argument("--bore-mm", type=float, default=None,
                   help="bore radius [mm] of the elastic body (default: the paper's ratio to "
                        "the root radius, 10 mm for its pinion)")
    f = parser.add_argument_group("FE model")
    f.add_argument("--positions", type=int, default=9,
                   help="load points evenly inside the path of contact (default %(default)s)")
    f.add_argument("--body", choices=FE_BODIES, default="elastic",
                   help="gear body: the elastic gear blank to the bore (E × 1, all teeth), "
                        f"the rigid body (a rim at {RIGID_BODY_MODULUS_FACTOR:g} × E) or the "
                        "clamped root arc")
    f.add_argument("--body-modulus-factor", type=float, default=None,
                   help="body modulus / tooth modulus (default: 1 elastic, "
                        f"{RIGID_BODY_MODULUS_FACTOR:g} rigid)")
    f.add_argument("--patch-half-width-mm", type=float, default=0.05,
                   help="half-width of the load patch [mm]")
    f.add_argument("--refine", type=float, default=1.0, help="mesh size factor")
    f.add_argument("--factors", type=float, nargs="+", default=[2.0, 1.0, 0.5],
                   help="mesh size factors of the convergence study")
    f.add_argument("--patch-sizes-mm", type=float, nargs="+",
                   default=[0.0125, 0.025, 0.05, 0.1, 0.2],
                   help="load-patch half-widths of the patch study [mm]")
    parser.add_argument("--out", type=Path, default=Path("gearcm-out/fe"), help="output folder")
    add_force_option(parser)


#: Finest mesh-size factor without --force (elements grow as 1/refine^2: 0.25 is ~16x the
#: default mesh, ~0.6 M degrees of freedom) and most load positions.
MIN_REFINE = 0.25
MAX_POSITIONS = 100
#: Most mesh factors of --study convergence without --force: each is a full FE study (the
#: default is 3); a long list ran for days.
MAX_FACTORS = 10
#: Most load-patch half-widths of --study patch without --force: each is a healthy and a
#: cracked FE solve (the default is 5).
MAX_PATCH_SIZES = 10


def check_refine(value: float, name: str, *, force: bool = False) -> None:
    """Refuse a mesh-size factor that is no number or, without ``force``, finer than the cap."""
    import math as _m

    if not _m.isfinite(value) or value <= 0 or value > 100:
        raise UserError(f"{name} = {value!r} must be a mesh-size factor in (0, 100]")
    if value < MIN_REFINE and not force:
        raise UserError(f"{name} = {value:g} makes a mesh about {1 / value**2:.0f} times the "
                        f"default; below the cap {MIN_REFINE} (fe.MIN_REFINE), use --force "
                        "to run it anyway")


def _check_sizes(args) -> None:
    """Refuse meshes and studies that would run for hours, before gmsh starts."""
    import math as _m

    for name, values in (("--refine", [args.refine]), ("--factors", args.factors)):
        for v in values:
            check_refine(v, name, force=args.force)
    for v in args.patch_sizes_mm + [args.patch_half_width_mm]:
        if not _m.isfinite(v) or not 1e-4 <= v <= 1.0:
            raise UserError(f"patch half-width {v!r} mm must be in [0.0001, 1] mm "
                            "(--patch-half-width-mm / --patch-sizes-mm)")
    from synth.checks import check_count

    check_count("--factors", len(args.factors), MAX_FACTORS, "fe.MAX_FACTORS", args.force)
    check_count("--patch-sizes-mm", len(args.patch_sizes_mm), MAX_PATCH_SIZES,
                "fe.MAX_PATCH_SIZES", args.force)
    if args.positions > MAX_POSITIONS and not args.force:
        raise UserError(f"--positions {args.positions} is above the cap of {MAX_POSITIONS} "
                        "(fe.MAX_POSITIONS); use --force to run it anyway")


def _write_csv(columns: dict, path: Path) -> Path:
    import pandas as pd

    return write_csv(pd.DataFrame(columns), path, float_format="%.8g")


def _cantilever_convergence(args) -> dict:
    import numpy as np

    from synth.fe.cantilever import cantilever_compliance_fe, default_sizes
    from synth.params import Material

    mat = Material(plane=args.plane)
    rows = {"factor": [], "a_over_d": [], "compliance": [], "delta_c": [], "n_dofs": []}
    for f in args.factors:
        sizes = default_sizes(5e-3, f)
        c0 = cantilever_compliance_fe(10e-3, 5e-3, 10e-3, 8.5e-3, 0.0, mat, sizes=sizes)
        for r in (0.0, 0.1, 0.3, 0.5, 0.6):
            c = c0 if r == 0 else cantilever_compliance_fe(10e-3, 5e-3, 10e-3, 8.5e-3,
                                                           r * 5e-3, mat, sizes=sizes)
            rows["factor"].append(f)
            rows["a_over_d"].append(r)
            rows["compliance"].append(c.compliance)
            rows["delta_c"].append(c.compliance - c0.compliance)
            rows["n_dofs"].append(c.n_dofs)
    comp = np.array(rows["compliance"]).reshape(len(args.factors), -1)
    dc = np.array(rows["delta_c"]).reshape(len(args.factors), -1)
    with np.errstate(invalid="ignore", divide="ignore"):
        rows["relative_change"] = np.vstack([np.full((1, comp.shape[1]), np.nan),
                                             comp[1:] / comp[:-1] - 1]).ravel()
        rows["relative_change_delta_c"] = np.vstack([np.full((1, dc.shape[1]), np.nan),
                                                     dc[1:] / dc[:-1] - 1]).ravel()
    return rows


def _fe_body(args):
    from dataclasses import replace

    from synth.fe.body import Body

    body = {"elastic": Body.elastic(), "rigid": Body.rigid(),
            "clamped": Body("clamped")}[args.body]
    if args.body_modulus_factor is not None:
        if args.body == "clamped":
            raise UserError("--body-modulus-factor has no meaning with --body clamped")
        body = replace(body, modulus_factor=args.body_modulus_factor)
    return body


@dataclass(frozen=True)
class _ToothStudy:
    """The tooth, load positions, crack and body one ``gearcm fe`` study works on."""

    gear: Any
    roll: Any
    crack: Any
    body: Any
    patch_half_width: float

    def both(self, **kw) -> tuple[Any, Any]:
        """Healthy and (if a crack is given, else None) cracked FE compliances."""
        from synth.fe.tooth import gear_tooth_compliance

        healthy = gear_tooth_compliance(self.gear, self.roll, body=self.body, **kw)
        if self.crack is None:
            return healthy, None
        return healthy, gear_tooth_compliance(self.gear, self.roll, crack=self.crack,
                                              body=self.body, **kw)


def _compliance_study(args: argparse.Namespace, t: _ToothStudy) -> tuple[dict, dict]:
    h, c = t.both(patch_half_width=t.patch_half_width, refine=args.refine)
    rows = {"healthy": h.compliance, "healthy_section": h.section_compliance,
            "healthy_indentation": h.indentation}
    if c is not None:
        rows["cracked"] = c.compliance
        rows["delta_c"] = c.compliance - h.compliance
    extra = {"n_dofs": (h.n_dofs, None if c is None else c.n_dofs),
             "crack_tip_below_root": None if c is None else c.crack_tip_below_root}
    return rows, extra


def _convergence_study(args: argparse.Namespace, t: _ToothStudy) -> tuple[dict, dict]:
    import numpy as np

    rows = {}
    for f in args.factors:
        h, c = t.both(patch_half_width=t.patch_half_width, refine=f)
        rows[f"healthy_x{f:g}"] = h.compliance
        if c is not None:
            rows[f"cracked_x{f:g}"] = c.compliance
            rows[f"delta_c_x{f:g}"] = c.compliance - h.compliance
    for kind in ("healthy", "cracked", "delta_c"):
        for f0, f1 in zip(args.factors[:-1], args.factors[1:], strict=True):
            if f"{kind}_x{f0:g}" in rows:
                rows[f"{kind}_change_x{f1:g}"] = rows[f"{kind}_x{f1:g}"] / \
                    rows[f"{kind}_x{f0:g}"] - 1
    last = args.factors[-1]
    extra = {"factors": args.factors,
             "last_refinement_max_change": {
                 kind: float(np.max(np.abs(rows[f"{kind}_change_x{last:g}"])))
                 for kind in ("healthy", "cracked", "delta_c")
                 if f"{kind}_change_x{last:g}" in rows}}
    return rows, extra


def _body_study(args: argparse.Namespace, t: _ToothStudy) -> tuple[dict, dict]:
    """The elastic body's FE against the rigid one, Sainsot's term and the PE model."""
    if args.body != "elastic":
        raise UserError("--study body compares the elastic body with the rigid one: "
                        "use --body elastic (the default)")
    from synth.crack_metric import pe_tooth_compliance
    from synth.fe.body import Body
    from synth.fe.tooth import gear_tooth_compliance
    from synth.foundation import foundation_compliance
    from synth.kinematics import load_point
    from synth.profile import tooth_profile

    gear, roll, b = t.gear, t.roll, t.patch_half_width
    elastic = gear_tooth_compliance(gear, roll, body=t.body, patch_half_width=b,
                                    refine=args.refine).compliance
    rigid = gear_tooth_compliance(gear, roll, body=Body.rigid(), patch_half_width=b,
                                  refine=args.refine).compliance
    sainsot = foundation_compliance(tooth_profile(gear), load_point(gear, roll))
    pe = pe_tooth_compliance(gear, roll, "rigid")
    rows = {"fe_elastic": elastic, "fe_rigid": rigid,
            "fe_body_term": elastic - rigid, "sainsot": sainsot,
            "fe_body_term_over_sainsot": (elastic - rigid) / sainsot,
            "pe_rigid": pe, "pe_with_sainsot": pe + sainsot,
            "fe_elastic_over_pe_with_sainsot": elastic / (pe + sainsot),
            "fe_rigid_over_pe": rigid / pe}
    return rows, {"bore_radius_m": gear.bore_radius}


def _patch_study(args: argparse.Namespace, t: _ToothStudy) -> tuple[dict, dict]:
    rows = {}
    for p in args.patch_sizes_mm:
        h, c = t.both(patch_half_width=p * 1e-3, refine=args.refine)
        rows[f"healthy_b{p:g}mm"] = h.compliance
        if c is not None:
            rows[f"delta_c_b{p:g}mm"] = c.compliance - h.compliance
    material = t.gear.material
    e = material.youngs_modulus if args.plane == "stress" else \
        material.youngs_modulus / (1 - material.poisson_ratio**2)
    return rows, {"flamant_step_per_halving":
                  2 * math.log(2) / (math.pi * e * t.gear.face_width)}


def output_name(args: argparse.Namespace) -> str:
    """The one table ``run`` writes into ``--out``."""
    return ("cantilever_convergence.csv" if args.problem == "cantilever"
            else f"tooth_{args.study}.csv")


@options_in_errors({"Gear.teeth": "--teeth", "Gear.module": "--module-mm",
                    "Gear.face_width": "--face-width-mm", "Gear.bore_radius": "--bore-mm",
                    "Body.modulus_factor": "--body-modulus-factor"},
                   si=("Gear.module", "Gear.face_width", "Gear.bore_radius"))
def run(args: argparse.Namespace) -> dict:
    import numpy as np

    from synth.crack import Crack
    from synth.folders import check_folder, prepare_folder
    from synth.params import Gear, GearPair, Material

    _check_sizes(args)
    out: Path = args.out
    # before the FE work, not after: a wrong folder or a user's file of the table's name
    check_folder(out, "fe", allow_unmarked=True, writes=(output_name(args),))
    if args.problem == "cantilever":
        if args.study != "convergence":
            raise UserError("--problem cantilever supports --study convergence only "
                            "(the comparison is `gearcm paper cantilever`)")
        prepare_folder(out, "fe", allow_unmarked=True)
        rows = _cantilever_convergence(args)
        rows["table"] = str(_write_csv(rows, out / output_name(args)))
        if not args.json:
            print(f"wrote {rows['table']}")
        return rows

    if args.positions < 1:
        raise UserError(f"--positions must be >= 1, got {args.positions}")
    gear = Gear(teeth=args.teeth, module=args.module_mm * 1e-3,
                face_width=args.face_width_mm * 1e-3, material=Material(plane=args.plane))
    bore = args.bore_mm * 1e-3 if args.bore_mm is not None else \
        gear.root_radius * PAPER_BORE_RATIO
    gear = replace(gear, bore_radius=bore)
    pair = GearPair(gear, gear)
    s0, s1 = pair.start_of_contact_roll, pair.end_of_contact_roll
    roll = np.linspace(s0, s1, args.positions + 2)[1:-1]
    crack = None
    if args.crack_level > 0:
        crack = Crack(args.crack_level, args.crack_angle, start=args.crack_start)
    body = _fe_body(args)
    b = args.patch_half_width_mm * 1e-3
    study = {"compliance": _compliance_study, "convergence": _convergence_study,
             "body": _body_study, "patch": _patch_study}[args.study]
    study_rows, extra = study(args, _ToothStudy(gear, roll, crack, body, b))
    rows: dict = {"roll_mm": roll * 1e3, **study_rows}
    prepare_folder(out, "fe", allow_unmarked=True)
    table = _write_csv(rows, out / output_name(args))
    result = {**rows, **extra, "table": str(table), "body": args.body,
              "body_modulus_factor": body.modulus_factor, "patch_half_width": b}
    if not args.json:
        keys = [k for k in rows if k != "roll_mm"]
        print("roll[mm] " + " ".join(f"{k:>18s}" for k in keys))
        for i, r in enumerate(roll):
            print(f"{r * 1e3:8.4f} " + " ".join(f"{rows[k][i]:18.6g}" for k in keys))
        print(f"wrote {table}")
    return result
