"""Policy pieces shared by the AORLD algorithms."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch as th
from stable_baselines3.common.noise import ActionNoise
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor


class ObservationOnlyExtractor(BaseFeaturesExtractor):
    """Feeds only the ``"observation"`` key of a Dict observation (plus ``"desired_goal"`` when the space has one,
    i.e. goal-conditioned envs) to the networks: the policy and critics never see ``"expert_actions"``, which
    exist for the bound computations only."""

    def __init__(self, observation_space: gym.spaces.Dict, key: str = "observation") -> None:
        if not isinstance(observation_space, gym.spaces.Dict) or key not in observation_space.spaces:
            raise ValueError(f"ObservationOnlyExtractor needs a Dict observation space with key {key!r}")
        keys = [key] + (["desired_goal"] if "desired_goal" in observation_space.spaces else [])
        super().__init__(observation_space, int(sum(np.prod(observation_space[k].shape) for k in keys)))
        self.keys = keys

    def forward(self, observations: dict[str, th.Tensor]) -> th.Tensor:  # type: ignore[override]
        return th.cat([th.flatten(observations[k], start_dim=1) for k in self.keys], dim=1)


class DecayingOrnsteinUhlenbeckNoise(ActionNoise):
    r"""Ornstein–Uhlenbeck exploration noise with MATLAB RL Toolbox semantics (Tables 3.1/3.3):

    ``x ← x + θ(μ − x)Ts + σ√Ts·N(0, 1)`` and after each sample ``σ ← σ(1 − decay)``, never below ``σ_min``.
    ``θ`` is the "mean attraction constant", ``σ`` the standard deviation (MATLAB's "Variance" option acts as
    one in the releases the thesis used), in the normalized action frame.
    """

    def __init__(self, size: int, theta: float = 5.0, sigma: float = 0.5, dt: float = 0.025, mean: float = 0.0,
                 decay: float = 1e-5, sigma_min: float = 0.0, seed: int | None = None) -> None:
        for name, v, lo in (("theta", theta, 0.0), ("sigma", sigma, 0.0), ("dt", dt, 1e-9)):
            if not np.isfinite(v) or v < lo:
                raise ValueError(f"{name} must be ≥ {lo}, got {v}")
        if not 0.0 <= decay < 1.0:
            raise ValueError(f"decay must be within [0, 1), got {decay}")
        super().__init__()
        self.size, self.theta, self.sigma0, self.dt, self.mean = size, theta, sigma, dt, mean
        self.decay, self.sigma_min = decay, sigma_min
        self.rng = np.random.default_rng(seed)
        self.sigma = sigma
        self.x = np.zeros(size)

    def __call__(self) -> np.ndarray:
        self.x = self.x + self.theta * (self.mean - self.x) * self.dt + self.sigma * np.sqrt(self.dt) * self.rng.normal(size=self.size)
        self.sigma = max(self.sigma * (1.0 - self.decay), self.sigma_min)
        return self.x.astype(np.float32)

    def reset(self) -> None:
        self.x = np.zeros(self.size)
