"""Gymnasium environments, registered on ``import visuomotor`` (ids ``visuomotor/<Name>-v0``)."""

from __future__ import annotations

import gymnasium as gym

ENV_IDS = {
    "visuomotor/VisualServo-v0": ("visuomotor.envs.visual_servo:VisualServoEnv", 400),
    "visuomotor/VisualServoGoal-v0": ("visuomotor.envs.visual_servo_goal:VisualServoGoalEnv", 400),
    "visuomotor/ContactPath-v0": ("visuomotor.envs.contact_path:ContactPathEnv", 500),
    "visuomotor/ContactPathHeightmap-v0": ("visuomotor.envs.contact_path:ContactPathHeightmapEnv", 500),
}


def register_envs() -> None:
    """Register every environment of the package with Gymnasium (idempotent)."""
    for env_id, (entry_point, steps) in ENV_IDS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point, max_episode_steps=steps)


register_envs()
