"""gearcm/GearCrack-v0: growth law, gymnasium contract, presets, costs, baselines, CLI."""

from __future__ import annotations

import json
import math
import warnings

import gymnasium
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import learn.env
from learn.env import GearCrackEnv, ParisGrowth, RecordSettings, ResponseSurface, SurfaceGrid
from learn.env.evaluate import evaluate_policy, mean_ci, run_episode
from learn.env.gear_crack import drift_matrix
from learn.env.growth import PAPER_ROOT_THICKNESS, cycles_per_interval
from learn.env.policies import (
    ClassifierThresholdPolicy,
    FeatureThresholdPolicy,
    FixedIntervalPolicy,
    InspectEveryKPolicy,
    RandomPolicy,
    surface_samples,
    train_surface_classifier,
)
from learn.env.presets import PRESETS, preset_values
from learn.env.surface import level_steps
from synth.fracture import edge_crack_bending_factor

# Short, coarse records keep the exact mode to a fraction of a second a record.
RECORD = RecordSettings(duration_s=0.2, fs_hz=12800.0)
FEATS = ("fm4", "residual_rms", "skewness")


def synthetic_surface(rpms=(1000.0,), torques=(10.0,), record=None, noise=1.0):
    """A response surface with a made-up, crack-revealing mean (API tests, no physics)."""
    record = RecordSettings(features=FEATS) if record is None else record
    grid = SurfaceGrid(levels_pct=level_steps(), rpms=rpms, torques=torques, record=record,
                       repeats=2)
    lv = np.array(grid.levels_pct)[:, None, None]
    k = len(record.features)
    mean = np.empty((len(lv), len(rpms), len(torques), k))
    for j in range(k):
        mean[..., j] = (3.0 + j) * (1.0 + 0.002 * lv ** 2) * (-1.0 if j == 2 else 1.0)
    root = np.zeros(mean.shape + (k,))
    for j in range(k):
        root[..., j, j] = noise * (0.5 + 0.1 * j)
    return ResponseSurface(grid, mean, root)


@pytest.fixture(scope="module")
def surface():
    return synthetic_surface()


def make_env(surface, **kw):
    kw.setdefault("rpms", surface.grid.rpms)
    kw.setdefault("torques", surface.grid.torques)
    kw.setdefault("record", surface.grid.record)
    return gymnasium.make(learn.env.ENV_ID, surface=surface, **kw)


# -- growth -------------------------------------------------------------------------
@pytest.mark.parametrize("m", [2.0, 2.5, 3.0, 3.7])
def test_tabulated_growth_matches_the_closed_form_for_a_constant_geometry_factor(m):
    """Φ(s) = (s^(1-m/2) - s0^(1-m/2)) / ((1-m/2) F0^m) (m = 2: ln(s/s0) / F0^2)."""
    g = ParisGrowth(geometry="constant", m=m, c=6.9e-12 * 5.0 ** (3.0 - m))
    s0, s1 = 0.05, np.linspace(0.06, 0.55, 40)
    e = 1.0 - m / 2.0
    exact = np.log(s1 / s0) / 1.12 ** 2 if m == 2 else (s1 ** e - s0 ** e) / (e * 1.12 ** m)
    # Linear interpolation of the table in ln s with 6000 nodes: error <= h^2/8 |Φ''|,
    # h = ln(6000) / 6000 -> relative 1e-6 at most here.
    assert g.damage(100 * s1) - g.damage(100 * s0) == pytest.approx(exact, rel=2e-6)
    # and grow() over the cycles the closed-form Paris integration needs from 5 % to 30 %
    torque = 12.0
    dsigma = g.stress_per_torque * torque / 1e6
    d = g.root_thickness
    a0, a1 = s0 * d, 0.3 * d
    k = g.c * (1.12 * dsigma * math.sqrt(math.pi)) ** m
    n = math.log(a1 / a0) / k if m == 2 else (a0 ** e - a1 ** e) / ((m / 2 - 1) * k)
    assert g.grow(100 * s0, n, torque) == pytest.approx(30.0, rel=1e-5)


