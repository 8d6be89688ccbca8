"""Do the baseline residual features read one crack level alike on every machine? (issue #18)

Two measurements behind README "What limits the severity model now":

``--table DIR`` (a ``gearcm run`` output folder, or its ``features`` folder): the residual
features of :mod:`learn.baseline` on the run's scored records, their baseline the run's
(:func:`learn.baseline.split_baseline`), 20° cracks.  Per feature: Spearman ρ with the
level within each machine (mean) and pooled over the machines (20°, and both angles);
the machines' max / min of the per-machine medians at 20 / 30 / 50 %; that spread at
50 % in level steps (ln(max/min) over the mean ln(median 50 % / median 40 %)); and the
spread over the 12 operating points within a machine at 50 % in the same steps.  A
feature invariant across machines has pooled ρ ≈ within ρ and a spread well below one
step.

``--noise-free`` (with ``--spec``): every record of the spec made again without its noise
(as ``benchmarks/ideal_bound.py``), and the crack's residual at the mesh orders over
the load-proportional part of each machine's healthy records, q = Σ_h |r_hz|² / Σ_h φ_h
|T S_hz|² (:func:`learn.baseline.load_slope`, :func:`learn.baseline.crack_profile`; 1 for
the reference crack, 30 % at 20°, on a machine that follows the linear model): the
transfer path cancels order by order, so machines that differ here differ in how their
mesh turns a crack into vibration (and the same ratio over the simulated twin's dynamic
profile instead of φ_h, :mod:`learn.twin`: 1 on a machine the twin describes).  Beside it
the same ratio of the loaded static
transmission error with each machine's drawn gear errors (:mod:`synth.static_te`, no
dynamics).

    python benchmarks/stiffness_invariance.py --table OUT [--spec SPEC --noise-free]
"""

from __future__ import annotations

import argparse
import glob
import json
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

FEATURES = ("b_resid_band_snr", "b_resid_snr", "b_resid_band_energy", "b_resid_tooth_peak",
            "b_resid_tooth_contrast", "b_resid_stiffness", "b_resid_stiffness_band",
            "b_resid_twin", "b_resid_twin_band", "twin_level")
#: Levels of the twin's own reading g(level) that ``twin_level`` inverts.
TWIN_LEVELS = (10.0, 20.0, 30.0, 40.0, 50.0)
#: Crack levels of the level-step figures (a healthy or 10 % median can be ≤ 0).
STEP_LEVELS = (20.0, 30.0, 40.0, 50.0)


def read_table(folder: Path) -> pd.DataFrame:
    """The feature table of a ``gearcm run`` folder (or of its ``features`` folder)."""
    for pattern in ("features/features/*.parquet", "features/*.parquet"):
        parts = sorted(glob.glob(str(folder / pattern)))
        if parts:
            return pd.concat([pd.read_parquet(p) for p in parts]).reset_index(drop=True)
    raise SystemExit(f"no feature table under {folder}")


def level_steps(x: np.ndarray, level: np.ndarray, cells: np.ndarray) -> float:
    """The within-level spread of the cells' medians in units of the between-level step:
    per level L of :data:`STEP_LEVELS` the standard deviation over the cells of
    ln(median of x in the cell at L), averaged over the levels, over the mean step of the
    cells' mean ln median from one level to the next.  NaN where a cell's median is ≤ 0."""
    cs = np.unique(cells)
    with np.errstate(divide="ignore", invalid="ignore"):
        m = np.array([[np.log(np.median(x[(cells == c) & (level == L)]))
                       if ((cells == c) & (level == L)).any() else np.nan for c in cs]
                      for L in STEP_LEVELS])
    if not np.isfinite(m).all():
        return np.nan
    step = float(np.mean(np.diff(m.mean(axis=1))))
    return float(np.mean(m.std(axis=1))) / step


