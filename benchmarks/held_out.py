"""Held-out test of the model ``gearcm run`` saves, at conditions the run never saw (issue #18).

The issue's acceptance ends with "a hidden held-out test like the one above is run again
when this is resolved": records at conditions absent from ``data/run_spec.toml``, scored
with ``gearcm evaluate MODEL F --split none`` on ``OUT/model.skops``.  This is our own
version of it.  The sets (``benchmarks/held_out.toml``) are the run's spec with only the
named parameters replaced: speeds and loads between the training ones, speeds 12-13 %
outside the range (700 / 1700 rpm), loads outside it (4 / 16 N m), crack angles 10 / 30°,
SNR 15 / 25 dB, the straight and the parabolic limiting line; and all of them pooled.

Each set is generated twice (``gearcm generate`` + ``gearcm features --no-methods``, as
the run does; cached under ``--work``, resumable):

- ``own``: the run spec's dataset seed, so the machines are the run's m0 / m1 / m2 (their
  gear errors, transfer path, sensor, shafts and tones are drawn from the dataset seed and
  the machine index, :func:`synth.realism.machine_seed`) and only the records are new;
- ``new``: another seed (``[seeds] new``), three machines the model never saw.

A baseline-mode model compares a record with its machine's healthy baseline.  As
``gearcm evaluate --split none`` does, the baseline is commissioned from the held-out set
itself (one healthy record per machine and operating point, never scored;
``--baseline-select one``), which for new machines is the only baseline there is.  For the
own machines the script also scores every record against the run's own baseline
(``own, run's baseline``: commissioned at the training operating points only, the
nearest one matched, as ``gearcm predict --baseline`` would; skipped for the SNR and
1700 rpm sets, whose records' SNR or sampling rate no baseline record shares).

Per set: macro-F1 with its 95 % group-bootstrap interval (groups: machine x operating
point), a plain RandomForest trained on the run's records beside it, AUC healthy vs 20 %
of the model's crack probability 1 − P(0 %) and of the detection statistic
``b_resid_band_snr`` (trained on nothing), the statistic's median on healthy records (≈ 1
at any condition when the baseline is at the record's operating point), the share of
records the model flags out of its envelope (and for its features alone, a speed or load
outside the training's aside), macro-F1 per value of the set's conditions
and the most confused classes.  The commissioned-here scores are checked against
:func:`learn.evaluate.evaluate` (what ``gearcm evaluate --split none`` runs)::

    gearcm run --out OUT
    python benchmarks/held_out.py OUT            # 1008 records x 2 draws of machines
    python benchmarks/held_out.py OUT --quick    # one operating point a set (a smoke test)

``--spec`` names the spec the run was made with (default the shipped run spec; it must
be the one ``OUT/dataset`` was generated from); ``--json FILE`` writes every figure.
"""

from __future__ import annotations

import argparse
import copy
import json
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pandas as pd

HERE = Path(__file__).resolve().parent
SETS = HERE / "held_out.toml"
#: Parameters a held-out set may replace (the spec's [parameters] keys).
SET_KEYS = ("crack_level_pct", "crack_angle_deg", "limiting_line", "rpm", "torque_nm",
            "snr_db", "duration_s", "fs_hz")
LEVEL_20 = 20.0
#: Why a set is not scored by a model of the twin features (learn.twin).
TWIN_ONE_LOAD = "the twin features need a baseline at two loads or more at each speed"


# ------------------------------------------------------------------------------------------
# the sets' specs


def read_sets(path: Path = SETS, *, quick: bool = False) -> tuple[dict, list[dict]]:
    """(seeds, sets) of a held-out file; with ``quick`` each set's ``quick`` parameters."""
    raw = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    sets = []
    for s in raw.get("set", []):
        params = {k: v for k, v in s.items() if k in SET_KEYS}
        unknown = set(s) - set(SET_KEYS) - {"name", "what", "quick"}
        if unknown:
            raise ValueError(f"{path}: set {s.get('name')!r}: unknown keys {sorted(unknown)}")
        if quick:
            params = {**params, **s.get("quick", {})}
        sets.append({"name": s["name"], "what": s.get("what", ""), "parameters": params})
    return raw.get("seeds", {}), sets


