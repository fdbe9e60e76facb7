"""Hindsight experience replay for AORLD with the stale-bounds problem handled (thesis Algorithms 2–3).

SB3's :class:`~stable_baselines3.HerReplayBuffer` relabels a transition with a goal achieved later in its
episode and recomputes the reward through the env's ``compute_reward``. The expert actions stored with the
transition, however, were computed for the *original* goal: after relabelling they are stale bounds. They
cannot be recomputed from the buffer (the episode's believed camera is not stored), so this buffer marks the
expert sets of relabelled ("virtual") samples as unknown — NaN — and :class:`~visuomotor.rl.aorld.AORLDTD3`
leaves such samples unbounded (no target clip or projection, no penalty). Real samples keep their bounds.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch as th
from stable_baselines3 import HerReplayBuffer

from visuomotor.rl.aorld import EXPERT_KEY


class AORLDHerReplayBuffer(HerReplayBuffer):
    """HER buffer whose relabelled samples carry NaN expert sets (= no valid bounds)."""

    def _get_virtual_samples(self, batch_indices: np.ndarray, env_indices: np.ndarray, env: Any = None) -> Any:
        samples = super()._get_virtual_samples(batch_indices, env_indices, env)
        for obs in (samples.observations, samples.next_observations):
            if EXPERT_KEY in obs:
                obs[EXPERT_KEY] = th.full_like(obs[EXPERT_KEY], float("nan"))
        return samples
