"""The node-table gathers of the non-stationary synthesis compiled with numba, against the
numpy gathers the synthesis uses: a measured alternative, not kept (branch nonstat14,
docs/realism.md §5.3).

    pip install "numba>=0.60"        # not a dependency of gearcm
    python benchmarks/gathers_numba.py [--records 16] [--rounds 3]

:mod:`synth.quasi_steady` reads 16 (linear excitation, ``_add_lagrange_gather``) and 64
(contact-loss part, ``_contact_part``) node-table values per fine sample and combines them
with the 4-point Lagrange weights of docs/realism.md §4.2 and §5.2.  Written with
``np.take`` each read is a pass over the record's samples with its own temporaries; the
kernels below read and sum each sample once, blockwise, with the same products and sums
in the same order and precision (float32, ``GATHER_DTYPE``), so their results are the
numpy path's bits (``numba.njit(cache=True)``, nopython; no ``fastmath``, which would let
LLVM contract or reorder the float32 sums; no ``parallel``: a record's bits must not
depend on the thread count).

Printed, each side by side with numpy's path: (1) the kernels alone on arrays of a
record's size (medians of interleaved rounds, CPU) and whether their bits are numpy's;
(2) the bench's ``field`` records (``bench_realism._requests``) with their node solves
kept (each record made once first), numpy's gathers and the kernels alternately per
record (``_add_lagrange_gather`` and ``_contact_part`` swapped in
:mod:`synth.quasi_steady`; the angle and node weights of the linear gather stay numpy's
there), CPU per record and whether the records' arrays hash the same; (3) what a worker
pays once: the CPU and peak RSS of a fresh interpreter importing
:mod:`synth.quasi_steady` with and without numba and these kernels loaded from its cache.
"""

from __future__ import annotations

import argparse
import dataclasses
import hashlib
import math
import os
import statistics
import subprocess
import sys
import time
import warnings
from pathlib import Path

import numpy as np
from numba import njit

import synth.quasi_steady as qs

#: samples per block: each sample's sums are one chain of dependent float32 additions
#: (their order is the numpy path's, fixed), so the kernels run over a block of samples
#: per table read, the block's independent chains side by side, and keep the block's
#: accumulators and weights in the L1 cache
BLOCK = 256


@njit(cache=True)
def linear_gather(acc, flat, base, stride, ta, wts):  # pragma: no cover - compiled
    """acc[n] += Σ_k wts[k, n] Σ_j ta[j, n] T_k[i_n + j − 1] for complex64 tables.

    ``acc``: (N, 2) float32, the complex64 accumulator viewed as (re, im) pairs;
    ``flat``: (M, 2) float32, the tables' rows of ``stride`` values as (re, im);
    ``base``: (N,) int64, the first row's index of each sample's stencil; ``ta``, ``wts``:
    (4, N) float32 angle and node weights.  As the numpy path: part = T·ta₀, part += T·ta_j
    (j = 1, 2, 3), part *= wts_k, acc += part, per component (a complex64 times a real
    float32 is its components times it)."""
    n = base.size
    for s0 in range(0, n, BLOCK):
        s1 = min(n, s0 + BLOCK)
        for k in range(4):
            off = k * stride
            for s in range(s0, s1):
                row = base[s] + off
                t = ta[0, s]
                pr = flat[row, 0] * t
                pi = flat[row, 1] * t
                t = ta[1, s]
                pr = pr + flat[row + 1, 0] * t
                pi = pi + flat[row + 1, 1] * t
                t = ta[2, s]
                pr = pr + flat[row + 2, 0] * t
                pi = pi + flat[row + 2, 1] * t
                t = ta[3, s]
                pr = pr + flat[row + 3, 0] * t
                pi = pi + flat[row + 3, 1] * t
                w = wts[k, s]
                acc[s, 0] = acc[s, 0] + pr * w
                acc[s, 1] = acc[s, 1] + pi * w