def test_root_crack_growth_matches_numerical_paris_integration_with_f_of_s():
    """da/dN = C (F(a/d) Δσ √(π a))^m, F from synth.fracture, integrated by solve_ivp."""
    g = ParisGrowth()
    torque, n = 12.0, 4e6
    d = g.root_thickness

    def rate(_, a):
        dk = edge_crack_bending_factor(min(a[0] / d, 0.6)) * g.stress_per_torque * torque / 1e6 \
            * np.sqrt(np.pi * a)
        return g.c * dk ** g.m

    sol = solve_ivp(rate, (0, n), [0.05 * d], rtol=1e-10, atol=1e-14)
    expected = sol.y[0, -1] / d * 100
    assert expected > 20.0  # grows into the region where F(s) rises
    assert g.grow(5.0, n, torque) == pytest.approx(expected, rel=1e-5)
    assert g.grow_one(5.0, n, torque, g.c) == pytest.approx(expected, rel=1e-5)


def test_growth_is_load_dependent_and_runs_away():
    g = ParisGrowth()
    n = g.cycles_to(4.0, 30.0, 10.0)
    assert g.grow(4.0, n, 10.0) == pytest.approx(30.0, rel=1e-6)
    assert math.isinf(g.grow(4.0, 10 * g.cycles_to(4.0, 55.0, 10.0), 10.0))
    assert g.cycles_to(4, 50, 5.0) / g.cycles_to(4, 50, 10.0) == pytest.approx(2.0 ** 3)
    # ΔK by hand at 50 %: F(0.5) (Brown-Srawley 1.4945) * 65.49 MPa * sqrt(pi * 0.5 d)
    assert g.stress_intensity_range(50.0, 10.0) == pytest.approx(
        1.4945 * 65.494 * math.sqrt(math.pi * 0.5 * PAPER_ROOT_THICKNESS), rel=1e-4)
    # F(s) < 1.12 at shallow cracks and > 1.12 deep: the constant-F law is slower at the end
    const = ParisGrowth(geometry="constant")
    assert g.cycles_to(30, 50, 10) < const.cycles_to(30, 50, 10)


def test_documented_default_life():
    hours = ParisGrowth().cycles_to(4.0, 50.0, 10.0) / cycles_per_interval(1000.0, 1.0)
    assert 150 < hours < 170  # module doc: about 166 h at 1000 rpm, 10 N m


def test_default_median_life_is_about_60_intervals():
    """The module doc's life, by an episode loop of its own over the default grid and drift."""
    g, rng, lives = ParisGrowth(), np.random.default_rng(0), []
    ops = [(n, t) for n in (800.0, 1000.0, 1200.0) for t in (5.0, 10.0, 15.0)]
    p = drift_matrix(3, 3, 0.3)
    for _ in range(400):
        level, c = g.new_gear(rng)
        o, n = rng.integers(9), 0
        while level < 50.0:
            rpm, torque = ops[o]
            level = g.grow(level, cycles_per_interval(rpm, 2.0), torque, g.interval_c(c, rng))
            n += 1
            o = rng.choice(9, p=p[o])
        lives.append(n)
    assert 52 <= np.median(lives) <= 70  # 400 gears: the median's sd is about 3 intervals


@pytest.mark.parametrize("kw,field", [({"c": -1.0}, "c"), ({"m": 9.0}, "m"),
                                      ({"initial_level_pct": (5.0, 2.0)}, "initial_level_pct"),
                                      ({"c_log_sd": float("nan")}, "c_log_sd"),
                                      ({"geometry": "round"}, "geometry")])
def test_growth_parameters_are_validated(kw, field):
    with pytest.raises(ValueError, match=f"ParisGrowth.{field}"):
        ParisGrowth(**kw)


