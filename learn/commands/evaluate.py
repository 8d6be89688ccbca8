"""``gearcm evaluate MODEL FEATURES``: severity scores per held-out operating condition.

Default (``--split shift``): the domain-shift report (:mod:`learn.shift`) —
every held-out-condition split the table can make (speeds including the
extremes, loads, crack angles, crack models, gear pairs / quality / transfer
path where present), the model's recipe beside a plain RandomForest and a
raw-statistics baseline on the same records, with 95 % bootstrap intervals
over operating-condition groups.  ``--detectability`` adds the detectability
map (smallest crack detected with ≥ 90 % probability at 1 % false alarms per
operating point and SNR, held-out speeds) with its figure and ROC AUCs.

With ``--split none`` the saved model predicts FEATURES and the scores
are broken down by speed, load, SNR and crack angle, each flagged as seen or
unseen in training.  With ``--split speed|load|snr|angle|group`` the model's
recipe is refitted on each fold without the held-out condition (a fresh
grouped hyper-parameter search per fold unless ``--no-search``) and scored on
it; ``--split random`` is the labelled optimistic contrast.  Writes
``report.json``, ``confusion.png`` and ``importances.png`` to ``--out``.
:func:`evaluate_files` is the same as a Python call.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from learn.choices import BASELINE_SELECTIONS, SPLIT_NAMES, scored_snr
from synth.app.cli import UserError, non_negative_int
from synth.app.progress import progress_bar

NAME = "evaluate"
HELP = "score a severity model on a feature table, per held-out operating condition"
#: Most permutation-importance repeats (scikit-learn's default is 5).
MAX_IMPORTANCE_REPEATS = 1000


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("model", metavar="MODEL",
                        help="model written by gearcm train: its --out folder or the model file")
    parser.add_argument("features", metavar="FEATURES",
                        help="feature table: a .parquet file or a folder")
    parser.add_argument("--split", choices=["shift", "none", *SPLIT_NAMES], default="shift",
                        help="shift: the domain-shift report (every split, contrasts, "
                             "intervals); none: score the saved model on FEATURES; speed / "
                             "load / snr / angle / crack-model / group: refit per fold, score "
                             "the held-out condition; random: the optimistic contrast "
                             "(default %(default)s)")
    parser.add_argument("--detectability", action="store_true",
                        help="also the detectability map (held-out speeds): smallest crack "
                             "level with >= 90 %% detection at 1 %% false alarms per operating "
                             "point and SNR, figure and table, ROC AUC per level")
    parser.add_argument("--baseline-select", choices=BASELINE_SELECTIONS, default="auto",
                        help="baseline-mode models: which healthy records of FEATURES are the "
                             "commissioning baseline (never scored; default %(default)s)")
    parser.add_argument("--baseline-scope", choices=("all", "train"), default="all",
                        help="baseline-mode models under a split: the baseline covers every "
                             "operating point (all) or only the training folds' (train); "
                             "default %(default)s")
    parser.add_argument("--held-out", nargs="+", default=None, metavar="VALUE",
                        help="hold out only these condition values (rpm, N m, dB, deg or "
                             "split-group labels; default: each value in turn)")
    parser.add_argument("--snr-train-min", type=float, default=None, metavar="DB",
                        help="--split snr: train on SNR >= DB (default: the highest level)")
    parser.add_argument("--no-search", action="store_true",
                        help="refit folds with the model's chosen hyper-parameters instead of "
                             "a nested search")
    parser.add_argument("--importance-repeats", type=int, default=5,
                        help="permutation-importance repeats (0: none; at most "
                             f"{MAX_IMPORTANCE_REPEATS}; default %(default)s)")
    parser.add_argument("--seed", type=non_negative_int("--seed"), default=0,
                        help="permutation seed (a whole number >= 0)")
    parser.add_argument("--out", default=None,
                        help="report folder (default: MODEL's folder / <model>-report-<split>)")
    parser.add_argument("--workers", type=int, default=None,
                        help="processes refitting folds at once (default: usable cores); "
                             "the report does not depend on it")


def _held_out_values(split: str, values: Sequence[str] | None):
    if values is None or split in ("group", "crack-model", "shift"):
        return values
    try:
        return [float(v) for v in values]
    except ValueError:
        raise UserError(f"--held-out {' '.join(values)}: give numbers for --split {split}") \
            from None


def evaluate_files(model: str | Path, features: str | Path, out: str | Path | None = None, *,
                   split: str | None = None, held_out: Sequence | None = None,
                   snr_train_min_db: float | None = None, search: bool | None = None,
                   importance_repeats: int = 5, seed: int = 0, detectability: bool = False,
                   baseline_select: str = "auto", baseline_scope: str = "all",
                   progress=None, say=None, workers: int | None = None) -> dict:
    """Load a model and a feature table, evaluate, write the report; returns the report.

    ``progress(done, total)`` counts the folds of a split; ``say(message)`` is told
    what the domain-shift report runs; ``workers`` processes refit the folds
    (None: the usable cores; the report does not depend on it).
    """
    from learn.data import read_feature_table
    from learn.evaluate import evaluate, write_report
    from learn.persist import load_model, model_path
    from learn.splits import SNRShift, make_split
    from synth.folders import check_folder

    split = None if split in (None, "none") else split
    model = model_path(model)
    if out is None:
        out = Path(model).parent / f"{Path(model).stem}-report-{split or 'none'}"
    # refuse a wrong folder before the work
    check_folder(out, "report", allow_unmarked=True,
                 writes=("report.md", "report.json") + (("shift.png",) if split == "shift"
                                                        else ()))
    trained = load_model(model)
    table = _with_twin(trained, read_feature_table(features), baseline_select)
    if split == "shift":
        return shift_files(trained, table, out, held_out=held_out,
                           detectability=detectability, baseline_select=baseline_select,
                           baseline_scope=baseline_scope, seed=seed, say=say,
                           workers=workers, kind="report")
    splitter = None
    if split == "snr":
        splitter = SNRShift(snr_train_min_db, held_out)
    elif split is not None:
        splitter = make_split(split, held_out)
    if importance_repeats < 0:
        raise ValueError(f"importance repeats must be >= 0, got {importance_repeats}")
    report = evaluate(trained, table, splitter, search=search,
                      importance_repeats=importance_repeats, random_state=seed,
                      baseline_select=baseline_select, baseline_scope=baseline_scope,
                      progress=progress, workers=workers)
    write_report(report, out)
    if detectability:
        report["detectability"] = detectability_files(trained, table, out,
                                                      baseline_select=baseline_select,
                                                      baseline_scope=baseline_scope, seed=seed,
                                                      workers=workers)
    return report


def _with_twin(model, table, baseline_select: str):
    """``table`` with the twin column of a model of the feature sets ``resid-snr-twin`` /
    ``resid-path-twin``
    (computed by the model's stored twin where the table lacks it), every record's over
    the loads of the table's commissioning baseline (``baseline_select``), as ``gearcm
    run`` adds it: the refitted recipes of the splits read the column, not the model."""
    if not model.reads_twin:
        return table
    from learn.baseline import TWIN_COLUMN, split_baseline

    if TWIN_COLUMN in table.columns:
        return table
    base, _ = split_baseline(table, baseline_select)
    return model.with_twin_columns(table, base)


def model_recipe(model):
    """The :class:`learn.shift.Recipe` of a trained model."""
    from learn.shift import Recipe

    name = f"model ({model.kind}, {model.mode}{', context' if model.context else ''})"
    return Recipe(name, model.kind, model.mode, bool(model.context),
                  model.info.get("feature_set", "all"))


def shift_files(model, table, out, *, held_out=None, detectability: bool = False,
                baseline_select: str = "auto", baseline_scope: str = "all",
                seed: int = 0, say=None, workers: int | None = None,
                kind: str | None = None) -> dict:
    """The domain-shift report of a model's recipe on a table, written to ``out``.

    ``say(message)``: told what runs (default: printed on stderr).  ``kind``: ``out`` is
    the command's own folder of that kind (synth.folders.prepare_folder: marked when new,
    so that the next ``gearcm evaluate`` may rewrite it); None: a sub-folder of the
    caller's (``gearcm run``'s ``evaluation/``), only created.
    """
    import json

    from learn.data import feature_matrix, severity_target
    from learn.evaluate import jsonable
    from learn.models import select_features
    from learn.shift import RECIPES, FitCache, domain_shift, plot_shift, shift_markdown
    from synth.files import atomic_write_bytes

    feature_matrix(table, model.feature_names)   # the model's own features must be there
    severity_target(table)                       # and the labels the report scores against
    recipe = model_recipe(model)
    recipes, skipped = [recipe], {}
    for r in RECIPES[1:]:
        try:
            select_features(table, r.feature_set)
            recipes.append(r)
        except ValueError as exc:   # e.g. a table without the raw statistics
            skipped[r.name] = str(exc)
    cache = FitCache()   # the detectability map's speed folds are the speed split's fits
    report = domain_shift(table, splits=held_out, recipes=tuple(recipes), bins=model.bins,
                          baseline_select=baseline_select, scope=baseline_scope,
                          random_state=seed, workers=workers, cache=cache,
                          progress=say or (lambda m: print(f"gearcm evaluate: {m}",
                                                           file=sys.stderr)))
    report["recipes_skipped"] = skipped
    out = Path(out)
    if kind is None:
        out.mkdir(parents=True, exist_ok=True)
    else:
        from synth.folders import prepare_folder

        prepare_folder(out, kind, allow_unmarked=True)
    md = shift_markdown(report) + "".join(f"\nContrast {k} skipped: {v}\n"
                                          for k, v in skipped.items())
    if detectability:
        report["detectability"] = detectability_files(model, table, out,
                                                      baseline_select=baseline_select,
                                                      baseline_scope=baseline_scope, seed=seed,
                                                      workers=workers, cache=cache)
        md += "\n" + open(report["detectability"]["markdown"], encoding="utf-8").read()
    figure = plot_shift(report, out / "shift.png")
    md += f"\n![macro-F1 per split, pooled]({figure.name})\n"
    report["files"] = {"report": str(out / "report.json"), "markdown": str(out / "report.md"),
                       "figure": str(figure)}
    atomic_write_bytes(out / "report.md", md.encode())
    atomic_write_bytes(out / "report.json", json.dumps(jsonable(report), indent=1).encode())
    report["evaluation"] = {"split": "shift", "contrast": False}
    return report


def detectability_files(model, table, out, *, baseline_select: str = "auto",
                        baseline_scope: str = "all", seed: int = 0,
                        workers: int | None = None, cache=None) -> dict:
    """Detectability map of a model's recipe on held-out speeds: JSON, Markdown and PNG.

    ``cache``: a :class:`learn.shift.FitCache` holding fits already made (those of the
    domain-shift report's speed split are these)."""
    import json

    from learn.baseline import split_baseline
    from learn.evaluate import jsonable
    from learn.shift import (
        DETECTOR,
        auc_table,
        detectability,
        detectability_markdown,
        detection_statistic,
        plot_detectability,
        run_split,
        score_auc_table,
    )
    from learn.splits import LeaveOneSpeedOut
    from synth.files import atomic_write_bytes

    base, scored = split_baseline(table, baseline_select)
    res = run_split(scored, base, LeaveOneSpeedOut(), recipes=(model_recipe(model),),
                    bins=model.bins, scope=baseline_scope, random_state=seed,
                    workers=workers, cache=cache)
    proba = next(iter(res["predictions"].values()))["proba"]
    # a probability is bounded at 1 inside its healthy tail: the tail is fitted on the
    # log-odds (on the probability itself the 1 % threshold of `gearcm run` read 1.006)
    # log-odds read at the probability's resolution (a forest's: half a vote)
    det = detectability(scored, 1.0 - proba[:, 0], bins=model.bins, probability=True,
                        clip=model.probability_step)
    from learn.data import severity_target

    level = severity_target(scored)
    groups = scored["split_group"].astype(str).to_numpy() if "split_group" in scored else \
        scored.index.astype(str).to_numpy()
    det["auc_vs_healthy"] = auc_table(level, proba, groups, model.bins, seed)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    det["figure"] = str(plot_detectability(det, out / "detectability.png"))
    md = detectability_markdown(det) + "\nAUC healthy vs each level (held-out speeds): " + \
        ", ".join(f"{r['level_pct']:g} %: {r['auc']:.3f}" for r in det["auc_vs_healthy"]) + "\n"
    stat = detection_statistic(scored, base)
    if stat is not None:
        # the same map from the detection statistic (trained on nothing)
        # a residual over noise, unbounded above: its tail is fitted where it lies
        ds = detectability(scored, stat, bins=model.bins)
        ds["statistic"] = DETECTOR
        ds["auc_vs_healthy"] = score_auc_table(level, stat, groups, model.bins, seed)
        ds["figure"] = str(plot_detectability(ds, out / "detectability_statistic.png"))
        det["detector"] = ds
        md += (f"\n### Detection statistic `{DETECTOR}` (no training)\n\n"
               + detectability_markdown(ds) + "\nAUC healthy vs each level: "
               + ", ".join(f"{r['level_pct']:g} %: {r['auc']:.3f}"
                           for r in ds["auc_vs_healthy"]) + "\n")
    atomic_write_bytes(out / "detectability.md", md.encode())
    det["markdown"] = str(out / "detectability.md")
    atomic_write_bytes(out / "detectability.json", json.dumps(jsonable(det), indent=1).encode())
    return det


def headline(report: dict) -> dict:
    """Per split and pooled: each recipe's macro-F1 at the goal SNR with its interval."""
    names = [r["name"] for r in report["recipes"]]
    out: dict = {}
    for split, e in report["splits"].items():
        if "skipped" in e:
            out[split] = {"skipped": e["skipped"]}
            continue
        first = e["recipes"][names[0]]
        out[split] = {"macro_f1": first["at_goal_snr"]["macro_f1"],
                      "macro_f1_ci95": first["at_goal_snr"]["macro_f1_ci95"],
                      "mae_pct": first["mae_pct"],
                      "out_of_envelope": first["out_of_envelope"],
                      "recipes": {n: e["recipes"][n]["at_goal_snr"]["macro_f1"] for n in names},
                      "per_condition": {f["held_out"]: f[names[0]] for f in e["folds"]}}
    if "pooled" in report:
        po = report["pooled"]
        auc20 = {r["level_pct"]: r["auc"] for r in po.get("auc_vs_healthy", [])}.get(20.0)
        out["pooled"] = {"macro_f1": po[names[0]]["macro_f1"],
                         "macro_f1_ci95": po[names[0]]["macro_f1_ci95"],
                         "recipes": {n: po[n]["macro_f1"] for n in names},
                         "over_plain_rf": po["difference"]["macro_f1"],
                         "over_plain_rf_ci95": po["difference"]["ci95"],
                         "auc_20pct": auc20}
        det = report.get("detector")
        if det:
            row = {r["level_pct"]: r for r in det["auc_vs_healthy"]}.get(20.0)
            out["pooled"]["detector"] = det["statistic"]
            out["pooled"]["auc_20pct_detector"] = None if row is None else row["auc"]
            out["pooled"]["auc_20pct_detector_ci95"] = None if row is None else row["auc_ci95"]
    return out


def split_line(name: str, h: dict) -> str:
    """One split's console line (``gearcm evaluate`` and ``gearcm run``): the pipeline's
    macro-F1 with its 95 % interval, then the contrasts' (an entry of :func:`headline`)."""
    if "skipped" in h:
        return f"  {name:<14} skipped: {h['skipped']}"
    lo, hi = h["macro_f1_ci95"]
    rest = ", ".join(f"{n} {v:.3f}" for n, v in list(h["recipes"].items())[1:])
    return f"  {name:<14} {h['macro_f1']:.3f} [{lo:.3f}, {hi:.3f}]  ({rest})"


def _aucs(rows: list[dict]) -> str:
    return ", ".join(f"{r['level_pct']:g} %: {r['auc']:.3f}" for r in rows) or "n/a"


def shift_summary(report: dict) -> list[str]:
    """What ``gearcm evaluate`` prints of a domain-shift report: per split the model's
    macro-F1 at the goal SNR with its interval beside the contrasts (the figures ``gearcm
    run`` prints, :func:`headline`), the pooled difference to the plain
    RandomForest, the AUCs healthy vs each level, and where the full report is.  The whole
    Markdown report (tables per held-out condition, the detectability tables) was printed
    before: some hundred lines on the console for a few figures."""
    names = [r["name"] for r in report["recipes"]]
    lines = [f"{names[0]} on {report['n_scored']} scored records ({report['n_baseline']} "
             f"baseline records, never scored); macro-F1 on held-out conditions at "
             f"{scored_snr(report['goal'])} [95 % CI], then the contrasts:"]
    lines += [split_line(name, h) for name, h in headline(report).items()]
    po = report.get("pooled")
    if po:
        d = po["difference"]
        lines.append(f"{d['what']} pooled: {d['macro_f1']:+.3f} [{d['ci95'][0]:+.3f}, "
                     f"{d['ci95'][1]:+.3f}]")
        lines.append("AUC healthy vs each level (held out, "
                     f"{scored_snr(report['goal'])}): {_aucs(po['auc_vs_healthy'])}")
    if report.get("detector"):
        det = report["detector"]
        lines.append(f"AUC of the detection statistic {det['statistic']} (no training): "
                     f"{_aucs(det['auc_vs_healthy'])}")
    for k, v in report.get("recipes_skipped", {}).items():
        lines.append(f"contrast {k} skipped: {v}")
    files = report["files"]
    lines.append(f"report: {files['markdown']} (figure {files['figure']}"
                 + (f", detectability {report['detectability']['figure']}"
                    if report.get("detectability") else "") + f"; JSON {files['report']})")
    return lines


def run(args: argparse.Namespace) -> dict:
    if not 0 <= args.importance_repeats <= MAX_IMPORTANCE_REPEATS:
        # each repeat rescores every feature column: 1e8 ran for ever
        raise UserError(f"--importance-repeats must be in [0, {MAX_IMPORTANCE_REPEATS}], got "
                        f"{args.importance_repeats}")
    if args.snr_train_min is not None and args.split != "snr":
        raise UserError("--snr-train-min goes with --split snr")
    if args.workers is not None and args.workers < 1:
        raise UserError(f"--workers must be >= 1, got {args.workers}")
    held = _held_out_values(args.split, args.held_out)
    report = evaluate_files(args.model, args.features, args.out, split=args.split,
                            held_out=held, snr_train_min_db=args.snr_train_min,
                            search=False if args.no_search else None,
                            importance_repeats=args.importance_repeats, seed=args.seed,
                            detectability=args.detectability,
                            baseline_select=args.baseline_select,
                            baseline_scope=args.baseline_scope,
                            progress=progress_bar("gearcm evaluate", enabled=not args.json,
                                                  unit="fold"),
                            say=(lambda m: None) if args.json else None,
                            workers=args.workers)
    if not args.json and args.split == "shift":
        print("\n".join(shift_summary(report)))
        return report
    if not args.json:
        ev = report["evaluation"]
        print(f"{ev['split'] or 'saved model'}{' (contrast)' if ev['contrast'] else ''}: "
              f"macro-F1 {report['macro_f1']:.3f}, balanced accuracy "
              f"{report['balanced_accuracy']:.3f}, MAE {report['mae_pct']:.2f} % "
              f"on {report['n']} records")
        for f in report["per_condition"]:
            print(f"  {f['held_out']:>28s}: macro-F1 {f['macro_f1']:.3f}, "
                  f"MAE {f['mae_pct']:.2f} % ({f['n_test']} records)")
        for w in report.get("warnings", []):
            print(f"warning: {w}", file=sys.stderr)
        print(f"report: {report['files']['report']}")
    return report
