"""A learned maintenance policy: Stable-Baselines3 PPO [1] (optional extra ``gearcm[rl]``).

The agent sees the observation through :class:`ScaledObservation`: each
feature as a z-score against the healthy gear at the current operating point
(the surface's healthy mean and scatter, as :class:`FeatureThresholdPolicy`),
compressed by sign(z) log(1 + |z|) so that a deep crack's z of several hundred
does not swamp the others, and the state entries scaled to order one.

Training needs torch and stable-baselines3; evaluation does not: the policy
network's weights are saved as plain arrays (``.npz``, no pickle) with the
scaling, and :class:`LearnedPolicy` runs the network's forward pass (SB3's
default ``MlpPolicy``: two tanh layers of 64) in numpy, acting greedily.

References
----------
[1] J. Schulman, F. Wolski, P. Dhariwal, A. Radford, O. Klimov, Proximal policy
    optimization algorithms, arXiv:1707.06347, 2017; A. Raffin et al.,
    Stable-Baselines3: reliable reinforcement learning implementations, JMLR 22
    (2021) 1-8.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import gymnasium as gym
import numpy as np

from synth.files import atomic_write

FORMAT = "gearcm-learned-policy-1"
STATE_SCALE = {"rpm": 1000.0, "torque_nm": 10.0, "age": 50.0, "revealed_level_pct": 50.0,
               "since_inspection": 20.0, "to_window": 10.0}


def observation_scaling(env) -> dict:
    """Arrays of the scaling of :class:`ScaledObservation` for ``env`` (fast mode)."""
    e = env.unwrapped
    if e.surface is None:
        raise ValueError("the observation scaling needs a fast-mode environment")
    k = len(e.feature_names)
    mu0 = np.array([e.surface.mean_at(0.0, n, t) for n, t in e.operating_points])
    sd0 = np.array([np.sqrt(np.einsum("ij,ij->i", r, r)) for r in
                    (e.surface.root_at(0.0, n, t) for n, t in e.operating_points)])
    sd0 = np.maximum(sd0, 1e-12 * (1.0 + np.abs(mu0)))
    ops = np.array(e.operating_points, dtype=np.float32).astype(float)
    scale = np.array([STATE_SCALE[n] for n in e.observation_names[k:]])
    return {"ops": ops, "mu0": mu0, "sd0": sd0, "state_scale": scale}


def scale_observation(obs, scaling: dict, k: int) -> np.ndarray:
    """The scaled observation (module doc) of one raw observation."""
    obs = np.asarray(obs, dtype=float)
    ops = scaling["ops"]
    o = int(np.argmin(np.abs(ops[:, 0] - obs[k]) + np.abs(ops[:, 1] - obs[k + 1])))
    z = (obs[:k] - scaling["mu0"][o]) / scaling["sd0"][o]
    return np.concatenate([np.sign(z) * np.log1p(np.abs(z)),
                           obs[k:] / scaling["state_scale"]]).astype(np.float32)


class ScaledObservation(gym.ObservationWrapper):
    """The observation as the learned policy sees it (module doc)."""

    def __init__(self, env):
        super().__init__(env)
        self.scaling = observation_scaling(env)
        self.k = len(env.unwrapped.feature_names)
        n = len(env.unwrapped.observation_names)
        self.observation_space = gym.spaces.Box(-1e6, 1e6, (n,), np.float32)

    def observation(self, observation):
        return scale_observation(observation, self.scaling, self.k)


def train_ppo(make_env: Callable, timesteps: int, seed: int = 0, n_envs: int = 4,
              progress: Callable[[str], None] | None = None):
    """Train PPO on ``n_envs`` copies of ``make_env()`` (fast mode); returns the SB3 model."""
    try:
        from stable_baselines3 import PPO
        from stable_baselines3.common.vec_env import DummyVecEnv
    except ImportError as exc:
        raise ImportError(f"training a learned policy needs stable-baselines3 ({exc})") from None
    import torch

    torch.set_num_threads(1)
    venv = DummyVecEnv([lambda: ScaledObservation(make_env()) for _ in range(n_envs)])
    venv.seed(seed)
    model = PPO("MlpPolicy", venv, seed=seed, n_steps=512, batch_size=256, gamma=0.995,
                gae_lambda=0.95, ent_coef=0.01, learning_rate=3e-4, verbose=0, device="cpu")
    if progress is not None:
        progress(f"PPO: {timesteps} steps on {n_envs} environments")
    model.learn(total_timesteps=int(timesteps))
    model._gearcm_scaling = venv.envs[0].scaling
    return model


#: The policy's file name in a ``gearcm env train --out`` folder.
POLICY_FILE = "policy.npz"


def save_learned(model, path, **meta) -> Path:
    """Write the policy network's weights and the scaling as ``.npz`` (no pickle)."""
    sd = {k: v.detach().cpu().numpy() for k, v in model.policy.state_dict().items()
          if k.startswith(("mlp_extractor.policy_net", "action_net"))}
    arrays = {f"w:{k}": v for k, v in sd.items()}
    arrays.update({f"s:{k}": v for k, v in model._gearcm_scaling.items()})
    arrays["meta"] = np.array(json.dumps({"format": FORMAT, **meta}))
    path = Path(path)
    atomic_write(path, lambda tmp: np.savez(tmp, **arrays))
    return path


