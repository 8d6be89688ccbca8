"""The contact-loss part's node interpolation against a dense reference (docs/realism.md §5.2).

Non-stationary ``field`` records (the speed benchmark's mix, ``bench_realism.py``: records
first … first + n − 1, 1 s at 25.6 kHz, every one losing contact at 10 N m) are made with
the default node grids and stencils, with the variants given by ``--variant`` and with a
dense reference: eight contact speed nodes per linear node, torque ratio 1.025, the
centred 4-point stencils.  Prints per record the rms of each variant's difference from the
reference over the reference's rms (``accel_y`` and ``accel_2``, the worse of the two), the
median and largest over the records (record 10 apart, whose nodes near a resonance fall on
one of two coexisting separated orbits depending on the node set: it is printed, not
counted), and each variant's separated solves, operator applications and CPU time per
record (each configuration in its own process, one after the other: compare the CPU times
at equal load only).

    python benchmarks/contact_dense_reference.py [--first 0] [--records 8]
        [--variant speed=4,torque=4 --variant speed=4,torque=3 ...]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

DENSE = {"subdivision": 8, "ratio": 1.025, "stencil": "centred", "speed": 4, "torque": 4}
NEAR_RESONANCE = (10,)      # the bench's record whose nodes may fall on another branch


def run(args: tuple) -> tuple:
    """Records [first, first + n) with one configuration (module constants of
    synth.quasi_steady); (waveforms per record, CPU s, separated solves, operator
    applications)."""
    first, n, cfg = args
    import sys
    import warnings

    import numpy as np

    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from bench_realism import _requests

    import synth.contact_balance as cb
    import synth.quasi_steady as qs
    from synth.chain import run_chain

    warnings.simplefilter("ignore")
    names = {"subdivision": ("CONTACT_SUBDIVISION", "ANCHOR_SPACING"), "ratio": ("TORQUE_RATIO",),
             "stencil": ("CONTACT_STENCIL",), "speed": ("SPEED_POINTS",),
             "torque": ("TORQUE_POINTS",)}
    for key, value in cfg.items():
        for name in names[key]:
            setattr(qs, name, value)
    count = {"solves": 0, "matvecs": 0}
    solve = cb.separated_balance

    def counted(*a, **k):
        out = solve(*a, **k)
        count["solves"] += 1
        count["matvecs"] += out.matvecs
        return out

    cb.separated_balance = counted
    reqs = _requests(first, n, "field")
    run_chain(reqs[:1])
    qs.clear_node_cache()
    count.update(solves=0, matvecs=0)
    cpu = time.process_time()
    outs = run_chain(reqs)
    cpu = time.process_time() - cpu
    waves = [{k: np.asarray(v, dtype=float) for k, v in o.record.waveforms.items()
              if k != "tach"} for o in outs]
    return waves, cpu, count["solves"], count["matvecs"]


def parse_variant(text: str) -> dict:
    out = {}
    for part in text.split(","):
        key, value = part.split("=")
        out[key.strip()] = (float if key.strip() == "ratio" else
                            str if key.strip() == "stencil" else int)(value)
    return out


def main() -> None:
    import numpy as np

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--records", type=int, default=8)
    ap.add_argument("--variant", action="append", default=[],
                    help="speed=P,torque=P[,ratio=R,subdivision=S,stencil=range|centred]; "
                         "default: the module's own settings alone")
    a = ap.parse_args()
    variants = [("default", {})] + [(v, parse_variant(v)) for v in a.variant]
    print(f"load average {os.getloadavg()[0]:.1f}")
    # a fresh process per configuration: the constants and the node cache are its own
    with ProcessPoolExecutor(1, mp_context=get_context("spawn"), max_tasks_per_child=1) as pool:
        ref = pool.submit(run, (a.first, a.records, DENSE)).result()
        results = [(name, pool.submit(run, (a.first, a.records, cfg)).result())
                   for name, cfg in variants]
    n = a.records
    print(f"dense reference: {1e3 * ref[1] / n:.0f} ms CPU, {ref[2] / n:.1f} solves, "
          f"{ref[3] / n:.0f} operator applications per record")
    for name, (waves, cpu, solves, matvecs) in results:
        errs = []
        for i, (w, r) in enumerate(zip(waves, ref[0], strict=True)):
            e = max(float(np.sqrt(np.mean((w[k] - r[k]) ** 2) / np.mean(r[k] ** 2)))
                    for k in r)
            errs.append((a.first + i, e))
        kept = [e for i, e in errs if i not in NEAR_RESONANCE]
        print(f"{name}: {1e3 * cpu / n:.0f} ms CPU, {solves / n:.1f} solves, "
              f"{matvecs / n:.0f} operator applications per record; rms difference from "
              f"the reference: median {statistics.median(kept):.1e}, largest "
              f"{max(kept):.1e}" + "".join(f"; record {i} {e:.1e}" for i, e in errs
                                            if i in NEAR_RESONANCE))
        print("   per record: " + " ".join(f"{i}:{e:.1e}" for i, e in errs))


if __name__ == "__main__":
    main()