@njit(cache=True)
def contact_gather(acc, flat, base, stride, nodes, ta, wts, lw):  # pragma: no cover
    """acc[n] += Σ_l Σ_k (wts[k, n] lw[l, n]) Σ_j ta[j, n] T_{l,k}[i_n + j − 1] for float32
    tables (torque node l, speed node k; rows of ``stride``, ``nodes`` speed rows per
    torque node), in the numpy path's order: l outer, k inner, the weight wts_k·lw_l
    rounded to float32 before it multiplies the angle sum."""
    n = base.size
    P = wts.shape[0]
    Q = lw.shape[0]
    for s0 in range(0, n, BLOCK):
        s1 = min(n, s0 + BLOCK)
        for l in range(Q):
            for k in range(P):
                off = (l * nodes + k) * stride
                for s in range(s0, s1):
                    row = base[s] + off
                    p = flat[row] * ta[0, s]
                    p = p + flat[row + 1] * ta[1, s]
                    p = p + flat[row + 2] * ta[2, s]
                    p = p + flat[row + 3] * ta[3, s]
                    acc[s] = acc[s] + p * (wts[k, s] * lw[l, s])


@njit(cache=True)
def angle_weights(pos, i, out):  # pragma: no cover - compiled
    """out[:, n] = the 4-point Lagrange weights (quasi_steady.lagrange_weights) at
    u = pos[n] − i[n], in double precision, rounded to ``out``'s dtype on the store (as
    ``lagrange_weights(pos - i).astype(out.dtype)``)."""
    for s in range(pos.size):
        u = pos[s] - i[s]
        out[0, s] = -u * (u - 1.0) * (u - 2.0) / 6.0
        out[1, s] = (u + 1.0) * (u - 1.0) * (u - 2.0) / 2.0
        out[2, s] = -(u + 1.0) * u * (u - 2.0) / 2.0
        out[3, s] = (u + 1.0) * u * (u - 1.0) / 6.0


@njit(cache=True)
def floor_weights(x, first, out):  # pragma: no cover - compiled
    """first[n] = ⌊x[n]⌋ and out[:, n] the 4-point weights at x[n] − ⌊x[n]⌋ in double
    precision, rounded to ``out``'s dtype (as ``n0 = np.floor(x).astype(np.int64);
    lagrange_weights(x - n0).astype(out.dtype)``)."""
    for s in range(x.size):
        n0 = np.int64(np.floor(x[s]))
        first[s] = n0
        u = x[s] - n0
        out[0, s] = -u * (u - 1.0) * (u - 2.0) / 6.0
        out[1, s] = (u + 1.0) * (u - 1.0) * (u - 2.0) / 2.0
        out[2, s] = -(u + 1.0) * u * (u - 2.0) / 2.0
        out[3, s] = (u + 1.0) * u * (u - 1.0) / 6.0


@njit(cache=True)
def clipped_weights32(x, lo, hi, first, out):  # pragma: no cover - compiled
    """first[n] = clip(⌊x[n]⌋, lo, hi) − 1 and out[:, n] (float32) the 4-point weights at
    u = float32(x[n] − clip(…)) in single precision (quasi_steady._stencil_weights, 4
    points: its float32 arithmetic, operation by operation)."""
    one = np.float32(1.0)
    two = np.float32(2.0)
    six = np.float32(6.0)
    for s in range(x.size):
        n0 = np.int64(np.floor(x[s]))
        n0 = min(max(n0, lo), hi)
        first[s] = n0 - 1
        u = np.float32(x[s] - n0)
        out[0, s] = -u * (u - one) * (u - two) / six
        out[1, s] = (u + one) * (u - one) * (u - two) / two
        out[2, s] = -(u + one) * u * (u - two) / two
        out[3, s] = (u + one) * u * (u - one) / six


def as_pairs(z: np.ndarray) -> np.ndarray:
    """A contiguous complex64 array viewed as (…, 2) float32 (re, im) without a copy."""
    if z.dtype != np.complex64 or not z.flags.c_contiguous:
        raise ValueError("as_pairs: a C-contiguous complex64 array is needed")
    return z.view(np.float32).reshape(z.shape + (2,))


