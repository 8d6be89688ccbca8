"""The ideal-observer bound of a run design (issue #18): what any classifier of the TSA can reach.

For every record of a spec (default ``data/run_spec.toml``) the chain makes the record
twice from the same request and seed: as the dataset has it, and with its noise off
(:func:`synth.realistic.simulate_realistic_batch` ``noise=False``: same machine, same
draws, no other source and no noise).  Both go through the feature extraction of
``gearcm features`` (:func:`features.batch.analyse_records`, the stored 20-harmonic
order-domain TSA and its measured noise per band, ``ord_tsa_noise``).  The noise-free
TSAs are the templates of :mod:`learn.bound`; the noise per order bin of a cell
(machine × operating point × angle) is the median over its records of the measured
one.  The observers, each scored in macro-F1 on the records ``gearcm run`` scores (the
baseline's healthy records left out, so the healthy class weighs what it weighs in
the report):

- ``known``: knows the record's machine, operating point and angle: nearest of that
  cell's six level templates.  An upper bound for any classifier of the synchronous
  content on every split (Gaussian noise of the measured variance);
- ``angle-unknown``: knows machine and operating point, has the templates of the
  other angle(s) only (the leave-one-angle-out split's training side);
- ``machine-unknown``: knows the operating point and angle and the held-out
  machine's own noise-free healthy TSA (its commissioning baseline without noise),
  and the crack signatures t_ℓ − t_0 of the other machines at that cell: nearest of
  t_0 + (t_ℓ − t_0) over those machines and levels (the leave-one-machine-out
  split's training side; a reference, not a bound: a model might learn a
  transfer-path invariance this observer does not use);
- ``known, noisy baseline``: the same, reading the residual against a noisy healthy
  record (as the pipeline does: twice the noise variance);
- ``band energy``: knows the same, but reads only each mesh-harmonic band's residual
  energy over its noise (noncentral χ², :func:`learn.bound.band_energy_confusion`): what
  the residual's phases add is lost; the bound of band-energy features such as
  ``b_resid_band_snr`` at a known condition; ``band energy, noisy baseline``: with a
  noisy baseline record;
- ``records``: the ``known`` observer applied to the actual noisy records (one draw
  of the real noise each: tones, 1/f, impulses, white), against the Gaussian figure.

Prints the figures pooled, per machine, per angle, per level pair, and writes JSON::

    python benchmarks/ideal_bound.py [--spec SPEC] [--draws 4000] [--json OUT.json]
        [--check-table gearcm-out/run/features]

``--check-table``: compare the noisy TSAs made here with those of a feature table of
the same spec (``gearcm run``'s ``OUT/features``), which must agree to float32.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np
import pandas as pd

from learn.bound import (
    band_energy_confusion,
    band_noncentrality,
    bin_band,
    bin_variance,
    macro_f1_of_confusion,
    nearest_template_confusion,
    order_bins,
    pairwise_distance,
)

CELL = ["machine_id", "rpm", "torque_nm", "crack_angle_deg"]
BATCH = 72
CHANNEL = "accel_y"


def records_of(spec_path: Path, noise: bool) -> tuple[pd.DataFrame, np.ndarray, np.ndarray]:
    """(labels, ord_tsa (N, P), ord_tsa_noise (N, H)) of every scenario of a spec, its
    records made with or without their noise, features as ``gearcm features`` makes them."""
    import warnings

    from features.batch import analyse_records
    from features.options import FeatureOptions
    from synth.dataset.simulate import request_for
    from synth.dataset.spec import load_spec
    from synth.realistic import simulate_realistic_batch

    spec = load_spec(spec_path)
    scen = spec.scenarios()
    rows, tsa, noise_h = [], [], []
    for start in range(0, len(scen), BATCH):
        part = scen[start:start + BATCH]
        reqs = [request_for(s) for s in part]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")          # the rigid body's crack warnings
            recs = [r for r, _, _ in simulate_realistic_batch(reqs, noise=noise)]
        opts = [FeatureOptions(methods=False).replace(teeth=int(r.pair.pinion.teeth),
                                                      tach_kind="signal") for r in reqs]
        res = analyse_records([r.waveforms[CHANNEL] for r in recs], [r.fs_hz for r in recs],
                              [r.waveforms["tach"] for r in recs], opts)
        for s, r, a in zip(part, reqs, res, strict=True):
            rows.append({"scenario_index": s.index, "scenario_id": s.scenario_id,
                         "machine_id": s.machine_id or "m0", "rpm": s.rpm,
                         "torque_nm": s.torque_nm, "crack_angle_deg": s.crack_angle_deg,
                         "crack_level_pct": s.crack_level_pct, "snr_db": s.snr_db,
                         "teeth": int(r.pair.pinion.teeth)})
            tsa.append(a.order_average)
            noise_h.append(a.order_noise)
    return pd.DataFrame(rows), np.array(tsa), np.array(noise_h)


def scored_mask(labels: pd.DataFrame) -> np.ndarray:
    """The records ``gearcm run`` scores: all but its baseline (one healthy record per machine
    and operating point, :func:`learn.baseline.split_baseline` with ``one``)."""
    from learn.baseline import split_baseline

    t = labels.assign(row=np.arange(len(labels)))
    base, _ = split_baseline(t, "one")
    mask = np.ones(len(labels), dtype=bool)
    mask[base["row"].to_numpy()] = False
    return mask


def _cell_variance(noise_h: np.ndarray, idx: np.ndarray, teeth: int, harmonics: int
                   ) -> np.ndarray:
    return bin_variance(np.median(noise_h[idx], axis=0), teeth, harmonics)


def observers(labels: pd.DataFrame, clean: np.ndarray, noisy: np.ndarray,
              noise_h: np.ndarray, *, draws: int = 4000, energy_draws: int = 500,
              seed: int = 0) -> dict:
    """Weighted confusions (levels × levels, expected scored counts) of every observer,
    per (machine, angle), and the level pairs' distances (module docstring)."""
    teeth = int(labels["teeth"].iloc[0])
    harmonics = noise_h.shape[1]
    levels = np.sort(labels["crack_level_pct"].unique())
    L = levels.size
    lev = np.searchsorted(levels, labels["crack_level_pct"].to_numpy())
    scored = scored_mask(labels)
    cb = order_bins(clean, teeth, harmonics)
    nb = order_bins(noisy, teeth, harmonics)
    rng = np.random.default_rng(seed)
    machines = sorted(labels["machine_id"].unique())
    angles = sorted(labels["crack_angle_deg"].unique())
    conf = {k: {} for k in ("known", "known, noisy baseline", "band energy",
                            "band energy, noisy baseline", "angle-unknown", "machine-unknown",
                            "records")}
    band = bin_band(teeth, harmonics)
    pairs, dropped = [], []
    cells = labels.groupby(CELL, sort=True).indices
    for key, idx in cells.items():
        m, rpm, tq, ang = key
        idx = idx[np.argsort(lev[idx])]
        if not np.array_equal(lev[idx], np.arange(L)):
            raise ValueError(f"cell {key}: one record per level expected")
        var = _cell_variance(noise_h, idx, teeth, harmonics)
        # bands past the records' Nyquist order (stored as zeros) or without an estimate
        live = var > 0
        dropped.append(int(np.sum(~live)))
        var = var[live]
        w = scored[idx].astype(float)                    # scored records of each level
        t = cb[idx][:, live]
        d = pairwise_distance(t, var)
        pairs += [{"machine_id": m, "rpm": rpm, "torque_nm": tq, "angle": ang,
                   "pair": f"{levels[i]:g}-{levels[i + 1]:g}", "d": float(d[i, i + 1])}
                  for i in range(L - 1)]
        c = nearest_template_confusion(t, t, np.arange(L), var, L, draws, rng)
        _add(conf["known"], (m, ang), w[:, None] * c, L)
        # the residual against a noisy baseline record of the same noise: twice the variance
        c = nearest_template_confusion(t, t, np.arange(L), 2 * var, L, draws, rng)
        _add(conf["known, noisy baseline"], (m, ang), w[:, None] * c, L)
        if energy_draws:
            lam = band_noncentrality(t, t[0], var, band[live])
            dof = 2.0 * np.bincount(band[live], minlength=lam.shape[1])
            keep = dof > 0
            for name, f in (("band energy", 1.0), ("band energy, noisy baseline", 0.5)):
                c = band_energy_confusion(f * lam[:, keep], dof[keep], energy_draws, rng)
                _add(conf[name], (m, ang), w[:, None] * c, L)
        # the actual noisy records, one draw each, against the same templates and metric
        rec = _decide(nb[idx][:, live], t, var)
        _add(conf["records"], (m, ang), w[:, None] * np.eye(L)[rec], L)
        others = [cells[(m, rpm, tq, a)] for a in angles if a != ang]
        if others:
            o = np.concatenate(others)
            c = nearest_template_confusion(t, cb[o][:, live], lev[o], var, L, draws, rng)
            _add(conf["angle-unknown"], (m, ang), w[:, None] * c, L)
        hyp, hl = [], []
        for k in machines:
            if k == m:
                continue
            j = cells[(k, rpm, tq, ang)]
            j = j[np.argsort(lev[j])]
            hyp.append(t[0] + (cb[j] - cb[j][0])[:, live])
            hl.append(np.arange(L))
        if hyp:
            c = nearest_template_confusion(t, np.concatenate(hyp), np.concatenate(hl), var,
                                           L, draws, rng)
            _add(conf["machine-unknown"], (m, ang), w[:, None] * c, L)
    return {"levels": levels, "confusion": conf, "pairs": pd.DataFrame(pairs),
            "noise_check": _noise_check(labels, cb, nb, noise_h, teeth, harmonics),
            "bins": cb.shape[1], "dropped_bins_median": float(np.median(dropped))}