class LearnedPolicy:
    """Greedy action of a saved PPO policy network, evaluated in numpy."""

    uses_info = False

    def __init__(self, weights: dict, scaling: dict, k: int, name: str = "ppo"):
        self.name = name
        self.k = k
        self.scaling = scaling
        idx = sorted({int(key.split(".")[2]) for key in weights
                      if key.startswith("mlp_extractor.policy_net.")})
        self.layers = [(weights[f"mlp_extractor.policy_net.{i}.weight"],
                        weights[f"mlp_extractor.policy_net.{i}.bias"]) for i in idx]
        self.head = (weights["action_net.weight"], weights["action_net.bias"])

    def reset(self) -> None:
        pass

    def logits(self, obs) -> np.ndarray:
        x = scale_observation(obs, self.scaling, self.k).astype(float)
        for w, b in self.layers:
            x = np.tanh(w @ x + b)
        return self.head[0] @ x + self.head[1]

    def __call__(self, obs, info=None) -> int:
        return int(np.argmax(self.logits(obs)))

    def settings(self) -> dict:
        return {"policy": self.name}


def load_learned(path, env) -> LearnedPolicy:
    """A :class:`LearnedPolicy` from a file of :func:`save_learned` (or the folder holding it
    as ``policy.npz``, ``gearcm env train --out``), checked against ``env``."""
    path = Path(path)
    if path.is_dir():
        path = path / POLICY_FILE
    if not path.is_file():
        raise ValueError(f"no such file: {path}")
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            weights = {k[2:]: z[k] for k in z.files if k.startswith("w:")}
            scaling = {k[2:]: z[k] for k in z.files if k.startswith("s:")}
    except (OSError, KeyError, ValueError) as exc:
        raise ValueError(f"not a learned-policy file ({exc})") from None
    if meta.get("format") != FORMAT:
        raise ValueError(f"format {meta.get('format')!r}, expected {FORMAT!r}")
    e = env.unwrapped
    k = len(e.feature_names)
    n_obs = len(e.observation_names)
    first = weights.get("mlp_extractor.policy_net.0.weight")
    if first is None or first.shape[1] != n_obs or weights["action_net.weight"].shape[0] != 3:
        raise ValueError(f"its network does not fit this environment's {n_obs} observations "
                         "and 3 actions")
    return LearnedPolicy(weights, scaling, k, name=f"ppo-{meta.get('preset', '?')}")
