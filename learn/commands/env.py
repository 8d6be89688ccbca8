"""``gearcm env evaluate`` / ``gearcm env train``: maintenance policies on ``gearcm/GearCrack-v0``.

``evaluate`` plays N seeded episodes of each policy on one preset (or
``--preset all``): random, fixed-interval replacement, inspect-every-k, a
threshold on each feature, the classifier-threshold policy (the model of
``--model``, else a classifier trained on fast-mode surface samples) — each
tuned on episodes of its own seeds — the oracle (dynamic programming on the
hidden state), the POMDP-aware belief policy, and a learned policy given by
``--learned`` (a file of ``gearcm env train``).  It prints the mean return
with its 95 % Student-t interval, the value of information (oracle − best
observable policy) and the part of the oracle's lead over the best simple
baseline that each other policy closes.

``train`` trains a Stable-Baselines3 PPO policy (the optional extra
``pip install "gearcm[rl]"``) on a preset and saves its weights to ``OUT/policy.npz``
(no pickle) for ``evaluate --learned OUT``.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from synth.app.cli import (
    UserError,
    add_force_option,
    non_negative_int,
    options_in_errors,
    parse_rpm,
)

NAME = "env"
HELP = "maintenance-decision environment: evaluate policies, train a learned one"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from learn.choices import ENV_PRESETS as PRESETS

    parser.add_argument("action", choices=("evaluate", "train"), help="what to do")
    parser.add_argument("--preset", default="default", choices=(*PRESETS, "all"),
                        help="scenario preset (default: the preset named %(default)r; 'all': every "
                             "preset)")
    parser.add_argument("--episodes", type=int, default=100,
                        help="seeded episodes per policy (default %(default)s)")
    parser.add_argument("--seed", type=non_negative_int("--seed"), default=0,
                        help="seed of the first episode (a whole number >= 0)")
    parser.add_argument("--mode", choices=("fast", "exact"), default="fast",
                        help="evaluation episodes: fast (response surface) or exact "
                             "(simulate every record); tuning is always fast")
    parser.add_argument("--episode-steps", type=int, default=None,
                        help="intervals per episode (at most 100000 without --force; default: the "
                             "registration's 200)")
    parser.add_argument("--tune-episodes", type=int, default=16,
                        help="episodes per candidate when tuning the baselines")
    for name in ("revenue", "inspect-cost", "replace-cost", "failure-cost"):
        parser.add_argument(f"--{name}", type=float, default=None,
                            help="in units of one interval's production (default: the preset's)")
    parser.add_argument("--snr-db", type=float, default=None,
                        help="signal-to-noise ratio of the records in dB (default: the preset's)")
    parser.add_argument("--duration", type=float, default=None,
                        help="record length in s (default: the preset's)")
    parser.add_argument("--fs", type=float, default=None,
                        help="sampling rate in Hz (default: the preset's)")
    parser.add_argument("--rpm", type=str, default=None,
                        help="grid speeds in rpm, a value or START:STOP:STEP (default: the "
                             "preset's)")
    parser.add_argument("--torque", type=float, nargs="+", default=None,
                        help="grid torques in N m (default: the preset's)")
    parser.add_argument("--surface-step", type=float, default=None,
                        help="level step of the fast-mode surface in %% (default 2)")
    parser.add_argument("--surface-repeats", type=int, default=None,
                        help="records per surface node (default 48)")
    parser.add_argument("--model", type=Path, default=None,
                        help="severity model from gearcm train for the classifier policy "
                             "(its features must be ones the env observes; default: a "
                             "classifier trained on fast-mode surface samples)")
    parser.add_argument("--learned", type=Path, default=None,
                        help="evaluate: a learned policy saved by gearcm env train: its "
                             "--out folder or the policy.npz file (default: none)")
    parser.add_argument("--no-oracle", action="store_true",
                        help="skip the oracle and the belief policy (no dynamic programming)")
    parser.add_argument("--timesteps", type=int, default=200000,
                        help="train: environment steps of PPO (default %(default)s)")
    parser.add_argument("--out", type=Path, default=None,
                        help="train: folder to write the policy to (OUT/policy.npz; no default, "
                             "train needs it)")
    parser.add_argument("--cache-dir", type=Path, default=None,
                        help="response-surface cache folder (default: the user cache)")
    add_force_option(parser)


#: Most episodes per policy (and per tuning candidate) without --force.
MAX_EPISODES = 10_000
#: Most intervals per episode without --force (500 x the registration's 200).
MAX_EPISODE_STEPS = 100_000


def _check(args, rpms, record) -> None:
    """Caps and the options' ranges before any work; the preset supplies what is not given."""
    from synth.checks import check_count, check_record_settings, check_value

    check_count("--episodes", args.episodes, MAX_EPISODES, "env.MAX_EPISODES", args.force)
    check_count("--tune-episodes", args.tune_episodes, MAX_EPISODES, "env.MAX_EPISODES",
                args.force)
    if args.episode_steps is not None:
        if args.episode_steps < 1:
            raise UserError(f"--episode-steps must be >= 1, got {args.episode_steps}")
        check_count("--episode-steps", args.episode_steps, MAX_EPISODE_STEPS,
                    "env.MAX_EPISODE_STEPS", args.force)
    if args.snr_db is not None:
        check_value("snr_db", args.snr_db, "--snr-db")
    for t in args.torque or ():
        check_value("torque_nm", t, "--torque")
    if args.fs is not None:
        check_value("fs_hz", args.fs, "--fs")
    if args.duration is not None:
        check_value("duration_s", args.duration, "--duration")
    if args.rpm is not None or args.fs is not None or args.duration is not None:
        from features.table import FeatureOptions

        fs = record.fs_hz if args.fs is None else args.fs
        duration = record.duration_s if args.duration is None else args.duration
        names = {"rpm": "--rpm", "fs_hz": "--fs", "duration_s": "--duration"}
        for rpm in (min(rpms), max(rpms)):  # the band the observed features use
            check_record_settings(rpm=rpm, fs_hz=fs, duration_s=duration,
                                  names=names, harmonics=FeatureOptions().harmonics,
                                  force=args.force)


