r"""Demonstration-bounded workspace for the contact envs (thesis §4.5): the commanded TCP stays in a region.

:class:`WorkspaceBoundWrapper` wraps a :class:`~visuomotor.envs.contact_path.ContactPathEnv` (directly or under
Gymnasium wrappers). Each step it predicts the TCP target of the action, ``p⁺ = p + a·v_limit·Ts``; if ``p⁺`` lies
outside the workspace (:mod:`visuomotor.contact.workspace`: convex hull or MATLAB-style ``boundary``) it is
replaced by its Euclidean projection onto the region and the action by the one that reaches it
(``a' = (proj(p⁺) − p)/(v_limit·Ts)``, clipped to [−1, 1]) — the bound is enforced on the commanded TCP target,
not by penalising the agent afterwards. When the tool is already outside (an elastic deflection, or a start outside the
demonstrations) the projection pulls it back at up to one full action per step. ``info["bounded"]`` flags the
steps that were changed and ``info["executed_action"]`` holds what was executed. To the agent the bound is part
of the environment's dynamics (like a safety layer), so its replay buffer keeps the action it chose — a
consistent MDP in which actions that would leave the region act like their projections.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from numpy.typing import NDArray

from visuomotor.contact.workspace import Workspace


class WorkspaceBoundWrapper(gym.Wrapper):  # type: ignore[type-arg]
    """Confine the commanded TCP of a contact env to ``workspace`` (m, world frame)."""

    def __init__(self, env: gym.Env, workspace: Workspace) -> None:  # type: ignore[type-arg]
        super().__init__(env)
        if not isinstance(workspace, Workspace):
            raise TypeError(f"workspace must be a visuomotor.contact.workspace.Workspace, got {type(workspace)}")
        from visuomotor.envs.contact_path import ContactPathEnv

        if not isinstance(env.unwrapped, ContactPathEnv):
            raise TypeError(f"WorkspaceBoundWrapper needs a visuomotor contact environment, got {type(env.unwrapped)}")
        self.workspace = workspace
        self.bounded_steps = 0

    def bound_action(self, action: NDArray[np.float32]) -> tuple[NDArray[np.float32], bool]:
        """The executed action and whether it was changed."""
        base = self.env.unwrapped
        a = np.clip(np.asarray(action, dtype=float).reshape(3), -1.0, 1.0)
        step = base.cfg.v_limit * base.cfg.ts
        target = base.p + a * step
        if bool(self.workspace.contains(target)):
            return a.astype(np.float32), False
        proj = np.asarray(self.workspace.project(target), dtype=float)
        return np.clip((proj - base.p) / step, -1.0, 1.0).astype(np.float32), True

    def step(self, action: NDArray[np.float32]) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        a, changed = self.bound_action(action)
        self.bounded_steps += int(changed)
        obs, r, term, trunc, info = self.env.step(a)
        info["bounded"] = changed
        info["executed_action"] = a
        return obs, r, term, trunc, info


def workspace_from_spec(spec: dict[str, Any]) -> Workspace:
    """A workspace from ``{"demonstrations": file.h5, "method": "hull" | "boundary", "shrink": s,
    "convention": "matlab" | "thesis"}`` — the TCP points of every demonstration in the file."""
    from visuomotor.contact.demonstrations import all_tcp_points, load_episodes
    from visuomotor.contact.workspace import AlphaShapeWorkspace, ConvexHullWorkspace

    episodes, _ = load_episodes(spec["demonstrations"])
    points = all_tcp_points(episodes)
    method = spec.get("method", "hull")
    if method == "hull":
        return ConvexHullWorkspace(points)
    if method != "boundary":
        raise ValueError(f"workspace method must be 'hull' or 'boundary', got {method!r}")
    return AlphaShapeWorkspace.from_boundary(points, shrink=float(spec["shrink"]),
                                             shrink_convention=spec.get("convention", "matlab"))