def set_spec(base: dict, parameters: dict, *, name: str, seed: int) -> dict:
    """The raw spec of one held-out set: ``base`` (a parsed spec TOML) with ``parameters``
    replaced, the dataset named ``name`` and seeded ``seed``; nothing else changes."""
    raw = copy.deepcopy(base)
    raw.setdefault("parameters", {}).update(copy.deepcopy(parameters))
    raw["dataset"] = {**raw.get("dataset", {}), "name": name, "seed": int(seed)}
    return raw


def machine_draws(base: dict, seeds: dict) -> dict[str, int]:
    """Dataset seed of each draw of the machines: ``own`` (the run's) and ``new``."""
    own = int(base["dataset"]["seed"])
    new = int(seeds.get("new", own + 1))
    if new == own:
        raise ValueError("[seeds] new must differ from the run spec's seed")
    return {"own": own, "new": new}


def check_run_spec(base: dict, base_dir: Path, run: Path) -> None:
    """Refuse a run folder generated from another spec than ``base`` (its held-out sets would
    differ from its training set in more than the named conditions)."""
    from synth.dataset.spec import parse_spec

    manifest = json.loads((run / "dataset" / "manifest.json").read_text(encoding="utf-8"))
    if manifest.get("spec") != parse_spec(base, base_dir).config:
        raise SystemExit(f"{run}/dataset was not generated from this spec: give the run's "
                         "spec with --spec")


# ------------------------------------------------------------------------------------------
# records


def feature_table(raw: dict, base_dir: Path, work: Path, workers: int | None) -> pd.DataFrame:
    """Generate the set (``work/dataset``) and its feature table (``work/features``) as
    ``gearcm run`` does (features without the paper's methods 1 / 2); both resumable."""
    from features.table import FeatureOptions, extract_features
    from learn.data import read_feature_table
    from synth.dataset.execute import generate
    from synth.dataset.spec import parse_spec

    spec = parse_spec(raw, base_dir)
    generate(spec, work / "dataset", workers=workers)
    extract_features(work / "dataset", work / "features",
                     options=FeatureOptions(methods=False), workers=workers)
    return read_feature_table(work / "features")


# ------------------------------------------------------------------------------------------
# scores


def _groups(table: pd.DataFrame, prefix: str = "") -> np.ndarray:
    """Bootstrap groups: machine x operating point (the records of one share its baseline
    record and its machine; a set at two operating points would give two groups alone)."""
    g = table["split_group"].astype(str) if "split_group" in table.columns else \
        table["rpm"].astype(str) + "|" + table["torque_nm"].astype(str)
    if "machine_id" in table.columns:
        g = table["machine_id"].astype(str) + "|" + g
    return (prefix + g).to_numpy()


def with_twin(model, table: pd.DataFrame, baseline: pd.DataFrame | None, raw: dict,
              base_dir: Path) -> pd.DataFrame | None:
    """``table`` with each record's twin profile (:func:`learn.twin.add_twin_columns`, the
    set's gearbox, the loads of ``baseline`` or, for None, of the baseline commissioned from
    the table) when the model reads the twin features (``gearcm run --feature-set
    resid-snr-twin`` or ``resid-path-twin``; the model's twin reference, ``--twin-reference``);
    else ``table`` itself.  None where the baseline has one load at some speed and the
    model's twin features need two (:func:`learn.twin.needs_two_loads`)."""
    if not getattr(model, "reads_twin", False):
        return table
    from dataclasses import replace

    from learn.baseline import split_baseline
    from learn.twin import TwinDescription, add_twin_columns, needs_two_loads, one_load_points
    from synth.dataset.spec import parse_spec

    if baseline is None:
        baseline, _ = split_baseline(table, "one")
    stored = model.twin_description
    desc = TwinDescription.from_spec(parse_spec(raw, base_dir))
    if stored is not None:
        desc = replace(desc, reference=stored.reference)
    if needs_two_loads(desc, model.reads_twin_residual) and one_load_points(table, baseline):
        return None
    return add_twin_columns(table, baseline, desc)