def warm() -> None:
    """Load (or compile) every kernel once on tiny arrays."""
    n = 4
    acc = np.zeros(n, dtype=np.complex64)
    w = np.full((4, n), 0.25, dtype=np.float32)
    base = np.zeros(n, dtype=np.int64)
    linear_gather(as_pairs(acc), as_pairs(np.zeros(8, dtype=np.complex64)), base, 4, w, w)
    contact_gather(np.zeros(n, dtype=np.float32), np.zeros(8, dtype=np.float32), base, 4, 1,
                   w, w, w)
    first = np.empty(n, dtype=np.int64)
    angle_weights(np.zeros(n), base, w)
    floor_weights(np.zeros(n), first, w)
    clipped_weights32(np.zeros(n), 1, 1, first, w)


# -- the synthesis' gathers with the kernels ------------------------------------------------

def compiled_lagrange_gather(acc, flat, base, stride, ta, wts, part, tmp) -> None:
    """quasi_steady._add_lagrange_gather by :func:`linear_gather` (``part``, ``tmp``
    unused)."""
    linear_gather(as_pairs(acc), as_pairs(flat), base, stride, ta, wts)


def compiled_stencil_weights(x, nodes, points, dtype):
    """quasi_steady._stencil_weights, its float32 4-point stencil by
    :func:`clipped_weights32`."""
    if points != 4 or dtype != np.float32:
        return qs._stencil_weights(x, nodes, points, dtype)
    first = np.empty(x.size, dtype=np.int64)
    weights = np.empty((4, x.size), dtype=np.float32)
    clipped_weights32(np.ascontiguousarray(x, dtype=float), 1, nodes - 3, first, weights)
    return first, weights


def compiled_contact_part(corr, L, i, ta, speed, torque_nm):
    """quasi_steady._contact_part with its weights and its gather by the kernels (the
    tables as there)."""
    tidx, fine, parts, tau = corr
    J, nodes = len(tidx), len(fine)
    real = ta.dtype
    flat = qs._contact_angle_tables(parts, L, real)
    x = qs.node_position(speed * 60 / (2 * math.pi)) * qs.CONTACT_SUBDIVISION - fine[0]
    n0, wts = compiled_stencil_weights(x, nodes, qs.SPEED_POINTS, real)
    xt = np.log(tau / torque_nm) / math.log(qs.TORQUE_RATIO) - tidx[0]
    m0, lw = compiled_stencil_weights(xt, J, qs.TORQUE_POINTS, real)
    stride = L + 3
    base = (m0 * nodes + n0) * stride + i
    acc = np.zeros(tau.size, dtype=real)
    contact_gather(acc, flat, base, stride, nodes, ta, wts, lw)
    return acc.astype(float)


def _use(compiled: bool) -> None:
    """The synthesis' gathers by the kernels (True) or by numpy (False)."""
    qs._add_lagrange_gather = compiled_lagrange_gather if compiled else _NUMPY_GATHER
    qs._contact_part = compiled_contact_part if compiled else _NUMPY_CONTACT


_NUMPY_GATHER, _NUMPY_CONTACT = qs._add_lagrange_gather, qs._contact_part


# -- the comparison -------------------------------------------------------------------------

def _best(fns: dict, rounds: int) -> dict:
    """Median CPU [s] of each function of ``fns``, called alternately ``rounds`` times."""
    spent: dict = {k: [] for k in fns}
    names = list(fns)
    for r in range(rounds):
        for name in (names if r % 2 == 0 else names[::-1]):
            t0 = time.process_time()
            fns[name]()
            spent[name].append(time.process_time() - t0)
    return {k: statistics.median(v) for k, v in spent.items()}


