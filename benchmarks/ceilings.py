"""Oracle ceilings of the crack-angle split (issue #18): what magnitude and shape allow.

The leave-one-angle-out split trains on one crack angle and scores the other.  A crack
level is geometric, and the stiffness one level removes differs by angle (on the rigid
body a 40 deg crack from 30 % on reaches below the root circle: README, "A ceiling below
the goal, in the labels").  This script scores oracles on the records ``gearcm run``
scores (its baseline, one healthy record per machine and operating point, left out), so
their macro-F1 reads like the report's angle split:

- ``stiffness``: the true stiffness loss of each record's tooth state
  (:func:`synth.tvms.mesh_stiffness` of the record's own ``tvms_key``: pair, crack,
  body, torque), as the largest relative loss over a revolution, max (k_h − k_c) / k_h,
  and as the RMS of k_h − k_c over the mean healthy stiffness.  A record of the held-out
  angle takes the level of the training angle whose value (same torque) is nearest in
  log: the best any feature of the crack's magnitude could do, the operating point
  known, no noise, no machine.
- ``signature``: the noise-free order-domain TSA (``benchmarks/ideal_bound.py``'s
  records, noise off), its mesh-band residual against the healthy record of the same
  machine and operating point, as the distance d from healthy in the measured noise
  metric; the same nearest-in-log rule, within the machine and operating point.  The
  magnitude of the signal the model sees, machine and operating point known.
- ``angle from shape``: does the residual's shape tell the angle?  Each residual of a
  cracked record is normalised to unit norm; leave-one-level-out nearest neighbour over
  both angles' other levels of the same machine and operating point, as the complex
  residual (1 − |<a, b>|, phase free) and as its band-energy profile (the share of each
  mesh-harmonic band, Hellinger distance); noise-free, and on the noisy records against
  one noisy healthy record of the machine and operating point for both angles (the
  pipeline's situation).  The same on the stiffness loss
  itself (its order spectrum over a revolution): the physics' own shape.
- ``ideal observer``, angle told or not: the nearest noise-free template in the noise
  metric (as ``benchmarks/ideal_bound.py``'s ``known``) with the templates of the
  record's angle only, and with both angles' (the angle not told, both in training):
  whether magnitude and shape together tell 40 deg 50 % from 20 deg 30 %.

    python benchmarks/ceilings.py [--spec SPEC] [--json OUT.json] [--draws 2000]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))
from ideal_bound import CELL, records_of, scored_mask  # noqa: E402

from learn.bound import bin_band, bin_variance, macro_f1_of_confusion, order_bins  # noqa: E402

OP = ["machine_id", "rpm", "torque_nm"]


def labels_of(spec_path: Path) -> tuple[pd.DataFrame, list]:
    """The spec's scenarios as a label table (the columns of ``records_of``) and their
    record requests."""
    from synth.dataset.simulate import request_for
    from synth.dataset.spec import load_spec

    scen = load_spec(spec_path).scenarios()
    reqs = [request_for(s) for s in scen]
    rows = [{"scenario_index": s.index, "scenario_id": s.scenario_id,
             "machine_id": s.machine_id or "m0", "rpm": s.rpm, "torque_nm": s.torque_nm,
             "crack_angle_deg": s.crack_angle_deg, "crack_level_pct": s.crack_level_pct,
             "snr_db": s.snr_db, "teeth": int(r.pair.pinion.teeth)}
            for s, r in zip(scen, reqs, strict=True)]
    return pd.DataFrame(rows), reqs


def stiffness_losses(reqs: list, harmonics: int = 20) -> pd.DataFrame:
    """Per record: the largest relative stiffness loss over a revolution, the RMS loss
    over the mean healthy stiffness, and the loss's order spectrum (orders 1 … harmonics
    × z, complex) of its tooth state against the healthy pair at the same torque."""
    from synth.tvms import mesh_stiffness

    cache: dict = {}

    def curve(pair, crack, model, torque, ppp):
        key = (pair, crack, model, torque, ppp)
        if key not in cache:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")        # the rigid body's crack warnings
                cache[key] = mesh_stiffness(pair, crack, torque=torque,
                                            positions_per_period=ppp, model=model).stiffness
        return cache[key]

    out = []
    for r in reqs:
        pair, crack, model, torque, ppp = r.tvms_key()[:5]
        kh = curve(pair, None, model, torque, ppp)
        dk = kh - (kh if crack is None else curve(pair, crack, model, torque, ppp))
        z = int(pair.pinion.teeth)
        spec = np.fft.rfft(dk)[1:harmonics * z + 1]
        out.append({"max_rel_loss": float(np.max(dk / kh)),
                    "rms_loss": float(np.sqrt(np.mean(dk ** 2)) / kh.mean()),
                    "dk_spectrum": spec})
    return pd.DataFrame(out)


def nearest_in_log(test: np.ndarray, train: np.ndarray, train_levels: np.ndarray) -> np.ndarray:
    """Level of the training value nearest to each test value in log (0 matches only 0:
    a healthy record's oracle value is exactly 0, a cracked one's never is)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        lt, lr = np.log(test), np.log(train)
        dist = np.abs(lt[:, None] - lr[None, :])
    both_zero = (test[:, None] == 0) & (train[None, :] == 0)
    dist = np.where(both_zero, 0.0, np.where(np.isfinite(dist), dist, np.inf))
    return train_levels[dist.argmin(axis=1)]


