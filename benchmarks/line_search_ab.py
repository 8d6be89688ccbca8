"""The side-by-side harness of the line-search experiments (``line_fit_newton.py``,
``line_search_numba.py``): the records of a dataset folder, the search run with one
piece of :mod:`features.order` replaced, and the two searches' lines compared.

Not a benchmark of its own: the two scripts import it (``python benchmarks/SCRIPT.py``
puts this folder on the path).
"""
from __future__ import annotations

import statistics
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

import features.batch as fb
import features.order as fo

#: Records that :func:`features.batch.analyse_records` takes together (as the command does).
GROUP = 50


def read_records(folder: Path, limit: int):
    """(signals, fs, tachs, options) of the first ``limit`` records of a dataset folder."""
    from features.table import FeatureOptions
    from synth.dataset.readers import read_parquet, waveform_matrix

    df = read_parquet(folder).head(limit)
    o = FeatureOptions()
    rows = [df.iloc[[i]] for i in range(len(df))]      # record by record: any lengths
    sig = [waveform_matrix(row, o.channel)[0].astype(np.float64) for row in rows]
    tach = [waveform_matrix(row, o.tach_channel)[0].astype(np.float64) for row in rows]
    teeth = (df["pinion_teeth"].astype(int).tolist() if "pinion_teeth" in df.columns
             else [36] * len(df))
    opts = [o.replace(teeth=z, tach_kind="signal") for z in teeth]
    return sig, df["fs_hz"].astype(float).tolist(), tach, opts


def search_with(records, piece: str, replacement: Callable) -> tuple[list, float]:
    """Per record (positions, amplitudes, pinned, noise, leak) of the line search with
    ``features.order.<piece>`` replaced by ``replacement``, and the search's CPU [s]
    (the time inside ``band_noise_and_leak_batch``)."""
    found: list = []
    cpu = [0.0]
    find, batch, saved = fo._find_lines_batch, fb.band_noise_and_leak_batch, \
        getattr(fo, piece)

    def find_lines(*args):
        out = find(*args)
        found.extend((p, a, q) for p, a, _, q in out)
        return out

    def timed(*args, **kwargs):
        c0 = time.process_time()
        try:
            return batch(*args, **kwargs)
        finally:
            cpu[0] += time.process_time() - c0

    setattr(fo, piece, replacement)
    fo._find_lines_batch, fb.band_noise_and_leak_batch = find_lines, timed
    try:
        fb.clear_plan_cache()
        sig, fs, tach, opts = records
        res = []
        for k in range(0, len(sig), GROUP):
            res += fb.analyse_records(sig[k:k + GROUP], fs[k:k + GROUP], tach[k:k + GROUP],
                                      opts[k:k + GROUP])
    finally:
        setattr(fo, piece, saved)
        fo._find_lines_batch, fb.band_noise_and_leak_batch = find, batch
    return [(p, a, q, r.order_noise, r.order_leak)
            for (p, a, q), r in zip(found, res, strict=True)], cpu[0]


def compare(folder: Path, limit: int, rounds: int, piece: str,
            searches: dict[str, Callable]) -> dict:
    """The two ``searches`` (name -> replacement of ``piece``; the first the reference) on
    the records of a dataset folder, in interleaved rounds: their CPU per record (medians,
    by name) and the largest differences of the second's lines from the first's."""
    records = read_records(folder, limit)
    (ref_name, _), (new_name, _) = searches.items()
    cpu: dict[str, list] = {name: [] for name in searches}
    rows: dict[str, list] = {}
    for k in range(rounds):
        for name in (searches if k % 2 == 0 else reversed(list(searches))):
            rows[name], c = search_with(records, piece, searches[name])
            cpu[name].append(c / len(rows[name]))
    out = {"records": len(rows[ref_name]), "lines": 0, "same_lines": 0, "same_pinned": 0,
           "pos": 0.0, "amp": 0.0, "noise": 0.0, "leak": 0.0,
           **{k: statistics.median(v) for k, v in cpu.items()}}
    for (p0, a0, q0, n0, l0), (p1, a1, q1, n1, l1) in zip(rows[ref_name], rows[new_name],
                                                          strict=True):
        out["lines"] += p0.size
        same = p0.size == p1.size
        out["same_lines"] += same
        out["same_pinned"] += np.array_equal(q0, q1)
        if same and p0.size:
            out["pos"] = max(out["pos"], float(np.abs(p1 - p0).max()))
            out["amp"] = max(out["amp"], float((np.abs(a1 - a0) / np.abs(a0)).max()))
        if n0 is not None:
            out["noise"] = max(out["noise"], float(np.abs(n1 - n0).max())
                               / max(float(np.abs(n0).max()), 1e-300))
            out["leak"] = max(out["leak"], float(np.abs(l1 - l0).max())
                              / max(float(np.abs(l0).max()), 1e-300))
    return out
