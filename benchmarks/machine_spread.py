"""What makes one crack level read differently on each machine, band by band? (issue #18)

On a ``gearcm run`` folder's feature table (its baseline as the run takes it,
:func:`learn.baseline.split_baseline` ``one``), every scored record's residual against its
machine's baseline is cut into the mesh-harmonic bands exactly as the noise-referenced
features read it (:func:`learn.baseline.residual_bands`, the lines' orders and an isolated
order left out; the arguments captured from :meth:`learn.baseline.HealthyBaseline.
reference` itself).  Per band h of record i:

- X_h = R_h − N_h, the crack's residual energy above the noise expected in it;
- B_h the matched baseline's energy over the band, M_h its power at the mesh order hz
  itself (the lines' spectrum taken off), so B_h − M_h is the baseline's own sideband
  energy (gear errors: pitch, run-out);
- N_h the noise energy of the band.

For each quantity q the **machine spread** is the standard deviation over the machines of
ln q at one level × operating point × band (20°, the cells where every machine's X_h is
above its noise by ``--min-snr``), averaged over the cells, in units of the mean step of
ln X_h from one level to the next (20→30→40→50 %): the same scale as
``benchmarks/stiffness_invariance.py``'s ``steps_machine``.  Read side by side:

- ln X_h: what a band's crack residual spreads over the machines;
- ln X_h/M_h, ln X_h/B_h: the same with the machine's own path at that band divided out
  (the crack's sidebands and the mesh harmonic they surround pass the same housing gain
  where it is flat across the band); what is left is each machine's mesh turning a crack
  into a modulation (its gear errors, the dynamics);
- ln M_h: the path's own spread (housing gain × mesh excitation), for scale;
- ln (B_h − M_h)/M_h: the machines' error sidebands relative to their harmonic.

Then the scalar features: the spread of ln f for the pipeline's ``b_resid_band_snr`` and
``b_resid_band_energy`` and of path-cancelled combinations of the bands' ratios
ρ_h (``benchmarks/path_screen.py``'s candidates).  With ``--spec`` (one per folder) also
ln X_h / (β_h B_h), β_h the simulated twin's crack spread over band h relative to its
harmonic (:mod:`learn.twin`, the reference crack at the record's operating point), and the
twin features; every per-band row then on the twin's kept bands.  Beside each per-band
spread, ``across_bands_ln``: how much ln q moves from one band to the next within a record.

    python benchmarks/machine_spread.py OUT [OUT ...] [--spec SPEC ...] [--min-snr 3]
        [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd

STEP_LEVELS = (20.0, 30.0, 40.0, 50.0)


def captured_bands(table: pd.DataFrame) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """(scored records, their referenced features, per-band arrays R, B, M, N, c, rM, beta
    [records × bands]): the arguments of every ``residual_bands`` call that
    :meth:`HealthyBaseline.reference` makes for the noise features (one a record), read
    again band by band."""
    import learn.baseline as lb
    from learn.commands.run import BASELINE_SELECT

    base, rest = lb.split_baseline(table, BASELINE_SELECT)
    calls: list[tuple] = []
    original = lb.residual_bands

    def spy(average, baseline, teeth, noise, lines=None, ratio=lb.LINE_NOISE_RATIO):
        calls.append((average, baseline, teeth, noise, lines, ratio))
        return original(average, baseline, teeth, noise, lines, ratio)

    hb = lb.HealthyBaseline.from_table(base, [])
    lb.residual_bands = spy
    try:
        ref = hb.reference(rest, noise=True)
    finally:
        lb.residual_bands = original
    if lb.TWIN_COLUMN in rest.columns:   # the twin's features, read without the spy
        ref = hb.reference(rest, noise=True, twin=True)
    if len(calls) != len(rest):
        raise SystemExit(f"{len(calls)} residual calls for {len(rest)} records")
    out: dict[str, list] = {k: [] for k in ("R", "B", "M", "N", "c", "rM", "beta")}
    for average, baseline, teeth, noise, lines, ratio in calls:
        rb, bb, nn, cc = lb.residual_bands(average, baseline, teeth, noise, lines, ratio)
        spec_b = np.fft.rfft(baseline)
        spec_r = np.fft.rfft(average - baseline)
        h = rb.size
        orders = teeth * np.arange(1, h + 1)
        lb_line = np.zeros(h, dtype=complex)
        lr_line = np.zeros(h, dtype=complex)
        if lines is not None:
            own, bl = (np.asarray(v) for v in lines)
            at = orders < min(own.size, bl.size)
            lb_line[at] = bl[orders[at]]
            lr_line[at] = own[orders[at]] - bl[orders[at]]
        for k, v in (("R", rb), ("B", bb), ("N", nn), ("c", cc),
                     ("beta", _twin_beta(rest, len(out["R"]), h)),
                     ("M", np.abs(spec_b[orders] - lb_line) ** 2),
                     ("rM", np.abs(spec_r[orders] - lr_line) ** 2)):
            out[k].append(v)
    return rest, ref, {k: np.array(v) for k, v in out.items()}


def _twin_beta(rest: pd.DataFrame, i: int, h: int) -> np.ndarray:
    """β^dyn_h of record i's twin profile (:mod:`learn.twin`; 0 where not kept), NaN
    without the twin column."""
    import learn.baseline as lb

    if lb.TWIN_COLUMN not in rest.columns:
        return np.full(h, np.nan)
    return lb._twin_profile(rest[lb.TWIN_COLUMN].iloc[i], h)[1]


def _cells(rest: pd.DataFrame) -> pd.Series:
    return (rest["rpm"].astype(int).astype(str) + "/" + rest["torque_nm"].astype(str))


def spread_steps(q: np.ndarray, x: np.ndarray, rest: pd.DataFrame, valid: np.ndarray,
                 angle: float = 20.0, levels=STEP_LEVELS) -> tuple[float, float]:
    """(spread, step): the mean over (level, operating point, band) cells where every machine
    is ``valid`` of the standard deviation over the machines of ln q (one record a cell in
    ``gearcm run``'s grid; the median where more), and the mean step of ln x from one level
    of ``levels`` to the next over the (machine, operating point, band) cells valid at both
    (natural logs; module docstring).  ``q``, ``x``, ``valid``: records × bands."""
    lev = rest["crack_level_pct"].to_numpy(float)
    ang = rest["crack_angle_deg"].to_numpy(float)
    mach = rest["machine_id"].astype(str).to_numpy()
    cell = _cells(rest).to_numpy()
    machines = np.unique(mach)
    sds, steps = [], []
    for p in np.unique(cell):
        for h in range(q.shape[1]):
            logs = {}
            for L in levels:
                for m in machines:
                    r = np.flatnonzero((lev == L) & (ang == angle) & (cell == p) & (mach == m))
                    if r.size and valid[r, h].all():
                        logs[(L, m)] = (np.log(np.median(q[r, h])), np.log(np.median(x[r, h])))
                if all((L, m) in logs for m in machines):
                    sds.append(np.std([logs[(L, m)][0] for m in machines]))
            for a, b in zip(levels[:-1], levels[1:], strict=True):
                steps += [logs[(b, m)][1] - logs[(a, m)][1] for m in machines
                          if (a, m) in logs and (b, m) in logs]
    if not sds or not steps:
        return (np.nan, np.nan)
    return (float(np.mean(sds)), float(np.mean(steps)))


def across_bands(q: np.ndarray, rest: pd.DataFrame, valid: np.ndarray,
                 angle: float = 20.0) -> float:
    """The median over the records at ``angle`` and 30–50 % with two valid bands or more of
    the standard deviation of ln q over their valid bands: how much a quantity moves from
    one harmonic to the next within one record (a reading that is flat across the bands
    does not depend on which bands a machine's path weights)."""
    rows = (rest["crack_angle_deg"].to_numpy(float) == angle) & \
        (rest["crack_level_pct"].to_numpy(float) >= 30) & (valid.sum(axis=1) >= 2)
    return float(np.median([np.std(np.log(q[i][valid[i]])) for i in np.flatnonzero(rows)]))


def band_table(rest: pd.DataFrame, bands: dict, min_snr: float) -> dict:
    """The per-band spreads of the module docstring: per quantity (spread over the machines
    in natural logs, the same in level steps of ln X_h, cells)."""
    R, B, M, N = bands["R"], bands["B"], bands["M"], bands["N"]
    X = R - N
    valid = (X > min_snr * N) & (M > 0) & (B > M)
    if np.isfinite(bands["beta"]).all():   # the same cells for every row: the twin's kept bands
        valid &= bands["beta"] > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        rows = {"ln X": X, "ln X/M (path at the mesh order divided out)": X / M,
                "ln X/B (path over the band divided out)": X / B,
                "ln X/(beta B) (and the twin's crack spread per band)": X / (bands["beta"] * B),
                "ln M (the path: housing gain x mesh excitation)": M,
                "ln (B-M)/M (error sidebands over the harmonic)": (B - M) / M,
                "ln N (noise)": N}
    out = {}
    xs = np.where(valid, X, 1.0)
    _, step = spread_steps(xs, xs, rest, valid)
    for k, v in rows.items():
        sd, _ = spread_steps(np.where(valid, v, 1.0), xs, rest, valid)
        out[k] = {"spread_ln": sd, "spread_steps": sd / step}
        out[k]["across_bands_ln"] = across_bands(np.where(valid, v, 1.0), rest, valid)
    out["level_step_ln"] = step
    out["valid_share"] = float(valid.mean())
    return out


def feature_spread(rest: pd.DataFrame, values: dict[str, np.ndarray]) -> dict:
    """Per scalar feature: its machine spread in level steps (20°, per operating point, as
    :func:`spread_steps` with one band; healthy-subtracted for the noise ratios) and its
    Spearman ρ with the level within a machine and pooled (20°)."""
    from scipy.stats import spearmanr

    lev = rest["crack_level_pct"].to_numpy(float)
    at20 = rest["crack_angle_deg"].to_numpy(float) == 20
    mach = rest["machine_id"].astype(str).to_numpy()
    out = {}
    for name, v in values.items():
        v = np.asarray(v, dtype=float)
        ok = np.isfinite(v) & (v > 0)
        col = np.where(ok, v, 1.0)[:, None]
        sd, step = spread_steps(col, col, rest, ok[:, None])
        out[name] = {
            "spread_ln": sd, "steps_machine": sd / step,
            "rho_within": float(np.mean([spearmanr(v[at20 & (mach == m)],
                                                   lev[at20 & (mach == m)]).statistic
                                         for m in np.unique(mach)])),
            "rho_pooled": float(spearmanr(v[at20], lev[at20]).statistic)}
    return out


def with_twin(table: pd.DataFrame, spec: Path) -> pd.DataFrame:
    """``table`` with each record's twin profile (:func:`learn.twin.add_twin_columns` over
    the run's baseline)."""
    import warnings

    from learn.baseline import split_baseline
    from learn.commands.run import BASELINE_SELECT
    from learn.twin import TwinDescription, add_twin_columns
    from synth.dataset.spec import load_spec

    base, _ = split_baseline(table, BASELINE_SELECT)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return add_twin_columns(table, base, TwinDescription.from_spec(load_spec(spec)))


def main() -> int:
    from path_screen import CANDIDATES

    from learn.data import read_feature_table

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folders", type=Path, nargs="+", help="gearcm run output folders")
    ap.add_argument("--min-snr", type=float, default=3.0,
                    help="a band counts where its crack residual is this many times its noise")
    ap.add_argument("--spec", type=Path, nargs="+",
                    help="the runs' specs, one per folder: adds the twin's profile (learn.twin)")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    result = {}
    specs = args.spec or [None] * len(args.folders)
    for folder, spec in zip(args.folders, specs, strict=True):
        t0 = time.process_time()
        table = read_feature_table(folder / "features")
        if spec is not None:
            table = with_twin(table, spec)
        rest, ref, bands = captured_bands(table)
        snr = {k: ref[k].to_numpy(float) - 1.0 for k in ("b_resid_band_snr", "b_resid_snr")}
        feats = {**snr, "b_resid_band_energy": ref["b_resid_band_energy"].to_numpy(float)}
        feats.update({k: ref[k].to_numpy(float) for k in ("b_resid_twin", "b_resid_twin_band")
                      if k in ref.columns})
        for name in ("ratio_ls", "ratio_median", "ratio_max", *(
                ("twin_B", "twin_M") if "b_resid_twin" in ref.columns else ())):
            bands["twin"] = rest.get("twin_profile")
            feats.update(CANDIDATES[name](bands))
        result[str(folder)] = {"bands": band_table(rest, bands, args.min_snr),
                               "features": feature_spread(rest, feats),
                               "cpu_s": time.process_time() - t0}
        r = result[str(folder)]
        print(f"{folder}  ({r['cpu_s']:.1f} s CPU)")
        for k, v in r["bands"].items():
            print(f"  {k:52s} " + ("  ".join(f"{a} {b:.3f}" for a, b in v.items())
                                   if isinstance(v, dict) else f"{v:.3f}"))
        for k, v in r["features"].items():
            print(f"  {k:22s} " + "  ".join(f"{a} {b:.3f}" for a, b in v.items()))
    if args.json:
        args.json.write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
