"""scipy's private pocketfft entry points against the public transforms, on real records.

The node solves' transforms once called ``scipy.fft._pocketfft.pypocketfft`` directly
(c2r / r2c into kept buffers), skipping the public functions' dispatch.  This script
measures what the public path costs on the records that run those solves, in one
process, the variants interleaved record by record (each record simulated afresh, its
node solves cleared, so every variant does the same work; CPU time, medians):

- ``private``: the linear node solves' fixed-point map
  (:func:`synth.harmonic_balance._lean_fixed_point`) as it was, calling pypocketfft
  (copied here), and the separated solves (:mod:`synth.contact_balance`) as they are;
- ``hb public``: the module's fixed-point map (numpy.fft with ``out``), the separated
  solves as they are;
- ``all public``: the separated solves' pocketfft calls also through numpy.fft (a shim
  in place of ``contact_balance._pfft``: the public functions plus one Python call).

For each variant: a record's CPU, the CPU inside the linear fixed-point map and inside
the separated solves' transforms; paired ratios against ``private``; whether the
records' samples are the same bits.  ``--moving`` records of the ``field`` preset (the
quasi-steady synthesis: the only caller of the linear fixed-point map) and ``--steady``
records of the default realism (separated steady solves only), as in
``bench_realism.py``.

    python benchmarks/fft_entry_points.py [--moving 16] [--steady 24] [--rounds 2]
"""

from __future__ import annotations

import argparse
import os
import statistics
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from bench_realism import _requests  # noqa: E402  (benchmarks/, the script's folder)

import synth.contact_balance as cb  # noqa: E402
import synth.harmonic_balance as hb  # noqa: E402
from synth.chain import run_chain  # noqa: E402
from synth.quasi_steady import clear_node_cache  # noqa: E402

CPU = {"map": 0.0, "cb_fft": 0.0}


