"""CPU per non-stationary record by stage (docs/realism.md §5.3).

Runs records ``--first`` … ``--first + --records − 1`` of the speed benchmark's mix
(``bench_realism.py``: 1 s at 25.6 kHz, ``field`` preset, each record its own machine) in
this process, one after the other, after a warm-up record (imports, TVMS caches; its node
solves are cleared), and splits their CPU time (``time.process_time``) by stage: the time
inside the functions of each stage, less the time inside the functions of the other stages
they call (exclusive time).  Prints ms per record per stage and the total.  Run the trees
to compare one after the other, alternately (``PYTHONPATH=<other tree>`` for another
checkout), at the load printed.

    python benchmarks/realism_stages.py [--first 0] [--records 16] [--skip 10,11]
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import time
import warnings

#: (stage, the functions timed for it as module:qualified name)
STAGES = (
    ("separated node solves", ("synth.quasi_steady:separated_node_excitation",)),
    ("linear node solves", ("synth.quasi_steady:node_excitation",
                            "synth.harmonic_balance:excitation_harmonics")),
    ("linear node tables + gathers", ("synth.quasi_steady:_excitation",)),
    ("contact-part tables + gathers", ("synth.quasi_steady:_contact_tables",
                                       "synth.quasi_steady:_contact_part")),
    ("realisation, loaded mesh (_prepare)", ("synth.realistic:_prepare",)),
    ("other sources (_electrical)", ("synth.realistic:_electrical",)),
    ("structure response on the grid", ("synth.quasi_steady:_structure_on_grid",)),
    ("channel responses", ("synth.quasi_steady:_channel_on_grid",)),
    ("speed, torque, angle (_track)", ("synth.quasi_steady:_track",)),
    ("validity check", ("synth.quasi_steady:quasi_steady_check",)),
)


def _install(spent: dict) -> None:
    """Wrap each stage's functions (in every loaded synth module that holds them) with an
    exclusive timer adding to ``spent[stage]``."""
    stack: list = []

    def wrap(stage, fn):
        def timed(*a, **k):
            t0 = time.process_time()
            stack.append(0.0)
            try:
                return fn(*a, **k)
            finally:
                inner = stack.pop()
                dt = time.process_time() - t0
                spent[stage] += dt - inner
                if stack:
                    stack[-1] += dt
        timed.__wrapped__ = fn
        return timed

    for stage, names in STAGES:
        spent.setdefault(stage, 0.0)
        for name in names:
            mod_name, attr = name.split(":")
            fn = getattr(importlib.import_module(mod_name), attr)
            new = wrap(stage, fn)
            for mod in list(sys.modules.values()):
                if getattr(mod, "__name__", "").startswith("synth") and \
                        getattr(mod, attr, None) is fn:
                    setattr(mod, attr, new)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--records", type=int, default=16)
    ap.add_argument("--skip", default="", help="record numbers left out (e.g. 10,11)")
    a = ap.parse_args()
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from bench_realism import _requests

    import synth.quasi_steady as qs
    from synth.chain import run_chain

    warnings.simplefilter("ignore")
    skip = {int(v) for v in a.skip.split(",") if v}
    reqs = [r for r in _requests(a.first, a.records, "field") if r.seed not in skip]
    run_chain(reqs[:1])
    qs.clear_node_cache()
    spent: dict = {}
    _install(spent)
    cpu = time.process_time()
    for r in reqs:
        run_chain([r])
    total = time.process_time() - cpu
    n = len(reqs)
    print(f"load average {os.getloadavg()[0]:.1f}; {n} records, synth from "
          f"{os.path.dirname(importlib.import_module('synth').__file__)}")
    for stage, _ in STAGES:
        print(f"{stage:40s} {1e3 * spent[stage] / n:7.1f} ms")
    rest = total - sum(spent.values())
    print(f"{'the rest':40s} {1e3 * rest / n:7.1f} ms")
    print(f"{'total':40s} {1e3 * total / n:7.1f} ms per record "
          f"({n / total:.1f} signal-s per CPU-s)")


if __name__ == "__main__":
    main()
