"""How much of a crack's residual lies along the twin's own crack signature? (issue #18)

Every residual feature of :mod:`learn.baseline` reads the residual r_o = X_o − X_b,o of a
record's order spectrum against its healthy baseline as energy, order by order or summed
over a mesh-harmonic band (h − ½)z ≤ o < (h + ½)z: a band's noise then fills all its
c_h = z order bins.  The simulated twin (:mod:`learn.twin`) knows the complex shape of the
reference crack's change of the pinion bearing force, s_o = ΔF_o (30 % at 20°, perfect
gears, the record's speed and load).  Through the machine's transfer path H_o the record's
residual is H_o s_o g (g the level's scale); where H is about constant over a stretch of
orders, one complex gain a stretch carries it.  With each band cut into L stretches G of
consecutive orders and the crack's tooth unknown (a shift by k teeth multiplies s_o by
e^{−2πiok/z}), the share of the residual's energy the template carries,

.. math:: κ_L = \\max_k \\frac{\\sum_h \\sum_{G \\subset h}
          |\\sum_{o \\in G} \\bar s_o e^{2πiok/z} r_o|^2 / \\sum_{o \\in G} |s_o|^2}
          {\\sum_h \\sum_{o \\in h} |r_o|^2}

(κ_z = 1: one gain an order is the energy itself), against noise, of which the projection
keeps L of the z bins of a band.  So κ_L z / L is what a detector of the template's shape
(a matched filter with L complex gains a band) gains in signal over noise energy per band
on the energy reading.  Measured on the spec's records made again without their noise
(``benchmarks/ideal_bound.py``'s ``records_of``), 20° cracks against the machine's healthy
record at the same operating point; the bands the twin and the records resolve.

    python benchmarks/twin_coherence.py --spec SPEC [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

STRETCHES = (1, 2, 4, 9, 36)
HARMONICS = 20


def coherence(spec_path: Path, stretches=STRETCHES, harmonics: int = HARMONICS) -> dict:
    from ideal_bound import records_of

    from learn.baseline import REFERENCE_CRACK
    from learn.twin import TwinDescription, bearing_force_spectra
    from synth.crack import Crack
    from synth.dataset.spec import load_spec

    t0 = time.process_time()
    labels, tsa, _ = records_of(spec_path, noise=False)
    desc = TwinDescription.from_spec(load_spec(spec_path))
    z = int(labels["teeth"].iloc[0])
    level, angle, line = REFERENCE_CRACK
    ref = Crack(level_percent=level, angle_deg=angle, limiting_line=line)
    shifts = np.arange(z)
    rows = []
    at20 = labels[labels["crack_angle_deg"] == 20]
    for (m, rpm, tq), cell in at20.groupby(["machine_id", "rpm", "torque_nm"]):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            F, P = bearing_force_spectra(desc, float(rpm), [None, ref], [float(tq)] * 2)
        top = min(tsa.shape[1] // 2, (F.shape[1] - 1) // P)
        sig = (F[1] - F[0])[np.arange(top + 1) * P]
        bands = [h for h in range(1, harmonics + 1)
                 if (h + 0.5) * z <= top and (h + 0.5) * z * rpm / 60 <= desc.band_hz]
        healthy = cell.index[cell["crack_level_pct"] == 0]
        if healthy.size == 0:
            continue
        for i in cell.index[cell["crack_level_pct"] > 0]:
            r = np.fft.rfft(tsa[i] - tsa[healthy[0]])
            total, kept = 0.0, {L: np.zeros(z) for L in stretches}
            for h in bands:
                o = np.arange(int(np.ceil((h - 0.5) * z)), int(np.ceil((h + 0.5) * z)))
                total += float(np.sum(np.abs(r[o]) ** 2))
                prod = (np.conj(sig[o]) * r[o])[:, None] * \
                    np.exp(2j * np.pi * np.outer(o, shifts) / z)
                for L in stretches:
                    for g in np.array_split(np.arange(o.size), L):
                        e = float(np.sum(np.abs(sig[o][g]) ** 2))
                        if e > 0:
                            kept[L] += np.abs(prod[g].sum(axis=0)) ** 2 / e
            rows.append({"machine": str(m), "level": float(cell.loc[i, "crack_level_pct"]),
                         **{L: float(kept[L].max() / total) for L in stretches}})
    out: dict = {}
    for L in stretches:
        v = np.array([r[L] for r in rows])
        out[L] = {"median": float(np.median(v)), "q10": float(np.quantile(v, 0.1)),
                  "q90": float(np.quantile(v, 0.9)),
                  "machines": {m: float(np.median([r[L] for r in rows if r["machine"] == m]))
                               for m in sorted({r["machine"] for r in rows})},
                  "levels": {lv: float(np.median([r[L] for r in rows if r["level"] == lv]))
                             for lv in sorted({r["level"] for r in rows})}}
    out["teeth"] = z
    out["cpu_s"] = time.process_time() - t0
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--spec", type=Path, default=Path("data/run_spec.toml"))
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    res = coherence(args.spec)
    for L in STRETCHES:
        r = res[L]
        print(f"L = {L:2d} stretches a band: kappa median {r['median']:.3f} "
              f"[q10 {r['q10']:.3f}, q90 {r['q90']:.3f}], machines "
              + " / ".join(f"{v:.2f}" for v in r["machines"].values())
              + ", levels " + " / ".join(f"{lv:g} %: {v:.2f}" for lv, v in r["levels"].items())
              + f"; kappa z / L {r['median'] * res['teeth'] / L:.1f}")
    print(f"CPU {res['cpu_s']:.1f} s")
    if args.json:
        args.json.write_text(json.dumps(res, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
