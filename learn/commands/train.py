"""``gearcm train FEATURES --out OUT``: fit a severity model on a feature table.

Fits a crack-level classifier (classes from ``--levels``, nearest level by
default) and a crack-level regressor, with a hyper-parameter search whose
inner cross-validation is grouped by operating condition (``--group-by``), and
saves both with skops to ``OUT/model.skops`` (a marked folder of kind ``model``).
:func:`train_features` is the same as a Python call.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from learn.choices import (
    BASELINE_SELECTIONS,
    DEFAULT_KIND,
    DEFAULT_LEVELS_PCT,
    FEATURE_SETS,
    MODEL_KINDS,
    MODES,
    RUN_FEATURE_SET,
    RUN_MODEL_KIND,
    TWIN_REFERENCES,
)
from synth.app.cli import non_negative_int, options_in_errors
from synth.app.progress import progress_bar
from synth.exceptions import InputError

NAME = "train"
HELP = "train a crack-severity classifier and regressor on a feature table (skops model)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("features", metavar="FEATURES",
                        help="feature table: a .parquet file or a folder (gearcm features output)")
    parser.add_argument("--out", required=True, metavar="OUT",
                        help="folder to write the model to (OUT/model.skops, skops); "
                             "gearcm evaluate / predict take OUT or the file")
    parser.add_argument("--model", choices=MODEL_KINDS, default=DEFAULT_KIND,
                        help="estimator: hgb (histogram gradient boosting), rf (random "
                             "forest), rf-balanced (random forest, balanced class weights, "
                             "leaves >= 3 records), svm (RBF SVM), logreg (logistic / ridge), "
                             "ordinal "
                             "(Frank & Hall calibrated gradient boosting); default %(default)s")
    parser.add_argument("--levels", type=float, nargs="+", default=list(DEFAULT_LEVELS_PCT),
                        metavar="PCT", help="nominal crack level of each severity class in "
                                            "percent (default: 0 10 20 30 40 50)")
    parser.add_argument("--edges", type=float, nargs="+", default=None, metavar="PCT",
                        help="class boundaries in percent (default: midpoints, nearest level)")
    parser.add_argument("--features", dest="feature_list", nargs="+", default=None,
                        metavar="NAME", help="feature columns to use (default: every numeric "
                                             "column that is not a label)")
    parser.add_argument("--exclude", nargs="+", default=[], metavar="NAME",
                        help="columns never to use as features")
    parser.add_argument("--healthy-relative", action="store_true",
                        help="also use the paper's methods 1 and 2 (m1_*, m2_* columns); left "
                             "out by default because gearcm features pairs every healthy "
                             "record with itself, which gives away its label")
    parser.add_argument("--drop-nan-features", action="store_true",
                        help="leave out feature columns holding NaN or infinite values (named "
                             "in the output) instead of stopping with an error")
    parser.add_argument("--no-search", action="store_true",
                        help="fit the default hyper-parameters instead of searching")
    parser.add_argument("--group-by", default="split_group",
                        help="condition column of the inner CV groups (default %(default)s)")
    parser.add_argument("--seed", type=non_negative_int("--seed"), default=0,
                        help="estimator seed (a whole number >= 0)")
    parser.add_argument("--mode", choices=MODES, default="plain",
                        help="plain: the table's features; baseline: features relative to the "
                             "machine's healthy baseline at the nearest operating point "
                             "(default %(default)s)")
    parser.add_argument("--baseline-select", choices=BASELINE_SELECTIONS, default="auto",
                        help="--mode baseline: the healthy records of FEATURES that form the "
                             "baseline (not trained on; default %(default)s)")
    parser.add_argument("--context", action="store_true",
                        help="take the operating point (rpm, torque_nm) as model inputs")
    parser.add_argument("--feature-set", choices=FEATURE_SETS, default="all",
                        help="all feature columns, the order-domain ones (order), the raw "
                             "statistics (raw: rms, kurtosis, crest factor, skewness); with "
                             "--mode baseline also core, core-snr, resid-snr (the TSA's "
                             "residual against the baseline and over the record's noise) and "
                             "its variants; gearcm run's pipeline is --mode baseline "
                             f"--feature-set {RUN_FEATURE_SET} --model {RUN_MODEL_KIND}; "
                             "default %(default)s")
    parser.add_argument("--twin-spec", type=Path, default=None, metavar="SPEC",
                        help="--feature-set resid-snr-twin / resid-path-twin: the dataset "
                             "spec whose gearbox the simulated twin describes (learn.twin); "
                             "the model stores the "
                             "twin, computes FEATURES' twin column when it lacks it, and "
                             "gearcm predict / evaluate compute it for tables without it "
                             "(default: none; then every table needs the column)")
    parser.add_argument("--twin-reference", choices=TWIN_REFERENCES, default="slope",
                        help="with --twin-spec: what the twin's crack change is read against, "
                             "its healthy load slope over the baseline's loads (slope: two "
                             "loads a speed) or its healthy harmonic at the record's own load "
                             "(healthy: one load is enough for resid-path-twin); default "
                             "%(default)s")


def train_features(features: str | Path, out: str | Path, *, kind: str = DEFAULT_KIND,
                   levels_pct: Sequence[float] = DEFAULT_LEVELS_PCT,
                   edges_pct: Sequence[float] | None = None,
                   feature_list: Sequence[str] | None = None, exclude: Sequence[str] = (),
                   search: bool = True, group_by: str = "split_group", seed: int = 0,
                   mode: str = "plain", baseline_select: str = "auto",
                   context: bool = False, feature_set: str = "all",
                   healthy_relative: bool = False, drop_nan_features: bool = False,
                   progress=None, twin_spec: str | Path | None = None,
                   twin_reference: str = "slope") -> dict:
    """Read a feature table, train, save the model to the folder ``out`` (``out/model.skops``);
    returns the summary dict.

    ``twin_spec``: feature set ``resid-snr-twin``, the spec of the simulated twin's
    gearbox (:meth:`learn.twin.TwinDescription.from_spec`), stored in the model, with
    ``twin_reference`` (:data:`learn.choices.TWIN_REFERENCES`)."""
    from learn.data import CONDITION_COLUMNS, SeverityBins, read_feature_table
    from learn.models import train
    from learn.persist import MODEL_FILE, check_model_path, save_model
    from synth.folders import check_folder, prepare_folder, refuse_file_form

    bins = SeverityBins(tuple(levels_pct), None if edges_pct is None else tuple(edges_pct))
    refuse_file_form(out, ".skops", MODEL_FILE)
    check_folder(out, "model")  # refuse a wrong --out before the training, not after
    check_model_path(Path(out) / MODEL_FILE)
    twin = _twin_of(twin_spec, feature_set, mode, twin_reference)
    table = read_feature_table(features)
    if group_by not in table.columns:
        labels = [c for c in table.columns if c in CONDITION_COLUMNS]
        raise InputError(f"--group-by {group_by!r} is not a column of the table; condition "
                         f"columns: {labels}")
    baseline = None
    if mode == "baseline":
        from learn.baseline import split_baseline

        baseline, table = split_baseline(table, baseline_select)
    model = train(table, kind=kind, bins=bins, features=feature_list, exclude=exclude,
                  search=search, group_by=group_by, random_state=seed, mode=mode,
                  baseline=baseline, context=context, feature_set=feature_set,
                  healthy_relative=healthy_relative, drop_nan_features=drop_nan_features,
                  progress=progress, twin=twin)
    prepare_folder(out, "model")
    path = save_model(model, Path(out) / MODEL_FILE)
    info = model.info
    return {"model": str(path), "kind": kind, "n_records": info["n_records"],
            "n_features": len(model.feature_names), "features": model.feature_names,
            "dropped_nan_features": info["dropped_nan_features"],
            "mode": model.mode, "context": list(model.context),
            "n_inputs": len(model.design_names or model.feature_names),
            "baseline_records": None if baseline is None else int(len(baseline)),
            "classes": bins.names,
            "classes_present": [bins.names[c] for c in info["classes_present"]],
            "classes_absent": [n for c, n in enumerate(bins.names)
                               if c not in info["classes_present"]],
            "seen_conditions": info["seen_conditions"], "search": info["search"],
            "group_by": info["group_by"],
            "classifier_params": info.get("classifier_params"),
            "inner_cv_macro_f1": info.get("classifier_inner_macro_f1"),
            "regressor_params": info.get("regressor_params"),
            "inner_cv_mae_pct": info.get("regressor_inner_mae_pct")}


def absent_classes_warning(summary: dict) -> str:
    """The line ``gearcm train`` prints when a class has no training record.  A baseline-mode
    model on a table with one healthy record per machine and operating point (one crack
    angle, no repeats) trained on no healthy record, so it never says "healthy", and only
    ``classes_present`` in the JSON said so."""
    absent = summary["classes_absent"]
    line = (f"gearcm train: warning: no training record in class{'es' if len(absent) > 1 else ''}"
            f" {', '.join(absent)}: the model never predicts {'them' if len(absent) > 1 else 'it'}")
    healthy = summary["classes"][0]
    if summary["mode"] == "baseline" and healthy in absent and summary["baseline_records"]:
        line += (f"; every healthy record ({summary['baseline_records']}) is the machines' "
                 "baseline, which is never trained on: record a second healthy record per "
                 "machine and operating point (a repeat, another crack angle's) to train on")
    return line


def _twin_of(twin_spec, feature_set: str, mode: str, reference: str = "slope"):
    """The twin of ``--twin-spec`` (None without it), refused with another feature set."""
    if twin_spec is None:
        if reference != "slope":
            raise InputError("--twin-reference goes with --twin-spec")
        return None
    from learn.choices import TWIN_SETS

    if feature_set not in TWIN_SETS or mode != "baseline":
        raise InputError("--twin-spec goes with --mode baseline --feature-set "
                         + " / ".join(TWIN_SETS))
    from learn.twin import TwinDescription
    from synth.dataset.spec import load_spec

    try:
        return replace(TwinDescription.from_spec(load_spec(twin_spec)), reference=reference)
    except ValueError as exc:    # a SpecError, or a spec of several gearboxes
        raise InputError(f"--twin-spec {twin_spec}: {exc}") from None


@options_in_errors({"SeverityBins.edges_pct": "--edges", "SeverityBins.levels_pct": "--levels"})
def run(args: argparse.Namespace) -> dict:
    try:
        summary = train_features(args.features, args.out, kind=args.model,
                                 levels_pct=args.levels, edges_pct=args.edges,
                                 feature_list=args.feature_list, exclude=args.exclude,
                                 search=not args.no_search, group_by=args.group_by,
                                 seed=args.seed, mode=args.mode,
                                 baseline_select=args.baseline_select, context=args.context,
                                 feature_set=args.feature_set,
                                 healthy_relative=args.healthy_relative,
                                 drop_nan_features=args.drop_nan_features,
                                 twin_spec=args.twin_spec,
                                 twin_reference=args.twin_reference,
                                 progress=progress_bar("gearcm train", enabled=not args.json,
                                                       unit="fit"))
    except InputError:  # bad input; any other error is a bug the CLI reports as one
        raise
    if summary["classes_absent"]:
        # a model that never saw a class never predicts it: on the console whatever the
        # output format, as predict's baseline warning (stderr)
        print(absent_classes_warning(summary), file=sys.stderr)
    if summary["dropped_nan_features"]:
        print(f"gearcm train: left out {len(summary['dropped_nan_features'])} feature columns "
              f"holding NaN or infinite values: {', '.join(summary['dropped_nan_features'])}",
              file=sys.stderr)
    if not args.json:
        inner = summary["inner_cv_macro_f1"]
        print(f"{summary['kind']} on {summary['n_records']} records x "
              f"{summary['n_features']} features -> {summary['model']}"
              + ("" if inner is None else f"  [inner grouped-CV macro-F1 {inner:.3f}, "
                                          f"MAE {summary['inner_cv_mae_pct']:.2f} %]"))
    return summary
