"""Oracle dynamic programming, the belief filter and policy, the learned-policy file."""

from __future__ import annotations

import math

import gymnasium
import numpy as np
import pytest
from test_env import synthetic_surface  # tests/ is on sys.path (pytest prepend mode)

import learn.env
from learn.env.belief import BeliefFilter, BeliefPolicy
from learn.env.evaluate import evaluate_policy, mean_ci, run_episode
from learn.env.oracle import DecisionModel, OracleDP, OraclePolicy
from learn.env.policies import FixedIntervalPolicy, InspectEveryKPolicy

H = 60  # a short horizon keeps the episodes cheap


def make(noise=0.3, **kw):
    surf = synthetic_surface(noise=noise)
    return gymnasium.make(learn.env.ENV_ID, surface=surf, rpms=(1000.0,), torques=(10.0,),
                          record=surf.grid.record, max_episode_steps=H, **kw)


@pytest.fixture(scope="module")
def env():
    return make(failure_cost=200.0)


@pytest.fixture(scope="module")
def dp(env):
    return OracleDP(DecisionModel(env))


def test_dp_expected_return_equals_the_oracles_simulated_mean(env, dp):
    """The grid DP's value against the continuous-state environment it models."""
    assert dp.model.horizon == H
    res = evaluate_policy(env, OraclePolicy(env, dp), 120, seed=0)
    m, lo, hi = res["mean_return"], *res["ci95"]
    # Sampling error of 120 episodes plus the grid's: C in 9 classes, 400 damage nodes
    # (the oracle acts on the nearest class, so it can only lose a little).
    assert lo - 0.01 * abs(m) <= dp.expected_return <= hi + 0.01 * abs(m), (m, lo, hi,
                                                                             dp.expected_return)
    fixed = evaluate_policy(env, FixedIntervalPolicy(env, 25), 120, seed=0)
    assert res["ci95"][0] > fixed["ci95"][1]  # seeing the crack is worth a lot here


def test_belief_prediction_matches_monte_carlo_growth(env, dp):
    """The filter's transition (shifts on the damage grid) against the growth law itself."""
    e = env.unwrapped
    g = e.growth
    f = BeliefFilter(dp.model, e.surface)
    for _ in range(30):
        f.predict(0)
    rng = np.random.default_rng(1)
    lv = []
    for _ in range(4000):
        level, c = g.new_gear(rng)
        for _ in range(30):
            level = g.grow_one(level, e._cycles[0], 10.0, g.interval_c(c, rng))
        lv.append(level)
    lv = np.array(lv)
    alive = lv < e.critical_level_pct
    marginal = f.b.sum(axis=1)
    mean = float(marginal @ dp.model.levels)
    assert mean == pytest.approx(lv[alive].mean(), rel=0.03)
    cdf = np.cumsum(marginal)
    med = float(np.interp(0.5, cdf, dp.model.levels))
    assert med == pytest.approx(np.median(lv[alive]), rel=0.03)


def test_belief_tracks_the_crack_with_informative_features_only():
    """With a revealing surface the posterior follows the hidden level; without, it cannot."""

    def tracking_error(noise):
        env = make(noise=noise)
        pol = BeliefPolicy(env)
        errs = []
        for seed in range(3):
            obs, info = env.reset(seed=seed)
            pol.reset()
            for _ in range(40):
                pol(obs, info)
                pol._last = (0, 0)  # pretend we kept running, whatever it chose
                errs.append(abs(pol.filter.level_mean() - info["crack_level_pct"]))
                obs, _, term, trunc, info = env.step(0)
                if term or trunc:
                    break
        return float(np.mean(errs))

    assert tracking_error(0.3) < 0.5 * tracking_error(100.0)


def test_inspection_concentrates_the_belief(env, dp):
    f = BeliefFilter(dp.model, env.unwrapped.surface)
    for _ in range(20):
        f.predict(0)
    f.correct_inspection(23.0, 0.5)
    assert f.level_mean() == pytest.approx(23.0, abs=0.5)


