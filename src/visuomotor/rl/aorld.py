r"""AORLD: TD3/DDPG whose actions are bounded by what several expert controllers propose (thesis §3.2).

:class:`AORLDTD3` subclasses Stable-Baselines3's :class:`~stable_baselines3.TD3` (no fork) and overrides exactly
two methods — ``_sample_action`` (what is executed and stored) and ``train`` (target action and actor loss).
The environment supplies the experts' actions of every state in the Dict-observation key
``"expert_actions"`` (K × n, normalized action frame); the replay buffer therefore holds the expert set of
``s`` *and* of ``s′`` for every transition, and target-policy smoothing uses the bounds of ``s′``.

Variants (``variant=``); ``B(s) = [lo, hi]`` is the expert box, ``H(s) = conv{a_k}`` the expert hull:

=========== ==================================== ============================== =================================
variant     executed action (buffer stores it)   target action a′(s′)           actor loss
=========== ==================================== ============================== =================================
``none``    π(s)+ε (plain TD3)                   clip(π′(s′)+ε̃, −1, 1)          −Q₁(s, π(s))
``cl``      clip(π(s)+ε, B(s))                   clip(π′(s′)+ε̃, B(s′))          −Q̂₁ + β Σ relu(π−hi)²+relu(lo−π)²
``hl``      clip(π(s)+ε, B(s))                   clip(π′(s′)+ε̃, B(s′))          −Q̂₁ + β ‖π − proj_H(π)‖²
``hf``      π(s)+ε, noise resampled until in H   proj_H(s′)(π′(s′)+ε̃)           −Q₁ (standard)
            (``max_tries``, then projected)
``hp``      proj_H(s)(π(s)+ε) (exact QP)         proj_H(s′)(π′(s′)+ε̃)           −Q₁ (standard)
``filter``  clip(π(s)+ε, B(s)) (case-1 DDPG)     clip(π′(s′)+ε̃, B(s′))          −Q₁ (standard)
=========== ==================================== ============================== =================================

Notes on the deviations from the printed algorithms (errata A7–A9):

* HL and CL clip to the *same* box — eq. 3.12's min/max over hull vertices equals the min/max over all expert
  actions — so they differ only by their "modified loss", which the thesis does not define. Here: CL penalizes
  leaving the box, HL the squared distance to the hull (Danskin: its gradient is ``2(π − proj_H(π))``). With
  ``Q̂₁ = Q₁ / mean|Q₁|`` (TD3+BC-style normalization, detached) ``β`` does not depend on the reward scale.
* Executed CL/HL actions are clipped to the same box as the targets (Algorithms 4–5: "sample actions inside
  the hull/hypercube using the TD3 policy"), so the critic learns the values of the actions the clipped target
  policy takes; ``execute_in_bounds=False`` executes π(s)+ε unclipped (the loss alone bounds the policy).
* The hull of 3 experts in 7-D is a triangle; it is handled in V-form by :mod:`visuomotor.rl.hull` (no Qhull).
* HP uses the exact Euclidean projection; ``hp_mode="legacy_alg7"`` reproduces Algorithm 7 (not a projection).
* Warm-up (before ``learning_starts``): ``none`` samples the whole action box like SB3; bounded variants sample
  inside their region (uniform in ``B(s)`` for ``cl``/``filter``, Dirichlet convex weights over the experts for
  ``hl``/``hf``/``hp``), since an unconstrained warm-up would fill the buffer with exactly the actions AORLD
  is meant to avoid.
* Terminal observations carry an all-zero expert set; their bootstrap term is masked by ``done`` anyway.

DDPG (case 1) is the same class with ``policy_delay=1``, ``target_noise_clip=0``, one critic
(:func:`aorld_ddpg_kwargs`).
"""

from __future__ import annotations

from typing import Any, Literal

import numpy as np
import torch as th
import torch.nn.functional as F
from stable_baselines3 import TD3
from stable_baselines3.common.utils import polyak_update

from visuomotor.rl import hull

Variant = Literal["none", "cl", "hl", "hf", "hp", "filter"]
VARIANTS: tuple[str, ...] = ("none", "cl", "hl", "hf", "hp", "filter")
EXPERT_KEY = "expert_actions"


