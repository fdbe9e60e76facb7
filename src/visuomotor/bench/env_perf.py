"""Throughput of the RL environments without learning (environment steps per second, one process)."""

from __future__ import annotations

import time
from typing import Any, Literal

import numpy as np

Driver = Literal["random", "hdvs"]


def env_throughput(env_id: str = "visuomotor/VisualServo-v0", steps: int = 5000, driver: Driver = "hdvs",
                   seed: int = 0, repeats: int = 3, **env_kwargs: Any) -> dict[str, float]:
    """Median over ``repeats`` of steps/s for ``steps`` steps (resets included), through ``gymnasium.make``.

    ``driver="hdvs"`` follows the HDVS expert (long episodes, the training regime once a policy is decent);
    ``"random"`` samples uniform actions (short episodes, so resets weigh more). Experts are computed every step
    either way (they are part of the observation).
    """
    import gymnasium as gym

    import visuomotor.envs  # noqa: F401

    if steps < 1 or repeats < 1:
        raise ValueError("steps and repeats must be ≥ 1")
    env = gym.make(env_id, **env_kwargs)
    rng = np.random.default_rng(seed)
    rates, resets = [], 0
    env.reset(seed=seed)
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(steps):
            a = rng.uniform(-1, 1, env.action_space.shape).astype(np.float32) if driver == "random" else env.unwrapped.expert_action("hdvs")
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
                resets += 1
        rates.append(steps / (time.perf_counter() - t0))
    env.close()
    return {"steps_per_s": float(np.median(rates)), "us_per_step": float(1e6 / np.median(rates)),
            "resets": resets, "steps": steps * repeats, "driver": driver}
