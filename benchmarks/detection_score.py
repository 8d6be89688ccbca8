"""Which crack score of a model detects best on held-out speeds: a measurement, not a test.

    python benchmarks/detection_score.py OUT        # OUT: a `gearcm run --out OUT` folder

On the leave-one-speed-out folds of the run's model (its recipe and design, as the
detectability map refits them) scores every held-out record by

- ``1-P(0)``: the model's crack probability, the score the report and the map use
  (for the default RandomForest a vote fraction of its 100 multi-class trees);
- ``binary RF``: a dedicated healthy-against-cracked forest on the same design
  (100 trees, min_samples_leaf 1 and 3: the second is the first cut of
  ``--kind ordinal-rf``);
- ``binary RF, sigmoid``: that forest (leaf 3) with Platt calibration fitted out of
  fold on the training side, the folds grouped by operating condition
  (``split_group``) or not (3-fold, as ``OrdinalClassifier`` does);

and prints for each the AUC of healthy against each level, the detectability map's
counts (threshold on the log-odds, :func:`learn.shift.detectability`), its false alarms
(in sample and against the other speeds' threshold) and the CPU time of its fits.
Every variant is fitted on the training side only; the held-out records only score.
"""

from __future__ import annotations

import argparse
import time
import warnings
from collections import Counter
from pathlib import Path

import numpy as np

from learn.baseline import split_baseline
from learn.commands.evaluate import model_recipe
from learn.data import read_feature_table, severity_target
from learn.persist import load_model
from learn.shift import FitCache, auc, detectability, plan_split
from learn.splits import LeaveOneSpeedOut


def _forest(leaf: int):
    from sklearn.ensemble import RandomForestClassifier

    return RandomForestClassifier(n_estimators=100, min_samples_leaf=leaf, random_state=0,
                                  n_jobs=1)


def _variants(X, y, groups):
    from sklearn.calibration import CalibratedClassifierCV
    from sklearn.model_selection import GroupKFold

    grouped = list(GroupKFold(3).split(X, y, groups))
    return {"binary RF, leaf 1": _forest(1), "binary RF, leaf 3": _forest(3),
            "binary RF, sigmoid (grouped CV)": CalibratedClassifierCV(
                _forest(3), method="sigmoid", cv=grouped),
            "binary RF, sigmoid (3-fold)": CalibratedClassifierCV(
                _forest(3), method="sigmoid", cv=3)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("out", type=Path, help="a `gearcm run --out` folder")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    model = load_model(args.out / "model.skops")
    table = read_feature_table(args.out / "features")
    base, scored = split_baseline(table, "auto")
    cache = FitCache()
    plan = plan_split(scored, base, LeaveOneSpeedOut(), recipes=(model_recipe(model),),
                      bins=model.bins, cache=cache)
    t = time.process_time()
    cache.fill(plan.tasks)
    cpu = {"1-P(0)": time.process_time() - t}
    scores = {"1-P(0)": np.full(len(scored), np.nan)}
    for _row, test_idx, fkeys in plan.folds:
        task = plan.tasks[fkeys[0]]
        scores["1-P(0)"][test_idx] = 1.0 - cache[fkeys[0]][1][:, 0]
        y = (task.train_t["crack_level_pct"].to_numpy() > 0).astype(int)
        groups = task.train_t["split_group"].astype(str).to_numpy()
        for name, est in _variants(task.X_train, y, groups).items():
            t = time.process_time()
            s = est.fit(task.X_train, y).predict_proba(task.X_test)[:, 1]
            cpu[name] = cpu.get(name, 0.0) + time.process_time() - t
            scores.setdefault(name, np.full(len(scored), np.nan))[test_idx] = s
    level = severity_target(scored)
    healthy = level == 0
    levels = [q for q in model.bins.levels_pct[1:] if np.isclose(level, q).any()]
    print(f"{args.out}: {len(scored)} scored records, {int(healthy.sum())} healthy; "
          f"load average {np.round(__import__('os').getloadavg(), 1).tolist()}")
    print("score | AUC " + " / ".join(f"{q:g}" for q in levels)
          + " | threshold | false alarms (other speeds') | map: level x points | CPU s")
    for name, s in scores.items():
        det = detectability(scored, s, bins=model.bins, probability=True)
        for key, th in det["thresholds"].items():
            cells = [c for c in det["cells"] if str(c["snr_db"]) == key]
            count = Counter("none" if c["smallest_detected_pct"] is None
                            else f"{c['smallest_detected_pct']:g}" for c in cells)
            aucs = " / ".join(f"{auc(s[healthy], s[np.isclose(level, q)]):.3f}"
                              for q in levels)
            cf = th.get("crossfit", {}).get("false_alarms")
            print(f"{name} | {aucs} | {th['threshold']:.4f} | {th['false_alarms']} ({cf}) "
                  f"of {th['healthy_records']} | "
                  + ", ".join(f"{k}: {v}" for k, v in sorted(count.items()))
                  + f" | {cpu[name]:.1f}")


if __name__ == "__main__":
    main()