def _env_kwargs(args, preset: str) -> dict:
    from dataclasses import replace

    from learn.env.presets import preset_values

    values = preset_values(preset)
    rpms = [float(v) for v in parse_rpm(args.rpm)] if args.rpm is not None else \
        [float(v) for v in values["rpms"]]
    _check(args, rpms, values["record"])
    if args.cache_dir is not None and args.cache_dir.exists() and not args.cache_dir.is_dir():
        raise UserError(f"--cache-dir {args.cache_dir} is not a folder")
    kw = {k: v for k, v in (("revenue", args.revenue), ("inspect_cost", args.inspect_cost),
                            ("replace_cost", args.replace_cost),
                            ("failure_cost", args.failure_cost)) if v is not None}
    rec = {k: v for k, v in (("snr_db", args.snr_db), ("duration_s", args.duration),
                             ("fs_hz", args.fs)) if v is not None}
    record = preset_values(preset)["record"]
    if args.model is not None:
        from learn.persist import load_model

        args._model = load_model(args.model)
        rec["features"] = tuple(args._model.feature_names)
    if rec:
        try:
            record = replace(record, **rec)
        except ValueError as exc:
            raise UserError(f"record settings: {exc}") from None
    if args.rpm is not None:
        kw["rpms"] = tuple(float(v) for v in parse_rpm(args.rpm))
    if args.torque is not None:
        kw["torques"] = tuple(args.torque)
    if args.surface_step is not None:
        from learn.env.surface import level_steps

        if not 0.1 <= args.surface_step <= 25:
            raise UserError(f"--surface-step must be in [0.1, 25] %, got {args.surface_step}")
        kw["surface_levels"] = level_steps(args.surface_step)
    if args.surface_repeats is not None:
        kw["surface_repeats"] = args.surface_repeats
    if args.episode_steps is not None:
        if args.episode_steps < 1:
            raise UserError(f"--episode-steps must be >= 1, got {args.episode_steps}")
        kw["max_episode_steps"] = args.episode_steps
    return {"preset": preset, "record": record, "cache_dir": args.cache_dir, **kw}


