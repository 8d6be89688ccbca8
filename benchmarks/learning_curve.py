"""Learning curve of the machine split (issue #18): does leave-one-machine-out rise with machines?

On the feature table of a ``gearcm run`` whose spec has many machines (a copy of
``data/run_spec.toml`` with ``[realism] machines = 9``: its machines m0 … m2 are the
default design's three, since a machine is drawn from the dataset seed and its index,
``synth.realism.machine_seed``), every machine is held out in turn and the pipeline's
recipe (``learn.shift.RECIPES[0]``: the class-balanced forest on the baseline residual
features, the machine's own commissioning baseline as ``gearcm run`` takes it) is
trained on ``k`` of the other machines, for each ``k`` of ``--train`` on ``--draws``
random subsets.  The figure per ``k`` is the macro-F1 over every held-out machine's
scored records (a subset draw each), the mean and range over the draws; the same
records are scored at every ``k``, so the curve is paired.

    python benchmarks/learning_curve.py OUT/features [--train 2 5 8] [--draws 3]
        [--json FILE] [--workers 2]

(On a 9-machine run: 40 s of user CPU, 79 s wall at load ≈ 10; figures in the README,
"What limits the severity classes".)
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np


class MachineSubsets:
    """Folds: each machine held out, trained on a random subset of ``k`` other machines
    (``draw`` picks the subset: a seeded generator per machine, k and draw)."""

    column = "machine_id"

    def __init__(self, k: int, draw: int, seed: int = 0) -> None:
        self.k, self.draw, self.seed = int(k), int(draw), int(seed)

    def folds(self, table):
        mid = table[self.column].astype(str).to_numpy()
        machines = sorted(set(mid))
        if not 1 <= self.k < len(machines):
            raise ValueError(f"k = {self.k} training machines needs 1 <= k < {len(machines)}")
        out = []
        for i, m in enumerate(machines):
            others = [x for x in machines if x != m]
            rng = np.random.default_rng([self.seed, i, self.k, self.draw])
            pick = set(rng.choice(others, size=self.k, replace=False).tolist())
            train = np.flatnonzero(np.isin(mid, list(pick)))
            test = np.flatnonzero(mid == m)
            out.append((train, test, f"machine_id={m} from {sorted(pick)}"))
        return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("features", type=Path, help="feature folder of a gearcm run (OUT/features)")
    ap.add_argument("--train", type=int, nargs="+", default=[2, 5, 8])
    ap.add_argument("--draws", type=int, default=3)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args()
    from features.table import read_features
    from learn.baseline import split_baseline
    from learn.data import SeverityBins, severity_target
    from learn.shift import RECIPES, FitCache, macro_f1, run_split

    t0 = time.process_time()
    table = read_features(args.features)
    baseline, scored = split_baseline(table, "auto")
    bins = SeverityBins()
    y = bins.classes(severity_target(scored))
    mid = scored["machine_id"].astype(str).to_numpy()
    machines = sorted(set(mid))
    cache = FitCache()
    out = {"features": str(args.features), "machines": machines, "scored": len(scored),
           "curve": {}}
    print(f"{args.features}: {len(machines)} machines, {len(scored)} scored records")
    for k in args.train:
        pooled, per_machine = [], {m: [] for m in machines}
        for d in range(args.draws):
            res = run_split(scored, baseline, MachineSubsets(k, d), recipes=RECIPES[:1],
                            bins=bins, workers=args.workers, cache=cache)
            cls = res["predictions"][RECIPES[0].name]["cls"]
            pooled.append(macro_f1(y, cls, bins.n_classes))
            for m in machines:
                sel = mid == m
                per_machine[m].append(macro_f1(y[sel], cls[sel], bins.n_classes))
        out["curve"][k] = {"pooled": pooled,
                           "per_machine_mean": {m: float(np.mean(v))
                                                for m, v in per_machine.items()}}
        print(f"trained on {k} machines: macro-F1 over the held-out machines "
              f"{np.mean(pooled):.3f} [{min(pooled):.3f}, {max(pooled):.3f}] over "
              f"{args.draws} draws; per machine "
              + " ".join(f"{m} {np.mean(v):.2f}" for m, v in per_machine.items()))
    # the fits run in worker processes, which this process's clock does not see
    out["cpu_s_this_process"] = time.process_time() - t0
    print(f"CPU of this process (the fits' workers not counted) "
          f"{out['cpu_s_this_process']:.1f} s")
    if args.json:
        args.json.write_text(json.dumps(out, indent=1, default=float))


if __name__ == "__main__":
    main()