def alone(rounds: int) -> None:
    """The kernels on arrays of a record's size against numpy's path: bits and CPU."""
    rng = np.random.default_rng(1)
    n, L, nodes = 48000, 36000, 6
    stride = L + 3
    flat = (rng.standard_normal(nodes * stride) +
            1j * rng.standard_normal(nodes * stride)).astype(np.complex64)
    i = np.minimum((np.cumsum(rng.uniform(0.0, 3.0, n)) % L).astype(np.int64), L - 1)
    pos = i + rng.uniform(0.0, 1.0, n)
    x = rng.uniform(1.0, nodes - 3.0, n)
    n0 = np.floor(x).astype(np.int64)
    ta = qs.lagrange_weights(pos - i).astype(np.float32)
    wts = qs.lagrange_weights(x - n0).astype(np.float32)
    base = (n0 - 1) * stride + i
    out = {}

    def numpy_gather():
        out["numpy"] = acc = np.zeros(n, dtype=np.complex64)
        qs._add_lagrange_gather(acc, flat, base, stride, ta, wts, np.empty_like(acc),
                                np.empty_like(acc))

    def kernel_gather():
        out["numba"] = acc = np.zeros(n, dtype=np.complex64)
        linear_gather(as_pairs(acc), as_pairs(flat), base, stride, ta, wts)

    def numpy_weights():
        out["numpy w"] = (qs.lagrange_weights(pos - i).astype(np.float32),
                          qs.lagrange_weights(x - np.floor(x).astype(np.int64))
                          .astype(np.float32))

    def kernel_weights():
        a, w, f = (np.empty((4, n), dtype=np.float32), np.empty((4, n), dtype=np.float32),
                   np.empty(n, dtype=np.int64))
        angle_weights(pos, i, a)
        floor_weights(x, f, w)
        out["numba w"] = (a, w)

    t = _best({"numpy": numpy_gather, "numba": kernel_gather}, rounds)
    same = out["numpy"].tobytes() == out["numba"].tobytes()
    print(f"linear gather ({n} samples, {nodes} nodes of L = {L}): {1e3 * t['numpy']:.2f} ms "
          f"(numpy) / {1e3 * t['numba']:.2f} ms (numba), same bits: {same}")
    t = _best({"numpy": numpy_weights, "numba": kernel_weights}, rounds)
    same = all(a.tobytes() == b.tobytes() for a, b in zip(out["numpy w"], out["numba w"],
                                                          strict=True))
    print(f"its angle and node weights: {1e3 * t['numpy']:.2f} ms (numpy) / "
          f"{1e3 * t['numba']:.2f} ms (numba), same bits: {same}")

    # the contact part: 4 x 4 stencils over a run-up and a torque swing
    t_ = np.linspace(0.0, 1.0, n)
    rpm = 1000.0 * qs.NODE_RATIO ** ((0.2 + 2.3 * t_) / qs.CONTACT_SUBDIVISION)
    speed = rpm * 2 * math.pi / 60
    tau = 10.0 * qs.TORQUE_RATIO ** (-1.3 + 2.9 * np.sin(7 * t_) ** 2)
    xs = qs.node_position(rpm) * qs.CONTACT_SUBDIVISION
    xt = np.log(tau / 10.0) / math.log(qs.TORQUE_RATIO)
    fine = qs.stencil_nodes(float(xs.min()), float(xs.max()), qs.SPEED_POINTS)
    tidx = qs.stencil_nodes(float(xt.min()), float(xt.max()), qs.TORQUE_POINTS)
    Lc = 4096
    parts = rng.standard_normal((fine.size, tidx.size, 40)) + \
        1j * rng.standard_normal((fine.size, tidx.size, 40))
    ic = np.minimum((np.cumsum(rng.uniform(0.0, 2.0, n)) % Lc).astype(np.int64), Lc - 1)
    corr = (tidx, fine, parts, tau)
    t = _best({"numpy": lambda: out.__setitem__("numpy c", _NUMPY_CONTACT(
                   corr, Lc, ic, ta, speed, 10.0)),
               "numba": lambda: out.__setitem__("numba c", compiled_contact_part(
                   corr, Lc, ic, ta, speed, 10.0))}, rounds)
    same = out["numpy c"].tobytes() == out["numba c"].tobytes()
    print(f"contact part ({fine.size} x {tidx.size} nodes, L = {Lc}, tables included): "
          f"{1e3 * t['numpy']:.2f} ms (numpy) / {1e3 * t['numba']:.2f} ms (numba), same bits: "
          f"{same}")