def leave_angle_out(labels: pd.DataFrame, value: np.ndarray, within: list[str],
                    weight: np.ndarray) -> dict:
    """Macro-F1 of the nearest-in-log rule, each angle held out in turn, the training
    angle's values taken within the same ``within`` group; the confusion per angle."""
    levels = np.sort(labels["crack_level_pct"].unique())
    L = levels.size
    lev = np.searchsorted(levels, labels["crack_level_pct"].to_numpy())
    conf: dict = {}
    groups = labels.groupby(within + ["crack_angle_deg"], sort=True).indices
    for key, idx in groups.items():
        *grp, ang = key
        train = np.concatenate([j for k, j in groups.items()
                                if list(k[:-1]) == grp and k[-1] != ang])
        pred = nearest_in_log(value[idx], value[train], lev[train])
        c = conf.setdefault(ang, np.zeros((L, L)))
        np.add.at(c, (lev[idx], pred), weight[idx])
    tot = sum(conf.values())
    return {"pooled": macro_f1_of_confusion(tot),
            **{f"held out {a:g}": macro_f1_of_confusion(c) for a, c in conf.items()},
            "confusion": {f"{a:g}": c.round(2).tolist() for a, c in conf.items()},
            "levels": levels.tolist()}


def angle_from_shape(labels: pd.DataFrame, residual: np.ndarray, band: np.ndarray | None,
                     weight: np.ndarray) -> dict:
    """Share of the cracked records whose angle the nearest other-level residual of the
    same machine and operating point gives (weighted by the scored records), per level."""
    cracked = labels["crack_level_pct"].to_numpy() > 0
    norm = np.linalg.norm(residual, axis=1, keepdims=True)
    unit = residual / np.where(norm > 0, norm, 1.0)
    if band is not None:
        energy = np.stack([np.bincount(band, weights=np.abs(u) ** 2, minlength=band.max() + 1)
                           for u in unit])
        total = energy.sum(axis=1, keepdims=True)      # 0 for the healthy records
        prof = np.sqrt(energy / np.where(total > 0, total, 1.0))
    right = {}
    for _, idx in labels[cracked].groupby(OP, sort=True).indices.items():
        rows = np.flatnonzero(cracked)[idx]
        lv = labels["crack_level_pct"].to_numpy()[rows]
        ang = labels["crack_angle_deg"].to_numpy()[rows]
        if band is None:
            dist = 1.0 - np.abs(unit[rows].conj() @ unit[rows].T)
        else:
            p = prof[rows]
            dist = np.sqrt(np.maximum(0.0, ((p[:, None] - p[None]) ** 2).sum(-1) / 2))
        dist[lv[:, None] == lv[None, :]] = np.inf      # leave the record's level out
        pick = dist.argmin(axis=1)
        for i, r in enumerate(rows):
            w, ok = right.setdefault(int(lv[i]), [0.0, 0.0])
            right[int(lv[i])] = [w + weight[r], ok + weight[r] * (ang[pick[i]] == ang[i])]
    tot_w = sum(v[0] for v in right.values())
    return {"accuracy": sum(v[1] for v in right.values()) / tot_w,
            "per level": {k: round(float(v[1] / v[0]), 3) for k, v in sorted(right.items())}}


