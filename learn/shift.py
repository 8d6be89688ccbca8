"""Domain-shift evaluation: the default report, with contrasts and 95 % intervals.

A severity diagnostic is judged on conditions it never saw.  :func:`domain_shift`
runs every split the table can make (:data:`SHIFT_SPLITS`):

- ``speed``: leave one speed out, every speed, the lowest and the highest
  included (extrapolation below and above the training speeds; flagged);
- ``load``: leave one load out; ``angle``: leave one crack angle out;
- ``crack-model``: train on one limiting-line model, test on the others;
- ``gearbox``, ``quality``, ``transfer-path``: leave one out, where the table
  has those columns (gear pairs and realism draws);

and scores, on the same held-out records, three recipes side by side
(:data:`RECIPES`): the **pipeline** (a class-balanced RandomForest, kind
``rf-balanced``, on the residual of each record's TSA against the machine's healthy
baseline at the nearest operating point, over the baseline's energy and over the
noise measured in the record, feature set ``resid-snr``; of the variants measured —
Frank & Hall ordinal over calibrated forests or logistic models, monotone gradient
boosting, a regressor with cut-points, the operating point or the baseline's level as
context, the referenced record statistics of :data:`learn.models.CORE_FEATURES` as
inputs — the best on gearcm run's splits over three dataset seeds, README
"Learning"), a **plain RandomForest** on the same feature table, and a
**raw-statistics** RandomForest (RMS, kurtosis, crest factor, skewness).
Every recipe is refitted on each fold's training records with fixed settings
(no nested search: the contrast is between recipes, not tuning budgets).

Intervals: 95 % percentile bootstrap over **operating-condition groups**
(the ``split_group`` column, an operating point): records of one group are
resampled together, because records at one operating point are not
independent evidence (1000 resamples, seeded).  The pooled comparison pools
every split's held-out predictions and bootstraps the paired difference
pipeline − plain RF over the same groups.

Detection: AUC of healthy against each crack level from the pipeline's
probability of a crack, 1 − P(0 %), on held-out records; the detectability
map (:func:`detectability`) is the smallest crack level detected with ≥ 90 %
probability at a 1 % false-alarm rate, per operating point and SNR.  A
probability's alarm threshold is fitted on its log-odds (a Gaussian tail on
[0, 1] can end above 1), and the map states what its records resolve: a few
dozen healthy records cannot show 1 % false alarms empirically (that needs 299
without an alarm at 95 %), so the threshold rests on the fitted tail, whose false
alarms on unseen speeds are counted by setting it on the other speeds alone.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from learn.baseline import HealthyBaseline, resolve_selection, split_baseline
from learn.choices import scored_snr
from learn.data import SeverityBins, condition_values, severity_target
from learn.models import train
from learn.splits import (
    CrackAngleShift,
    LeaveOneConditionOut,
    LeaveOneLoadOut,
    LeaveOneSpeedOut,
    TrainOnOneCondition,
)

#: Split name -> (column, factory).  Splits whose column is absent or constant are skipped.
SHIFT_SPLITS = {
    "speed": ("rpm", LeaveOneSpeedOut),
    "load": ("torque_nm", LeaveOneLoadOut),
    "angle": ("crack_angle_deg", CrackAngleShift),
    "crack-model": ("limiting_line", lambda: TrainOnOneCondition("limiting_line")),
    "gearbox": ("gearbox_id", lambda: LeaveOneConditionOut("gearbox_id")),
    "machine": ("machine_id", lambda: LeaveOneConditionOut("machine_id")),
    "quality": ("quality_grade", lambda: LeaveOneConditionOut("quality_grade")),
    "transfer-path": ("transfer_path", lambda: LeaveOneConditionOut("transfer_path")),
}
GOAL_F1 = 0.9
GOAL_SNR_DB = 20.0
N_BOOT = 1000


@dataclass(frozen=True)
class Recipe:
    """How a model is trained in the comparison."""

    name: str
    kind: str
    mode: str = "plain"
    context: bool = False
    feature_set: str = "all"


RECIPES = (Recipe("pipeline", "rf-balanced", "baseline", False, "resid-snr"),
           Recipe("plain RF", "rf", "plain", False, "all"),
           Recipe("raw statistics", "rf", "plain", False, "raw"))


def macro_f1(y_true: np.ndarray, y_pred: np.ndarray, n_classes: int) -> float:
    """Macro-F1 over the classes present in truth or prediction (as scikit-learn's)."""
    cm = np.bincount(y_true * n_classes + y_pred, minlength=n_classes * n_classes).reshape(
        n_classes, n_classes)
    tp = np.diag(cm).astype(float)
    support, predicted = cm.sum(axis=1), cm.sum(axis=0)
    present = (support + predicted) > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(support + predicted > 0, 2 * tp / (support + predicted), 0.0)
    return float(f[present].mean()) if present.any() else 0.0


def _group_index(groups: np.ndarray) -> list[np.ndarray]:
    _, inv = np.unique(groups, return_inverse=True)
    return [np.flatnonzero(inv == g) for g in range(inv.max() + 1)]


def bootstrap_ci(stat, groups: np.ndarray, *, n_boot: int = N_BOOT, seed: int = 0
                 ) -> tuple[float, float]:
    """95 % percentile interval of ``stat(idx)`` with groups resampled with replacement."""
    members = _group_index(np.asarray(groups))
    rng = np.random.default_rng(seed)
    vals = []
    for _ in range(n_boot):
        pick = rng.integers(0, len(members), len(members))
        idx = np.concatenate([members[g] for g in pick])
        v = stat(idx)
        if np.isfinite(v):
            vals.append(v)
    if not vals:
        return (float("nan"), float("nan"))
    lo, hi = np.percentile(vals, [2.5, 97.5])
    return float(lo), float(hi)


def resample_weights(groups: np.ndarray, *, n_boot: int = N_BOOT, seed: int = 0
                     ) -> np.ndarray:
    """(n_boot, n) multiplicity of every record in each group-bootstrap resample.

    The resamples of :func:`bootstrap_ci` (the same generator draws, one row per
    resample): a record counts as many times as its group was drawn.
    """
    _, inv = np.unique(np.asarray(groups), return_inverse=True)
    inv = inv.reshape(-1)
    n_groups = int(inv.max()) + 1 if inv.size else 0
    if n_groups == 0:
        return np.zeros((n_boot, 0))
    picks = np.random.default_rng(seed).integers(0, n_groups, (n_boot, n_groups))
    counts = np.zeros((n_boot, n_groups))
    np.add.at(counts, (np.repeat(np.arange(n_boot), n_groups), picks.reshape(-1)), 1.0)
    return counts[:, inv]


def _percentile_ci(vals: np.ndarray) -> tuple[float, float]:
    vals = vals[np.isfinite(vals)]
    if vals.size == 0:
        return (float("nan"), float("nan"))
    lo, hi = np.percentile(vals, [2.5, 97.5])
    return float(lo), float(hi)


def _macro_f1_weighted(y, pred, k, W) -> np.ndarray:
    """Macro-F1 of every resample (rows of the multiplicities ``W``), as :func:`macro_f1`."""
    onehot = np.zeros((len(y), k * k))
    onehot[np.arange(len(y)), np.asarray(y) * k + np.asarray(pred)] = 1.0
    cm = (W @ onehot).reshape(-1, k, k)
    tp = np.diagonal(cm, axis1=1, axis2=2)
    denom = cm.sum(axis=2) + cm.sum(axis=1)
    present = denom > 0
    with np.errstate(divide="ignore", invalid="ignore"):
        f = np.where(present, 2 * tp / denom, 0.0)
    n_present = present.sum(axis=1)
    return np.where(n_present > 0, f.sum(axis=1) / np.maximum(n_present, 1), 0.0)


def bootstrap_macro_f1(y, pred, k: int, groups, *, n_boot: int = N_BOOT, seed: int = 0,
                       versus=None) -> tuple[float, float]:
    """:func:`bootstrap_ci` of macro-F1 (or of its difference to ``versus``' predictions
    on the same resamples), in one pass over the resamples."""
    if len(y) == 0:
        return (float("nan"), float("nan"))
    W = resample_weights(groups, n_boot=n_boot, seed=seed)
    vals = _macro_f1_weighted(y, pred, k, W)
    if versus is not None:
        vals = vals - _macro_f1_weighted(y, versus, k, W)
    return _percentile_ci(vals)


def bootstrap_auc(score, healthy, faulty, groups, *, n_boot: int = N_BOOT, seed: int = 0
                  ) -> tuple[float, float]:
    """:func:`bootstrap_ci` of :func:`auc` (healthy records vs faulty records, masks over
    ``score``): the Mann-Whitney count of every resample from one comparison matrix."""
    s = np.asarray(score, dtype=float)
    h, f = s[healthy], s[faulty]
    W = resample_weights(groups, n_boot=n_boot, seed=seed)
    wh, wf = W[:, healthy], W[:, faulty]
    c = (f[None, :] > h[:, None]) + 0.5 * (f[None, :] == h[:, None])
    num = np.sum((wh @ c) * wf, axis=1)
    den = wh.sum(axis=1) * wf.sum(axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        vals = np.where(den > 0, num / den, np.nan)
    return _percentile_ci(vals)


def auc(healthy_scores: np.ndarray, faulty_scores: np.ndarray) -> float:
    """Area under the ROC curve: P(faulty score > healthy score), ties counted half."""
    h, f = np.asarray(healthy_scores, float), np.asarray(faulty_scores, float)
    if h.size == 0 or f.size == 0:
        return float("nan")
    allv = np.concatenate([h, f])
    order = np.argsort(allv, kind="mergesort")
    ranks = np.empty(allv.size)
    sv = allv[order]
    # average ranks over ties
    i = 0
    while i < sv.size:
        j = i
        while j + 1 < sv.size and sv[j + 1] == sv[i]:
            j += 1
        ranks[order[i:j + 1]] = 0.5 * (i + j) + 1
        i = j + 1
    rf = ranks[h.size:].sum()
    return float((rf - f.size * (f.size + 1) / 2) / (h.size * f.size))


def _scores(level, cls, reg, groups, bins, seed) -> dict:
    y = bins.classes(level)
    k = bins.n_classes
    f1 = macro_f1(y, cls, k)
    lo, hi = bootstrap_macro_f1(y, cls, k, groups, seed=seed)
    regressed = np.isfinite(reg)
    return {"n": int(len(y)), "macro_f1": f1, "macro_f1_ci95": [lo, hi],
            "mae_pct": float(np.mean(np.abs(reg - level))) if regressed.all() and reg.size
            else None,
            "class_mae_pct": float(np.mean(np.abs(bins.level_of(cls) - level)))}


@dataclass(frozen=True)
class _FitTask:
    """One recipe fitted on one fold's training records and scored on its test records.

    The design matrices come precomputed (:class:`FitCache`); the tables carry only
    what :func:`learn.models.train` reads besides them (labels, identities,
    operating point), so that a task sent to a worker process is small.
    """

    recipe: Recipe
    features: tuple[str, ...]
    train_t: pd.DataFrame
    test_t: pd.DataFrame
    X_train: np.ndarray
    X_test: np.ndarray
    baseline: HealthyBaseline | None
    bins: SeverityBins
    random_state: int
    regress: bool


def _fit_task(task: _FitTask) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    r = task.recipe
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = train(task.train_t, kind=r.kind, bins=task.bins, search=False, mode=r.mode,
                      context=r.context, features=list(task.features),
                      feature_set=r.feature_set, baseline=task.baseline,
                      random_state=task.random_state, design=task.X_train,
                      fit_regressor=task.regress)
        proba = model.proba_of_design(task.X_test)
        reg = model.level_of_design(task.X_test) if task.regress else \
            np.full(len(task.test_t), np.nan)
        env = model.envelope_of_design(task.X_test, task.test_t)["out_of_envelope"].to_numpy()
    return np.argmax(proba, axis=1), proba, reg, env


def _fingerprint(keys) -> str:
    import hashlib

    return hashlib.sha256("\n".join(map(str, keys)).encode()).hexdigest()


class FitCache:
    """The out-of-fold fits of one report, each made once and shared.

    Splits of one table often hold out the same records (the machines of a
    test bench are its quality grades, one transfer path is one machine; the
    detectability map refits the speed split), and every fold of a recipe reads
    the same baseline-referenced design matrix (a record's features against the
    baseline do not depend on the other records).  A fit is keyed by the recipe,
    the identities (:func:`learn.data.record_keys`) of its training, test and
    baseline records, the classes, the random state and whether the level is
    regressed: the same key is the same fit, so reusing it changes no number.
    """

    def __init__(self) -> None:
        self._designs: dict = {}
        self._results: dict = {}

    def design(self, recipe: Recipe, table: pd.DataFrame, baseline: pd.DataFrame,
               table_key: str, baseline_key: str):
        """(feature names, HealthyBaseline or None, design matrix of ``table``)."""
        from learn.models import unfitted_model

        key = (recipe.mode, recipe.feature_set, recipe.context, table_key,
               baseline_key if recipe.mode == "baseline" else None)
        if key not in self._designs:
            model, hb = unfitted_model(table, kind=recipe.kind, mode=recipe.mode,
                                       context=recipe.context, feature_set=recipe.feature_set,
                                       baseline=baseline if recipe.mode == "baseline"
                                       else None)
            self._designs[key] = (tuple(model.feature_names), hb,
                                  model.design_matrix(table, hb))
        return self._designs[key]

    def fill(self, tasks: dict, workers: int | None = 1) -> None:
        """Fit the tasks (key -> :class:`_FitTask`) not fitted yet, on ``workers`` processes."""
        from learn.fanout import ordered_map

        todo = [k for k in dict.fromkeys(tasks) if k not in self._results]
        for k, res in zip(todo, ordered_map(_fit_task, [tasks[k] for k in todo],
                                            workers=workers), strict=True):
            self._results[k] = res

    def __getitem__(self, key):
        return self._results[key]

    def __len__(self) -> int:
        return len(self._results)


def _label_columns(table: pd.DataFrame, features) -> list[str]:
    """Columns a fold's tables keep for :func:`learn.models.train` (besides the design)."""
    from learn.baseline import AVERAGE_COLUMN

    drop = set(features) | {AVERAGE_COLUMN}
    return [c for c in table.columns if c not in drop]


@dataclass
class _SplitPlan:
    folds: list
    tasks: dict


def plan_split(table: pd.DataFrame, baseline_all: pd.DataFrame, split, *, recipes=RECIPES,
               bins: SeverityBins, scope: str = "all", random_state: int = 0,
               cache: FitCache) -> _SplitPlan:
    """The fits :func:`run_split` needs (keyed as in :class:`FitCache`), before fitting."""
    from learn.data import record_keys

    keys = np.asarray(record_keys(table), dtype=object)
    table_key = _fingerprint(keys)
    folds, tasks = [], {}
    for train_idx, test_idx, label in split.folds(table):
        bl = baseline_all
        if scope == "train" and split.column in baseline_all.columns:
            seen = set(condition_values(table.iloc[train_idx], split.column).tolist())
            bl = baseline_all[[v in seen for v in condition_values(baseline_all,
                                                                   split.column)]]
        bl_key = _fingerprint(record_keys(bl))
        fkeys = []
        for j, r in enumerate(recipes):
            feats, hb, X = cache.design(r, table, bl, table_key, bl_key)
            key = (r, bins, int(random_state), j == 0,
                   bl_key if r.mode == "baseline" else None,
                   _fingerprint(keys[train_idx]), _fingerprint(keys[test_idx]))
            fkeys.append(key)
            if key not in tasks:
                cols = _label_columns(table, feats)
                tasks[key] = _FitTask(
                    r, feats, table.iloc[train_idx][cols].reset_index(drop=True),
                    table.iloc[test_idx][cols].reset_index(drop=True), X[train_idx],
                    X[test_idx], hb, bins, int(random_state), j == 0)
        folds.append(({"held_out": label, "n_train": int(len(train_idx)),
                       "n_test": int(len(test_idx))}, test_idx, fkeys))
    return _SplitPlan(folds, tasks)


def _assemble(table: pd.DataFrame, plan: _SplitPlan, recipes, bins: SeverityBins,
              cache: FitCache) -> dict:
    n = len(table)
    out = {r.name: {"cls": np.full(n, -1), "proba": np.zeros((n, bins.n_classes)),
                    "reg": np.full(n, np.nan), "env": np.zeros(n, bool)} for r in recipes}
    level = severity_target(table)
    rows = []
    for row, test_idx, fkeys in plan.folds:
        row = dict(row)
        y = bins.classes(level[test_idx])
        for r, key in zip(recipes, fkeys, strict=True):
            cls, proba, reg, env = cache[key]
            o = out[r.name]
            o["cls"][test_idx], o["proba"][test_idx], o["reg"][test_idx] = cls, proba, reg
            o["env"][test_idx] = env
            row[r.name] = macro_f1(y, cls, bins.n_classes)
        rows.append(row)
    return {"folds": rows, "predictions": out}


def run_split(table: pd.DataFrame, baseline_all: pd.DataFrame, split, *,
              recipes=RECIPES, bins: SeverityBins, scope: str = "all",
              random_state: int = 0, workers: int | None = 1,
              cache: FitCache | None = None) -> dict:
    """Out-of-fold predictions of every recipe under one split (on the scored records).

    The fits (every fold × recipe) run on ``workers`` processes
    (:func:`learn.fanout.ordered_map`); each is one-threaded with a fixed random
    state, so the predictions do not depend on ``workers``.  ``cache``: fits
    already made for this table (:class:`FitCache`) are reused, new ones added.
    Only the first recipe regresses the crack level (its MAE is the one
    reported); the others' ``reg`` is NaN.
    """
    cache = FitCache() if cache is None else cache
    plan = plan_split(table, baseline_all, split, recipes=recipes, bins=bins, scope=scope,
                      random_state=random_state, cache=cache)
    cache.fill(plan.tasks, workers)
    return _assemble(table, plan, recipes, bins, cache)


def _at_snr(table: pd.DataFrame, snr_db: float) -> np.ndarray | None:
    """The records at ``snr_db``, or None when none is (a table without the column, or
    recorded at other SNRs)."""
    if "snr_db" not in table.columns:
        return None
    m = np.isclose(condition_values(table, "snr_db"), snr_db)
    return m if m.any() else None


def _snr_mask(table: pd.DataFrame, snr_db: float) -> np.ndarray:
    """The records at ``snr_db``; every record when none is (:func:`_scored_at` then says
    so)."""
    m = _at_snr(table, snr_db)
    return np.ones(len(table), bool) if m is None else m


def _scored_at(table: pd.DataFrame, snr_db: float) -> str:
    """Where the goal's scores are read: ``"20 dB"``, or every SNR when no scored record is
    at the goal's (:func:`_snr_mask`; :func:`learn.choices.scored_snr` reads it).  A table
    of 25 dB records was scored on all of them while the console, the report and the
    figure said "at 20 dB"."""
    if _at_snr(table, snr_db) is not None:
        return f"{snr_db:g} dB"
    return f"every SNR of the table (no scored record at {snr_db:g} dB)"


def domain_shift(table: pd.DataFrame, *, splits=None, recipes=RECIPES,
                 bins: SeverityBins | None = None, baseline_select: str = "auto",
                 scope: str = "all", goal_snr_db: float = GOAL_SNR_DB,
                 random_state: int = 0, progress=None, workers: int | None = 1,
                 cache: FitCache | None = None) -> dict:
    """The domain-shift report of a feature table (see the module docstring).

    Parameters
    ----------
    table : feature table (``gearcm features``), with healthy records to take the
        baseline from (:func:`learn.baseline.split_baseline`, ``baseline_select``);
        the baseline records are never scored, by any recipe
    splits : split names (default: every one of :data:`SHIFT_SPLITS` the table can make),
        each optionally with the condition values to hold out (train on, for
        ``crack-model``): ``"speed:800,1500"``
    recipes : the recipes compared (default :data:`RECIPES`)
    scope : ``all`` or ``train``, see :func:`learn.evaluate.evaluate`
    goal_snr_db : the SNR the goal is judged at (scores there are reported too)
    progress : callable(str) told what runs
    workers : processes fitting the folds and recipes of every split at once (None: the
        usable cores); the report does not depend on it
    cache : a :class:`FitCache` to reuse and fill (e.g. shared with the detectability
        map); each distinct fit is made once whatever the splits that need it
    """
    bins = SeverityBins() if bins is None else bins
    cache = FitCache() if cache is None else cache
    baseline_all, scored = split_baseline(table, baseline_select)
    level = severity_target(scored)
    groups = scored["split_group"].astype(str).to_numpy() if "split_group" in scored else \
        np.arange(len(scored)).astype(str)
    at_goal = _snr_mask(scored, goal_snr_db)
    names = list(splits) if splits is not None else list(SHIFT_SPLITS)
    chosen = {}
    for spec in names:
        # "speed" or "speed:800,1500" (only these held-out values / training values)
        name, _, vals = str(spec).partition(":")
        if name not in SHIFT_SPLITS:
            raise ValueError(f"unknown domain-shift split {name!r}; known: {list(SHIFT_SPLITS)}")
        chosen[name] = [v for v in vals.split(",") if v] or None
    report = {"recipes": [vars(r) for r in recipes], "n_scored": int(len(scored)),
              "n_classes": int(np.unique(bins.classes(level)).size),
              "n_baseline": int(len(baseline_all)),
              "baseline_select": resolve_selection(table, baseline_select),
              "baseline_scope": scope, "goal": {"macro_f1": GOAL_F1, "snr_db": goal_snr_db,
                                                "scored_at": _scored_at(scored, goal_snr_db),
                                                "pipeline_over_rf": 0.03, "auc_20pct": 0.95},
              "interval": "95 % percentile bootstrap over operating-condition groups "
                          f"(split_group), {N_BOOT} resamples", "splits": {}}
    pooled = {r.name: {"cls": [], "proba": [], "reg": [], "idx": []} for r in recipes}
    plans, tasks = {}, {}
    for name, values in chosen.items():
        column, factory = SHIFT_SPLITS[name]
        if column not in scored.columns:
            report["splits"][name] = {"skipped": f"the table has no {column!r} column"}
            continue
        if len(np.unique(condition_values(scored, column))) < 2:
            report["splits"][name] = {"skipped": f"only one {column} value in the table"}
            continue
        split = factory()
        if values is not None:
            numeric = column != "limiting_line" and scored[column].dtype.kind in "if"
            vals = [float(v) for v in values] if numeric else values
            if hasattr(split, "train_on"):
                split.train_on = vals
            else:
                split.held_out = vals
        plans[name] = plan_split(scored, baseline_all, split, recipes=recipes, bins=bins,
                                 scope=scope, random_state=random_state, cache=cache)
        tasks.update(plans[name].tasks)
        report["splits"][name] = None   # keeps the splits' order
    if progress and tasks:
        progress(f"{len(tasks)} fits for the splits {', '.join(plans)} "
                 f"({sum(len(p.folds) for p in plans.values()) * len(recipes)} fold x recipe)")
    cache.fill(tasks, workers)
    for name, plan in plans.items():
        column = SHIFT_SPLITS[name][0]
        res = _assemble(scored, plan, recipes, bins, cache)
        entry = {"column": column, "folds": res["folds"], "recipes": {}}
        if name == "speed":
            v = np.unique(condition_values(scored, "rpm"))
            for f in entry["folds"]:
                f["extrapolation"] = f["held_out"] in (f"rpm={v[0]:g}", f"rpm={v[-1]:g}")
            entry["speeds_present"] = [float(x) for x in v]
        for r in recipes:
            p = res["predictions"][r.name]
            done = p["cls"] >= 0
            sc = _scores(level[done], p["cls"][done], p["reg"][done], groups[done], bins,
                         random_state)
            g = done & at_goal
            sc["at_goal_snr"] = _scores(level[g], p["cls"][g], p["reg"][g], groups[g], bins,
                                        random_state)
            sc["out_of_envelope"] = float(p["env"][done].mean())
            if r.name == recipes[0].name:
                sc["auc_vs_healthy"] = auc_table(level[g], p["proba"][g], groups[g], bins,
                                                  random_state)
            entry["recipes"][r.name] = sc
            pooled[r.name]["cls"].append(p["cls"][done])
            pooled[r.name]["proba"].append(p["proba"][done])
            pooled[r.name]["reg"].append(p["reg"][done])
            pooled[r.name]["idx"].append(np.flatnonzero(done))
        report["splits"][name] = entry
    if pooled[recipes[0].name]["idx"]:
        report["pooled"] = _pooled(pooled, recipes, level, groups, at_goal, bins, random_state)
    stat = detection_statistic(scored, baseline_all)
    if stat is not None:
        # trained on nothing: every scored record is unseen by it, whatever the split
        report["detector"] = {
            "statistic": DETECTOR, "n": int(at_goal.sum()),
            "what": "baseline residual over the noise measured in the record's non-"
                    "synchronous order bins, SNR-weighted over the mesh-harmonic bands "
                    "(healthy ~ 1); no training, so every scored record is unseen",
            "auc_vs_healthy": score_auc_table(level[at_goal], stat[at_goal], groups[at_goal],
                                              bins, random_state)}
    return report


def auc_table(level, proba, groups, bins: SeverityBins, seed: int) -> list[dict]:
    """AUC of healthy against each crack level from the crack probability 1 − P(0 %)."""
    return score_auc_table(level, 1.0 - proba[:, 0], groups, bins, seed)


#: The dedicated detection statistic: the baseline residual over the noise measured in
#: the record (learn.baseline.noise_referenced), trained on nothing.
DETECTOR = "b_resid_band_snr"


def detection_statistic(table: pd.DataFrame, baseline: pd.DataFrame) -> np.ndarray | None:
    """:data:`DETECTOR` of every record of ``table`` against the healthy ``baseline``
    (None for tables without the order-domain TSA and its noise)."""
    from learn.baseline import AVERAGE_COLUMN, NOISE_COLUMN

    cols = (AVERAGE_COLUMN, NOISE_COLUMN)
    if not all(c in table.columns and c in baseline.columns for c in cols):
        return None
    rel = HealthyBaseline.from_table(baseline, []).reference(table, noise=True)
    return rel[DETECTOR].to_numpy(dtype=float)


def score_auc_table(level, score, groups, bins: SeverityBins, seed: int) -> list[dict]:
    """AUC of healthy against each crack level from a crack score, 95 % group-bootstrap CI."""
    score = np.asarray(score, dtype=float)
    healthy = level == bins.levels_pct[0]
    rows = []
    for q in bins.levels_pct[1:]:
        m = np.isclose(level, q)
        if not m.any() or not healthy.any():
            continue
        rows.append({"level_pct": float(q), "auc": auc(score[healthy], score[m]),
                     "auc_ci95": list(bootstrap_auc(score, healthy, m, groups, seed=seed))})
    return rows


def _pooled(pooled, recipes, level, groups, at_goal, bins, seed) -> dict:
    out = {}
    idx = np.concatenate(pooled[recipes[0].name]["idx"])
    lv, gr, ag = level[idx], groups[idx], at_goal[idx]
    y = bins.classes(lv)
    k = bins.n_classes
    cls = {r.name: np.concatenate(pooled[r.name]["cls"]) for r in recipes}
    for r in recipes:
        c = cls[r.name]
        out[r.name] = {"macro_f1": macro_f1(y, c, k),
                       "macro_f1_ci95": list(bootstrap_macro_f1(y, c, k, gr, seed=seed)),
                       "macro_f1_at_goal_snr": macro_f1(y[ag], c[ag], k)}
    a, b = recipes[0].name, recipes[1].name
    ca, cb = cls[a], cls[b]

    out["difference"] = {"what": f"{a} - {b}",
                         "macro_f1": macro_f1(y, ca, k) - macro_f1(y, cb, k),
                         "ci95": list(bootstrap_macro_f1(y, ca, k, gr, seed=seed, versus=cb))}
    proba = np.concatenate(pooled[a]["proba"])
    out["auc_vs_healthy"] = auc_table(lv[ag], proba[ag], gr[ag], bins, seed)
    return out


# ------------------------------------------------------------------------------------------
# detectability


#: Probabilities are clipped to [ε, 1 − ε] before their log-odds (:func:`alarm_threshold`)
#: unless the caller knows their resolution (a forest's: half a vote, 1 / (2T)).
PROBABILITY_CLIP = 1e-6
#: Confidence of the bounds the detectability table states (false alarms, detection).
RESOLUTION_CONFIDENCE = 0.95


def _log_odds(p: np.ndarray, clip: float | None = None) -> np.ndarray:
    eps = PROBABILITY_CLIP if clip is None else clip
    q = np.clip(np.asarray(p, dtype=float), eps, 1.0 - eps)
    return np.log(q / (1.0 - q))


def alarm_threshold(healthy: np.ndarray, far: float, probability: bool = False,
                    clip: float | None = None) -> float:
    """The alarm threshold for false-alarm rate ``far`` from healthy scores.

    The larger of their empirical (1 − far) quantile and the Gaussian one,
    mean + z_(1−far) · std: with a few dozen healthy records the empirical 1 %
    quantile is about their maximum, and the Gaussian one does not rest on one
    record.  A Gaussian tail cannot hold on a score bounded above within it — a
    probability: mean + 2.33 std of 36 forest votes of healthy records read 1.006,
    above any score — so a probability's tail is fitted on its log-odds
    ln(s / (1 − s)), which has no bound (s clipped to [ε, 1 − ε], ε = ``clip``,
    default :data:`PROBABILITY_CLIP`; ``probability=True``).  ε is the score's
    resolution: a forest of 100 trees that gives a healthy record 0 says "below half
    a vote", 0.005; read at 1e-6 that one record (log-odds −13.8 against −4.6 for one
    vote) set the threshold of `gearcm run --realism ideal` at 0.997 instead of 0.84.
    """
    h = np.asarray(healthy, dtype=float)
    z = _z(far)
    if probability:
        t = _log_odds(h, clip)
        gauss = float(1.0 / (1.0 + np.exp(-(t.mean() + z * t.std(ddof=1)))))
    else:
        gauss = float(h.mean() + z * h.std(ddof=1))
    return max(float(np.quantile(h, 1 - far)), gauss)


def rate_bounds(k: int, n: int, confidence: float = RESOLUTION_CONFIDENCE
                ) -> tuple[float, float]:
    """One-sided Clopper-Pearson bounds (lower, upper) of a rate seen as k of n."""
    from scipy.stats import beta

    a = 1.0 - confidence
    lower = 0.0 if k == 0 else float(beta.ppf(a, k, n - k + 1))
    upper = 1.0 if k == n else float(beta.ppf(1 - a, k + 1, n - k))
    return lower, upper


def false_alarm_resolution(n_healthy: int, false_alarms: int, far: float,
                           confidence: float = RESOLUTION_CONFIDENCE) -> dict:
    """What ``n_healthy`` healthy records can say about a false-alarm rate ``far``.

    The smallest rate they resolve is 1 / n; with k alarms among them the rate is
    below the Clopper-Pearson upper bound at ``confidence``; to show a rate ≤ far
    empirically (no alarm among n) needs n ≥ ln(1 − confidence) / ln(1 − far)
    records (299 for 1 % at 95 %).  Below that the threshold rests on the fitted tail.
    """
    need = int(np.ceil(np.log(1 - confidence) / np.log(1 - far)))
    return {"healthy_records": int(n_healthy), "false_alarms": int(false_alarms),
            "false_alarm_rate": false_alarms / n_healthy,
            "false_alarm_upper": rate_bounds(false_alarms, n_healthy, confidence)[1],
            "smallest_empirical_rate": 1.0 / n_healthy, "records_for_empirical": need,
            "basis": "empirical" if n_healthy >= need else "tail model",
            "confidence": confidence}


def _crossfit_false_alarms(s: np.ndarray, healthy: np.ndarray, rpm: np.ndarray, far: float,
                           probability: bool, clip: float | None
                           ) -> tuple[int, int] | None:
    """False alarms of each speed's healthy records against a threshold set on the
    other speeds' healthy records alone: (alarms, records), or None with one speed."""
    speeds = np.unique(rpm[healthy])
    if speeds.size < 2:
        return None
    alarms = n = 0
    for v in speeds:
        own, rest = healthy & np.isclose(rpm, v), healthy & ~np.isclose(rpm, v)
        if rest.sum() < 2:
            continue
        thr = alarm_threshold(s[rest], far, probability, clip)
        alarms += int((s[own] > thr).sum())
        n += int(own.sum())
    return (alarms, n) if n else None


def detectability(table: pd.DataFrame, score: np.ndarray, *, far: float = 0.01,
                  pod: float = 0.9, bins: SeverityBins | None = None,
                  probability: bool = False, upper: float | None = None,
                  clip: float | None = None) -> dict:
    """Smallest crack level detected with probability ≥ ``pod`` at false-alarm rate ``far``.

    The alarm threshold is set per SNR on the healthy records pooled over
    operating points (a monitoring system has one threshold per sensor chain),
    by :func:`alarm_threshold` (on the log-odds when ``probability``).
    Then for each operating point (rpm, torque) and SNR the probability of
    detection of each crack level is the fraction of its records above the
    threshold; the map holds the smallest level with POD ≥ ``pod`` (None: none).

    What the records can resolve is stated beside it (:func:`false_alarm_resolution`,
    and a one-sided lower bound of each POD): a few dozen healthy records cannot
    show 1 % false alarms empirically, so the threshold then rests on the fitted
    tail; the false alarms of each speed's healthy records against a threshold set
    on the other speeds' (``crossfit``) say whether that tail holds on unseen
    speeds.  A threshold at or above ``upper``, the largest value the score can
    take (1 for a probability), detects nothing by construction: its cells
    read "not resolvable" (``resolvable`` False), not "none".

    Parameters
    ----------
    table : held-out records (crack level, rpm, torque, SNR columns)
    score : crack score of each record (higher: more likely cracked), e.g. 1 − P(0 %)
    probability : the score is a probability (in [0, 1]): its Gaussian tail is fitted on
        the log-odds (:func:`alarm_threshold`)
    upper : the score's largest possible value (default 1 for a probability, else none)
    clip : a probability's resolution, where its log-odds are clipped (default
        :data:`PROBABILITY_CLIP`; a forest's: :attr:`learn.models.TrainedModel.probability_step`)
    """
    if not 0.0 < far < 1.0 or not 0.0 < pod <= 1.0:
        raise ValueError(f"far must be in (0, 1) and pod in (0, 1]; got far={far}, pod={pod}")
    bins = SeverityBins() if bins is None else bins
    upper = (1.0 if probability else np.inf) if upper is None else float(upper)
    level = severity_target(table)
    s = np.asarray(score, dtype=float)
    if s.shape != (len(table),):
        raise ValueError(f"score has shape {s.shape}; the table has {len(table)} records")
    if probability and s.size and (np.nanmin(s) < 0 or np.nanmax(s) > 1):
        raise ValueError("probability=True takes a score in [0, 1]; got "
                         f"{np.nanmin(s):g} .. {np.nanmax(s):g}")
    snr = condition_values(table, "snr_db") if "snr_db" in table.columns else np.full(len(s),
                                                                                       np.inf)
    rpm_all = table["rpm"].to_numpy(float)
    tq_all = table["torque_nm"].to_numpy(float)
    rows, thresholds = [], {}
    for sv in np.unique(snr):
        m = snr == sv
        h = s[m & (level == 0)]
        if h.size < 2:
            continue
        thr = alarm_threshold(h, far, probability, clip)
        resolvable = thr < upper
        key = None if np.isinf(sv) else float(sv)
        entry = {"threshold": thr, "resolvable": bool(resolvable),
                 **false_alarm_resolution(h.size, int((h > thr).sum()), far)}
        cf = _crossfit_false_alarms(s, m & (level == 0), rpm_all, far, probability, clip)
        if cf is not None:
            entry["crossfit"] = {"false_alarms": cf[0], "healthy_records": cf[1],
                                 "false_alarm_upper": rate_bounds(*cf)[1],
                                 "what": "each speed's healthy records against the "
                                         "threshold of the other speeds' healthy records"}
        thresholds[str(key)] = entry
        ops = sorted(set(zip(rpm_all[m], tq_all[m], strict=True)))
        for rpm, tq in ops:
            cell = m & np.isclose(rpm_all, rpm) & np.isclose(tq_all, tq)
            pods, lower = {}, {}
            for q in bins.levels_pct[1:]:
                c = cell & np.isclose(level, q)
                if c.any():
                    hits = int((s[c] > thr).sum())
                    pods[float(q)] = hits / int(c.sum())
                    lower[float(q)] = rate_bounds(hits, int(c.sum()))[0]
            smallest = next((q for q in sorted(pods) if pods[q] >= pod), None) \
                if resolvable else None
            rows.append({"snr_db": key, "rpm": rpm, "torque_nm": tq, "pod": pods,
                         "pod_lower": lower, "smallest_detected_pct": smallest,
                         "resolvable": bool(resolvable),
                         "records_per_level": int(min((cell & np.isclose(level, q)).sum()
                                                      for q in pods)) if pods else 0})
    eps = PROBABILITY_CLIP if clip is None else float(clip)
    return {"far": far, "pod": pod, "scale": "log-odds" if probability else "linear",
            "upper": upper, "clip": eps if probability else None,
            "thresholds": thresholds, "cells": rows,
            "rule": "threshold per SNR on pooled healthy held-out records: max(empirical "
                    f"{1 - far:g} quantile, mean + {_z(far):.3f} std)"
                    + (f" of the log-odds, probabilities read in [{eps:g}, 1 − {eps:g}]"
                       if probability else "")}


def _z(far: float) -> float:
    from statistics import NormalDist

    return NormalDist().inv_cdf(1 - far)


def plot_detectability(det: dict, path: str | Path) -> Path:
    """Heat map (speed × load) of the smallest crack level detected, one panel per SNR."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from learn.evaluate import save_figure

    snrs = sorted({c["snr_db"] for c in det["cells"]}, key=lambda v: -np.inf if v is None
                  else -v)
    fig, axes = plt.subplots(1, max(len(snrs), 1), figsize=(4.2 * max(len(snrs), 1), 4.0),
                             dpi=110, squeeze=False)
    im = None
    if not snrs:   # no operating point with healthy and cracked held-out records
        axes[0][0].text(0.5, 0.5, "no cell to map", ha="center", va="center")
        axes[0][0].set_axis_off()
    for ax, sv in zip(axes[0], snrs, strict=False):
        cells = [c for c in det["cells"] if c["snr_db"] == sv]
        rpms = sorted({c["rpm"] for c in cells})
        tqs = sorted({c["torque_nm"] for c in cells})
        grid = np.full((len(tqs), len(rpms)), np.nan)
        labels = {}
        for c in cells:
            v = c["smallest_detected_pct"]
            ij = (tqs.index(c["torque_nm"]), rpms.index(c["rpm"]))
            grid[ij] = 60.0 if v is None else v
            labels[ij] = "n/r" if not c.get("resolvable", True) else "—" if v is None \
                else f"{v:g}"
        im = ax.imshow(grid, origin="lower", cmap="viridis_r", vmin=0, vmax=60, aspect="auto")
        for (i, j), text in labels.items():
            ax.text(j, i, text, ha="center", va="center",
                    color="white" if grid[i, j] > 30 else "black", fontsize=8)
        ax.set_xticks(range(len(rpms)), [f"{r:g}" for r in rpms], fontsize=7)
        ax.set_yticks(range(len(tqs)), [f"{t:g}" for t in tqs], fontsize=7)
        ax.set_xlabel("speed [rpm]")
        ax.set_ylabel("torque [N m]")
        th = det["thresholds"].get(str(sv), {})
        basis = (f"\n{th['healthy_records']} healthy records: the threshold rests on the "
                 f"{'records' if th['basis'] == 'empirical' else 'fitted tail'}"
                 if "basis" in th else "")
        ax.set_title(f"SNR {'none' if sv is None else f'{sv:g} dB'}: smallest crack [%]\n"
                     f"POD ≥ {det['pod']:.0%} at {det['far']:.0%} false alarms{basis}",
                     fontsize=8)
    fig.subplots_adjust(top=0.8)   # room for the three-line titles
    if im is not None:
        fig.colorbar(im, ax=axes[0].tolist(), shrink=0.8,
                     label="crack level [%] (— none, n/r not resolvable)")
    return save_figure(fig, Path(path))


def plot_shift(report: dict, path: str | Path) -> Path:
    """Bars of macro-F1 at the goal SNR per split and pooled, one bar per recipe, 95 % CI.

    The goal line (macro-F1 0.9) is drawn; a split the table could not make is left out.
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from learn.evaluate import save_figure

    names = [r["name"] for r in report["recipes"]]
    groups, vals, los, his = [], [], [], []
    for split, e in report["splits"].items():
        if "skipped" in e:
            continue
        groups.append(split)
        sc = [e["recipes"][n]["at_goal_snr"] for n in names]
        vals.append([s["macro_f1"] for s in sc])
        los.append([s["macro_f1_ci95"][0] for s in sc])
        his.append([s["macro_f1_ci95"][1] for s in sc])
    if "pooled" in report:
        po = report["pooled"]
        groups.append("pooled")
        vals.append([po[n]["macro_f1"] for n in names])
        los.append([po[n]["macro_f1_ci95"][0] for n in names])
        his.append([po[n]["macro_f1_ci95"][1] for n in names])
    v, lo, hi = (np.asarray(a, float).reshape(len(groups), len(names)) for a in (vals, los, his))
    fig, ax = plt.subplots(figsize=(3.2 + 1.1 * max(len(groups), 1), 3.6), dpi=110)
    width = 0.8 / len(names)
    x = np.arange(len(groups))
    for j, n in enumerate(names):
        err = np.vstack([np.clip(v[:, j] - lo[:, j], 0, None), np.clip(hi[:, j] - v[:, j], 0,
                                                                        None)])
        ax.bar(x + (j - (len(names) - 1) / 2) * width, v[:, j], width, label=n,
               yerr=np.nan_to_num(err), capsize=2)
    goal = report["goal"]
    ax.axhline(goal["macro_f1"], color="k", lw=0.8, ls="--", label=f"goal {goal['macro_f1']}")
    if report.get("n_classes"):
        # a model that ignores the crack (a uniform guess) scores about 1/k
        ax.axhline(1.0 / report["n_classes"], color="grey", lw=0.8, ls=":",
                   label=f"chance (uniform guess) 1/{report['n_classes']}")
    ax.set_xticks(x, groups, fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel(f"macro-F1 at {scored_snr(goal)} (held out)", fontsize=8)
    ax.set_title("Domain shift: held-out conditions (95 % CI over operating points)",
                 fontsize=8)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.0, 1.0))
    fig.tight_layout()
    return save_figure(fig, Path(path))


def detectability_markdown(det: dict) -> str:
    """Markdown of a :func:`detectability` map, with what its records can resolve."""
    lines = [f"Smallest crack level detected with POD ≥ {det['pod']:.0%} at "
             f"{det['far']:.0%} false alarms ({det['rule']}).", ""]
    for key, t in det["thresholds"].items():
        sn = "no noise" if key == "None" else f"{float(key):g} dB"
        basis = "records" if t["basis"] == "empirical" else "fitted tail"
        line = (f"- {sn}: threshold {t['threshold']:.4g} from {t['healthy_records']} healthy "
                f"records, {t['false_alarms']} above it ({t['false_alarm_rate']:.1%}; "
                f"≤ {t['false_alarm_upper']:.1%} at {t['confidence']:.0%}); "
                f"{t['healthy_records']} records resolve {t['smallest_empirical_rate']:.1%} "
                f"empirically and {det['far']:.0%} needs ≥ {t['records_for_empirical']}, so "
                f"the threshold rests on the {basis}")
        if "crossfit" in t:
            c = t["crossfit"]
            line += (f"; each speed's healthy records against the other speeds' threshold: "
                     f"{c['false_alarms']} of {c['healthy_records']} false alarms "
                     f"(≤ {c['false_alarm_upper']:.1%})")
        if not t.get("resolvable", True):
            line += (f"; the threshold is at or above the score's largest value "
                     f"{det.get('upper', np.inf):g}: **not resolvable**")
        lines.append(line + ".")
    lines += ["", "| SNR [dB] | rpm | torque [N m] | smallest [%] | POD per level | "
              "records per level |", "|---|---|---|---|---|---|"]
    for c in det["cells"]:
        pods = ", ".join(f"{q:g}: {p:.2f}" for q, p in c["pod"].items())
        sm = "not resolvable" if not c.get("resolvable", True) else \
            "none" if c["smallest_detected_pct"] is None else f"{c['smallest_detected_pct']:g}"
        sn = "none" if c["snr_db"] is None else f"{c['snr_db']:g}"
        lines.append(f"| {sn} | {c['rpm']:g} | {c['torque_nm']:g} | {sm} | {pods} | "
                     f"{c['records_per_level']} |")
    n = min((c["records_per_level"] for c in det["cells"]), default=0)
    if n:
        k = int(np.ceil(det["pod"] * n - 1e-9))
        lines += ["", f"With {n} records per level (the fewest in a cell) a POD ≥ "
                  f"{det['pod']:.0%} means ≥ {k} of {n} detected; the one-sided "
                  f"{RESOLUTION_CONFIDENCE:.0%} lower bound of the POD at {k} of {n} is "
                  f"{rate_bounds(k, n)[0]:.2f}."]
    return "\n".join(lines) + "\n"


def shift_markdown(report: dict) -> str:
    """Markdown of a :func:`domain_shift` report: per split, the three recipes with intervals."""
    goal = report["goal"]
    names = [r["name"] for r in report["recipes"]]
    lines = ["## Domain shift: held-out conditions", "",
             f"{report['n_scored']} scored records; {report['n_baseline']} healthy commissioning "
             f"records are the baseline ({report['baseline_select']}, scope "
             f"{report['baseline_scope']}) and are never scored.  Intervals: "
             f"{report['interval']}.  Goal: macro-F1 ≥ {goal['macro_f1']} at "
             f"{goal['snr_db']:g} dB on every split.", "",
             "| split | " + " | ".join(f"{n} macro-F1 [95 % CI]" for n in names)
             + f" | {names[0]} at {scored_snr(goal)} | MAE [%] | out of envelope | goal |",
             "|---" * (len(names) + 5) + "|"]
    for name, e in report["splits"].items():
        if "skipped" in e:
            lines.append(f"| {name} | skipped: {e['skipped']} |" + " |" * (len(names) + 3))
            continue
        cells = []
        for n in names:
            s = e["recipes"][n]
            cells.append(f"{s['macro_f1']:.3f} [{s['macro_f1_ci95'][0]:.3f}, "
                         f"{s['macro_f1_ci95'][1]:.3f}]")
        p = e["recipes"][names[0]]
        f1g = p["at_goal_snr"]["macro_f1"]
        lines.append(f"| {name} | " + " | ".join(cells) + f" | {f1g:.3f} | "
                     f"{p['mae_pct']:.2f} | {p['out_of_envelope']:.0%} | "
                     f"{'met' if f1g >= goal['macro_f1'] else 'NOT met'} |")
    if "pooled" in report:
        po = report["pooled"]
        d = po["difference"]
        lines += ["", "Pooled over the splits: " + ", ".join(
            f"{n} {po[n]['macro_f1']:.3f} [{po[n]['macro_f1_ci95'][0]:.3f}, "
            f"{po[n]['macro_f1_ci95'][1]:.3f}]" for n in names)
            + f"; {d['what']} = {d['macro_f1']:+.3f} [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}] "
            f"(goal ≥ +{goal['pipeline_over_rf']})."]
        if po.get("auc_vs_healthy"):
            lines += ["", f"AUC healthy vs each level ({names[0]}, held out, "
                      f"{scored_snr(goal)}): " + ", ".join(
                          f"{r['level_pct']:g} %: {r['auc']:.3f} [{r['auc_ci95'][0]:.3f}, "
                          f"{r['auc_ci95'][1]:.3f}]" for r in po["auc_vs_healthy"])]
    if report.get("detector"):
        d = report["detector"]
        aucs = ", ".join(f"{r['level_pct']:g} %: {r['auc']:.3f} [{r['auc_ci95'][0]:.3f}, "
                         f"{r['auc_ci95'][1]:.3f}]" for r in d["auc_vs_healthy"]) or \
            "n/a (no healthy record among the scored ones at the goal SNR)"
        lines += ["", f"Detection statistic `{d['statistic']}` ({d['what']}), AUC healthy vs "
                  "each level at the goal SNR: " + aucs]
    lines += ["", "Per held-out condition (macro-F1):", ""]
    for name, e in report["splits"].items():
        if "skipped" in e:
            continue
        cells = []
        for f in e["folds"]:
            tag = " (extrapolation)" if f.get("extrapolation") else ""
            cells.append(f"{f['held_out']}{tag}: " + " / ".join(f"{f[n]:.2f}" for n in names))
        lines.append(f"- {name} ({' / '.join(names)}): " + "; ".join(cells))
    return "\n".join(lines) + "\n"
