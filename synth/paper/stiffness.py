"""``gearcm paper stiffness``: the validation study of the crack models against FE.

The paper's grid (crack levels 10, 20, 40, 50 % × angles 10°, 20°, 30°) on both
body models (``rigid``, the paper's; ``elastic``, the gear blank to the
bore): the FE compliance of the pinion tooth at ``--positions`` load points
spanning the cracked tooth's engagement, placed between the calibration
table's points so that no fitting point is reused, then every crack model at
the same positions, judged on the strict metric (:mod:`synth.crack_metric`):

- e_ΔC(p) and e_Δk(p) at every position p for the FE map (θ-free,
  :mod:`synth.crack_map`), the MLL with θ from the table of that body (fitted
  on the strict metric; with and without the crack-mouth term), the MLL with
  the paper's one-position θ, the straight and parabolic lines and the crack
  ignored (ΔC = 0, which the metric must fail);
- beside them, labelled: the diluted pair-stiffness error k_model / k_FE − 1
  and the paper's literal whole-tooth comparison (the PE cracked tooth
  against the whole FE cracked tooth, same mesh, same contact);
- the healthy tooth, FE against PE (with the Sainsot foundation on the
  elastic body), split into the beam-like section part and the local
  indentation under the load patch;
- on the rigid body the crack-mouth comparison: the FE's local part of ΔC
  against the closed form of :mod:`synth.crack_mouth`.

On the rigid body, configurations whose crack tip lies below the root circle
are flagged (``tip_below_root``); the FE map refuses them there.

:func:`study` runs it; :func:`write_tables` writes ``errors.csv`` (maxima per
body, configuration and model), ``errors_positions.csv`` (every position),
``healthy.csv`` and ``crack_mouth.csv``; the figures are
:mod:`synth.paper.stiffness_figures`; the command is ``gearcm paper
stiffness`` (:mod:`synth.app.commands.paper_stiffness`).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np

from synth.calibration import MODELS, CalibrationSettings, fe_compliances, pe_delta_c
from synth.choices import PAPER_STUDY_ANGLES, PAPER_STUDY_LEVELS
from synth.crack import BODY_MODELS, Crack, CrackIntoRigidBodyWarning, place_crack
from synth.crack_map import crack_map_for
from synth.crack_metric import MeshBaseline, pe_tooth_compliance, strict_errors
from synth.crack_tables import load_table, theta_for_crack
from synth.exceptions import InputError
from synth.files import write_csv
from synth.kinematics import mesh_period
from synth.mll import PEModel
from synth.params import paper_pair
from synth.profile import tooth_profile

LEVELS = PAPER_STUDY_LEVELS
ANGLES = PAPER_STUDY_ANGLES


def validation_rolls(pair, n: int, half_width: float) -> np.ndarray:
    """n roll distances offset by half a step from a uniform grid of the engagement [m]."""
    start = pair.start_of_contact_roll
    end = pair.end_of_contact_roll - 2 * half_width
    return start + (end - start) * (np.arange(n) + 0.5) / n


def _one_position_theta(table: dict, level: float, angle: float) -> float | None:
    """The paper's one-position θ, stored for the table's grid points only."""
    for e in table["entries"]:
        if e["level"] == level and e["angle"] == angle:
            return e["theta_one_position_deg"]
    return None


def _model_deltas(pair, body: str, table: dict, level: float, angle: float, roll,
                  tip_below: bool) -> dict:
    """ΔC of every model at the rolls [m/N] (None where a model refuses the crack)."""
    model = PEModel(pair, Crack(level, angle), roll)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", CrackIntoRigidBodyWarning)
        theta = theta_for_crack(Crack(level, angle, "mll", mouth_term=False), pair, body=body)
        theta_m = theta_for_crack(Crack(level, angle, "mll", mouth_term=True), pair, body=body)
    one = _one_position_theta(table, level, angle)
    out = {"mll": model.delta_c(theta, mouth=False),
           "mll_mouth": model.delta_c(theta_m, mouth=True),
           "mll_one_position": None if one is None else model.delta_c(one, mouth=False),
           "straight": pe_delta_c(pair, Crack(level, angle, "straight"), roll),
           "parabolic": pe_delta_c(pair, Crack(level, angle, "parabolic"), roll),
           "no_crack": np.zeros_like(np.asarray(roll, float)),
           "fe-map": None}
    if not (body == "rigid" and tip_below):
        out["fe-map"] = crack_map_for(pair, body).delta_c(level, angle, roll)
    thetas = {"mll": theta, "mll_mouth": theta_m, "mll_one_position": one}
    return out, thetas


def study(levels=LEVELS, angles=ANGLES, positions: int = 17, refine: float = 1.0,
          workers: int | None = None, bodies=BODY_MODELS) -> dict:
    """Run the study (FE included); returns the results per body as plain Python data."""
    if positions < 9:
        raise InputError(f"--positions = {positions}: the study needs at least 9 positions")
    pair = paper_pair()
    out = {"bodies": {}, "models": list(MODELS),
           "mesh_period_deg": math.degrees(mesh_period(pair))}
    for body in bodies:
        out["bodies"][body] = _study_body(pair, body, levels, angles, positions, refine,
                                          workers)
    return out


def _study_body(pair, body, levels, angles, positions, refine, workers) -> dict:
    table = load_table(pair, body)
    ts = table["settings"]
    settings = CalibrationSettings(body=body, refine=refine, n_positions=positions,
                                   patch_half_width=ts["patch_half_width"],
                                   crack_faces=ts["crack_faces"], torque=ts["torque"])
    roll = validation_rolls(pair, positions, settings.patch_half_width)
    prof = tooth_profile(pair.pinion)
    configs = [(lv, an) for an in angles for lv in levels]
    fe = fe_compliances(pair, [None] + [Crack(lv, an) for lv, an in configs], roll, settings,
                        workers=workers, section=True)
    (fe_h, fe_h_sec), cracked = fe[0], fe[1:]
    base = MeshBaseline(pair, roll, torque=settings.torque, body=body)
    pe_h = pe_tooth_compliance(pair.pinion, roll, body)
    k0 = base.stiffness(np.zeros_like(roll))
    rows, per_position, curves, mouth = [], [], {}, []
    for (lv, an), (c_fe, c_sec) in zip(configs, cracked, strict=True):
        delta_fe = c_fe - fe_h
        tip_below = place_crack(prof, Crack(lv, an)).tip_below_root
        deltas, thetas = _model_deltas(pair, body, table, lv, an, roll, tip_below)
        row = {"body": body, "level": lv, "angle": an, "tip_below_root": tip_below,
               "theta_mll_deg": thetas["mll"], "theta_mll_mouth_deg": thetas["mll_mouth"],
               "theta_one_position_deg": thetas["mll_one_position"],
               "fe_delta_c_max": float(np.max(delta_fe))}
        curves[(lv, an)] = {"fe": base.stiffness(delta_fe).tolist()}
        for m, d in deltas.items():
            if d is None:
                continue
            err = strict_errors(d, delta_fe, base)
            for k, v in err.summary().items():
                row[f"{k}_{m}"] = v
            curves[(lv, an)][m] = base.stiffness(d).tolist()
            for p in range(len(roll)):
                per_position.append({"body": body, "level": lv, "angle": an, "model": m,
                                     "position": p, "roll_m": float(roll[p]),
                                     "e_delta_c": float(err.e_delta_c[p]),
                                     "e_delta_k": float(err.e_delta_k[p]),
                                     "pair_stiffness": float(err.pair_stiffness[p])})
        if deltas["fe-map"] is not None:
            # the paper's literal comparison: whole PE tooth vs whole FE tooth, same mesh
            k_pe = base.stiffness(deltas["fe-map"])
            k_lit = base.stiffness(c_fe - pe_h)
            row["literal_fe_map"] = float(np.max(np.abs(k_pe / k_lit - 1)))
        rows.append(row)
        if body == "rigid":
            from synth.crack_mouth import crack_mouth_compliance

            geom = place_crack(prof, Crack(lv, an))
            mouth.append({"level": lv, "angle": an, "fe_delta_c": delta_fe.tolist(),
                          "fe_local": ((c_fe - c_sec) - (fe_h - fe_h_sec)).tolist(),
                          "closed_form": crack_mouth_compliance(
                              geom, PEModel(pair, Crack(lv, an), roll).load).tolist(),
                          "straight_delta_c": deltas["straight"].tolist()})
    phi = (roll - pair.start_of_contact_roll) / pair.pinion.base_radius
    healthy = {"pinion_angle_deg": np.degrees(phi).tolist(), "fe": fe_h.tolist(),
               "fe_section": fe_h_sec.tolist(), "fe_indentation": (fe_h - fe_h_sec).tolist(),
               "pe": pe_h.tolist(), "k_healthy": k0.tolist()}
    return {"rows": rows, "positions": per_position, "curves": curves, "healthy": healthy,
            "crack_mouth": mouth, "double_contact": base.double_contact.tolist(),
            "table": table}


def output_names(levels, angles, bodies, figures: bool = True) -> list[str]:
    """The files :func:`write_tables` and (``figures``) ``stiffness_figures.write_figures``
    write for a study of ``levels`` x ``angles`` on ``bodies``: known before the study, so
    that a command refuses a user's file of one of these names before the FE work."""
    levels, angles = [float(v) for v in levels], [float(v) for v in angles]
    names = ["errors.csv", "errors_positions.csv", "healthy.csv"]
    if "rigid" in bodies:  # the crack-mouth comparison is made on the rigid body
        names.append("crack_mouth.csv")
    if figures:
        for body in dict.fromkeys(bodies):
            names += [f"tvms_fe_{body}_{a:g}deg.png" for a in sorted(set(angles))]
            names += [f"angles_{body}_{lv:g}pct.png" for lv in sorted(set(levels))
                      if levels.count(lv) * len(angles) > 1]
            names += [f"{m}_{body}.png" for m in ("e_delta_c", "e_delta_k")]
            names += [f"errors_{body}.png", f"theta_{body}.png", f"theta_surface_{body}.png"]
    return names


