"""Speed and memory of realistic records (issue 17).

Two workloads, each run in two worker processes (2 cores) and in one:

- **steady**: ``--records`` (default 1000) × 1 s at 25.6 kHz with the default
  realism (``[realism]`` empty: ISO errors, housing path, sensor chain, other
  sources), a dataset-like mix of speeds (800–1500 rpm) and cracks (0, 25,
  50 %), each worker running :func:`synth.chain.run_chain` on chunks of 50
  requests.  Goal: ≤ 60 s wall on 2 cores.
- **non-stationary**: ``--moving`` records × 1 s with the ``field`` preset
  (speed and load fluctuation: the quasi-steady synthesis, docs/realism.md
  §4.2, within its limits; the time integrator beyond).  Goal: ≥ 50
  signal-seconds per second of one core (printed beside the figure, from the
  workers' CPU time).  With ``--machines N`` record i runs on machine i mod N and
  records of one machine share their node solves (docs/realism.md §5.2);
  ``--repeats R`` repeats each design point R times (own seeds); ``--kept``
  times the records with their node solves kept: the synthesis' own cost.

Steady records whose linear mesh force goes negative are solved again with
tooth separation (``contact_loss = "model"``, docs/realism.md §5): at the
default 10 N m most of the mix does; the active-set harmonic balance
(docs/realism.md §5.1) takes about half of the steady time.  Non-stationary
records that lose contact (every ``field`` record at 10 N m) get the contact-loss part
of the separated node orbits added to their excitation (docs/realism.md §5.2): those
node solves dominate their time.

Prints medians over ``--runs``, the ideal chain on the same steady workload
for the ratio, the peak resident memory of the workers (goal ≤ 2 GB), the
machine's load average, and the workers' CPU time: on a shared machine the
wall times are only comparable at equal load, the CPU time / 2 is the wall
time two free cores would take.

    python benchmarks/bench_realism.py [--records 1000] [--moving 64] [--runs 1]
                                       [--moving-preset field|run-up] [--machines N]
                                       [--repeats R] [--kept]
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

CHUNK = 50


def _requests(first: int, n: int, realism: str | None, duration: float = 1.0,
              machines: int = 0, repeats: int = 1):
    from synth.chain import RecordRequest
    from synth.crack import Crack
    from synth.realism import machine_seed, parse_realism, read_realism

    spec = None if realism is None else (parse_realism({}) if realism == "default"
                                         else read_realism(realism))
    rpms = (800.0, 1000.0, 1200.0, 1500.0)
    cracks = (None, Crack(25.0, 20.0, "straight"), Crack(50.0, 20.0, "straight"))
    out = []
    for i in range(first, first + n):
        # ``repeats`` consecutive records repeat one design point with their own seeds;
        # with machines, point p runs on machine p mod N (its gears, path and sensor)
        p = i // repeats
        ms = machine_seed(0, p % machines) if machines and spec is not None else None
        out.append(RecordRequest(crack=cracks[p % 3], rpm=rpms[(p // 3) % 4], seed=i,
                                 snr_db=30.0, duration_s=duration, realism=spec,
                                 machine_seed=ms))
    return out


def work(args: tuple) -> tuple[float, float, float]:
    """Simulate requests [first, first + n) (``machines``: see ``--machines``); return
    (wall time [s], peak RSS [MB], CPU time [s] of the loop)."""
    first, n, realism, machines, repeats, kept = args
    from synth.chain import run_chain
    from synth.quasi_steady import clear_node_cache

    reqs = _requests(first, n, realism, machines=machines, repeats=repeats)
    run_chain(reqs[:1])                                   # imports and TVMS caches warm
    # but not the warm-up record's node solves: it is timed again below
    clear_node_cache()
    if kept:
        # every record's node solves made before the timed loop: it times the rest
        for k in range(0, n, CHUNK):
            run_chain(reqs[k:k + CHUNK])
    t = time.perf_counter()
    cpu = time.process_time()
    clipped = []
    for k in range(0, n, CHUNK):
        clipped += [_clipped_fraction(out.record.metadata)
                    for out in run_chain(reqs[k:k + CHUNK])]
    wall = time.perf_counter() - t
    return (wall, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            time.process_time() - cpu, clipped)


def _clipped_fraction(metadata: dict) -> float:
    """The largest share of a record's samples the ADC clipped over its channels (0 for
    an ideal record, which has no ADC)."""
    return max((float(v) for k, v in metadata.items() if k.endswith(".clipped_fraction")),
               default=0.0)


def timed(n: int, realism: str | None, workers: int, machines: int = 0,
          repeats: int = 1, kept: bool = False) -> tuple:
    parts = [(i * n // workers, (i + 1) * n // workers - i * n // workers, realism, machines,
              repeats, kept) for i in range(workers)]
    with ProcessPoolExecutor(workers, mp_context=get_context("spawn")) as pool:
        t = time.perf_counter()
        res = list(pool.map(work, parts))
        wall = time.perf_counter() - t
    # the workers' own loop times exclude process start and warm-up
    return (max(r[0] for r in res), max(r[1] for r in res), wall, sum(r[2] for r in res),
            [f for r in res for f in r[3]])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", type=int, default=1000)
    ap.add_argument("--moving", type=int, default=64)
    ap.add_argument("--runs", type=int, default=1)
    ap.add_argument("--moving-preset", default="field",
                    help="realism preset of the non-stationary workload (field, run-up)")
    ap.add_argument("--machines", type=int, default=0,
                    help="non-stationary records on this many machines (record i on machine "
                         "i mod N: their node solves are shared); 0: each its own machine")
    ap.add_argument("--repeats", type=int, default=1,
                    help="non-stationary records per design point (consecutive records, "
                         "their own seeds: with --machines, records that share node solves)")
    ap.add_argument("--kept", action="store_true",
                    help="time the non-stationary records with their node solves kept (made "
                         "by an untimed first pass): the synthesis' own cost")
    a = ap.parse_args()
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    on = (f", {a.machines} machines" if a.machines else "") + (
        f", {a.repeats} repeats per point" if a.repeats > 1 else "") + (
        ", node solves kept" if a.kept else "")
    for label, realism, n, machines, repeats, kept in (
            ("steady, default realism", "default", a.records, 0, 1, False),
            ("steady, ideal chain", None, a.records, 0, 1, False),
            (f"non-stationary, {a.moving_preset} preset{on}", a.moving_preset, a.moving,
             a.machines, a.repeats, a.kept)):
        if n <= 0:
            continue
        loops, mems, cpus = [], [], []
        for _ in range(a.runs):
            loop, mem, _, cpu, clipped = timed(n, realism, 2, machines, repeats, kept)
            loops.append(loop)
            mems.append(mem)
            cpus.append(cpu)
        wall, cpu = statistics.median(loops), statistics.median(cpus)
        # on a shared machine the workers get less than their cores: their CPU time / 2
        # is the wall time two free cores would take
        print(f"{label}: {n} records x 1 s at 25.6 kHz on 2 workers: {wall:.1f} s wall "
              f"({n / wall:.1f} records/s, {n / wall / 2:.1f} signal-s per wall-s per core); "
              f"worker CPU {cpu:.1f} s ({1e3 * cpu / n:.0f} ms per record, {n / cpu:.1f} "
              f"signal-s per CPU-s, {cpu / 2:.1f} s on 2 free cores); "
              f"peak worker RSS {max(mems):.0f} MB (goal <= {MEMORY_GOAL_MB} MB)")
        print("  " + goal_line(label, n, cpu))
        if realism is not None:
            print("  " + clipping_line(clipped))


#: issue 17's goals: 1000 steady records x 1 s in <= 60 s on 2 cores; non-stationary
#: records >= 50 signal-seconds per second of one core; <= 2 GB
STEADY_GOAL_S = 60.0
MOVING_GOAL = 50.0
MEMORY_GOAL_MB = 2048


def goal_line(label: str, n: int, cpu: float) -> str:
    """The workload's figure beside its goal, from the workers' CPU time (what free cores
    would take: on a shared machine the wall time is not the code's)."""
    if label.startswith("steady, default"):
        t = 1000 * cpu / n / 2
        return (f"goal: 1000 records <= {STEADY_GOAL_S:.0f} s on 2 cores; now {t:.1f} s on 2 "
                f"free cores ({'met' if t <= STEADY_GOAL_S else 'not met'})")
    if label.startswith("non-stationary"):
        r = n / cpu
        status = "met" if r >= MOVING_GOAL else f"not met: x{MOVING_GOAL / r:.1f} to go"
        return f"goal: >= {MOVING_GOAL:.0f} signal-s per CPU-s per core; now {r:.1f} ({status})"
    return "(the ideal chain: the steady workload's floor)"


def clipping_line(clipped: list[float]) -> str:
    """How many of the last run's records the ADC clipped, and how many beyond the share
    gearcm warns of (:data:`synth.realistic.CLIPPING_WARN_FRACTION`)."""
    from synth.realistic import CLIPPING_WARN_FRACTION

    f = sorted(clipped, reverse=True)
    over = sum(x > CLIPPING_WARN_FRACTION for x in f)
    top = ", ".join(f"{x:.2%}" for x in f[:3] if x > 0) or "none"
    return (f"ADC clipping: {sum(x > 0 for x in f)} of {len(f)} records clip at all, {over} "
            f"on more than {CLIPPING_WARN_FRACTION:.1%} of their samples (largest: {top})")


if __name__ == "__main__":
    main()