def test_belief_policy_closes_the_gap_on_a_partly_observed_problem():
    """Weak features, cheap inspections: the belief policy beats inspect-every-k."""
    env = make(noise=3.0, inspect_cost=0.2, failure_cost=200.0)
    dp = OracleDP(DecisionModel(env))
    best_k = max((evaluate_policy(env, InspectEveryKPolicy(env, k, q), 12,
                                  seed=10 ** 6)["mean_return"], k, q)
                 for k in (3, 6, 10) for q in (15.0, 25.0))
    simple = evaluate_policy(env, InspectEveryKPolicy(env, best_k[1], best_k[2]), 40, seed=0)
    belief = evaluate_policy(env, BeliefPolicy(env, dp), 40, seed=0)
    d = np.asarray(belief["returns"]) - np.asarray(simple["returns"])
    assert mean_ci(d)[1] > 0  # paired: better on the same episodes


def test_learned_policy_file_round_trip_and_checks(tmp_path, env):
    from learn.env.learned import FORMAT, LearnedPolicy, load_learned, observation_scaling

    e = env.unwrapped
    n = len(e.observation_names)
    rng = np.random.default_rng(0)
    w = {"mlp_extractor.policy_net.0.weight": rng.normal(size=(8, n)),
         "mlp_extractor.policy_net.0.bias": np.zeros(8),
         "mlp_extractor.policy_net.2.weight": rng.normal(size=(8, 8)),
         "mlp_extractor.policy_net.2.bias": np.zeros(8),
         "action_net.weight": rng.normal(size=(3, 8)), "action_net.bias": np.zeros(3)}
    scaling = observation_scaling(env)
    path = tmp_path / "P" / "policy.npz"   # a gearcm env train --out folder
    path.parent.mkdir()
    np.savez(path, meta=np.array(f'{{"format": "{FORMAT}", "preset": "x"}}'),
             **{f"w:{k}": v for k, v in w.items()}, **{f"s:{k}": v for k, v in scaling.items()})
    pol = load_learned(path, env)
    ref = LearnedPolicy(w, scaling, len(e.feature_names))
    obs, info = env.reset(seed=0)
    assert pol(obs) == ref(obs) and pol.name == "ppo-x"
    assert load_learned(path.parent, env)(obs) == pol(obs)   # the folder names its policy.npz
    assert run_episode(env, pol, 0)["steps"] >= 1
    np.savez(tmp_path / "bad.npz", meta=np.array('{"format": "other"}'))
    with pytest.raises(ValueError, match="format"):
        load_learned(tmp_path / "bad.npz", env)
    with pytest.raises(ValueError, match="no such file"):
        load_learned(tmp_path / "none.npz", env)


def test_ppo_numpy_forward_pass_equals_stable_baselines3(tmp_path, env):
    """Only with the optional extra gearcm[rl] (torch, stable-baselines3)."""
    pytest.importorskip("stable_baselines3")
    import torch

    from learn.env.learned import ScaledObservation, load_learned, save_learned, train_ppo

    model = train_ppo(lambda: make(), 1024, seed=0, n_envs=2)
    path = save_learned(model, tmp_path / "ppo.npz", preset="test")
    pol = load_learned(path, env)
    wrapped = ScaledObservation(make())
    for seed in range(5):
        obs, _ = env.reset(seed=seed)
        x = wrapped.observation(obs)
        with torch.no_grad():
            ref, _ = model.predict(x, deterministic=True)
        assert pol(obs) == int(ref)
    assert math.isfinite(run_episode(env, pol, 0)["return"])


def test_episode_progress_counts_every_episode_and_changes_no_result(env):
    """evaluate_policy and tune report (done, total) after each episode, in order, the
    tuning over all candidates' episodes; the results are those of a run without it."""
    from learn.env.evaluate import tune

    seen: list = []
    pol = FixedIntervalPolicy(env, 20)
    with_bar = evaluate_policy(env, pol, 5, seed=3, progress=lambda d, t: seen.append((d, t)))
    assert seen == [(i, 5) for i in range(1, 6)]
    assert with_bar == evaluate_policy(env, pol, 5, seed=3)
    seen.clear()
    cands = [FixedIntervalPolicy(env, t) for t in (10, 30, 50)]
    best = tune(env, cands, 4, seed=7, progress=lambda d, t: seen.append((d, t)))
    assert seen == [(i, 12) for i in range(1, 13)]
    assert best[1] == tune(env, cands, 4, seed=7)[1] and best[0] is tune(env, cands, 4, seed=7)[0]