def write_tables(res: dict, out: Path) -> dict:
    """The study's CSV tables into ``out``; returns {name: path}."""
    import pandas as pd

    rows, positions, healthy, mouth = [], [], [], []
    for body, r in res["bodies"].items():
        rows += r["rows"]
        positions += r["positions"]
        healthy += [{"body": body, **dict(zip(r["healthy"], v, strict=True))}
                    for v in zip(*r["healthy"].values(), strict=True)]
        phi = r["healthy"]["pinion_angle_deg"]
        mouth += [{"level": m["level"], "angle": m["angle"], "pinion_angle_deg": p,
                   "fe_delta_c_m_per_N": t, "fe_local_m_per_N": f, "closed_form_m_per_N": c,
                   "straight_delta_c_m_per_N": s}
                  for m in r["crack_mouth"]
                  for p, t, f, c, s in zip(phi, m["fe_delta_c"], m["fe_local"],
                                           m["closed_form"], m["straight_delta_c"],
                                           strict=True)]
    files = {}
    for name, data in (("errors", rows), ("errors_positions", positions),
                       ("healthy", healthy), ("crack_mouth", mouth)):
        if data:
            files[name] = str(write_csv(pd.DataFrame(data), out / f"{name}.csv"))
    return files


def summary(res: dict) -> dict:
    """Per body and model: the largest e_ΔC, e_Δk and diluted error over the study."""
    out = {}
    for body, r in res["bodies"].items():
        rec = {}
        for m in res["models"]:
            vals = [row for row in r["rows"] if f"e_delta_c_{m}" in row]
            if not vals:
                continue
            rec[m] = {k: max(row[f"{k}_{m}"] for row in vals)
                      for k in ("e_delta_c", "e_delta_k", "pair_stiffness")}
            rec[m]["n_configurations"] = len(vals)
        h = r["healthy"]
        rec["healthy_fe_over_pe"] = (np.array(h["fe"]) / np.array(h["pe"])).tolist()
        rec["error_matrix"] = {m: {f"{row['level']:g}/{row['angle']:g}":
                                   None if f"e_delta_c_{m}" not in row else
                                   max(row[f"e_delta_c_{m}"], row[f"e_delta_k_{m}"])
                                   for row in r["rows"]} for m in res["models"]}
        out[body] = rec
    return out