def _decide(y: np.ndarray, templates: np.ndarray, var: np.ndarray) -> np.ndarray:
    """Nearest template of each observation y (n, B) in the noise metric."""
    dist = (np.abs(y[:, None, :] - templates[None]) ** 2 / var).sum(-1)
    return dist.argmin(axis=1)


def _add(store: dict, key, c: np.ndarray, L: int) -> None:
    store[key] = store.get(key, np.zeros((L, L))) + c


def _noise_check(labels, cb, nb, noise_h, teeth, harmonics) -> pd.DataFrame:
    """Per machine: the median over records of mean_o |noisy − clean|² / v_o (the actual
    noise in the TSA over the measured estimate; 1 if the estimate is right)."""
    v = bin_variance(noise_h, teeth, harmonics)
    live = v > 0
    ratio = np.array([np.mean(np.abs(nb[i] - cb[i])[live[i]] ** 2 / v[i][live[i]])
                      for i in range(len(v))])
    return pd.DataFrame({"machine_id": labels["machine_id"], "ratio": ratio}).groupby(
        "machine_id")["ratio"].median()


def summary(result: dict) -> dict:
    """Macro-F1 of every observer pooled, per machine and per angle; recall per level."""
    out = {}
    for name, store in result["confusion"].items():
        if not store:
            continue
        tot = sum(store.values())
        row = {"pooled": macro_f1_of_confusion(tot),
               "recall": (np.diag(tot) / tot.sum(axis=1)).round(3).tolist()}
        for m in sorted({k[0] for k in store}):
            row[f"machine {m}"] = macro_f1_of_confusion(
                sum(c for k, c in store.items() if k[0] == m))
        for a in sorted({k[1] for k in store}):
            row[f"angle {a:g}"] = macro_f1_of_confusion(
                sum(c for k, c in store.items() if k[1] == a))
        out[name] = row
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", type=Path, default=None)
    ap.add_argument("--draws", type=int, default=4000)
    ap.add_argument("--energy-draws", type=int, default=500,
                    help="draws of the band-energy observers (0: leave them out)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--check-table", type=Path, default=None)
    args = ap.parse_args()
    from synth.resources import RUN_SPEC, data_path

    spec = args.spec or data_path(RUN_SPEC)
    t0 = time.process_time()
    labels, clean, _ = records_of(spec, noise=False)
    labels_n, noisy, noise_h = records_of(spec, noise=True)
    t1 = time.process_time()
    if args.check_table is not None:
        from features.table import read_features

        tab = read_features(args.check_table).set_index("scenario_id")
        stored = np.stack(tab.loc[labels_n["scenario_id"], "ord_tsa"].to_numpy())
        err = np.max(np.abs(stored - noisy.astype(np.float32)))
        print(f"check: largest |ord_tsa here - stored| = {err:.3g} "
              f"(stored RMS {np.sqrt(np.mean(stored ** 2)):.3g})")
    res = observers(labels, clean, noisy, noise_h, draws=args.draws,
                    energy_draws=args.energy_draws, seed=args.seed)
    t2 = time.process_time()
    summ = summary(res)
    print(f"{spec}: {len(labels)} records; CPU {t1 - t0:.1f} s records + features, "
          f"{t2 - t1:.1f} s observers")
    print("noise in the TSA over its estimate, median per machine:",
          res["noise_check"].round(3).to_dict())
    for name, row in summ.items():
        figs = "  ".join(f"{k} {v:.3f}" for k, v in row.items() if k != "recall")
        print(f"{name:28s} {figs}  recall per level {row['recall']}")
    pairs = res["pairs"]
    tab = pairs.groupby(["machine_id", "angle", "pair"])["d"].median().unstack("pair")
    print("median d between adjacent levels over the operating points (Phi(d/2): "
          "pairwise right answers):")
    print(tab.round(2).to_string())
    if args.json:
        args.json.write_text(json.dumps({"spec": str(spec), "summary": summ,
                                         "pairs_median": {
                                             f"{m} {a:g}": row for (m, a), row in
                                             tab.round(4).to_dict("index").items()},
                                         "noise_check": res["noise_check"].to_dict()},
                                        indent=1, default=float))


if __name__ == "__main__":
    main()