def predictions(model, plain, table: pd.DataFrame, baseline: pd.DataFrame | None) -> dict:
    """The model's and the plain RandomForest's predictions on a held-out table.

    ``baseline``: the healthy records to reference against (None: commissioned from the
    table, one per machine and operating point, and those records not scored)."""
    from learn.baseline import HealthyBaseline, split_baseline
    from learn.data import severity_target
    from learn.shift import detection_statistic

    if baseline is None:
        baseline, scored = split_baseline(table, "one")
    else:
        scored = table
    hb = HealthyBaseline.from_table(baseline, model.feature_names)
    proba = model.predict_proba(scored, hb)
    env = model.out_of_envelope(scored, hb)
    return {"table": scored, "level": severity_target(scored),
            "cls": model.predict_class(scored, hb), "proba": proba,
            "plain": plain.predict_class(scored),
            "out_of_envelope": env["out_of_envelope"].to_numpy(dtype=bool),
            # the flag for the features alone (a speed / load outside the training's aside)
            "features_flag": env["features_outside"].to_numpy(dtype=float) > getattr(
                getattr(model, "envelope", None), "max_outside", 1.0),
            "statistic": detection_statistic(scored, baseline), "n_baseline": len(baseline)}


def scores(pred: dict, bins, groups: np.ndarray, by: tuple[str, ...] = ()) -> dict:
    """Macro-F1 [95 %], plain RF, AUCs 0 vs 20 %, the statistic's healthy median, the
    envelope share, per-value macro-F1 of the columns ``by`` and the most confused cells."""
    from learn.shift import auc, bootstrap_auc, bootstrap_macro_f1, macro_f1

    level, cls = pred["level"], pred["cls"]
    y, k = bins.classes(level), bins.n_classes
    healthy, c20 = level == 0.0, np.isclose(level, LEVEL_20)
    crack_p = 1.0 - pred["proba"][:, 0]
    stat = pred["statistic"]
    out = {"n": int(len(y)), "n_baseline": int(pred["n_baseline"]),
           "macro_f1": macro_f1(y, cls, k),
           "macro_f1_ci95": list(bootstrap_macro_f1(y, cls, k, groups)),
           "plain_rf": macro_f1(y, pred["plain"], k),
           "auc_20": auc(crack_p[healthy], crack_p[c20]),
           "auc_20_ci95": list(bootstrap_auc(crack_p, healthy, c20, groups)),
           "out_of_envelope": float(np.mean(pred["out_of_envelope"])),
           "features_outside": float(np.mean(pred["features_flag"]))}
    if stat is not None:
        out["statistic_auc_20"] = auc(stat[healthy], stat[c20])
        # NaN, not numpy's warning, for a set with no healthy record left to score
        out["statistic_healthy_median"] = float(np.median(stat[healthy])) if healthy.any() \
            else float("nan")
        t = pred["table"]
        if "machine_id" in t.columns:
            m = t["machine_id"].astype(str).to_numpy()
            out["statistic_healthy_median_by_machine"] = {
                mid: float(np.median(stat[healthy & (m == mid)])) for mid in np.unique(m)
                if (healthy & (m == mid)).any()}
    t = pred["table"]
    out["by_value"] = {}
    for col in by:
        vals = t[col].to_numpy()
        out["by_value"][col] = {str(v): macro_f1(y[vals == v], cls[vals == v], k)
                                for v in pd.unique(vals)}
    cm = np.bincount(y * k + cls, minlength=k * k).reshape(k, k)
    off = sorted(((int(cm[i, j]), i, j) for i in range(k) for j in range(k) if i != j),
                 reverse=True)
    out["most_confused"] = [f"{bins.names[i]}->{bins.names[j]} {c}" for c, i, j in off[:3]
                            if c > 0]
    out["recall"] = {bins.names[i]: float(cm[i, i] / cm[i].sum()) for i in range(k)
                     if cm[i].sum()}
    return out