# -- gymnasium contract ---------------------------------------------------------------
@pytest.mark.parametrize("preset", list(PRESETS))
def test_check_env_fast_every_preset_and_render_mode(preset):
    from gymnasium.utils.env_checker import check_env

    v = preset_values(preset)
    surf = synthetic_surface(v["rpms"], v["torques"], v["record"])
    for render_mode in (None, "ansi", "rgb_array"):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            env = gymnasium.make(learn.env.ENV_ID, preset=preset, surface=surf,
                                 render_mode=render_mode)
            check_env(env.unwrapped, skip_render_check=render_mode is None)


@pytest.mark.parametrize("preset", list(PRESETS))
def test_check_env_exact_every_preset(preset):
    # check_env also resets twice with one seed and compares: the exact mode's noise is seeded
    from dataclasses import replace

    from gymnasium.utils.env_checker import check_env

    v = preset_values(preset)
    rec = replace(v["record"], duration_s=0.35, fs_hz=12800.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(GearCrackEnv("exact", preset=preset, record=rec,
                               rpms=v["rpms"][:1], torques=v["torques"][:1]),
                  skip_render_check=True)


def test_time_limit_comes_from_the_registration(surface):
    env = make_env(surface)
    assert env.spec.max_episode_steps == learn.env.MAX_EPISODE_STEPS == 200
    env.reset(seed=0, options={"crack_level_pct": 1.0, "paris_c": 1e-15})  # never breaks
    flags = [env.step(1)[2:4] for _ in range(200)]
    assert flags[-1] == (False, True) and all(f == (False, False) for f in flags[:-1])
    raw = GearCrackEnv(surface=surface, rpms=(1000.0,), torques=(10.0,),
                       record=surface.grid.record)
    raw.reset(seed=0)
    assert not any(raw.step(1)[3] for _ in range(300))  # the env itself never truncates


def test_step_after_termination_raises_until_reset(surface):
    env = make_env(surface).unwrapped
    env.reset(seed=0, options={"crack_level_pct": 49.9})
    obs, r, term, trunc, info = env.step(0)
    assert term and info["failures"] == 1
    with pytest.raises(RuntimeError, match="terminated"):
        env.step(0)
    env.reset(seed=1)
    env.step(0)
    with pytest.raises(RuntimeError, match="before reset"):
        GearCrackEnv(surface=surface, rpms=(1000.0,), torques=(10.0,),
                     record=surface.grid.record).step(0)


def test_reset_options(surface):
    env = make_env(surface, rpms=(1000.0,), torques=(10.0,)).unwrapped
    _, info = env.reset(seed=0, options={"crack_level_pct": 12.5, "paris_c": 1e-11})
    assert info["crack_level_pct"] == 12.5 and info["paris_c"] == 1e-11
    with pytest.raises(ValueError, match="unknown"):
        env.reset(options={"level": 3})
    with pytest.raises(ValueError, match="crack_level_pct"):
        env.reset(options={"crack_level_pct": 60.0})
    with pytest.raises(ValueError, match="grid operating point"):
        env.reset(options={"rpm": 900.0})


def test_render_modes(surface):
    env = make_env(surface, render_mode="ansi")
    env.reset(seed=1)
    env.step(1)
    text = env.render()
    assert "crack" in text and "inspections 1" in text
    env = make_env(surface, render_mode="rgb_array")
    env.reset(seed=1)
    for _ in range(5):
        env.step(1)
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3 and img.std() > 0


def test_same_seed_same_episode(surface):
    def play(seed):
        env = make_env(surface)
        obs, info = env.reset(seed=seed)
        out = [obs]
        rng = np.random.default_rng(0)
        for _ in range(60):
            obs, r, term, trunc, info = env.step(int(rng.choice(3, p=[0.9, 0.05, 0.05])))
            out.append(np.append(obs, [r, info["crack_level_pct"]]))
            if term or trunc:
                break
        return out

    a, b, c = play(3), play(3), play(4)
    assert len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c, strict=False))