def twin_level(rest: pd.DataFrame, base: pd.DataFrame, desc, g: np.ndarray,
               harmonics: int = 20) -> np.ndarray:
    """``b_resid_twin`` read as a crack level [%]: at each record's operating point the
    twin's own reading of the levels :data:`TWIN_LEVELS` (20°), g_L = Σ φ_ref φ_L / Σ φ_ref²
    over the kept harmonics (its dynamic profiles, :func:`learn.twin.dynamic_profile`),
    and ln g interpolated on ln g_L → ln level (the brief's "the twin's healthy-to-crack
    scale as the reference"; an offline reading, not a model input)."""
    from learn.baseline import crack_profile
    from learn.twin import baseline_loads, dynamic_profile
    from synth.crack import Crack

    out = np.full(len(rest), np.nan)
    maps: dict = {}
    for i, (n, t, ld) in enumerate(zip(rest["rpm"].astype(float), rest["torque_nm"].astype(float),
                                       baseline_loads(rest, base), strict=True)):
        if (n, t, ld) not in maps:
            ref, _ = dynamic_profile(desc, n, t, ld, harmonics)
            kept = crack_profile(harmonics)[2] & np.isfinite(ref)
            gl = [np.sum(ref[kept] * dynamic_profile(
                desc, n, t, ld, harmonics, Crack(level_percent=lv, angle_deg=20.0,
                                                 limiting_line="mll"))[0][kept])
                  / np.sum(ref[kept] ** 2) for lv in TWIN_LEVELS]
            maps[(n, t, ld)] = np.log(gl)
        out[i] = np.exp(np.interp(np.log(max(g[i], 1e-9)), maps[(n, t, ld)],
                                  np.log(TWIN_LEVELS)))
    return out


def invariance(table: pd.DataFrame, twin_spec: Path | None = None) -> pd.DataFrame:
    """The figures of ``--table`` (module docstring), one row per feature; ``twin_spec``:
    the table's spec, to add the twin columns (:mod:`learn.twin`) and read the twin
    features too."""
    from scipy.stats import spearmanr

    from learn.baseline import HealthyBaseline, split_baseline

    base, rest = split_baseline(table, "auto")
    twin = twin_spec is not None
    if twin:
        from learn.twin import TwinDescription, add_twin_columns
        from synth.dataset.spec import load_spec

        desc = TwinDescription.from_spec(load_spec(twin_spec))
        rest = add_twin_columns(rest, base, desc)
    ref = HealthyBaseline.from_table(base, []).reference(rest, noise=True, stiffness=True,
                                                         twin=twin)
    if twin:
        ref["twin_level"] = twin_level(rest, base, desc, ref["b_resid_twin"].to_numpy(float))
    lev = rest["crack_level_pct"].to_numpy(float)
    mach = rest["machine_id"].to_numpy()
    at20 = rest["crack_angle_deg"].to_numpy(float) == 20
    machines = sorted(np.unique(mach))
    rows = []
    rpm = rest["rpm"].to_numpy(float)
    for f in FEATURES:
        if f not in ref.columns:
            continue
        x = ref[f].to_numpy(float)
        med = {L: np.array([np.median(x[at20 & (mach == m) & (lev == L)]) for m in machines])
               for L in (20, 30, 40, 50)}
        step = float(np.mean(np.log(med[50] / med[40])))
        ops = np.mean([np.log(np.max(x[at20 & (mach == m) & (lev == 50)])
                              / np.min(x[at20 & (mach == m) & (lev == 50)]))
                       for m in machines]) / step
        rows.append({
            "feature": f,
            "rho_within": np.mean([spearmanr(x[at20 & (mach == m)],
                                             lev[at20 & (mach == m)]).statistic
                                   for m in machines]),
            "rho_pooled": spearmanr(x[at20], lev[at20]).statistic,
            "rho_pooled_both_angles": spearmanr(x, lev).statistic,
            **{f"machines_{L}": med[L].max() / med[L].min() if med[L].min() > 0 else np.inf
               for L in (20, 30, 50)},
            "machine_steps_50": np.log(med[50].max() / med[50].min()) / step,
            "op_steps_50": ops,
            # within-level spread over the cells / between-level step (STEP_LEVELS, 20°)
            "steps_machine_speed": level_steps(
                x[at20], lev[at20], np.char.add(mach[at20].astype(str),
                                                rpm[at20].astype(int).astype(str))),
            "steps_machine": level_steps(x[at20], lev[at20], mach[at20].astype(str)),
            "steps_speed": np.mean([level_steps(x[at20 & (mach == m)], lev[at20 & (mach == m)],
                                                rpm[at20 & (mach == m)]) for m in machines]),
            "medians_50": " / ".join(f"{v:.3g}" for v in med[50])})
    return pd.DataFrame(rows)