def _digest(obj, h) -> None:
    """Every array (and number) reachable from ``obj`` into the hash ``h``."""
    if isinstance(obj, np.ndarray):
        h.update(str(obj.dtype).encode() + str(obj.shape).encode())
        h.update(np.ascontiguousarray(obj).tobytes())
    elif dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        for f in dataclasses.fields(obj):
            _digest(getattr(obj, f.name), h)
    elif isinstance(obj, dict):
        for k in sorted(obj, key=str):
            h.update(str(k).encode())
            _digest(obj[k], h)
    elif isinstance(obj, (list, tuple)):
        for v in obj:
            _digest(v, h)
    elif isinstance(obj, (int, float, str, bool)) or obj is None:
        h.update(repr(obj).encode())


def records(n: int, rounds: int) -> None:
    """The bench's ``field`` records, node solves kept: numpy's gathers and the kernels
    alternately per record."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    from bench_realism import _requests

    from synth.chain import run_chain

    reqs = _requests(0, n, "field")
    spent: dict = {"numpy": [], "numba": []}
    differ = 0
    for k, req in enumerate(reqs):
        _use(False)
        run_chain([req])                                # its node solves, kept from here
        seen = {}
        for r in range(rounds):
            for name in (("numpy", "numba") if (k + r) % 2 == 0 else ("numba", "numpy")):
                _use(name == "numba")
                t0 = time.process_time()
                out = run_chain([req])
                spent[name].append(time.process_time() - t0)
                h = hashlib.sha256()
                _digest(out, h)
                seen.setdefault(name, set()).add(h.hexdigest())
        differ += seen["numpy"] != seen["numba"]
    _use(False)
    a, b = np.array(spent["numpy"]), np.array(spent["numba"])
    print(f"{len(reqs)} field records x {rounds} rounds, node solves kept: "
          f"{1e3 * a.mean():.1f} ms (numpy) / {1e3 * b.mean():.1f} ms (numba) per record, "
          f"paired median {1e3 * np.median(b - a):+.1f} ms; records whose arrays hash "
          f"differently: {differ}")


def startup(rounds: int) -> None:
    """CPU and peak RSS of a fresh interpreter importing synth.quasi_steady, with and
    without numba and the kernels loaded from its cache."""
    here = str(Path(__file__).parent)
    # VmHWM, not ru_maxrss: Linux carries ru_maxrss over fork and exec from this process
    tail = ("; import resource, re; r = resource.getrusage(resource.RUSAGE_SELF); "
            "hwm = re.search(r'VmHWM:\\s+(\\d+)', open('/proc/self/status').read()); "
            "print(r.ru_utime + r.ru_stime, int(hwm.group(1)) / 1024)")
    codes = {"plain": "import synth.quasi_steady" + tail,
             "numba": f"import synth.quasi_steady, sys; sys.path.insert(0, {here!r}); "
                      "import gathers_numba as g; g.warm()" + tail}
    got: dict = {k: [] for k in codes}
    for r in range(rounds):
        for name in (list(codes) if r % 2 == 0 else list(codes)[::-1]):
            res = subprocess.run([sys.executable, "-c", codes[name]], check=True,
                                 capture_output=True, text=True)
            got[name].append(tuple(float(v) for v in res.stdout.split()[-2:]))
    cpu = {k: statistics.median(c for c, _ in v) for k, v in got.items()}
    rss = {k: statistics.median(m for _, m in v) for k, v in got.items()}
    print(f"a worker's imports in a fresh interpreter: {cpu['plain']:.2f} s CPU, "
          f"{rss['plain']:.0f} MB peak RSS; with numba and the kernels from its cache "
          f"{cpu['numba']:.2f} s, {rss['numba']:.0f} MB (+{cpu['numba'] - cpu['plain']:.2f} s, "
          f"+{rss['numba'] - rss['plain']:.0f} MB once per worker)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", type=int, default=16)
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds (medians)")
    a = ap.parse_args()
    warnings.simplefilter("ignore")
    warm()              # compiles once into benchmarks/__pycache__, then loads from there
    print(f"load average {os.getloadavg()[0]:.1f}")
    alone(max(a.rounds, 5))
    if a.records > 0:
        records(a.records, a.rounds)
    startup(a.rounds)


if __name__ == "__main__":
    main()