def test_vector_envs_sync_async_and_make_vec(surface):
    env = gymnasium.make("learn.env:" + learn.env.ENV_ID, surface=surface, rpms=(1000.0,),
                         torques=(10.0,), record=surface.grid.record)
    assert env.spec.id == "gearcm/GearCrack-v0"
    kw = dict(surface=surface, rpms=(1000.0,), torques=(10.0,), record=surface.grid.record)
    for vec in (gymnasium.vector.SyncVectorEnv([lambda: make_env(surface)] * 3),
                gymnasium.vector.AsyncVectorEnv([lambda: make_env(surface)] * 2),
                gymnasium.make_vec(learn.env.ENV_ID, num_envs=2, vectorization_mode="sync",
                                   **kw),
                gymnasium.make_vec(learn.env.ENV_ID, num_envs=2, vectorization_mode="async",
                                   **kw)):
        obs, _ = vec.reset(seed=11)
        assert obs.shape == (vec.num_envs, len(env.unwrapped.observation_names))
        done = 0
        for _ in range(120):  # across terminations and autoresets
            obs, rew, term, trunc, info = vec.step(np.zeros(vec.num_envs, dtype=int))
            assert vec.single_observation_space.contains(obs[0])
            done += int(term.sum())
        assert done >= 1 and not np.array_equal(obs[0], obs[1])
        vec.close()


def test_drift_matrix():
    p = drift_matrix(3, 2, 0.4)
    np.testing.assert_allclose(p.sum(axis=1), 1.0)
    assert p[0, 0] == pytest.approx(0.8) and p[0, 1] == pytest.approx(0.1)  # two of 4 ways
    assert p[0, 3] == 0.0  # no diagonal moves
    np.testing.assert_allclose(p, p.T)  # symmetric: the uniform start stays uniform
    assert drift_matrix(1, 1, 0.5)[0, 0] == 1.0


def test_actions_costs_inspection_error_and_windows(surface):
    env = make_env(surface, revenue=1.0, inspect_cost=2.0, replace_cost=10.0,
                   failure_cost=100.0, inspect_sd_pct=0.0).unwrapped
    names = env.observation_names
    obs, info = env.reset(seed=0)
    assert obs[names.index("revealed_level_pct")] == -1 and obs[names.index("age")] == 0
    obs, r, *_ = env.step(0)
    assert r == 1.0 and obs[names.index("age")] == 1
    level = env.step(0)[4]["crack_level_pct"]
    obs, r, _, _, info = env.step(1)
    assert r == -2.0 and info["crack_level_pct"] == level  # inspection: no growth
    assert obs[names.index("revealed_level_pct")] == pytest.approx(level, rel=1e-6)
    assert obs[names.index("since_inspection")] == 0
    assert env.step(0)[0][names.index("since_inspection")] == 1
    obs, r, _, _, info = env.step(2)
    assert r == -10.0 and obs[names.index("age")] == 0 and info["replacements"] == 1
    assert obs[names.index("revealed_level_pct")] == -1
    while True:
        obs, r, term, trunc, info = env.step(0)
        if term:
            break
    assert r == 1.0 - 100.0 and info["failures"] == 1 and info["crack_level_pct"] >= 50.0
    # inspection error: revealed - true has the stated standard deviation
    env = make_env(surface, inspect_sd_pct=2.0).unwrapped
    env.reset(seed=3, options={"crack_level_pct": 25.0})
    errs = [env.step(1)[0][names.index("revealed_level_pct")] - 25.0 for _ in range(800)]
    assert np.std(errs) == pytest.approx(2.0, rel=0.08)  # 800 draws: 2.5 % sd of the sd
    # windows: cost factor outside, to_window counts down
    env = make_env(surface, window_every=4, off_window_factor=3.0).unwrapped
    obs, _ = env.reset(seed=0)
    col = names.index("to_window")
    seen = [obs[col]]
    rewards = []
    for _ in range(5):
        obs, r, *_ = env.step(1)
        seen.append(obs[col])
        rewards.append(r)
    assert seen == [0, 3, 2, 1, 0, 3]
    assert rewards == [-2.0, -6.0, -6.0, -6.0, -2.0]