def angle_mixed_observer(labels: pd.DataFrame, bins: np.ndarray, noise_h: np.ndarray,
                         weight: np.ndarray, teeth: int, draws: int, seed: int = 0) -> dict:
    """The ideal observer (nearest noise-free template, Gaussian noise of the measured
    variance: :func:`learn.bound.nearest_template_confusion`) at a known machine and
    operating point, with the templates of the record's own angle only (``known``) and with
    both angles' templates, the angle not told (``mixed``: both angles in training, as on
    every split but the angle split).  If mixed ≈ known, the signal itself (magnitude and
    shape) tells the angle where it matters.  ``other angle``: only the other angle's
    templates (the angle split's training side: its ceiling for any classifier of the
    mesh-band TSA, the machine and operating point known)."""
    from learn.bound import nearest_template_confusion

    harmonics = noise_h.shape[1]
    levels = np.sort(labels["crack_level_pct"].unique())
    L = levels.size
    lev = np.searchsorted(levels, labels["crack_level_pct"].to_numpy())
    ang = labels["crack_angle_deg"].to_numpy()
    var_all = bin_variance(noise_h, teeth, harmonics)
    rng = np.random.default_rng(seed)
    conf = {"known": {}, "mixed": {}, "other angle": {}}
    for _, idx in labels.groupby(OP, sort=True).indices.items():
        v = np.median(var_all[idx], axis=0)
        live = v > 0
        t = bins[idx][:, live]
        for a in np.unique(ang[idx]):
            own = ang[idx] == a
            for name, hyp in (("known", own), ("mixed", np.ones_like(own)),
                              ("other angle", ~own)):
                c = nearest_template_confusion(t[own], t[hyp], lev[idx][hyp], v[live], L,
                                               draws, rng)
                store = conf[name].setdefault(a, np.zeros((L, L)))
                store[lev[idx][own]] += weight[idx][own][:, None] * c
    out = {}
    for name, per in conf.items():
        out[name] = {"pooled": macro_f1_of_confusion(sum(per.values())),
                     **{f"angle {a:g}": macro_f1_of_confusion(c) for a, c in per.items()},
                     "confusion": {f"{a:g}": c.round(2).tolist() for a, c in per.items()}}
    return out


def cell_residuals(labels: pd.DataFrame, bins: np.ndarray, reference: np.ndarray,
                   by: list[str] = CELL) -> np.ndarray:
    """Each record's bins minus the first healthy record's bins of ``reference`` (the
    noise-free or the noisy records) in its ``by`` group: per machine × operating point ×
    angle, or per machine × operating point (one baseline record for both angles, as
    ``gearcm run`` commissions it: a noisy baseline's own noise is then common to both
    angles' residuals and cannot tell them apart)."""
    out = np.empty_like(bins)
    for _, idx in labels.groupby(by, sort=True).indices.items():
        healthy = idx[labels["crack_level_pct"].to_numpy()[idx] == 0]
        out[idx] = bins[idx] - reference[healthy[0]]
    return out