def private_fixed_point(op, h):
    """The fixed-point map as it was: pypocketfft's c2r / r2c called directly."""
    from scipy.fft._pocketfft import pypocketfft as pfft

    K, N = op.K, op.N
    kept: dict = {}

    def apply(d, rows):
        key = rows.tobytes()
        if key not in kept:
            src = op.owner[rows]
            kept[key] = (op.damp[src], op.dk_t[src], h[src],
                         np.zeros((src.size, N // 2 + 1), dtype=complex),
                         np.empty((src.size, N)))
        damp, dk, hs, spec, grid = kept[key]
        np.multiply(d, damp, out=spec[:, : K + 1])
        prod = pfft.c2r(spec, (1,), N, False, 2, grid, 1)
        np.multiply(dk, prod, out=prod)
        return hs * pfft.r2c(prod, (1,), True, 0, None, 1)[:, : K + 1]

    return apply


class PublicPocketfft:
    """pypocketfft's c2r / r2c signatures served by numpy.fft (the norms the separated
    solves pass: 1/n backward, none forward)."""

    @staticmethod
    def c2r(spec, axes, n, forward, norm, out, workers):
        assert not forward and norm == 2
        return np.fft.irfft(spec, n=n, axis=axes[0], out=out)

    @staticmethod
    def r2c(x, axes, forward, norm, out, workers):
        assert forward and norm == 0 and out is None
        return np.fft.rfft(x, axis=axes[0])


class TimedFft:
    """Wraps an object with c2r / r2c, adding their CPU to ``CPU['cb_fft']``."""

    def __init__(self, inner):
        self.inner = inner

    def _timed(self, transform, *a):
        c = time.process_time()
        try:
            return transform(*a)
        finally:
            CPU["cb_fft"] += time.process_time() - c

    def c2r(self, *a):
        return self._timed(self.inner.c2r, *a)

    def r2c(self, *a):
        return self._timed(self.inner.r2c, *a)


def timed_map(make):
    def lean(op, h):
        f = make(op, h)

        def apply(d, rows):
            c = time.process_time()
            try:
                return f(d, rows)
            finally:
                CPU["map"] += time.process_time() - c
        return apply
    return lean


def run_shards(count: int) -> list[list]:
    """The requests of the first ``count`` shards of gearcm run's dataset spec."""
    from synth.dataset.simulate import request_for
    from synth.dataset.spec import load_spec
    from synth.resources import RUN_SPEC, data_path

    spec = load_spec(data_path(RUN_SPEC))
    scen, per = spec.scenarios(), spec.records_per_shard
    return [[request_for(s) for s in scen[k:k + per]]
            for k in range(0, min(len(scen), count * per), per)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--moving", type=int, default=16)
    ap.add_argument("--steady", type=int, default=24)
    ap.add_argument("--run-shards", type=int, default=0,
                    help="also the first N shards of gearcm run's dataset "
                         "(data/run_spec.toml), a shard per run_chain as gearcm generate "
                         "runs them")
    ap.add_argument("--rounds", type=int, default=2)
    a = ap.parse_args()
    private_cb = cb._pfft
    public_map = hb._lean_fixed_point
    variants = {
        "private": (timed_map(private_fixed_point), TimedFft(private_cb)),
        "hb public": (timed_map(public_map), TimedFft(private_cb)),
        "all public": (timed_map(public_map), TimedFft(PublicPocketfft())),
    }
    print(f"load average {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores; "
          f"{a.rounds} rounds, variants interleaved per record")
    workloads = [("non-stationary, field preset",
                  [[r] for r in _requests(0, a.moving, "field")]),
                 ("steady, default realism", [[r] for r in _requests(0, a.steady, "default")])]
    if a.run_shards:
        workloads.append(("gearcm run's dataset, a shard at a time", run_shards(a.run_shards)))
    for label, units in workloads:
        if not units:
            continue
        run_chain(units[0][:1])                  # imports and caches warm, not timed
        cpu = {v: [] for v in variants}
        parts = {v: {"map": [], "cb_fft": []} for v in variants}
        first: dict[int, np.ndarray] = {}
        same = {v: True for v in variants}
        for rnd in range(a.rounds):
            for i, unit in enumerate(units):
                names = list(variants)
                shift = (i + rnd) % len(names)    # each variant first in turn
                for v in names[shift:] + names[:shift]:
                    hb._lean_fixed_point, cb._pfft = variants[v]
                    clear_node_cache()
                    CPU.update(map=0.0, cb_fft=0.0)
                    c = time.process_time()
                    recs = [o.record for o in run_chain(unit)]
                    cpu[v].append(time.process_time() - c)
                    parts[v]["map"].append(CPU["map"])
                    parts[v]["cb_fft"].append(CPU["cb_fft"])
                    x = np.concatenate([w.view(np.uint32) for rec in recs
                                        for w in rec.waveforms.values()])
                    if i not in first:
                        first[i] = x
                    same[v] &= bool(np.array_equal(first[i], x))
        hb._lean_fixed_point, cb._pfft = public_map, private_cb
        base = cpu["private"]
        n = sum(len(u) for u in units)
        print(f"\n{label}: {n} records in {len(units)} units x {a.rounds} rounds "
              "(figures per unit)")
        for v in variants:
            ratio = statistics.median(x / y for x, y in zip(cpu[v], base, strict=True))
            diff = statistics.median(x - y for x, y in zip(cpu[v], base, strict=True))
            print(f"  {v:10s} unit {1e3 * statistics.median(cpu[v]):7.1f} ms CPU (median), "
                  f"mean {1e3 * statistics.mean(cpu[v]):7.1f}; linear fixed-point map "
                  f"{1e3 * statistics.mean(parts[v]['map']):6.2f} ms, separated solves' "
                  f"transforms {1e3 * statistics.mean(parts[v]['cb_fft']):6.2f} ms a unit "
                  f"(means); paired vs private: ratio {ratio:.4f}, {1e3 * diff:+.2f} ms; "
                  f"same bits: {same[v]}")


if __name__ == "__main__":
    main()