def pooled(preds: list[tuple[str, dict]], bins) -> dict:
    """:func:`scores` of several sets' predictions together (groups: set and point)."""
    keys = ("level", "cls", "proba", "plain", "out_of_envelope", "features_flag")
    cat = {k: np.concatenate([p[k] for _, p in preds]) for k in keys}
    stats = [p["statistic"] for _, p in preds]
    cat["statistic"] = None if any(s is None for s in stats) else np.concatenate(stats)
    cat["table"] = pd.concat([p["table"] for _, p in preds], ignore_index=True)
    cat["n_baseline"] = sum(p["n_baseline"] for _, p in preds)
    groups = np.concatenate([_groups(p["table"], f"{name}:") for name, p in preds])
    return scores(cat, bins, groups)


def check_against_evaluate(model, table: pd.DataFrame, pred: dict) -> list[str]:
    """What ``gearcm evaluate MODEL F --split none`` reports on the same table (its macro-F1
    must be ours) and its warnings."""
    from learn.evaluate import evaluate
    from learn.shift import macro_f1

    rep = evaluate(model, table, None, importance_repeats=0, baseline_select="one")
    k = model.bins.n_classes
    ours = macro_f1(model.bins.classes(pred["level"]), pred["cls"], k)
    if not np.isclose(rep["macro_f1"], ours, rtol=0, atol=1e-12):
        raise AssertionError(f"gearcm evaluate reads macro-F1 {rep['macro_f1']:.4f}, this "
                             f"script {ours:.4f}: they must score the same records alike")
    return list(rep.get("warnings", []))


# ------------------------------------------------------------------------------------------
# the study


VARIANTS = (("own", "held-out set"), ("own", "run's baseline"), ("new", "held-out set"))


def variant_label(draw: str, commissioned: str) -> str:
    return {"own": "run's machines", "new": "new machines"}[draw] + (
        ", run's baseline" if commissioned == "run's baseline" else "")


def study(run: Path, *, spec: Path, sets_file: Path = SETS, quick: bool = False,
          work: Path | None = None, workers: int | None = None,
          say=lambda m: print(m, file=sys.stderr)) -> dict:
    """Every set on every draw of the machines, scored with the run's model; the results."""
    from learn.baseline import split_baseline
    from learn.data import read_feature_table
    from learn.models import train
    from learn.persist import load_model

    base = tomllib.loads(Path(spec).read_text(encoding="utf-8"))
    base_dir = Path(spec).resolve().parent
    check_run_spec(base, base_dir, run)
    seeds, sets = read_sets(sets_file, quick=quick)
    draws = machine_draws(base, seeds)
    work = Path(work) if work is not None else run / ("held-out-quick" if quick else "held-out")
    model = load_model(run / "model.skops")
    run_table = read_feature_table(run / "features")
    run_base, run_scored = split_baseline(run_table, "one")
    # the shift report's plain contrast, fitted on the records the model learned from
    plain = train(run_scored, kind="rf", search=False, mode="plain", feature_set="all")
    results: dict = {"run": str(run), "spec": str(spec), "quick": quick, "seeds": draws,
                     "sets": {}, "pooled": {}, "warnings": {}, "records": {}}
    collected: dict[str, list] = {variant_label(*v): [] for v in VARIANTS}
    t0 = time.perf_counter()
    for s in sets:
        tables, raws = {}, {}
        for draw, seed in draws.items():
            raw = set_spec(base, s["parameters"], name=f"held-out-{s['name']}", seed=seed)
            raws[draw] = raw
            say(f"held-out {s['name']} ({draw} machines): generate, features")
            tables[draw] = feature_table(raw, base_dir, work / draw / s["name"], workers)
            results["records"][f"{s['name']}/{draw}"] = int(len(tables[draw]))
        by = tuple(c for c in s["parameters"] if c in tables["own"].columns
                   and tables["own"][c].nunique() > 1)
        row = {}
        for draw, commissioned in VARIANTS:
            label = variant_label(draw, commissioned)
            table = tables[draw]
            if commissioned == "run's baseline":
                other = [c for c in ("snr_db", "fs_hz", "duration_s")
                         if set(table[c]) - set(run_base[c])]
                if other:   # the baseline matches a record's measurement chain exactly
                    row[label] = {"skipped": "the run's baseline has no record at this "
                                             + " / ".join(other)}
                    continue
                table = with_twin(model, table, run_base, raws[draw], base_dir)
                if table is None:
                    row[label] = {"skipped": TWIN_ONE_LOAD}
                    continue
                pred = predictions(model, plain, table, run_base)
            else:
                table = with_twin(model, table, None, raws[draw], base_dir)
                if table is None:
                    row[label] = {"skipped": TWIN_ONE_LOAD}
                    continue
                pred = predictions(model, plain, table, None)
                warn = check_against_evaluate(model, table, pred)
                if warn:
                    results["warnings"][f"{s['name']}/{draw}"] = warn
            row[label] = scores(pred, model.bins, _groups(pred["table"]), by)
            collected[label].append((s["name"], pred))
        results["sets"][s["name"]] = {"what": s["what"], "parameters": s["parameters"],
                                      "scores": row}
    for label, preds in collected.items():
        if preds:
            results["pooled"][label] = pooled(preds, model.bins)
    results["wall_s"] = time.perf_counter() - t0
    return results


