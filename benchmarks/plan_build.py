"""CPU of building one resampling plan of ``gearcm features`` (issue #20), this tree against
another side by side.

    python benchmarks/plan_build.py [--against TREE] [--rounds 7] [--reps 4]

A plan (``features.batch._plan``: the TSA and order-tracking positions of one speed, their
spline weights and the sparse resampling matrix, ``features.resample.SplineSampler``) is
built once per record speed in each worker process.  This builds the plans of the
throughput benchmark's 25 speeds (800-1500 rpm, 1 s records at 25.6 kHz, the default
feature options; constant-speed pulses as ``features.tsa.steady_pulses`` makes them for a
constant-speed record) from a cold cache, ``--reps`` times, and prints the CPU per plan
(user + system: the plan's ~4 MB of kept arrays are new pages, whose first touch is
system time).
With ``--against TREE`` (a checkout of another tree, e.g. ``git archive main | tar -x -C
TREE``) it runs each tree in its own interpreter (``PYTHONPATH``), alternately,
``--rounds`` times, and prints the medians, their ratio, and whether the two trees'
plans are the same bits (positions, matrix entries, indices, row pointers).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import statistics
import subprocess
import sys
from pathlib import Path

FS, N = 25600.0, 25600
SPEEDS = 25


def _pulses(rpm: float):
    import numpy as np

    period = 60.0 / rpm
    t0 = 0.37 * period                       # a pulse phase that is not on a sample
    return np.ascontiguousarray(t0 + period * np.arange(int((1.0 - t0) / period) + 1))


def measure(reps: int) -> dict:
    """In this interpreter: CPU [ms] per plan (median over ``reps`` passes) and a digest."""
    import numpy as np

    from features.batch import _plan, clear_plan_cache
    from features.options import FeatureOptions

    o = FeatureOptions()
    pulses = [_pulses(r) for r in np.linspace(800.0, 1500.0, SPEEDS)]
    _plan(N, FS, pulses[0], o)                # imports and first-call costs out of the figure
    user, system = [], []
    for _ in range(reps):
        clear_plan_cache()
        r0 = resource.getrusage(resource.RUSAGE_SELF)
        for p in pulses:
            _plan(N, FS, p, o)
        r1 = resource.getrusage(resource.RUSAGE_SELF)
        user.append((r1.ru_utime - r0.ru_utime) / SPEEDS * 1e3)
        system.append((r1.ru_stime - r0.ru_stime) / SPEEDS * 1e3)
        clear_plan_cache()
    digest = hashlib.sha256()
    for p in pulses:
        plan = _plan(N, FS, p, o)[1]
        m = plan.sampler.matrix
        for a in (plan.tsa.positions, plan.angular.positions, m.data, m.indices, m.indptr):
            digest.update(np.ascontiguousarray(a).tobytes())
    total = [a + b for a, b in zip(user, system, strict=True)]
    return {"ms_per_plan": statistics.median(total), "user": statistics.median(user),
            "sys": statistics.median(system), "digest": digest.hexdigest()}


def _run(tree: Path, reps: int) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS="1",
               OPENBLAS_NUM_THREADS="1")
    out = subprocess.run([sys.executable, __file__, "--child", "--reps", str(reps)],
                         env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--against", type=Path, help="another tree, measured alternately")
    ap.add_argument("--rounds", type=int, default=7)
    ap.add_argument("--reps", type=int, default=4)
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.child:
        print(json.dumps(measure(args.reps)))
        return
    here = Path(__file__).resolve().parents[1]
    trees = {"this tree": here} | ({"against": args.against.resolve()} if args.against else {})
    times: dict[str, list[float]] = {k: [] for k in trees}
    split: dict[str, list[tuple[float, float]]] = {k: [] for k in trees}
    digests = {}
    for _ in range(args.rounds):
        for name, tree in trees.items():
            r = _run(tree, args.reps)
            times[name].append(r["ms_per_plan"])
            split[name].append((r["user"], r["sys"]))
            digests[name] = r["digest"]
    print(f"plan build, {SPEEDS} speeds 800-1500 rpm, 1 s at 25.6 kHz, CPU per plan "
          f"(medians of {args.rounds} interleaved rounds, load {os.getloadavg()[0]:.1f}):")
    for name, tree in trees.items():
        print(f"  {name:9s} {statistics.median(times[name]):6.3f} ms   "
              f"[{min(times[name]):.3f}, {max(times[name]):.3f}]  user "
              f"{statistics.median(u for u, _ in split[name]):.3f} + sys "
              f"{statistics.median(s for _, s in split[name]):.3f}  {tree}")
    if args.against:
        ratio = statistics.median(times["this tree"]) / statistics.median(times["against"])
        same = digests["this tree"] == digests["against"]
        print(f"  this tree / against: x{ratio:.2f}; plans the same bits: {same}")


if __name__ == "__main__":
    main()
