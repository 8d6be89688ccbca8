"""Throughput against the machine's floor (issue 20): generate, features, run — one run.

    python benchmarks/bench_throughput.py                    # 1000 records, 3 rounds, 2 workers
    python benchmarks/bench_throughput.py --records 200 --rounds 1 --skip run

Prints, from rounds that interleave every measurement (so that a shared
machine's load hits them alike; medians over the rounds):

1. ``gearcm generate`` of N x 1 s records at 25.6 kHz, both writers, ideal
   signals (no noise), the whole command in a subprocess: wall time, CPU time
   of the process tree and its peak memory (sum of the resident sets of the
   command and its workers, sampled every 20 ms) — against the **floor**
   measured in this process on the same machine, for the same records: the
   harmonic-balance solves of the batches the chain forms (TVMS computed
   beforehand, not timed), zstd of the same waveform bytes for each writer (at
   each writer's level), and the write + fsync of bytes as large as the
   command's output; floor wall = that CPU work spread over the workers.  The
   sensor step (band-limited sampling, not in the floor) is timed too, and so is
   what the floor leaves out, itemised: each writer's CPU per record beyond its
   zstd (both writers on a few shards' records, in this process), and the
   command's fixed cost (``gearcm generate`` of a 10-record spec of the same grid,
   2 shards: start-up, imports, the first TVMS, exit); their sum beside the
   command's wall says where its time goes.
2. ``gearcm features`` on that dataset (whole command, subprocess): records/s
   wall; and in process, :func:`features.batch.analyse_records` a shard at a
   time (what the command runs) against the numpy floor per record (the five
   statistics and one rFFT), and against that floor vectorised over the shard;
   :func:`features.extract.record_features` record by record for comparison.
1b. ``gearcm generate`` of ``gearcm run``'s dataset (data/run_spec.toml: 432 realistic
   records of three test-bench machines, most of them solved with tooth separation),
   the whole command: wall, CPU of the process tree, CPU per record.
3. ``gearcm run`` on its defaults (subprocess, wall).

The grid: crack levels 0-40 % (5) x 25 speeds 800-1500 rpm x 8 torques 6-20 N m
(N = 1000): every record has its own physics, 40 tooth states (crack, torque)
share the TVMS.  Ratios are what this benchmark is for: absolute times on a
shared machine are the machine's, and must be remeasured on a quiet one.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import statistics
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402
from process_memory import tree_rss  # noqa: E402  (benchmarks/, the script's folder)

SPEC = """
[dataset]
name = "throughput"
seed = 7
design = "grid"
records_per_shard = {per}
[parameters]
crack_level_pct = [0, 10, 20, 30, 40]
crack_angle_deg = [20]
limiting_line = ["mll"]
rpm = {rpm}
torque_nm = {torque}
snr_db = ["none"]
duration_s = [1.0]
fs_hz = [25600.0]
[split]
by = ["rpm", "torque_nm"]
[output]
channels = ["accel_y", "tach"]
mcap_block = 1024
parquet_compression = "zstd"
"""


def spec_text(records: int, per_shard: int) -> str:
    """A grid of about ``records`` records: 5 crack levels x speeds x torques."""
    states = 5
    n_torque = 8 if records >= 200 else 2
    n_rpm = max(1, round(records / (states * n_torque)))
    rpm = [round(float(v), 3) for v in np.linspace(800, 1500, n_rpm)]
    torque = [round(float(v), 3) for v in np.linspace(6, 20, n_torque)]
    return SPEC.format(per=per_shard, rpm=rpm, torque=torque)


# -- subprocess measurement ------------------------------------------------------

def run_command(args: list[str]) -> dict:
    """Run ``gearcm ARGS --json`` in a subprocess: wall [s], CPU of the tree [s], peak RSS [B]."""
    import resource

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.Popen([sys.executable, "-m", "synth.app.cli", *args, "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    peak = [0]
    stop = threading.Event()

    def sample() -> None:
        while not stop.is_set():
            peak[0] = max(peak[0], tree_rss(proc.pid))
            stop.wait(0.02)

    th = threading.Thread(target=sample, daemon=True)
    th.start()
    out, err = proc.communicate()
    wall = time.perf_counter() - t0
    stop.set()
    th.join()
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise RuntimeError(f"gearcm {' '.join(args)} failed:\n{err.decode()[-3000:]}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return {"wall": wall, "cpu": cpu, "peak": peak[0], "json": json.loads(out)}


# -- the floor -------------------------------------------------------------------

def _requests(spec_path: Path):
    from synth.dataset.simulate import request_for
    from synth.dataset.spec import load_spec

    spec = load_spec(spec_path)
    scen = spec.scenarios()
    per = spec.records_per_shard
    return [[request_for(s) for s in scen[k:k + per]] for k in range(0, len(scen), per)]


def _batches(shard):
    groups: dict[tuple, list] = {}
    for r in shard:
        groups.setdefault((r.dynamics, float(r.rpm), r.fs_hz / 2.0), []).append(r)
    return list(groups.values())


class Clock:
    """Accumulates CPU (process_time) and wall (perf_counter) seconds of timed blocks."""

    def __init__(self) -> None:
        self.cpu = self.wall = 0.0

    def __enter__(self):
        self._c, self._w = time.process_time(), time.perf_counter()
        return self

    def __exit__(self, *exc) -> None:
        self.cpu += time.process_time() - self._c
        self.wall += time.perf_counter() - self._w


def floor_times(shards, out_bytes: int, tmp: Path) -> dict:
    """The floor's parts for all records: {part: (CPU s, wall s)}, done in this process."""
    import zstandard

    from synth.chain import periodic_stiffness
    from synth.harmonic_balance import simulate_harmonic
    from synth.sensor import measure

    for shard in shards:        # TVMS first: the floor assumes it computed, once per state
        for r in shard:
            periodic_stiffness(*r.tvms_key())
    hb, sensor, zstd, write = Clock(), Clock(), Clock(), Clock()
    blobs = []
    for shard in shards:
        waves = []
        for batch in _batches(shard):
            first = batch[0]
            curves = [periodic_stiffness(*r.tvms_key()) for r in batch]
            with hb:
                resp = simulate_harmonic(first.dynamics, curves, np.full(len(batch), first.rpm),
                                         np.array([r.torque_nm for r in batch]),
                                         band=first.fs_hz / 2.0)
            with sensor:
                meas = measure(resp, fs=first.fs_hz, duration=first.duration_s,
                               quantity=first.quantity)
            waves += [s.astype(np.float32).tobytes() + t.astype(np.float32).tobytes()
                      for s, t in zip(meas.signal, meas.tach, strict=True)]
        blobs.append(b"".join(waves))
    with zstd:   # each writer compresses the waveforms once: Parquet at level 1, MCAP at 3
        packed = [zstandard.ZstdCompressor(level=1).compress(b) for b in blobs]
        packed += [zstandard.ZstdCompressor(level=3).compress(b) for b in blobs]
    # write as many bytes as the command's output, in as many files, with fsync
    sizes = np.array([len(b) for b in packed], float)
    sizes = np.maximum(1, np.round(sizes * out_bytes / sizes.sum())).astype(int)
    payload = os.urandom(int(sizes.max()))
    with write:
        for k, n in enumerate(sizes):
            with open(tmp / f"floor-{k}.bin", "wb") as f:
                f.write(payload[:n])
                f.flush()
                os.fsync(f.fileno())
    for k in range(len(sizes)):
        (tmp / f"floor-{k}.bin").unlink()
    return {"hb": (hb.cpu, hb.wall), "zstd": (zstd.cpu, zstd.wall),
            "write": (write.cpu, write.wall), "sensor": (sensor.cpu, sensor.wall),
            "raw_bytes": (sum(len(b) for b in blobs),) * 2}