def aorld_ddpg_kwargs() -> dict[str, Any]:
    """Constructor arguments that turn :class:`AORLDTD3` into DDPG (SB3's own DDPG does the same)."""
    return {"policy_delay": 1, "target_noise_clip": 0.0, "target_policy_noise": 0.1}


class AORLDTD3(TD3):
    """TD3 (or DDPG) with AORLD expert action bounds; see the module docstring for the variants.

    Args (beyond :class:`~stable_baselines3.TD3`'s; every one has a default so ``load`` works):
        variant: one of :data:`VARIANTS`.
        penalty_coef: β of the CL/HL actor penalty.
        max_tries: HF resampling attempts before falling back to the projection.
        hp_mode: ``"exact"`` projection or the thesis' ``"legacy_alg7"``.
        normalize_q: divide the Q term of the CL/HL actor loss by ``mean|Q₁|`` (detached).
        execute_in_bounds: clip executed CL/HL actions to the expert box (default) or not.
        actor_burn_in: environment steps after ``learning_starts`` during which only the critics learn (the
            "burn-in" of residual policy learning, Silver et al. 2018: an untrained critic would otherwise drag a
            zero-initialized residual away from the expert).
        random_warmup: ``False`` acts with the policy (+ noise) during warm-up too (residual learning, where a
            zero-initialized actor means "follow the expert").
    """

    def __init__(self, *args: Any, variant: Variant = "none", penalty_coef: float = 2.5, max_tries: int = 10,
                 hp_mode: Literal["exact", "legacy_alg7"] = "exact", normalize_q: bool = True,
                 random_warmup: bool = True, execute_in_bounds: bool = True, actor_burn_in: int = 0,
                 **kwargs: Any) -> None:
        if variant not in VARIANTS:
            raise ValueError(f"variant must be one of {VARIANTS}, got {variant!r}")
        if not (np.isfinite(penalty_coef) and penalty_coef >= 0.0):
            raise ValueError(f"penalty_coef must be ≥ 0, got {penalty_coef}")
        if not 1 <= int(max_tries) <= 1000:
            raise ValueError(f"max_tries must be within [1, 1000], got {max_tries}")
        if hp_mode not in ("exact", "legacy_alg7"):
            raise ValueError(f"hp_mode must be 'exact' or 'legacy_alg7', got {hp_mode!r}")
        self.variant = variant
        self.penalty_coef = float(penalty_coef)
        self.max_tries = int(max_tries)
        self.hp_mode = hp_mode
        self.normalize_q = bool(normalize_q)
        self.random_warmup = bool(random_warmup)
        self.execute_in_bounds = bool(execute_in_bounds)
        if not 0 <= int(actor_burn_in) <= 10**9:
            raise ValueError(f"actor_burn_in must be ≥ 0 steps, got {actor_burn_in}")
        self.actor_burn_in = int(actor_burn_in)
        self.bound_stats = {"violations": 0, "projected": 0, "resampled": 0, "actions": 0}
        super().__init__(*args, **kwargs)
        if variant != "none":
            space = self.observation_space
            if not hasattr(space, "spaces") or EXPERT_KEY not in space.spaces:  # type: ignore[union-attr]
                raise ValueError(f"variant {variant!r} needs a Dict observation with key {EXPERT_KEY!r}")
        self._bound_rng = np.random.default_rng(self.seed)

    # ------------------------------------------------------------------------------------------ geometry
    def _project(self, a: np.ndarray, P: np.ndarray) -> np.ndarray:
        if self.hp_mode == "legacy_alg7":
            return np.stack([hull.legacy_alg7(a[i], P[i]) for i in range(a.shape[0])])
        return hull.project_onto_hull(a, P)

    @staticmethod
    def _inside_and_projection(a: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Membership (as :func:`hull.in_hull`, tol 1e-6) and the exact projection, from one projection."""
        proj = hull.project_onto_hull(a, P)
        scale = np.maximum(1.0, np.abs(P).max(axis=(-2, -1)))
        return np.linalg.norm(a - proj, axis=-1) <= 1e-6 * scale, proj

    def _experts_now(self, n_envs: int) -> np.ndarray:
        obs = self._last_obs
        assert isinstance(obs, dict), "AORLD needs Dict observations"
        return np.asarray(obs[EXPERT_KEY], dtype=float).reshape(n_envs, *self.observation_space[EXPERT_KEY].shape)  # type: ignore[index]

    # ------------------------------------------------------------------------------------------ acting
    def _sample_action(self, learning_starts: int, action_noise: Any = None, n_envs: int = 1) -> tuple[np.ndarray, np.ndarray]:
        if self.variant == "none":
            return super()._sample_action(learning_starts if self.random_warmup else 0, action_noise, n_envs)
        P = self._experts_now(n_envs)
        lo, hi = P.min(axis=1), P.max(axis=1)
        rng = self._bound_rng
        if self.num_timesteps < learning_starts:
            if self.variant in ("cl", "filter"):
                a = hull.sample_in_box(lo, hi, rng)
            else:
                a = hull.sample_in_hull(P, rng)
            a = np.clip(a, -1.0, 1.0)
            return self.policy.unscale_action(a), a
        mean, _ = self.predict(self._last_obs, deterministic=True)  # type: ignore[arg-type]
        mean = self.policy.scale_action(mean)

        def noisy() -> np.ndarray:
            eps = action_noise() if action_noise is not None else 0.0
            return np.clip(mean + eps, -1.0, 1.0)

        a = noisy()
        self.bound_stats["actions"] += n_envs
        if self.variant == "filter":
            a = np.clip(a, lo, hi)
        elif self.variant in ("hf", "hp"):
            inside, proj = self._inside_and_projection(a, P)
            self.bound_stats["violations"] += int((~inside).sum())
            if self.variant == "hf":
                tries = 1
                while not inside.all() and tries < self.max_tries:
                    b = noisy()
                    a = np.where(inside[:, None], a, b)
                    inside, proj = self._inside_and_projection(a, P)
                    self.bound_stats["resampled"] += 1
                    tries += 1
            if not inside.all():
                a = np.where(inside[:, None], a, proj if self.hp_mode == "exact" else self._project(a, P))
                self.bound_stats["projected"] += int((~inside).sum())
        else:  # cl / hl: the loss shapes the policy; the executed action is clipped to the box by default
            outside = hull.box_violation(a, lo, hi) > 1e-12
            self.bound_stats["violations"] += int(outside.sum())
            if self.execute_in_bounds:
                a = np.clip(a, lo, hi)
                self.bound_stats["projected"] += int(outside.sum())
        a = a.astype(np.float32)
        return self.policy.unscale_action(a), a

    def bounded_predict(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """Deterministic deployed action: the actor's output with the variant's execution rule and no noise —
        ``hp``/``hf`` project onto the expert hull (HF's fallback for a mean outside it), ``filter`` and (with
        ``execute_in_bounds``) ``cl``/``hl`` clip to the expert box; ``none`` returns the actor's output."""
        a, _ = self.predict(observation, deterministic=True)
        if self.variant not in ("hf", "hp", "filter") and not (self.variant in ("cl", "hl") and self.execute_in_bounds):
            return a
        single = np.asarray(a).ndim == 1
        a2 = np.atleast_2d(self.policy.scale_action(np.asarray(a, dtype=np.float32)))
        P = np.asarray(observation[EXPERT_KEY], dtype=float).reshape(a2.shape[0], *self.observation_space[EXPERT_KEY].shape)  # type: ignore[index]
        if self.variant in ("filter", "cl", "hl"):
            out = np.clip(a2, P.min(axis=1), P.max(axis=1))
        else:
            out = self._project(a2.astype(float), P)
        out = self.policy.unscale_action(np.clip(out, -1, 1).astype(np.float32))
        return out[0] if single else out

    # ------------------------------------------------------------------------------------------ learning
    def _target_actions(self, next_obs: Any, like: th.Tensor) -> th.Tensor:
        noise = like.clone().data.normal_(0, self.target_policy_noise).clamp(-self.target_noise_clip, self.target_noise_clip)
        a = (self.actor_target(next_obs) + noise).clamp(-1, 1)
        if self.variant == "none":
            return a
        P_t = next_obs[EXPERT_KEY]
        valid = ~th.isnan(P_t).any(dim=2).any(dim=1)  # HER-relabelled samples carry no valid bounds
        if not bool(valid.any()):
            return a
        out = a.clone()
        if self.variant in ("cl", "hl", "filter"):
            P_v = P_t[valid]
            lo, hi = P_v.min(dim=1).values, P_v.max(dim=1).values
            out[valid] = th.minimum(th.maximum(a[valid], lo), hi).clamp(-1, 1)
            return out
        proj = self._project(a[valid].cpu().numpy().astype(float), P_t[valid].cpu().numpy().astype(float))
        out[valid] = th.as_tensor(proj, dtype=a.dtype, device=a.device).clamp(-1, 1)
        return out

    def _penalty(self, pi: th.Tensor, obs: Any) -> th.Tensor | None:
        if self.variant not in ("cl", "hl"):
            return None
        P = obs[EXPERT_KEY]
        valid = ~th.isnan(P).any(dim=2).any(dim=1)  # HER-relabelled samples carry no valid bounds
        if not bool(valid.any()):
            return pi.sum() * 0.0
        P, pv = P[valid], pi[valid]
        if self.variant == "cl":
            lo, hi = P.min(dim=1).values, P.max(dim=1).values
            per = (F.relu(pv - hi) ** 2 + F.relu(lo - pv) ** 2).sum(dim=1)
        else:
            target = hull.project_onto_hull(pv.detach().cpu().numpy().astype(float), P.cpu().numpy().astype(float))
            per = ((pv - th.as_tensor(target, dtype=pi.dtype, device=pi.device)) ** 2).sum(dim=1)
        return per.sum() / pi.shape[0]

    def train(self, gradient_steps: int, batch_size: int = 100) -> None:
        """SB3 2.9 ``TD3.train`` with the AORLD target action and actor loss (two marked edits)."""
        self.policy.set_training_mode(True)
        self._update_learning_rate([self.actor.optimizer, self.critic.optimizer])
        actor_losses, critic_losses, penalties = [], [], []
        for _ in range(gradient_steps):
            self._n_updates += 1
            replay_data = self.replay_buffer.sample(batch_size, env=self._vec_normalize_env)  # type: ignore[union-attr]
            discounts = replay_data.discounts if replay_data.discounts is not None else self.gamma
            with th.no_grad():
                next_actions = self._target_actions(replay_data.next_observations, replay_data.actions)  # edit 1
                next_q = th.cat(self.critic_target(replay_data.next_observations, next_actions), dim=1)
                next_q, _ = th.min(next_q, dim=1, keepdim=True)
                target_q = replay_data.rewards + (1 - replay_data.dones) * discounts * next_q
            current_q = self.critic(replay_data.observations, replay_data.actions)
            critic_loss = sum(F.mse_loss(cq, target_q) for cq in current_q)
            assert isinstance(critic_loss, th.Tensor)
            critic_losses.append(critic_loss.item())
            self.critic.optimizer.zero_grad()
            critic_loss.backward()
            self.critic.optimizer.step()
            if self._n_updates % self.policy_delay == 0 and self.num_timesteps >= self.learning_starts + self.actor_burn_in:
                pi = self.actor(replay_data.observations)
                q = self.critic.q1_forward(replay_data.observations, pi)
                penalty = self._penalty(pi, replay_data.observations)  # edit 2
                if penalty is None:
                    actor_loss = -q.mean()
                else:
                    scale = q.abs().mean().detach().clamp_min(1e-6) if self.normalize_q else 1.0
                    actor_loss = -q.mean() / scale + self.penalty_coef * penalty
                    penalties.append(penalty.item())
                actor_losses.append(actor_loss.item())
                self.actor.optimizer.zero_grad()
                actor_loss.backward()
                self.actor.optimizer.step()
                polyak_update(self.critic.parameters(), self.critic_target.parameters(), self.tau)
                polyak_update(self.actor.parameters(), self.actor_target.parameters(), self.tau)
                polyak_update(self.critic_batch_norm_stats, self.critic_batch_norm_stats_target, 1.0)
                polyak_update(self.actor_batch_norm_stats, self.actor_batch_norm_stats_target, 1.0)
        self.logger.record("train/n_updates", self._n_updates, exclude="tensorboard")
        if actor_losses:
            self.logger.record("train/actor_loss", float(np.mean(actor_losses)))
        self.logger.record("train/critic_loss", float(np.mean(critic_losses)))
        if penalties:
            self.logger.record("train/bound_penalty", float(np.mean(penalties)))
        n = max(self.bound_stats["actions"], 1)
        self.logger.record("train/violation_rate", self.bound_stats["violations"] / n)

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_bound_rng"]

    def _setup_model(self) -> None:
        super()._setup_model()
        self._bound_rng = np.random.default_rng(self.seed)