def _mesh_order_ratio(healthy: dict, cracked: np.ndarray, torque: float, teeth: int,
                      harmonics: int, phi: np.ndarray | None = None) -> float:
    """Σ|r_hz|² / Σ φ_h |T S_hz|² over the kept harmonics (healthy: torque -> average);
    ``phi``: another profile than the static one (the twin's), NaN where not kept."""
    from learn.baseline import crack_profile, load_slope

    static, _, kept = crack_profile(harmonics)
    if phi is None:
        phi = static
    kept = kept & np.isfinite(phi)
    orders = teeth * np.arange(1, harmonics + 1)
    loads = sorted(healthy)
    slope = load_slope([healthy[t] for t in loads], loads, orders)
    r = np.fft.rfft(cracked - healthy[torque])[orders]
    return float(np.sum(np.abs(r[kept]) ** 2)
                 / np.sum(phi[kept] * np.abs(torque * slope[kept]) ** 2))


def noise_free(spec_path: Path, harmonics: int = 20, oracle: bool = False) -> dict:
    """The figures of ``--noise-free`` (module docstring)."""
    from ideal_bound import records_of

    from learn.twin import TwinDescription, dynamic_profile, profile_with_errors
    from synth.crack import Crack
    from synth.dataset.simulate import request_for
    from synth.dataset.spec import load_spec
    from synth.realistic import _draw_errors, mesh_curve
    from synth.static_te import loaded_mesh

    t0 = time.process_time()
    labels, tsa, _ = records_of(spec_path, noise=False)
    teeth = int(labels["teeth"].iloc[0])
    desc = TwinDescription.from_spec(load_spec(spec_path))
    out: dict = {"records": {}, "twin": {}, "static": {}, "twin_errors": {}}
    at20 = labels[labels["crack_angle_deg"] == 20]
    first = {}
    for sc in load_spec(spec_path).scenarios():
        first.setdefault(sc.machine_id or "m0", sc)
    for m, g in at20.groupby("machine_id"):
        per_level: dict = {}
        per_level_twin: dict = {}
        per_level_err: dict = {}
        req = request_for(first[m])
        own_errors = _draw_errors(req.realism, req.pair, req.machine_seed, {})
        for (rpm, tq), cell in g.groupby(["rpm", "torque_nm"]):
            healthy = {float(t): tsa[i] for t, i in zip(
                labels.loc[(labels.machine_id == m) & (labels.rpm == rpm)
                           & (labels.crack_level_pct == 0) & (labels.crack_angle_deg == 20),
                           "torque_nm"],
                labels.index[(labels.machine_id == m) & (labels.rpm == rpm)
                             & (labels.crack_level_pct == 0)
                             & (labels.crack_angle_deg == 20)], strict=True)}
            phi_twin, _ = dynamic_profile(desc, float(rpm), float(tq), tuple(healthy),
                                          harmonics)
            # the bound of identifying the errors: the twin told the machine's realised ones
            phi_err = profile_with_errors(desc, float(rpm), float(tq), tuple(healthy),
                                          harmonics, None, own_errors)[0] if oracle else None
            for i, row in cell[cell.crack_level_pct > 0].iterrows():
                if oracle:
                    per_level_err.setdefault(float(row.crack_level_pct), []).append(
                        _mesh_order_ratio(healthy, tsa[i], float(tq), teeth, harmonics,
                                          phi_err))
                per_level.setdefault(float(row.crack_level_pct), []).append(
                    _mesh_order_ratio(healthy, tsa[i], float(tq), teeth, harmonics))
                per_level_twin.setdefault(float(row.crack_level_pct), []).append(
                    _mesh_order_ratio(healthy, tsa[i], float(tq), teeth, harmonics, phi_twin))
        out["records"][m] = {lv: float(np.median(v)) for lv, v in sorted(per_level.items())}
        out["twin"][m] = {lv: float(np.median(v)) for lv, v in sorted(per_level_twin.items())}
        out["twin_errors"][m] = {lv: float(np.median(v))
                                 for lv, v in sorted(per_level_err.items())}
    # the loaded static transmission error of each machine's pair with its drawn errors
    grid = np.arange(tsa.shape[1]) * 2 * np.pi / tsa.shape[1]
    for m, sc in sorted(first.items()):
        req = request_for(sc)
        errors = _draw_errors(req.realism, req.pair, req.machine_seed, {})

        def te(crack, torque, req=req, errors=errors):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                curve = mesh_curve(req.pair, crack, req.mesh_model, torque, 100)
                if errors is None:      # perfect gears: the static TE is F / k
                    force = req.pair.contact_force(torque)
                    return np.interp(grid, curve.pinion_angle, force / curve.stiffness,
                                     period=2 * np.pi)
                lm = loaded_mesh(curve, errors)
            return np.interp(grid, lm.pinion_angle, lm.static_te, period=2 * np.pi)

        healthy = {t: te(None, t) for t in (6.0, 10.0, 14.0)}
        out["static"][m] = {lv: _mesh_order_ratio(
            healthy, te(Crack(level_percent=lv, angle_deg=20, limiting_line="mll"), 10.0),
            10.0, teeth, harmonics) for lv in (20.0, 50.0)}
    out["cpu_s"] = time.process_time() - t0
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--table", type=Path, help="gearcm run output folder")
    ap.add_argument("--spec", type=Path, default=Path("data/run_spec.toml"))
    ap.add_argument("--noise-free", action="store_true")
    ap.add_argument("--twin", action="store_true",
                    help="also the twin-referenced features (learn.twin) of --spec's gearbox")
    ap.add_argument("--oracle-errors", action="store_true",
                    help="with --noise-free: also the twin told each machine's realised gear "
                         "errors (a bound on identifying them, not a method)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    result: dict = {}
    if args.table:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            inv = invariance(read_table(args.table), args.spec if args.twin else None)
        with pd.option_context("display.width", 200, "display.precision", 3):
            print(inv.to_string(index=False))
        result["invariance"] = inv.to_dict(orient="records")
    if args.noise_free:
        nf = noise_free(args.spec, oracle=args.oracle_errors)
        print("noise-free records, mesh-order ratio over the reference crack's (20 deg, "
              "median over operating points):")
        for m, v in nf["records"].items():
            print(f"  {m}: " + "  ".join(f"{lv:g} %: {q:.3g}" for lv, q in v.items()))
        print("the same over the twin's dynamic profile at the record's operating point:")
        for m, v in nf["twin"].items():
            print(f"  {m}: " + "  ".join(f"{lv:g} %: {q:.3g}" for lv, q in v.items()))
        if args.oracle_errors:
            print("the same over a twin told the machine's realised gear errors (a bound):")
            for m, v in nf["twin_errors"].items():
                print(f"  {m}: " + "  ".join(f"{lv:g} %: {q:.3g}" for lv, q in v.items()))
        print("loaded static transmission error with the machine's errors (10 N m):")
        for m, v in nf["static"].items():
            print(f"  {m}: " + "  ".join(f"{lv:g} %: {q:.3g}" for lv, q in v.items()))
        print(f"CPU {nf['cpu_s']:.1f} s")
        result["noise_free"] = nf
    if args.json:
        args.json.write_text(json.dumps(result, indent=1, default=float))


if __name__ == "__main__":
    main()