def test_operating_point_drifts_between_neighbours(surface):
    surf = synthetic_surface(rpms=(800.0, 1000.0, 1200.0), torques=(5.0, 10.0, 15.0))
    env = make_env(surf, drift=0.5).unwrapped
    env.reset(seed=0)
    ops = [env.step(1)[4]["op_index"] for _ in range(2000)]
    moves = [(a, b) for a, b in zip(ops, ops[1:], strict=False) if a != b]
    # moves: drift x (share of the 4 directions on the grid, 24 of 36 over the 9 points)
    assert len(moves) / len(ops) == pytest.approx(0.5 * 24 / 36, abs=0.04)
    assert all(abs(a // 3 - b // 3) + abs(a % 3 - b % 3) == 1 for a, b in moves)


@pytest.mark.parametrize("action", [3, -1, 1.5, "keep", None])
def test_invalid_actions_raise(surface, action):
    env = make_env(surface).unwrapped
    env.reset(seed=0)
    with pytest.raises(ValueError, match="action"):
        env.step(action)


@pytest.mark.parametrize("kw,field", [
    ({"mode": "quick"}, "mode"), ({"preset": "nope"}, "preset"),
    ({"interval_hours": -1.0}, "interval_hours"),
    ({"critical_level_pct": 60.0}, "critical_level_pct"),
    ({"failure_cost": float("nan")}, "failure_cost"), ({"drift": 1.5}, "drift"),
    ({"torques": (-5.0,)}, "torques"), ({"rpms": (900.0,)}, "surface"),
    ({"window_every": 2.5}, "window_every"), ({"off_window_factor": 0.5}, "off_window_factor"),
    ({"record": RecordSettings(duration_s=0.1)}, "record.duration_s"),
    ({"render_mode": "human"}, "render_mode")])
def test_invalid_constructor_parameters_raise(surface, kw, field):
    kw = {"surface": surface, "rpms": (1000.0,), "torques": (10.0,),
          "record": surface.grid.record, **kw}
    mode = kw.pop("mode", "fast")
    with pytest.raises(ValueError, match=f"GearCrackEnv.{field}"):
        GearCrackEnv(mode, **kw)


# -- baselines and evaluation --------------------------------------------------------------
def test_mean_ci_student_t():
    m, lo, hi = mean_ci([1.0, 2.0, 3.0, 4.0])
    assert m == 2.5 and hi - m == pytest.approx(3.182446 * math.sqrt(5 / 3) / 2, rel=1e-6)
    with pytest.raises(ValueError):
        mean_ci([1.0])


def test_baseline_policies_behave(surface):
    env = make_env(surface)
    ep = run_episode(env, FixedIntervalPolicy(env, 10), seed=0)
    assert ep["replacements"] == 200 // 11 and ep["inspections"] == 0 and ep["steps"] == 200
    ep = run_episode(env, InspectEveryKPolicy(env, k=5, threshold_pct=90.0), seed=0)
    assert ep["inspections"] >= 1 and ep["replacements"] == 0
    ep = run_episode(env, RandomPolicy(env, probabilities=(0, 0, 1)), seed=0)
    assert ep["replacements"] == 200
    with pytest.raises(ValueError, match="probabilities"):
        RandomPolicy(env, probabilities=(0.5, 0.5, 0.5))


def test_feature_threshold_policy_scores_against_the_healthy_gear(surface):
    env = make_env(surface)
    pol = FeatureThresholdPolicy(env, "skewness", 3.0)  # falls with the crack here
    assert pol.direction == -1.0
    names = env.unwrapped.observation_names
    obs = np.zeros(len(names), dtype=np.float32)
    obs[names.index("rpm")], obs[names.index("torque_nm")] = 1000.0, 10.0
    obs[names.index("skewness")] = -5.0 - 3.5 * 0.7  # healthy mean -5, sd 0.7
    assert pol.score(obs) == pytest.approx(3.5, rel=1e-5) and pol(obs) == 2
    with pytest.raises(ValueError, match="not observed"):
        FeatureThresholdPolicy(env, "m8a", 3.0)


def test_classifier_policy_replaces_deep_cracks(surface):
    env = make_env(surface)
    clf, levels = train_surface_classifier(env, n_samples=600, seed=0)
    x, level = surface_samples(env, 300, seed=1)
    pred = np.asarray(levels)[clf.predict(x)]
    assert np.mean(np.abs(pred - level) <= 10.0) > 0.8
    pol = ClassifierThresholdPolicy(env, clf, levels, env.unwrapped.feature_names,
                                    threshold_pct=30.0)
    assert pol._linear is not None  # the fast path decides as predict() does
    k = len(env.unwrapped.feature_names)
    obs = np.concatenate([x, np.zeros((len(x), len(pol.names) - k))], axis=1)
    assert [pol.predicted_level(o) for o in obs] == list(pred)
    res = evaluate_policy(env, pol, 5, seed=0)
    assert res["mean_failures"] == 0 and res["mean_replacements"] >= 1
    with pytest.raises(ValueError, match="does not observe"):
        ClassifierThresholdPolicy(env, clf, levels, ["m8a"])


def test_cli_env_evaluate_json(tmp_path, capsys):
    """Small real surface (one operating point, 10 % steps, 4 repeats): the whole study."""
    from synth.app.cli import main

    rc = main(["env", "evaluate", "--json", "--episodes", "3", "--tune-episodes", "1",
               "--episode-steps", "40",
               "--rpm", "1000", "--torque", "10", "--duration", "0.2", "--fs", "12800",
               "--surface-step", "10", "--surface-repeats", "4",
               "--cache-dir", str(tmp_path)])
    assert rc == 0
    out = json.loads(capsys.readouterr().out)["presets"]["default"]
    names = [p["policy"] for p in out["policies"]]
    assert names[:3] == ["random", "fixed-interval", "inspect-every-k"]
    assert {"threshold-fm4", "classifier-threshold", "oracle", "pomdp-belief"} <= set(names)
    for p in out["policies"]:
        assert p["ci95"][0] <= p["mean_return"] <= p["ci95"][1]
    assert "value_of_information" in out and "gap_closed" in out
    assert main(["env", "evaluate", "--episodes", "1"]) == 2


def test_cli_env_refuses_the_other_actions_options(tmp_path, capsys):
    """`gearcm env evaluate --out D` ran the whole study and wrote nothing to D (--out is
    train's policy folder): an option silently ignored.  Each action now refuses the
    other's file options, before any work."""
    from synth.app.cli import main

    small = ["--episodes", "2", "--tune-episodes", "1", "--episode-steps", "5", "--no-oracle",
             "--rpm", "1000", "--torque", "10", "--duration", "0.2", "--fs", "12800",
             "--surface-step", "25", "--surface-repeats", "2", "--cache-dir", str(tmp_path)]
    assert main(["env", "evaluate", *small, "--out", str(tmp_path / "P")]) == 2
    err = capsys.readouterr().err
    assert "--out" in err and "writes no files" in err
    assert not (tmp_path / "P").exists()
    assert main(["env", "train", "--learned", str(tmp_path / "p.npz"),
                 "--out", str(tmp_path / "P")]) == 2
    assert "--learned goes with gearcm env evaluate" in capsys.readouterr().err
