"""Does a detector of the twin's crack shape read the noisy records better? (issue #18)

``benchmarks/twin_coherence.py`` finds that one complex gain per quarter band carries most
of a crack's residual along the twin's crack signature s_o.  This reads it on a ``gearcm
run`` folder's scored records: r_o the record's order spectrum minus its baseline's (the
run's, :func:`learn.baseline.split_baseline`), n_h the noise per order bin of band h of
record and baseline (``ord_tsa_noise``), each band cut into L stretches G, the tooth shift
k that maximises the whitened projected energy, and

.. math:: m_L = \\max_k \\frac{\\sum_h \\sum_{G \\subset h} |\\sum_{o \\in G} \\bar s_o
          e^{2πiok/z} r_o|^2 / (n_h \\sum_{o \\in G} |s_o|^2)}{\\sum_h L_h}

(≈ 1 plus the maximum's bias with noise alone; L = z is the band energy over its noise,
``b_resid_snr``'s reading); ``--weighted``: each band's terms and count weighted by
w_h = B_h / (c_h n_h), the baseline's band energy over its noise (``b_resid_band_snr``'s
weights); ``--twin-weights``: w_h = |X_b,hz|² / |F_hz|² Σ_{o∈h} |s_o|² / n_h, the twin's crack
energy in the band through the machine's gain at its mesh order (baseline over the twin's
healthy harmonic) over the noise; ``--track``: the crack stays on its tooth, so one shift k a
machine, the one with the most projected energy summed over the machine's scored records
(unlabelled; what a monitor tracking one machine would do), instead of each record's best;
``--sidebands``: without the mesh orders.  The lines of other sources are not
taken off (``b_resid_*`` take them off).
Printed per L beside ``b_resid_snr`` and ``b_resid_band_snr``:
AUC healthy vs 10 % and vs 20 % (all records), Spearman ρ with the level within each
machine (mean), the spread of the machines' medians at 30 % in ln units over the mean
ln step 30 → 40 %, and the medians of healthy and 10 % records (≈ 1 and above for a
statistic whose noise is the estimate's).  An offline reading, not a model input.

    python benchmarks/twin_matched.py OUT --spec SPEC
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np

STRETCHES = (1, 2, 4, 9, 36)


def auc(neg: np.ndarray, pos: np.ndarray) -> float:
    from scipy.stats import mannwhitneyu

    return float(mannwhitneyu(pos, neg).statistic / (pos.size * neg.size))


def main() -> int:
    from scipy.stats import spearmanr

    from learn.baseline import REFERENCE_CRACK, HealthyBaseline, split_baseline
    from learn.commands.run import BASELINE_SELECT
    from learn.data import read_feature_table
    from learn.twin import TwinDescription, bearing_force_spectra
    from synth.crack import Crack
    from synth.dataset.spec import load_spec

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folder", type=Path)
    ap.add_argument("--spec", type=Path, required=True)
    ap.add_argument("--sidebands", action="store_true",
                    help="leave the mesh orders o = hz out of the projection (where a record's "
                         "own load and speed draw moves the healthy harmonics)")
    ap.add_argument("--twin-weights", action="store_true",
                    help="weight each band by the twin's crack energy in it through the "
                         "machine's gain at its mesh order, over the noise")
    ap.add_argument("--track", action="store_true",
                    help="one tooth a machine (the shift with the most projected energy over "
                         "the machine's scored records, unlabelled) instead of the best per record")
    ap.add_argument("--weighted", action="store_true",
                    help="weight each band by the baseline's band energy over its noise "
                         "(the weights w_h of b_resid_band_snr)")
    args = ap.parse_args()
    weighted, twin_weights, track = args.weighted, args.twin_weights, args.track
    sidebands = args.sidebands
    table = read_feature_table(args.folder / "features")
    base, rest = split_baseline(table, BASELINE_SELECT)
    desc = TwinDescription.from_spec(load_spec(args.spec))
    z = int(desc.pair.pinion.teeth)
    level, angle, line = REFERENCE_CRACK
    ref = Crack(level_percent=level, angle_deg=angle, limiting_line=line)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        known = HealthyBaseline.from_table(base, ["rms"] if "rms" in base else []).reference(
            rest, noise=True)
    sigs: dict = {}
    shifts = np.arange(z)
    out = {L: np.full(len(rest), np.nan) for L in STRETCHES}
    per_shift: dict = {L: [] for L in STRETCHES}
    for i, row in enumerate(rest.itertuples()):
        m, n, t = str(row.machine_id), float(row.rpm), float(row.torque_nm)
        b = base[(base.machine_id.astype(str) == m) & (base.rpm == n) & (base.torque_nm == t)]
        if (n, t) not in sigs:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                F, P = bearing_force_spectra(desc, n, [None, ref], [t, t])
            sigs[(n, t)] = ((F[1] - F[0]), P, F[0])
        d, P, healthy = sigs[(n, t)]
        a = np.asarray(row.ord_tsa, dtype=float)
        r = np.fft.rfft(a - np.asarray(b.ord_tsa.iloc[0], dtype=float))
        noise = np.asarray(row.ord_tsa_noise, dtype=float) + \
            np.asarray(b.ord_tsa_noise.iloc[0], dtype=float)
        top = min(r.size - 1, (d.size - 1) // P)
        sig = d[np.arange(top + 1) * P]
        bands = [h for h in range(1, noise.size + 1)
                 if (h + 0.5) * z <= top and (h + 0.5) * z * n / 60 <= desc.band_hz]
        acc = {L: np.zeros(z) for L in STRETCHES}
        count = dict.fromkeys(STRETCHES, 0.0)
        xb = np.fft.rfft(np.asarray(b.ord_tsa.iloc[0], dtype=float))
        for h in bands:
            o = np.arange(int(np.ceil((h - 0.5) * z)), int(np.ceil((h + 0.5) * z)))
            if sidebands:
                o = o[o % z != 0]
            # each band weighted by its signal-to-noise ratio, as b_resid_band_snr's w_h
            if twin_weights:    # the twin's crack energy in the band through the path at hz
                gain = np.abs(xb[h * z]) ** 2 / max(np.abs(healthy[h * z * P]) ** 2, 1e-300)
                w = gain * float(np.sum(np.abs(sig[o]) ** 2)) / noise[h - 1]
            elif weighted:
                w = float(np.sum(np.abs(xb[o]) ** 2)) / (o.size * noise[h - 1])
            else:
                w = 1.0
            prod = (np.conj(sig[o]) * r[o])[:, None] * np.exp(2j * np.pi * np.outer(o, shifts) / z)
            for L in STRETCHES:
                for g in np.array_split(np.arange(o.size), L):
                    e = float(np.sum(np.abs(sig[o][g]) ** 2))
                    if e > 0:
                        acc[L] += w * np.abs(prod[g].sum(axis=0)) ** 2 / (e * noise[h - 1])
                        count[L] += w
        for L in STRETCHES:
            out[L][i] = acc[L].max() / max(count[L], 1)
            per_shift[L].append(acc[L] / max(count[L], 1))
    lev = rest["crack_level_pct"].to_numpy(dtype=float)
    mach = rest["machine_id"].astype(str).to_numpy()
    if track:   # one tooth a machine: the shift with the most projected energy over its records
        for L in STRETCHES:
            v = np.array(per_shift[L])
            for m in set(mach):
                k = int(np.argmax(v[mach == m].sum(axis=0)))
                out[L][mach == m] = v[mach == m, k]
    cols = {f"m_{L}": out[L] for L in STRETCHES}
    cols["b_resid_snr"] = known["b_resid_snr"].to_numpy(dtype=float)
    cols["b_resid_band_snr"] = known["b_resid_band_snr"].to_numpy(dtype=float)
    for name, x in cols.items():
        lx = np.log(np.maximum(x, 1e-12))
        rho = np.mean([spearmanr(x[mach == m], lev[mach == m]).statistic for m in set(mach)])
        med = {lv: np.array([np.median(lx[(mach == m) & (lev == lv)]) for m in sorted(set(mach))])
               for lv in (30.0, 40.0)}
        step = float(np.mean(med[40.0] - med[30.0]))
        spread = float(np.ptp(med[30.0]) / step) if step > 0 else np.nan
        print(f"{name:17s} AUC 10 % {auc(x[lev == 0], x[lev == 10]):.3f}  20 % "
              f"{auc(x[lev == 0], x[lev == 20]):.3f}  rho within machine {rho:.3f}  "
              f"machines' spread at 30 % {spread:.2f} steps; healthy median "
              f"{np.median(x[lev == 0]):.2f}, 10 % {np.median(x[lev == 10]):.2f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
