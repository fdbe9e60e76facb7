r"""``visuomotor/VisualServoGoal-v0``: the goal-conditioned VisualServo for hindsight experience replay (HER).

Same robot, camera, experts, terminations and domain randomization as :mod:`visuomotor.envs.visual_servo`, plus
a goal drawn per episode (the desired tag pose ``ᶜ*Mₒ`` = ``desired_cMo`` ± ``goal_translation`` /
``goal_rotation``) and the Gymnasium-Robotics goal layout:

* ``"observation"`` (63,) — the base observation without its goal-dependent block (measured corners, tag-pose
  estimate, Jacobian, joints);
* ``"achieved_goal"`` / ``"desired_goal"`` (8,) — measured corner pixels and the teach-image corners, both as
  ``((u − u₀)/(W/2), (v − v₀)/(H/2))``;
* ``"expert_actions"`` (3, 7) — as in the base env, for the goal of the episode.

The reward is eq. 3.8 with ``r₁`` computed from ``achieved_goal`` vs ``desired_goal`` (the *measured* corners:
a relabelled reward can only use what was stored) and ``r₂, r₃`` and the termination hold factor taken from the
step's ``info`` (HER with ``copy_info_dict=True``), so :meth:`compute_reward` reproduces ``step()``'s reward
exactly and works vectorized for relabelled goals.

**Stale bounds.** After relabelling a transition with a goal achieved later in the episode, the stored expert
actions still belong to the *original* goal (the experts servo to the desired features; the thesis' Algorithms 2–3 leave
this gap open). They cannot be recomputed from the buffer (the episode's believed intrinsics are
not stored), so :class:`visuomotor.rl.her.AORLDHerReplayBuffer` marks relabelled samples' expert sets as
unknown (NaN) and :class:`~visuomotor.rl.aorld.AORLDTD3` applies no clip and no penalty to them: bounds act
only where they are valid.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray

from visuomotor.envs.visual_servo import EXPERTS, OBS_LIMIT, VisualServoConfig, VisualServoEnv
from visuomotor.spatial import pose_from_vector

FloatArray = NDArray[np.float64]
GOAL_OBS_DIM = 8 + 6 + 42 + 7


class VisualServoGoalEnv(VisualServoEnv):
    """Goal-conditioned VisualServo (see the module docstring). Extra keyword arguments: ``goal_translation``
    (± m per axis, default (0.05, 0.05, 0.08)) and ``goal_rotation`` (± rad per θu axis, default 0.3)."""

    def __init__(self, config: VisualServoConfig | dict[str, Any] | None = None,
                 goal_translation: tuple[float, float, float] = (0.05, 0.05, 0.08), goal_rotation: float = 0.3,
                 **overrides: Any) -> None:
        super().__init__(config, **overrides)
        gt = np.asarray(goal_translation, dtype=float)
        if gt.shape != (3,) or not np.all(np.isfinite(gt)) or np.any(gt < 0) or np.any(gt > 0.3):
            raise ValueError(f"goal_translation must be 3 values within [0, 0.3] m, got {goal_translation}")
        if not (np.isfinite(goal_rotation) and 0.0 <= goal_rotation <= 1.0):
            raise ValueError(f"goal_rotation must be within [0, 1] rad, got {goal_rotation}")
        self.goal_translation, self.goal_rotation = gt, float(goal_rotation)
        self._nominal = np.asarray(self.cfg.desired_cMo, dtype=float)
        goal_box = spaces.Box(-OBS_LIMIT, OBS_LIMIT, (8,), np.float32)
        self.observation_space = spaces.Dict({
            "observation": spaces.Box(-OBS_LIMIT, OBS_LIMIT, (GOAL_OBS_DIM,), np.float32),
            "achieved_goal": goal_box,
            "desired_goal": goal_box,
            "expert_actions": spaces.Box(-1.0, 1.0, (len(EXPERTS), self.n), np.float32),
        })

    def _sample_goal(self) -> None:
        rng = self.np_random
        for _ in range(100):
            d = self._nominal.copy()
            d[:3] += rng.uniform(-self.goal_translation, self.goal_translation)
            d[3:] += rng.uniform(-self.goal_rotation, self.goal_rotation, 3)
            if self._set_goal(pose_from_vector(list(d))):
                return
        self._set_goal(pose_from_vector(list(self._nominal)))

    def _desired_goal(self) -> NDArray[np.float32]:
        """The teach-image corners as ``((u − u₀)/(W/2), (v − v₀)/(H/2))`` (8,), float32."""
        return ((self.desired_pixels - self._c_uv) / self._half_wh).ravel().astype(np.float32)

    def _observation(self, obs: NDArray[np.float32], experts: NDArray[np.float32]) -> dict[str, NDArray[np.float32]]:
        # the base 71-vector is (corners 8, their error to the goal 8, pose 6, Jacobian 42, joints 7), each clipped
        return {"observation": np.concatenate((obs[:8], obs[16:])),
                "achieved_goal": obs[:8].copy(),
                "desired_goal": self._desired_goal(),
                "expert_actions": experts}

    def _r1_from_goals(self, achieved: FloatArray, desired: FloatArray) -> FloatArray:
        """``r₁`` (normalized image units) from goal vectors (…, 8)."""
        scale = np.array([self._half_wh[0] / self.camera.px, self._half_wh[1] / self.camera.py])
        diff = (np.asarray(achieved, dtype=float) - np.asarray(desired, dtype=float)).reshape(*np.shape(achieved)[:-1], 4, 2)
        return -np.sum(np.linalg.norm(diff * scale, axis=-1), axis=-1)

    def _image_term(self, r1: float, obs: NDArray[np.float32]) -> float:
        # from the float32 goal vectors exactly as observed (the measured corners, clipped), so that
        # compute_reward reproduces it bit for bit
        return float(self._r1_from_goals(obs[:8], self._desired_goal()))

    def compute_reward(self, achieved_goal: FloatArray, desired_goal: FloatArray, info: Any) -> FloatArray:
        """Vectorized eq. 3.8 for (possibly relabelled) goals; ``info`` is one dict or an array of dicts."""
        c = self.cfg
        r1 = self._r1_from_goals(achieved_goal, desired_goal)
        infos = [info] if isinstance(info, dict) else list(np.atleast_1d(info))
        r2 = np.array([i.get("r2", 0.0) for i in infos], dtype=float)
        r3 = np.array([i.get("r3", 0.0) for i in infos], dtype=float)
        hold = np.array([i.get("hold_factor", 1.0) for i in infos], dtype=float)
        if isinstance(info, dict):
            r2, r3, hold = r2[0], r3[0], hold[0]
        r = (c.w_f * r1 + c.w_q * r2 + c.w_m * r3) * hold
        return -r if c.reward_sign == "thesis_literal" else r

    def compute_terminated(self, achieved_goal: FloatArray, desired_goal: FloatArray, info: Any) -> bool:
        return bool(info.get("termination", "")) if isinstance(info, dict) else False

    def compute_truncated(self, achieved_goal: FloatArray, desired_goal: FloatArray, info: Any) -> bool:
        return False
