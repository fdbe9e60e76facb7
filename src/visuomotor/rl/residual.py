r"""Residual policy learning on an expert (Silver et al. 2018; Johannink et al. 2019) — the RL-with-expert-prior
baseline AORLD is judged against.

The executed action is ``clip(a_expert(s) + α·a_θ(s), −1, 1)``: the expert (HDVS by default) acts, the policy
learns a bounded correction ``α·a_θ`` (α = 0.3 by default). The actor's output layer starts at zero and the
critic trains alone for a burn-in (5000 steps by default, ``TrainConfig.actor_burn_in``), so the agent starts
exactly at the expert's performance — what AORLD's bounds also aim for, by a different route.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from visuomotor.envs.visual_servo import EXPERTS


class ResidualExpertWrapper(gym.ActionWrapper):
    """Adds the agent's action, scaled by ``scale``, to the expert's action of the current state."""

    def __init__(self, env: gym.Env, expert: str = "hdvs", scale: float = 0.5) -> None:
        super().__init__(env)
        if expert not in EXPERTS:
            raise ValueError(f"expert must be one of {EXPERTS}, got {expert!r}")
        if not (np.isfinite(scale) and 0.0 < scale <= 2.0):
            raise ValueError(f"scale must be within (0, 2], got {scale}")
        self.expert, self.scale = expert, float(scale)
        self._k = EXPERTS.index(expert)
        self._prior = np.zeros(env.action_space.shape, dtype=np.float32)

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._prior = np.asarray(obs["expert_actions"][self._k], dtype=np.float32)
        return obs, info

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        obs, r, term, trunc, info = self.env.step(self.action(action))
        self._prior = np.asarray(obs["expert_actions"][self._k], dtype=np.float32)
        return obs, r, term, trunc, info

    def action(self, action: Any) -> np.ndarray:
        a = np.asarray(action, dtype=np.float32)
        return np.clip(self._prior + self.scale * a, -1.0, 1.0)