def _make(mode: str, kw: dict):
    import gymnasium

    import learn.env

    try:
        return gymnasium.make(learn.env.ENV_ID, mode=mode, **kw)
    except ValueError as exc:
        raise UserError(str(exc)) from None


def _say(message: str) -> None:  # progress on stderr, so --json stays one object
    print(f"gearcm env: {message}", file=sys.stderr)


@options_in_errors({"GearCrackEnv.revenue": "--revenue",
                    "GearCrackEnv.inspect_cost": "--inspect-cost",
                    "GearCrackEnv.replace_cost": "--replace-cost",
                    "GearCrackEnv.failure_cost": "--failure-cost",
                    "SurfaceGrid.repeats": "--surface-repeats"})
def run(args: argparse.Namespace) -> dict:
    from learn.env.presets import PRESETS

    if args.episodes < 2:
        raise UserError(f"--episodes must be >= 2 for a confidence interval, got {args.episodes}")
    if args.tune_episodes < 1:
        raise UserError(f"--tune-episodes must be >= 1, got {args.tune_episodes}")
    if args.action == "evaluate" and args.out is not None:
        # it was ignored: the user looked for files that never came
        raise UserError("--out is gearcm env train's policy folder; gearcm env evaluate "
                        "writes no files (it prints its study; --json for one JSON object)")
    if args.action == "train" and args.learned is not None:
        raise UserError("--learned goes with gearcm env evaluate (the policy to score); "
                        "gearcm env train writes one to --out")
    args._model = None
    presets = list(PRESETS) if args.preset == "all" else [args.preset]
    if args.action == "train":
        return _train(args, presets)
    out = {"mode": args.mode, "episodes": args.episodes, "seed": args.seed, "presets": {}}
    from synth.app.progress import progress_bar

    shown = not getattr(args, "json", False)
    for preset in presets:
        kw = _env_kwargs(args, preset)
        # a surface that is not cached takes minutes to build: its nodes get a bar
        env = _make("fast", {**kw, "surface_progress": progress_bar(
            f"gearcm env: {preset} surface", enabled=shown, unit="node")})
        eval_env = _make("exact", kw) if args.mode == "exact" else None
        learned = None
        if args.learned is not None:
            from learn.env.learned import load_learned

            try:
                learned = load_learned(args.learned, env)
            except ValueError as exc:
                raise UserError(f"--learned {args.learned}: {exc}") from None
        from learn.env.evaluate import study, study_text

        _say(f"preset {preset}")
        res = study(env, args.episodes, args.seed, model=args._model, learned=learned,
                    eval_env=eval_env, n_tune=args.tune_episodes,
                    with_oracle=not args.no_oracle, with_belief=not args.no_oracle,
                    progress=_say,
                    bar=lambda label: progress_bar(f"gearcm env: {label}", enabled=shown,
                                                   unit="episode"))
        out["presets"][preset] = res
        if shown:
            print(study_text(preset, res))
    return out


def _train(args, presets) -> dict:
    from learn.env.learned import save_learned, train_ppo

    if len(presets) != 1:
        raise UserError("gearcm env train takes one --preset")
    if args.out is None:
        raise UserError("gearcm env train needs --out FOLDER (it writes FOLDER/policy.npz)")
    if args.timesteps < 1000:
        raise UserError(f"--timesteps must be >= 1000, got {args.timesteps}")
    from learn.env.learned import POLICY_FILE
    from synth.folders import check_folder, prepare_folder, refuse_file_form

    refuse_file_form(args.out, ".npz", POLICY_FILE)
    check_folder(args.out, "policy")  # refuse a wrong --out before the training, not after
    kw = _env_kwargs(args, presets[0])
    try:
        model = train_ppo(lambda: _make("fast", kw), args.timesteps, seed=args.seed,
                          progress=_say)
    except ImportError as exc:
        raise UserError(f"{exc}; install the optional extra: pip install 'gearcm[rl]'") from None
    prepare_folder(args.out, "policy")
    path = save_learned(model, args.out / POLICY_FILE, preset=presets[0], timesteps=args.timesteps)
    if not getattr(args, "json", False):
        print(f"wrote {path}")
    return {"preset": presets[0], "timesteps": args.timesteps, "out": str(path)}
