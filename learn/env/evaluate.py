"""Mean return of maintenance policies with 95 % intervals; tuning; the value of information.

Episode ``i`` of every policy starts from ``reset(seed=seed + i)``, so all
policies meet the same first gear and the same random stream (common random
numbers).  The interval is the Student-t interval of the mean over the N
episodes,

.. math:: \\bar R \\pm t_{0.975, N-1} \\, s / \\sqrt{N}.

The simple baselines (:mod:`learn.env.policies`) are tuned on their own
episodes (seeds from :data:`TUNING_SEED_OFFSET`), each over a small grid of
its parameters fixed here, so that each is the strongest of its kind.
:func:`study` evaluates them with the oracle (:mod:`learn.env.oracle`), the
POMDP-aware belief policy (:mod:`learn.env.belief`) and, if given, a learned
policy, and reports

- the value of information: oracle − best observable policy;
- the gap closed by a policy: (R − R_simple) / (R_oracle − R_simple), with
  R_simple the best simple baseline.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np
from scipy import stats

from synth.exceptions import InputError

from .policies import (
    ClassifierThresholdPolicy,
    FeatureThresholdPolicy,
    FixedIntervalPolicy,
    InspectEveryKPolicy,
    Policy,
    RandomPolicy,
    train_surface_classifier,
)

#: Seeds of the tuning episodes start here, far from evaluation seeds.
TUNING_SEED_OFFSET = 10 ** 6
TUNING_EPISODES = 16
FIXED_INTERVALS = tuple(range(4, 101, 4))
INSPECT_KS = (2, 3, 4, 6, 8, 12, 16)
INSPECT_THRESHOLDS_PCT = (10.0, 15.0, 20.0, 25.0, 30.0, 35.0)
FEATURE_Z = (2.0, 3.0, 4.0, 6.0, 8.0, 12.0, 16.0, 24.0, 32.0)
CLASSIFIER_THRESHOLDS_PCT = (10.0, 20.0, 30.0, 40.0)
SIMPLE = ("random", "fixed-interval", "inspect-every-k", "feature-threshold",
          "classifier-threshold")


def run_episode(env, policy, seed: int) -> dict:
    """Play one episode (until termination or truncation); its return, length and counts."""
    obs, info = env.reset(seed=seed)
    policy.reset()
    total, steps = 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs, info))
        total += float(reward)
        steps += 1
        if terminated or truncated:
            break
        if steps > 10 ** 7:
            raise RuntimeError("episode did not end: wrap the environment in a TimeLimit "
                               "(gymnasium.make does)")
    return {"return": total, "steps": steps, "failures": info["failures"],
            "replacements": info["replacements"], "inspections": info["inspections"]}


def mean_ci(values, level: float = 0.95) -> tuple[float, float, float]:
    """(mean, low, high) Student-t confidence interval of the mean."""
    x = np.asarray(values, dtype=float)
    if x.size < 2:
        raise InputError(f"a confidence interval needs at least 2 episodes, got {x.size}")
    m = float(x.mean())
    half = float(stats.t.ppf(0.5 + level / 2, x.size - 1) * x.std(ddof=1) / math.sqrt(x.size))
    return m, m - half, m + half


#: ``progress(done, total)`` over episodes, or None.
Progress = Callable[[int, int], None] | None


def _episodes(env, policy, seeds: range, progress: Progress) -> list[dict]:
    eps = []
    for s in seeds:
        eps.append(run_episode(env, policy, s))
        if progress is not None:
            progress(len(eps), len(seeds))
    return eps


def evaluate_policy(env, policy, n_episodes: int, seed: int = 0,
                    progress: Progress = None) -> dict:
    """Mean return with its 95 % interval over ``n_episodes`` seeded episodes."""
    if isinstance(n_episodes, bool) or int(n_episodes) != n_episodes or n_episodes < 2:
        raise InputError(f"n_episodes = {n_episodes!r} must be a whole number >= 2")
    from learn.models import limited_threads

    with limited_threads():  # one-row predictions: OpenMP start-up would dominate
        eps = _episodes(env, policy, range(seed, seed + int(n_episodes)), progress)
    returns = [e["return"] for e in eps]
    m, lo, hi = mean_ci(returns)
    settings = policy.settings() if hasattr(policy, "settings") else {"policy": policy.name}
    return {"policy": policy.name, "episodes": int(n_episodes), "mean_return": m,
            "ci95": [lo, hi], "returns": returns, "settings": settings,
            **{f"mean_{k}": float(np.mean([e[k] for e in eps]))
               for k in ("steps", "failures", "replacements", "inspections")}}


def tune(env, candidates, n_episodes: int = TUNING_EPISODES,
         seed: int = TUNING_SEED_OFFSET, progress: Progress = None) -> tuple[Policy, float]:
    """(best policy, its mean return) among ``candidates`` on the tuning episodes
    (``progress`` over all candidates' episodes)."""
    best, best_r = None, -math.inf
    from learn.models import limited_threads

    candidates = list(candidates)
    total = len(candidates) * n_episodes

    def each(k: int) -> Progress:
        return None if progress is None else \
            (lambda done, _: progress(k * n_episodes + done, total))

    with limited_threads():
        for k, pol in enumerate(candidates):
            eps = _episodes(env, pol, range(seed, seed + n_episodes), each(k))
            r = float(np.mean([e["return"] for e in eps]))
            if r > best_r:
                best, best_r = pol, r
    return best, best_r


def best_fixed_interval(env, candidates=FIXED_INTERVALS, n_episodes: int = TUNING_EPISODES,
                        seed: int = TUNING_SEED_OFFSET) -> int:
    """Replacement interval with the best mean return on tuning episodes (own seeds)."""
    pol, _ = tune(env, [FixedIntervalPolicy(env, t) for t in candidates], n_episodes, seed)
    return pol.interval


#: ``bar(label)``: a ``progress(done, total)`` for the episodes of one step, or None.
Bar = Callable[[str], Progress] | None


def _no_bar(label: str) -> Progress:
    return None


def simple_baselines(env, *, model=None, seed: int = 0, n_tune: int = TUNING_EPISODES,
                     progress: Callable[[str], None] | None = None,
                     bar: Bar = None) -> list[Policy]:
    """The simple baselines for ``env``, each tuned (module doc).

    One :class:`FeatureThresholdPolicy` per observed feature; the classifier
    policy uses ``model`` (a :class:`learn.models.TrainedModel`) or a classifier
    trained on surface samples.  ``progress`` gets a line per step, ``bar`` makes
    each step's episode counter.
    """
    say = progress or (lambda msg: None)
    bar = bar or _no_bar
    out: list[Policy] = [RandomPolicy(env, seed=seed)]

    def tuned(label: str, candidates) -> Policy:
        say(label)
        return tune(env, candidates, n_tune, progress=bar(label))[0]

    out.append(tuned("tuning the fixed replacement interval",
                     [FixedIntervalPolicy(env, t) for t in FIXED_INTERVALS]))
    out.append(tuned("tuning inspect-every-k",
                     [InspectEveryKPolicy(env, k, q) for k in INSPECT_KS
                      for q in INSPECT_THRESHOLDS_PCT]))
    for f in env.unwrapped.feature_names:
        out.append(tuned(f"tuning the threshold on {f}",
                         [FeatureThresholdPolicy(env, f, z) for z in FEATURE_Z]))
    if model is not None:
        clf = ClassifierThresholdPolicy.from_model(env, model)
    else:
        say("training the severity classifier on surface samples")
        c, levels = train_surface_classifier(env, seed=seed)
        clf = ClassifierThresholdPolicy(env, c, levels, env.unwrapped.feature_names)
    out.append(tuned("tuning the classifier threshold",
                     [clf.with_threshold(q) for q in CLASSIFIER_THRESHOLDS_PCT]))
    return out


def study(env, n_episodes: int = 100, seed: int = 0, *, model=None, learned=None,
          eval_env=None, n_tune: int = TUNING_EPISODES, with_oracle: bool = True,
          with_belief: bool = True, progress: Callable[[str], None] | None = None,
          bar: Bar = None) -> dict:
    """All policies on one environment: returns, intervals, value of information, gap closed.

    ``env`` (fast mode) is used for tuning and by the model-based policies;
    ``eval_env`` (default ``env``; e.g. an exact-mode twin) for the evaluation
    episodes.  ``learned`` is an extra policy (e.g. :mod:`learn.env.learned`).
    ``progress`` gets a line per step, ``bar(label)`` makes each step's episode
    counter (:func:`simple_baselines`).
    """
    from .belief import BeliefPolicy
    from .oracle import DecisionModel, OracleDP, OraclePolicy

    say = progress or (lambda msg: None)
    ev = env if eval_env is None else eval_env
    bar = bar or _no_bar
    policies = simple_baselines(env, model=model, seed=seed, n_tune=n_tune, progress=progress,
                                bar=bar)
    dp = None
    if with_oracle or with_belief:
        say("dynamic programming on the hidden state")
        dp = OracleDP(DecisionModel(env))
    if with_oracle:
        policies.append(OraclePolicy(env, dp))
    if with_belief:
        policies.append(BeliefPolicy(env, dp))
    if learned is not None:
        policies.append(learned)
    results = []
    for pol in policies:
        label = f"{pol.name}: {n_episodes} episodes"
        say(label)
        results.append(evaluate_policy(ev, pol, n_episodes, seed, progress=bar(label)))
    return summarize(results, dp_expected=None if dp is None else dp.expected_return)


def summarize(results: list[dict], dp_expected: float | None = None) -> dict:
    """Best simple baseline, value of information and the gap closed, from policy results."""
    by = {r["policy"]: r for r in results}
    simple = [r for r in results if r["policy"] in SIMPLE or
              r["policy"].startswith("threshold-")]
    best_simple = max(simple, key=lambda r: r["mean_return"]) if simple else None
    observable = [r for r in results if r["policy"] != "oracle"]
    best_obs = max(observable, key=lambda r: r["mean_return"]) if observable else None
    out = {"policies": [{k: v for k, v in r.items() if k != "returns"} for r in results],
           "best_simple": None if best_simple is None else best_simple["policy"],
           "best_observable": None if best_obs is None else best_obs["policy"]}
    if dp_expected is not None:
        out["dp_expected_return"] = dp_expected
    oracle = by.get("oracle")
    if oracle is not None and best_simple is not None:
        gap = oracle["mean_return"] - best_simple["mean_return"]
        out["value_of_information"] = oracle["mean_return"] - best_obs["mean_return"]
        out["oracle_minus_best_simple"] = gap
        out["oracle_beats_best_simple"] = bool(oracle["ci95"][0] > best_simple["ci95"][1])
        # paired differences (common random numbers): a tighter interval of the gap
        d = np.asarray(oracle["returns"]) - np.asarray(best_simple["returns"])
        out["gap_ci95_paired"] = list(mean_ci(d)[1:])
        out["gap_closed"] = {
            r["policy"]: (r["mean_return"] - best_simple["mean_return"]) / gap if gap > 0
            else None
            for r in results if r["policy"] not in ("oracle",) and r is not best_simple
            and r not in simple}
    return out


def study_text(preset: str, res: dict) -> str:
    """The console summary of one preset's :func:`study`: every policy's mean return
    with its 95 % interval and counts, the oracle's gap to the best simple baseline and
    the part of it each policy closes."""
    lines = [f"preset {preset}"]
    for r in res["policies"]:
        lo, hi = r["ci95"]
        lines.append(f"  {r['policy']:30s} mean return {r['mean_return']:8.2f}  95 % CI "
                     f"[{lo:8.2f}, {hi:8.2f}]  failures {r['mean_failures']:.2f}  "
                     f"replacements {r['mean_replacements']:.2f}  inspections "
                     f"{r['mean_inspections']:.2f}")
    if "value_of_information" in res:
        lo, hi = res["gap_ci95_paired"]
        beats = res.get("oracle_beats_best_simple")
        lines.append(f"  best simple baseline: {res['best_simple']}; oracle − best simple "
                     f"{res['oracle_minus_best_simple']:.2f} (paired 95 % CI [{lo:.2f}, "
                     f"{hi:.2f}])" + ("" if beats is None else
                                      f"; beyond both intervals: {beats}") +
                     f"; value of information {res['value_of_information']:.2f}")
        for name, g in res["gap_closed"].items():
            if g is not None:
                lines.append(f"  gap closed by {name}: {100 * g:.0f} %")
    return "\n".join(lines)


def describe(policy) -> dict:
    """The settings of a policy, for reports."""
    return policy.settings() if hasattr(policy, "settings") else {"policy": policy.name}
