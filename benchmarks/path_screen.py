"""Screen path-cancelled residual readings as inputs of the pipeline (issue #18).

``benchmarks/machine_spread.py`` finds that within one mesh-harmonic band the crack's
residual energy above its noise, X_h = R_h − N_h, spreads over the machines by about as
much as the band's healthy energy B_h does (the housing's gain at that band), and that
their ratio X_h / B_h spreads far less.  This script adds candidate readings of those
per-band ratios (:data:`CANDIDATES`) to the pipeline's ``resid-snr`` inputs and scores
them with the run's own table, baseline, folds and recipe (``learn.commands.evaluate.
shift_files``, no detectability map): the columns are computed from the same per-band
sums the noise-referenced features read (:func:`learn.baseline.residual_bands`, captured
from :meth:`learn.baseline.HealthyBaseline.reference` itself), appended to its output and
kept by the ``resid-snr`` design (``b_*``).  ``--candidates none`` scores the run as it is
(the same figures as ``gearcm run``'s report: a check of this script).

    python benchmarks/path_screen.py OUT [OUT ...] [--candidates none ratio_ls ...]
        [--seed K [K ...]] [--json F]

``--seed K`` refits the report's forests (and draws its bootstrap) with seed K instead of
``gearcm run``'s 0: how far a candidate's difference is the forests' own draw.  With several
seeds (``--seed 0 1 2``) every table and candidate is scored with each, and the last lines
give each candidate's paired differences against the first candidate named, each table's
difference the mean over the forest seeds, as mean [min, max] over the tables: a screen
that judges a variant on more than one forest draw (``swap_ratio`` is today's default
``resid-path``, so ``--candidates swap_ratio CANDIDATE ...`` screens against it).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
import warnings
from pathlib import Path

import numpy as np

SPLITS = ("speed", "load", "angle", "machine", "quality", "transfer-path")


def _bands_of(calls: list[tuple]) -> dict[str, np.ndarray]:
    import learn.baseline as lb

    out: dict[str, list] = {k: [] for k in ("R", "B", "N", "c", "M")}
    for average, baseline, teeth, noise, lines, ratio in calls:
        for k, v in zip("RBNc", lb.residual_bands(average, baseline, teeth, noise, lines,
                                                 ratio), strict=True):
            out[k].append(v)
        h = out["R"][-1].size
        orders = teeth * np.arange(1, h + 1)
        spec = np.fft.rfft(baseline)[orders]
        if lines is not None:   # the baseline's lines taken off its mesh orders
            bl = np.asarray(lines[1])
            spec = spec - np.where(orders < bl.size, bl[np.minimum(orders, bl.size - 1)], 0)
        out["M"].append(np.abs(spec) ** 2)
    return {k: np.array(v) for k, v in out.items()}


def _twin_betas(b: dict) -> np.ndarray:
    from learn.baseline import _twin_profile

    h = b["R"].shape[1]
    return np.array([_twin_profile(v, h)[1] for v in b["twin"]])


def twin_scale(b: dict, template: str) -> np.ndarray:
    """The least-squares scale of X_h on the twin's crack spread β^dyn_h (learn.twin, the
    reference crack) times the baseline's ``template`` ("B": band energy, "M": mesh-order
    power), bands weighted by their noise variance N_h² / c_h."""
    R, N, c = b["R"], b["N"], b["c"]
    q = _twin_betas(b) * b[template]
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where((N > 0) & (c > 0), q * c / N ** 2, 0.0)
        return np.sum(w * (R - N), axis=1) / np.sum(w * q, axis=1)


def ratio_ls(b: dict) -> np.ndarray:
    """Σ_h (B_h c_h / N_h²) X_h / Σ_h B_h² c_h / N_h²: the least-squares scale of the bands'
    excess X_h on the template B_h, each band weighted by its noise variance N_h² / c_h."""
    R, B, N, c = b["R"], b["B"], b["N"], b["c"]
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where((N > 0) & (c > 0), B * c / N ** 2, 0.0)
        return np.sum(w * (R - N), axis=1) / np.sum(w * B, axis=1)


def ratio_sum(b: dict) -> np.ndarray:
    """Σ_h X_h / Σ_h B_h: the mesh band's excess over the baseline's energy (the band
    energies' own weights)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.sum(b["R"] - b["N"], axis=1) / np.sum(b["B"], axis=1)


def _per_band(b: dict, min_snr: float) -> tuple[np.ndarray, np.ndarray]:
    X = b["R"] - b["N"]
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = X / b["B"]
    return rho, (X > min_snr * b["N"]) & (b["B"] > 0)


def ratio_median(b: dict, min_snr: float = 3.0) -> np.ndarray:
    """The median of ρ_h = X_h / B_h over the bands whose excess is ``min_snr`` times their
    noise (each such band one vote, whatever the path passes of it); 0 where none is."""
    rho, ok = _per_band(b, min_snr)
    return np.array([np.median(r[k]) if k.any() else 0.0 for r, k in zip(rho, ok,
                                                                          strict=True)])


def ratio_max(b: dict, min_snr: float = 3.0) -> np.ndarray:
    """The largest ρ_h over the bands of :func:`ratio_median`; 0 where none is."""
    rho, ok = _per_band(b, min_snr)
    return np.array([np.max(r[k]) if k.any() else 0.0 for r, k in zip(rho, ok, strict=True)])


def twin_median(b: dict, min_snr: float = 3.0) -> np.ndarray:
    """The median over the bands of :func:`ratio_median` (excess above ``min_snr`` times the
    noise) of ρ_h / β^dyn_h, each band's ratio over the twin's crack spread there: a reading
    of the twin's template that one band off (a machine's own mesh factor there) does not
    move, where the least squares of :func:`twin_scale` follows it; 0 where no band votes."""
    rho, ok = _per_band(b, min_snr)
    beta = _twin_betas(b)
    ok = ok & (beta > 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        g = rho / beta
    return np.array([np.median(r[k]) if k.any() else 0.0 for r, k in zip(g, ok, strict=True)])


def ratio_best(b: dict) -> np.ndarray:
    """ρ_h of the band whose excess stands out most from its noise (largest X_h / N_h): the
    one band where the ratio is measured best; 0 where no band's excess is positive."""
    X, N, B = b["R"] - b["N"], b["N"], b["B"]
    with np.errstate(divide="ignore", invalid="ignore"):
        snr = np.where((N > 0) & (B > 0), X / N, -np.inf)
        rho = X / B
    k = np.argmax(snr, axis=1)
    at = np.arange(len(k))
    return np.where(snr[at, k] > 0, rho[at, k], 0.0)


def ratio_bands(b: dict, bands: int = 10) -> dict[str, np.ndarray]:
    """ρ_h = X_h / B_h of the first ``bands`` mesh-harmonic bands, one column each."""
    with np.errstate(divide="ignore", invalid="ignore"):
        rho = (b["R"] - b["N"]) / b["B"]
    return {f"b_ratio_band{h + 1}": rho[:, h] for h in range(min(bands, rho.shape[1]))}


CANDIDATES = {
    "ratio_ls": lambda b: {"b_resid_path_ls": ratio_ls(b)},
    "ratio_sum": lambda b: {"b_ratio_sum": ratio_sum(b)},
    "ratio_median": lambda b: {"b_resid_path_median": ratio_median(b)},
    "ratio_max": lambda b: {"b_resid_path_max": ratio_max(b)},
    "ratio_robust": lambda b: {"b_resid_path_median": ratio_median(b),
                               "b_resid_path_max": ratio_max(b), "b_resid_path_ls": ratio_ls(b)},
    "ratio_bands": ratio_bands,
    "twin_B": lambda b: {"b_twin_B": twin_scale(b, "B")},
    "twin_M": lambda b: {"b_twin_M": twin_scale(b, "M")},
}
CANDIDATES["ratio_twin"] = lambda b: {**CANDIDATES["ratio_robust"](b), **CANDIDATES["twin_B"](b)}
CANDIDATES["swap_twin"] = CANDIDATES["twin_B"]
CANDIDATES["swap_ratio_twin"] = CANDIDATES["ratio_twin"]
#: ``swap_ratio`` is the feature set ``resid-path`` (learn.baseline.path_referenced, the same
#: columns in the same order: ``gearcm run --feature-set resid-path`` gives its figures).
CANDIDATES["swap_ratio"] = CANDIDATES["ratio_robust"]
#: The same two with the twin's crack change over its healthy harmonic at the record's own
#: load (learn.twin.add_twin_columns ``reference="healthy"``) instead of its load slope.
CANDIDATES["twin_B_own"] = CANDIDATES["twin_B"]
CANDIDATES["swap_ratio_best"] = lambda b: {**CANDIDATES["ratio_robust"](b),
                                           "b_ratio_best": ratio_best(b)}
CANDIDATES["swap_ratio_twin_own"] = CANDIDATES["ratio_twin"]
#: Candidates that read the table's twin profile (learn.twin.add_twin_columns), and the
#: reference of the twin's profile each reads (the others: ``slope``).
CANDIDATES["swap_ratio_twin_median"] = lambda b: {**CANDIDATES["ratio_twin"](b),
                                                  "b_twin_median": twin_median(b)}
NEEDS_TWIN = ("twin_B", "twin_M", "ratio_twin", "swap_twin", "swap_ratio_twin", "twin_B_own",
              "swap_ratio_twin_own", "swap_ratio_twin_median")
TWIN_REFERENCE = {"twin_B_own": "healthy", "swap_ratio_twin_own": "healthy"}
#: The path-weighted columns a ``swap_*`` candidate takes out of the design (their bands
#: weighted by the machine's own baseline energy: benchmarks/machine_spread.py).
PATH_WEIGHTED = ("b_resid_energy", "b_resid_band_energy", "b_resid_band_snr")


class Patch:
    """While active, :meth:`HealthyBaseline.reference` with ``noise`` appends the columns
    of one candidate and :meth:`HealthyBaseline.feature_names` names them."""

    def __init__(self, make, drop: tuple[str, ...] = ()):
        import learn.baseline as lb

        self.lb, self.make, self.drop = lb, make, drop
        self.orig_ref = lb.HealthyBaseline.reference
        self.orig_names = lb.HealthyBaseline.feature_names
        self.names: list[str] = []

    def __enter__(self):
        lb, patch = self.lb, self

        def feature_names(hb, **kw):
            names = patch.orig_names(hb, **kw)
            if not kw.get("noise"):
                return names
            return [n for n in names if n not in patch.drop] + patch.names

        def reference(hb, table, **kw):
            calls = []
            original = lb.residual_bands

            def spy(*args):
                calls.append(args)
                return original(*args)

            # the noise features' bands, one call a record (the screened sets read no
            # stiffness or twin feature, whose functions would call it again)
            lb.residual_bands = spy
            lb.HealthyBaseline.feature_names = patch.orig_names
            try:
                out = patch.orig_ref(hb, table, **kw)
            finally:
                lb.residual_bands = original
                lb.HealthyBaseline.feature_names = feature_names
            if kw.get("noise") and calls:
                bands = _bands_of(calls)
                if lb.TWIN_COLUMN in table.columns:
                    bands["twin"] = table[lb.TWIN_COLUMN].tolist()
                cols = patch.make(bands)
                patch.names = list(cols)
                for k, v in cols.items():
                    out[k] = v
            return out

        # the names a design asks for before any reference call (unfitted_model)
        patch.names = list(self.make({**{k: np.ones((1, 20)) for k in "RBNcM"},
                                      "twin": [np.ones(40)]}))
        lb.HealthyBaseline.reference = reference
        lb.HealthyBaseline.feature_names = feature_names
        return self

    def __exit__(self, *exc):
        self.lb.HealthyBaseline.reference = self.orig_ref
        self.lb.HealthyBaseline.feature_names = self.orig_names


def score(folder: Path, candidate: str, workers: int | None, spec: Path | None = None,
          seed: int = 0) -> dict:
    from contextlib import nullcontext

    from learn.baseline import split_baseline
    from learn.commands.evaluate import shift_files
    from learn.commands.run import BASELINE_SELECT, headline
    from learn.data import read_feature_table
    from learn.models import train

    t0 = time.process_time()
    table = read_feature_table(folder / "features")
    if candidate in NEEDS_TWIN:
        from learn.twin import TwinDescription, add_twin_columns
        from synth.dataset.spec import load_spec

        if spec is None:
            raise SystemExit(f"{candidate} needs --spec (the twin of the run's gearbox)")
        base, _ = split_baseline(table, BASELINE_SELECT)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            table = add_twin_columns(table, base, TwinDescription.from_spec(load_spec(spec)),
                                     reference=TWIN_REFERENCE.get(candidate, "slope"))
    ctx = nullcontext() if candidate == "none" else Patch(
        CANDIDATES[candidate], PATH_WEIGHTED if candidate.startswith("swap") else ())
    with ctx, warnings.catch_warnings():
        warnings.simplefilter("ignore")
        baseline, scored = split_baseline(table, BASELINE_SELECT)
        model = train(scored, kind="rf-balanced", search=False, mode="baseline",
                      baseline=baseline, feature_set="resid-snr")
        with tempfile.TemporaryDirectory() as tmp:
            report = shift_files(model, table, Path(tmp), detectability=False,
                                 baseline_select=BASELINE_SELECT, say=lambda m: None,
                                 workers=workers, seed=seed)
    head = headline(report)
    out = {s: head[s]["macro_f1"] for s in SPLITS if s in head and "macro_f1" in head[s]}
    out["pooled"] = head["pooled"]["macro_f1"]
    out["auc_20pct"] = head["pooled"]["auc_20pct"]
    out["design"] = len(model.feature_names)
    out["cpu_s"] = time.process_time() - t0
    return out


def _line(r: dict) -> str:
    return "  ".join(f"{k} {v:.3f}" if isinstance(v, float) else f"{k} {v}"
                     for k, v in r.items())


def forest_mean(by_seed: dict[int, dict]) -> dict:
    """The figures of one table and candidate averaged over the forest seeds scored."""
    keys = [k for k in next(iter(by_seed.values())) if k in (*SPLITS, "pooled", "auc_20pct")]
    return {k: float(np.mean([r[k] for r in by_seed.values()])) for k in keys}


def paired(result: dict, first: str) -> dict[str, dict[str, list[float]]]:
    """Per candidate other than ``first``: per split the paired differences against
    ``first`` of each table, each the mean over the forest seeds scored."""
    out: dict[str, dict[str, list[float]]] = {}
    for cands in result.values():
        ref = cands[first]["forest_mean"]
        for cand, r in cands.items():
            if cand == first:
                continue
            for k, v in r["forest_mean"].items():
                out.setdefault(cand, {}).setdefault(k, []).append(v - ref[k])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("folders", type=Path, nargs="+", help="gearcm run output folders")
    ap.add_argument("--candidates", nargs="+", default=["none", *CANDIDATES],
                    choices=["none", *CANDIDATES])
    ap.add_argument("--workers", type=int, default=1,
                    help="processes (1: the candidates' columns are made in this one)")
    ap.add_argument("--spec", type=Path, nargs="+",
                    help="the runs' specs, one per folder (twin candidates)")
    ap.add_argument("--seed", type=int, nargs="+", default=[0],
                    help="the report's forests' and bootstrap's seeds (gearcm run: 0); "
                         "with several, each table and candidate is scored with each and "
                         "the differences against the first candidate are their means")
    ap.add_argument("--json", type=Path)
    args = ap.parse_args()
    result: dict = {}
    specs = args.spec or [None] * len(args.folders)
    for folder, spec in zip(args.folders, specs, strict=True):
        for cand in args.candidates:
            by_seed = {}
            for seed in args.seed:
                r = score(folder, cand, args.workers, spec, seed)
                by_seed[seed] = r
                tag = f" seed {seed}" if len(args.seed) > 1 else ""
                print(f"{folder} {cand}{tag}: {_line(r)}", flush=True)
            mean = forest_mean(by_seed)
            if len(args.seed) > 1:
                print(f"{folder} {cand} mean of {len(args.seed)} forest seeds: {_line(mean)}",
                      flush=True)
            result.setdefault(str(folder), {})[cand] = {
                "by_seed": {str(k): v for k, v in by_seed.items()}, "forest_mean": mean}
            if args.json:
                args.json.write_text(json.dumps(result, indent=1))
    if len(args.candidates) > 1:
        first = args.candidates[0]
        print(f"paired against {first}, each table's difference the mean over forest seeds "
              f"{' '.join(map(str, args.seed))}; mean [min, max] over the {len(result)} tables:")
        for cand, diffs in paired(result, first).items():
            print(f"  {cand}: " + "  ".join(
                f"{k} {np.mean(v):+.3f} [{min(v):+.3f}, {max(v):+.3f}]"
                for k, v in diffs.items()), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