def _ci(v) -> str:
    return f"[{v[0]:.2f}, {v[1]:.2f}]"


def markdown(results: dict) -> str:
    """The table of the README (one row per set and draw of machines, pooled last)."""
    head = ("| held-out set | machines (baseline) | scored | macro-F1 [95 %] | plain RF | "
            "AUC 0 vs 20 % | statistic AUC 20 % | statistic healthy median | "
            "out of envelope (features alone) |")
    lines = [head, "|" + "---|" * (head.count("|") - 1)]

    def row(name, label, sc):
        if "skipped" in sc:
            return f"| {name} | {label} | skipped: {sc['skipped']} | | | | | | |"
        return (f"| {name} | {label} | {sc['n']} | {sc['macro_f1']:.3f} "
                f"{_ci(sc['macro_f1_ci95'])} | {sc['plain_rf']:.3f} | {sc['auc_20']:.3f} | "
                f"{sc.get('statistic_auc_20', float('nan')):.3f} | "
                f"{sc.get('statistic_healthy_median', float('nan')):.2f} | "
                f"{sc['out_of_envelope']:.0%} ({sc['features_outside']:.0%}) |")

    for name, s in results["sets"].items():
        for label, sc in s["scores"].items():
            lines.append(row(name, label, sc))
    for label, sc in results["pooled"].items():
        lines.append(row("**pooled**", label, sc))
    lines += ["", "Per condition value (macro-F1) and most confused classes (true->predicted "
              "count):", ""]
    for name, s in results["sets"].items():
        for label, sc in s["scores"].items():
            if "skipped" in sc:
                continue
            vals = "; ".join(f"{c} {v} {f:.2f}" for c, d in sc["by_value"].items()
                             for v, f in d.items())
            med = sc.get("statistic_healthy_median_by_machine", {})
            lines.append(f"- {name}, {label}: {vals or '-'}; confused "
                         f"{', '.join(sc['most_confused'])}; statistic healthy median per "
                         "machine " + " / ".join(f"{m} {v:.2f}" for m, v in med.items()))
    for key, warn in results["warnings"].items():
        lines.append(f"- warning from gearcm evaluate on {key}: {'; '.join(warn)}")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> dict:
    from synth.resources import RUN_SPEC, data_path

    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run", type=Path, help="a gearcm run --out folder (model.skops, features/)")
    ap.add_argument("--spec", type=Path, default=None,
                    help="the spec the run was made with (default the shipped run spec)")
    ap.add_argument("--sets", type=Path, default=SETS, help="held-out sets (TOML)")
    ap.add_argument("--quick", action="store_true",
                    help="one operating point a set: a smoke test, not a measurement")
    ap.add_argument("--work", type=Path, default=None,
                    help="where the sets' datasets go (default RUN/held-out[-quick])")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--json", type=Path, default=None, help="write every figure to this file")
    args = ap.parse_args(argv)
    spec = args.spec if args.spec is not None else data_path(RUN_SPEC)
    results = study(args.run, spec=spec, sets_file=args.sets, quick=args.quick,
                    work=args.work, workers=args.workers)
    print(markdown(results))
    if args.json is not None:
        args.json.write_text(json.dumps(results, indent=1, default=float), encoding="utf-8")
    return results


if __name__ == "__main__":
    main()