def whitened_distance(labels: pd.DataFrame, residual: np.ndarray, noise_h: np.ndarray,
                      teeth: int, harmonics: int) -> np.ndarray:
    """‖residual‖ in the cell's noise metric (median measured noise per bin): d from
    healthy, as ``learn.bound`` measures the levels' distances."""
    var = bin_variance(noise_h, teeth, harmonics)
    d = np.empty(len(labels))
    for _, idx in labels.groupby(CELL, sort=True).indices.items():
        v = np.median(var[idx], axis=0)
        live = v > 0
        d[idx] = np.sqrt((np.abs(residual[idx][:, live]) ** 2 / (v[live] / 2)).sum(-1))
    return d


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--spec", type=Path, default=None)
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--draws", type=int, default=2000, help="noise draws of the observers")
    args = ap.parse_args()
    from synth.resources import RUN_SPEC, data_path

    spec = args.spec or data_path(RUN_SPEC)
    t0 = time.process_time()
    labels, reqs = labels_of(spec)
    weight = scored_mask(labels).astype(float)
    stiff = stiffness_losses(reqs)
    t1 = time.process_time()
    out: dict = {"spec": str(spec), "records": len(labels), "scored": int(weight.sum())}
    table = labels.assign(**stiff[["max_rel_loss", "rms_loss"]])
    per = table[table["machine_id"] == table["machine_id"].iloc[0]].groupby(
        ["crack_angle_deg", "crack_level_pct"])[["max_rel_loss", "rms_loss"]].agg(["min", "max"])
    print(f"{spec}: {len(labels)} records, {int(weight.sum())} scored; stiffness "
          f"{t1 - t0:.1f} s CPU")
    print("stiffness loss per angle and level (min-max over the loads):")
    print((100 * per).round(2).to_string())
    out["stiffness_loss_pct"] = {f"{a:g} {lv:g}": (100 * row).round(3).tolist()
                                 for (a, lv), row in per.iterrows()}
    for name in ("max_rel_loss", "rms_loss"):
        r = leave_angle_out(labels, table[name].to_numpy(), ["torque_nm"], weight)
        out[f"stiffness {name}"] = r
        print(f"oracle stiffness {name:13s} leave-one-angle-out macro-F1 {r['pooled']:.3f}  "
              + "  ".join(f"{k} {v:.3f}" for k, v in r.items() if k.startswith("held")))
    dk = np.stack(stiff["dk_spectrum"].to_numpy())
    z = int(labels["teeth"].iloc[0])
    dk_band = (np.arange(1, dk.shape[1] + 1) / z + 0.5).astype(int).clip(0, 20)
    mach0 = (labels["machine_id"] == labels["machine_id"].iloc[0]).to_numpy()
    for name, b in (("complex", None), ("band profile", dk_band)):
        r = angle_from_shape(labels[mach0].reset_index(drop=True), dk[mach0], b,
                             weight[mach0])
        out[f"stiffness shape {name}"] = r
        print(f"angle from the stiffness loss's shape ({name}): {r['accuracy']:.3f} "
              f"per level {r['per level']}")

    _, clean, _ = records_of(spec, noise=False)
    labels_n, noisy, noise_h = records_of(spec, noise=True)
    if not (labels_n["scenario_id"].to_numpy() == labels["scenario_id"].to_numpy()).all():
        raise RuntimeError("records out of order")
    t2 = time.process_time()
    harmonics = noise_h.shape[1]
    cb, nb = order_bins(clean, z, harmonics), order_bins(noisy, z, harmonics)
    band = bin_band(z, harmonics)
    res_clean = cell_residuals(labels, cb, cb)
    res_noisy = cell_residuals(labels, nb, nb, OP)
    d = whitened_distance(labels, res_clean, noise_h, z, harmonics)
    r = leave_angle_out(labels, d, OP, weight)
    out["signature magnitude"] = r
    print(f"oracle signature magnitude (noise-free d from healthy, machine and operating "
          f"point known) leave-one-angle-out macro-F1 {r['pooled']:.3f}  "
          + "  ".join(f"{k} {v:.3f}" for k, v in r.items() if k.startswith("held")))
    obs = angle_mixed_observer(labels, cb, noise_h, weight, z, args.draws)
    out["observer"] = obs
    for name, r in obs.items():
        print(f"ideal observer ({name}): "
              + "  ".join(f"{k} {v:.3f}" for k, v in r.items() if k != "confusion"))
    for lab, res in (("noise-free", res_clean), ("noisy records, noisy baseline", res_noisy)):
        for name, b in (("complex", None), ("band profile", band)):
            s = angle_from_shape(labels, res, b, weight)
            out[f"signature shape {name}, {lab}"] = s
            print(f"angle from the residual's shape ({name}, {lab}): {s['accuracy']:.3f} "
                  f"per level {s['per level']}")
    out["cpu_s"] = {"stiffness": t1 - t0, "records": t2 - t1,
                    "oracles": time.process_time() - t2}
    print(f"CPU: records {t2 - t1:.1f} s, oracles {time.process_time() - t2:.1f} s")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