def writer_times(spec_path: Path, tmp: Path, n_shards: int = 4) -> dict:
    """CPU seconds per record of each writer on ``n_shards`` shards of the spec (spread over
    it), and of zstd of the same waveform bytes at that writer's level (what the floor
    counts for it): {"parquet", "parquet_zstd", "mcap", "mcap_zstd"}."""
    import zstandard

    from synth.dataset.execute import FORMAT, dataset_identity
    from synth.dataset.mcap_io import write_mcap_shard
    from synth.dataset.parquet_io import write_parquet_shard
    from synth.dataset.simulate import simulate_batch, simulate_scenario
    from synth.dataset.spec import load_spec

    spec = load_spec(spec_path)
    scen, per = spec.scenarios(), spec.records_per_shard
    info = {"format": FORMAT, **dataset_identity(spec, simulate_scenario), "spec": spec.config}
    starts = sorted({int(k) for k in np.linspace(0, (len(scen) - 1) // per, n_shards)})
    out = {"parquet": 0.0, "parquet_zstd": 0.0, "mcap": 0.0, "mcap_zstd": 0.0}
    n = 0
    slot_ns = (int(max(s.duration_s for s in scen)) + 2) * 10**9
    for k in starts:
        shard = scen[k * per:(k + 1) * per]
        records = simulate_batch(shard)
        n += len(records)
        raw = b"".join(np.ascontiguousarray(r.waveforms[ch], "<f4").tobytes()
                       for ch in spec.channels for r in records)
        c0 = time.process_time()
        write_parquet_shard(tmp / "w.parquet", shard, records, spec.channels, info,
                            spec.parquet_compression)
        c1 = time.process_time()
        write_mcap_shard(tmp / "w.mcap", shard, records, spec.channels, info,
                         spec.mcap_block, slot_ns)
        out["parquet"] += c1 - c0
        out["mcap"] += time.process_time() - c1
        for key, level in (("parquet_zstd", 1), ("mcap_zstd", 3)):
            c0 = time.process_time()
            zstandard.ZstdCompressor(level=level).compress(raw)
            out[key] += time.process_time() - c0
    (tmp / "w.parquet").unlink()
    (tmp / "w.mcap").unlink()
    return {key: v / n for key, v in out.items()}


# -- features in process -----------------------------------------------------------

def numpy_floor(x: np.ndarray) -> None:
    """Statistics and one rFFT of a record: the least any feature set must do."""
    m = x.mean()
    d = x - m
    d2 = d * d
    v = d2.mean()
    _ = (np.sqrt((x * x).mean()), np.abs(x).max(), (d2 * d).mean() / v ** 1.5,
         (d2 * d2).mean() / v ** 2, x.max() - x.min())
    np.fft.rfft(x)


def numpy_floor_batch(x: np.ndarray) -> None:
    """:func:`numpy_floor` of the rows of x (B, N) at once (reductions along the rows)."""
    m = x.mean(axis=-1, keepdims=True)
    d = x - m
    d2 = d * d
    v = d2.mean(axis=-1)
    _ = (np.sqrt((x * x).mean(axis=-1)), np.abs(x).max(axis=-1),
         (d2 * d).mean(axis=-1) / v ** 1.5, (d2 * d2).mean(axis=-1) / v ** 2,
         x.max(axis=-1) - x.min(axis=-1))
    np.fft.rfft(x, axis=-1)


def _cpu_per_record(fn, batches) -> float:
    """CPU seconds per record of fn(batch) over the batches (process_time)."""
    c0 = time.process_time()
    for batch in batches:
        fn(batch)
    return (time.process_time() - c0) / sum(len(b) for b in batches)


def feature_times(dataset: Path, limit: int, per_shard: int) -> dict:
    """CPU seconds per record, in this process, ``gearcm features``' default options.

    ``batch``: :func:`features.batch.analyse_records` on the records a shard at a time, what
    ``gearcm features`` runs; ``features``: :func:`features.extract.record_features` record by
    record; ``floor``: :func:`numpy_floor` record by record; ``floor_batch``: the same
    statistics and rFFT a shard at a time (:func:`numpy_floor_batch`).  The resampling cache
    (features.batch) is cleared first, so its operators are built within the timing.
    """
    from features.batch import analyse_records, clear_plan_cache
    from features.extract import record_features
    from features.table import FeatureOptions
    from synth.dataset.readers import read_parquet, waveform_matrix

    o = FeatureOptions()
    df = read_parquet(dataset).head(limit)
    fs = float(df["fs_hz"].iloc[0])
    sig = waveform_matrix(df, o.channel).astype(np.float64)
    tach = waveform_matrix(df, o.tach_channel).astype(np.float64)
    healthy = sig[0] if o.methods else None
    teeth = o.teeth if o.teeth is not None else 36    # the benchmark's grid: the paper's pinion
    ro = o.replace(teeth=teeth, tach_kind="signal")
    kw = {"healthy": healthy, "options": ro}
    idx = np.arange(len(sig))
    shards = [idx[k:k + per_shard] for k in range(0, len(sig), per_shard)]
    for x, t in zip(sig[:3], tach[:3], strict=True):   # warm-up (imports, FFT plans)
        record_features(x, fs, t, **kw)
        numpy_floor(x)
    numpy_floor_batch(sig[:3])

    def batch(rows):
        analyse_records(sig[rows], fs, list(tach[rows]), ro,
                        healthy=None if healthy is None else [healthy] * len(rows))

    def single(rows):
        for i in rows:
            record_features(sig[i], fs, tach[i], **kw)

    clear_plan_cache()
    out = {"batch": _cpu_per_record(batch, shards)}
    clear_plan_cache()
    out["features"] = _cpu_per_record(single, shards)
    out["floor"] = _cpu_per_record(lambda rows: [numpy_floor(sig[i]) for i in rows], shards)
    out["floor_batch"] = _cpu_per_record(lambda rows: numpy_floor_batch(sig[rows]), shards)
    return out


def read_times(dataset: Path, limit: int) -> float:
    """CPU seconds per record to read a shard's two waveform columns as ``gearcm features``'
    workers do (one row group, one thread) and to make them float64: the reading floor."""
    import pyarrow.parquet as pq

    from features.table import _list_rows

    c0, n = time.process_time(), 0
    for path in sorted((dataset / "parquet").glob("part-*.parquet")):
        pf = pq.ParquetFile(path)
        for rg in range(pf.num_row_groups):
            tbl = pf.read_row_group(rg, columns=["accel_y", "tach"], use_threads=False)
            n += len(_list_rows(tbl.column(0)))
            _list_rows(tbl.column(1))
        if n >= limit:
            break
    return (time.process_time() - c0) / n


#: What any reader of the dataset's waveforms must import: numpy and pyarrow's Parquet reader.
LEAST_MODULES = ("numpy", "pyarrow.parquet")


def startup_cpu(modules: tuple[str, ...] | None = None) -> float:
    """CPU seconds of one interpreter that imports ``modules``, by default what a ``gearcm
    features`` worker imports (the fork server pays it once for all workers)."""
    import resource

    if modules is None:
        from features.table import WORKER_MODULES as modules

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run([sys.executable, "-c", "import " + ", ".join(modules)], check=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


# -- bytecode --------------------------------------------------------------------------

PACKAGES = ("synth", "features", "learn")


def missing_bytecode() -> tuple[int, int]:
    """(modules without an up-to-date .pyc, modules) of gearcm's packages.  A wheel install
    has them (pip compiles); an editable checkout run with PYTHONDONTWRITEBYTECODE set never
    gets them, and then every process of a command compiles the modules it imports from
    source (~0.2 s of CPU in ``gearcm generate``'s command and fork server)."""
    from importlib.util import cache_from_source, find_spec

    missing = total = 0
    for name in PACKAGES:
        found = find_spec(name)
        if found is None or not found.submodule_search_locations:
            continue
        for src in Path(next(iter(found.submodule_search_locations))).rglob("*.py"):
            total += 1
            pyc = Path(cache_from_source(str(src)))
            if not pyc.is_file() or pyc.stat().st_mtime < src.stat().st_mtime:
                missing += 1
    return missing, total


def compile_bytecode() -> None:
    """Compile gearcm's packages to .pyc (what a wheel install holds), quietly."""
    import compileall
    from importlib.util import find_spec

    for name in PACKAGES:
        found = find_spec(name)
        if found is not None and found.submodule_search_locations:
            compileall.compile_dir(next(iter(found.submodule_search_locations)), quiet=2)


# -- main ----------------------------------------------------------------------------

def med(values):
    return statistics.median(values)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", type=int, default=1000)
    ap.add_argument("--rounds", type=int, default=3, help="interleaved rounds (medians)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--per-shard", type=int, default=50, help="records per shard")
    ap.add_argument("--skip", nargs="*", default=[],
                    choices=["floor", "realistic", "features", "run"])
    ap.add_argument("--compile-bytecode", action="store_true",
                    help="compile gearcm's modules to .pyc first (as a wheel install has them)")
    args = ap.parse_args()
    if args.compile_bytecode:
        compile_bytecode()
    print(f"cores: {os.cpu_count()}; workers: {args.workers}; load average before: "
          f"{os.getloadavg()[0]:.2f}; {args.rounds} interleaved rounds, medians")
    missing, total = missing_bytecode()
    if missing:
        print(f"note: {missing} of gearcm's {total} modules have no up-to-date .pyc"
              f"{' (PYTHONDONTWRITEBYTECODE is set)' if sys.flags.dont_write_bytecode else ''}"
              ": every process compiles those it imports from source; --compile-bytecode "
              "measures what a wheel install runs")
    res: dict[str, list] = {}

    def add(key, value):
        res.setdefault(key, []).append(value)

    with tempfile.TemporaryDirectory(prefix="gearcm-throughput-") as tmpdir:
        tmp = Path(tmpdir)
        spec = tmp / "spec.toml"
        spec.write_text(spec_text(args.records, args.per_shard))
        tiny = tmp / "tiny.toml"        # the command's fixed cost: 10 records, 2 shards
        tiny.write_text(SPEC.format(per=5, rpm=[800.0], torque=[6.0, 20.0]))
        shards = _requests(spec) if "floor" not in args.skip else None
        n = sum(len(s) for s in shards) if shards else args.records
        for k in range(args.rounds):
            out = tmp / f"ds{k}"
            g = run_command(["generate", str(spec), str(out), "--workers", str(args.workers),
                             "--no-progress"])
            add("gen_wall", g["wall"])
            add("gen_cpu", g["cpu"])
            add("gen_peak", g["peak"])
            out_bytes = g["json"]["parquet_bytes"] + g["json"]["mcap_bytes"]
            add("pq_bytes", g["json"]["parquet_bytes"])
            add("mcap_bytes", g["json"]["mcap_bytes"])
            if "floor" not in args.skip:
                f = floor_times(shards, out_bytes, tmp)
                for key, v in f.items():
                    add(f"floor_{key}", v)
                for key, v in writer_times(spec, tmp).items():
                    add(f"writer_{key}", v)
                fixed = run_command(["generate", str(tiny), str(tmp / f"tiny{k}"), "--workers",
                                     str(args.workers), "--no-progress"])
                add("fixed_wall", fixed["wall"])
                add("fixed_cpu", fixed["cpu"])
                shutil.rmtree(tmp / f"tiny{k}")
            if "realistic" not in args.skip:
                from synth.resources import RUN_SPEC, data_path

                rg = run_command(["generate", str(data_path(RUN_SPEC)), str(tmp / f"real{k}"),
                                  "--workers", str(args.workers), "--no-progress"])
                add("real_wall", rg["wall"])
                add("real_cpu", rg["cpu"])
                add("real_n", rg["json"]["scenarios"])
                shutil.rmtree(tmp / f"real{k}")
            if "features" not in args.skip:
                fo = tmp / f"feat{k}"
                fr = run_command(["features", str(out), str(fo), "--workers",
                                  str(args.workers), "--no-progress"])
                add("feat_wall", fr["wall"])
                add("feat_cpu", fr["cpu"])
                add("feat_peak", fr["peak"])
                ft = feature_times(out, min(n, 200), args.per_shard)
                for key, v in ft.items():
                    add(f"feat_{key}", v)
                add("feat_read", read_times(out, min(n, 200)))
                add("feat_startup", startup_cpu())
                add("feat_startup_least", startup_cpu(LEAST_MODULES))
            if "run" not in args.skip:
                r = run_command(["run", "--out", str(tmp / f"run{k}"), "--workers",
                                 str(args.workers)])
                add("run_wall", r["wall"])
                add("run_cpu", r["cpu"])
                add("run_stages", r["json"].get("times_s", {}))
                add("run_peak", r["peak"])
            shutil.rmtree(out)
    w = args.workers
    runs = ", ".join(f"{v:.2f}" for v in res["gen_wall"])
    gen_wall, gen_cpu = med(res["gen_wall"]), med(res["gen_cpu"])
    print(f"\n1. gearcm generate, {n} x 1 s @ 25.6 kHz, Parquet + MCAP, ideal, {w} workers")
    print(f"   wall {gen_wall:.2f} s (runs {runs}); CPU of the process tree {gen_cpu:.1f} s; "
          f"peak memory {med(res['gen_peak']) / 2**20:.0f} MiB (goal <= 1024)")
    pq_b, mc_b = med(res["pq_bytes"]), med(res["mcap_bytes"])
    print(f"   output per record: Parquet {pq_b / n / 1e3:.1f} kB, MCAP {mc_b / n / 1e3:.1f} kB "
          f"(MCAP / Parquet = {mc_b / pq_b:.2f}, goal <= 1.1)")
    if "floor" not in args.skip:
        part = {k: (med([v[0] for v in res[f"floor_{k}"]]), med([v[1] for v in
                                                                res[f"floor_{k}"]]))
                for k in ("hb", "zstd", "write", "sensor")}
        cpu_floor = sum(part[k][0] for k in ("hb", "zstd", "write"))
        wall_floor = sum(part[k][1] for k in ("hb", "zstd", "write")) / w
        raw = res["floor_raw_bytes"][0][0]
        print(f"   floor (same records, this machine, this round): harmonic balance "
              f"{part['hb'][0]:.2f} s CPU ({1e3 * part['hb'][0] / n:.2f} ms/record); zstd of "
              f"the waveforms for both writers {part['zstd'][0]:.2f} s CPU "
              f"({2 * raw / part['zstd'][1] / 1e6:.0f} MB/s); write + fsync of "
              f"{(pq_b + mc_b) / 1e6:.0f} MB {part['write'][1]:.2f} s wall")
        print(f"   floor on {w} workers: {wall_floor:.2f} s wall, {cpu_floor:.2f} s CPU; not in "
              f"it: the TVMS (40 tooth states) and the sensor step "
              f"({1e3 * part['sensor'][0] / n:.2f} ms/record CPU)")
        wall_ratio = med([g / (sum(res[f"floor_{k}"][i][1] for k in ("hb", "zstd", "write"))
                               / w) for i, g in enumerate(res["gen_wall"])])
        cpu_ratio = med([g / sum(res[f"floor_{k}"][i][0] for k in ("hb", "zstd", "write"))
                         for i, g in enumerate(res["gen_cpu"])])
        print(f"   generate / floor: wall x{wall_ratio:.2f}, CPU x{cpu_ratio:.2f} (goal: within "
              f"x2; per round, median)")
        wr = {k: med(res[f"writer_{k}"]) for k in ("parquet", "parquet_zstd", "mcap",
                                                    "mcap_zstd")}
        pq_extra, mc_extra = wr["parquet"] - wr["parquet_zstd"], wr["mcap"] - wr["mcap_zstd"]
        sensor = part["sensor"][0] / n
        fixed_wall, fixed_cpu = med(res["fixed_wall"]), med(res["fixed_cpu"])
        extra = n * (sensor + pq_extra + mc_extra) / w
        print(f"   not in the floor, per record (CPU, this process): the sensor step "
              f"{1e3 * sensor:.2f} ms; Parquet {1e3 * wr['parquet']:.2f} ms, "
              f"{1e3 * pq_extra:.2f} ms beyond its zstd; MCAP {1e3 * wr['mcap']:.2f} ms, "
              f"{1e3 * mc_extra:.2f} ms beyond its zstd; together {extra:.2f} s wall on {w} "
              f"workers")
        print(f"   the command's fixed cost (gearcm generate of 10 records, 2 shards): "
              f"{fixed_wall:.2f} s wall, {fixed_cpu:.2f} s CPU of the tree; floor + these: "
              f"{wall_floor + extra + fixed_wall:.2f} s wall against the command's "
              f"{gen_wall:.2f} s (the rest: the TVMS, message and table building the "
              f"writers' figures include, first calls, the last shard's wait)")
    print(f"   goal <= 8 s wall: {'met' if gen_wall <= 8 else 'NOT met'} on this machine now")
    if "realistic" not in args.skip:
        rn = res["real_n"][0]
        runs = ", ".join(f"{v:.1f}" for v in res["real_wall"])
        print(f"\n1b. gearcm generate of gearcm run's dataset ({rn} realistic records, {w} "
              f"workers): wall {med(res['real_wall']):.1f} s (runs {runs}); CPU of the process "
              f"tree {med(res['real_cpu']):.1f} s = {1e3 * med(res['real_cpu']) / rn:.0f} "
              "ms/record")
    if "features" not in args.skip:
        fw = med(res["feat_wall"])
        print(f"\n2. gearcm features on those {n} records, {w} workers: {fw:.2f} s wall = "
              f"{n / fw:.0f} records/s (goal >= 1500); CPU of the process tree "
              f"{med(res['feat_cpu']):.1f} s = {1e3 * med(res['feat_cpu']) / n:.1f} ms/record "
              f"(wall on {w} idle cores would be about CPU / {w}); peak "
              f"{med(res['feat_peak']) / 2**20:.0f} MiB")
        fb, fr = med(res["feat_batch"]), med(res["feat_features"])
        ff, fv = med(res["feat_floor"]), med(res["feat_floor_batch"])
        print(f"   in process (CPU per record, {min(n, 200)} records, {args.per_shard} at a "
              f"time): analyse_records (what the command runs) {1e3 * fb:.3f} ms; numpy floor "
              f"(statistics + one rFFT) per record {1e3 * ff:.3f} ms -> x{fb / ff:.2f} (goal <= "
              f"1.3)")
        print(f"   against the floor vectorised over the shard ({1e3 * fv:.3f} ms): "
              f"x{fb / fv:.2f}; record_features record by record {1e3 * fr:.3f} ms "
              f"(x{fr / ff:.2f} the per-record floor)")
        rd, su = med(res["feat_read"]), med(res["feat_startup"])
        least = med(res["feat_startup_least"])
        ceiling = n / (su + n * (rd + ff) / w)
        print(f"   the command's floor: reading a record's two waveforms as float64 "
              f"{1e3 * rd:.3f} ms + the numpy floor {1e3 * ff:.3f} ms per record on {w} "
              f"workers, after one interpreter's start-up with the workers' imports "
              f"({su:.2f} s CPU): at most {ceiling:.0f} records/s for {n} records (the "
              f"command: x{ceiling / (n / fw):.1f} below; with its analysis instead of "
              f"the floor: {n / (su + n * (rd + fb) / w):.0f} records/s)")
        # the same bound for any implementation: the least start-up a reader must pay
        # (numpy and pyarrow's Parquet reader), and the analysis per record it leaves for
        # the goal of 1500 records/s
        budget = (n / 1500.0 - least) * w / n - rd
        print(f"   for any implementation (its start-up at least an interpreter with "
              f"{' + '.join(LEAST_MODULES)}, {least:.2f} s CPU): at most "
              f"{n / (least + n * (rd + ff) / w):.0f} records/s with the numpy floor; 1500 "
              f"records/s leaves {1e3 * budget:.3f} ms per record for the analysis "
              f"(x{budget / ff:.2f} the numpy floor; this one: {1e3 * fb:.3f} ms)")
    if "run" not in args.skip:
        runs = ", ".join(f"{v:.1f}" for v in res["run_wall"])
        print(f"\n3. gearcm run (defaults, {w} workers): {med(res['run_wall']):.1f} s wall "
              f"(runs {runs}; goal <= 60); CPU of the process tree {med(res['run_cpu']):.1f} s; "
              f"peak {med(res['run_peak']) / 2**20:.0f} MiB")
        stages = res["run_stages"][0].keys()
        print("   stages (wall, median): " + ", ".join(
            f"{k.removesuffix('_s')} {med([st[k] for st in res['run_stages']]):.1f} s"
            for k in stages))
    print(f"\nload average after: {os.getloadavg()[0]:.2f}.  Absolute times are this "
          "machine's now; remeasure them on a quiet machine (the ratios travel better).")

if __name__ == "__main__":
    main()
