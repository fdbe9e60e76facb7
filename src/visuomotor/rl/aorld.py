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

Notes on the deviations from the printed algorithms (deviation A7–A9):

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

**Relaxed bounds** (``relax=``, issue: policies that outperform their experts). The exact bounds let a policy
at best blend what the experts propose at each step. A relaxation schedule widens the region during training,
as a function of the number of environment steps ``t`` only (so a resumed run follows the same schedule):

* ``"margin"``: the region is the expert hull (``hp``/``hf``) or box (``cl``/``hl``/``filter``) inflated by
  ``m(t)`` (normalized action units). The inflated hull ``H ⊕ B(m)`` (Minkowski sum with a ball) has the
  exact Euclidean projection :func:`inflated_projection` ``= proj_H(a) + (a − proj_H(a))·min(1, m/‖a − proj_H(a)‖)``;
  the inflated box is ``[lo − m, hi + m]``;
* ``"boost"``: the region is the hull (or box) of the experts *and* their consensus at a higher gain,
  ``(1 + b(t))·p̄`` with ``p̄ = mean_k p_k`` (:func:`boosted_points`). It contains the hull and grows with
  ``b``; it widens the experts' region only along the direction they agree on, where the adaptive gain of the
  servo laws is conservative (faster convergence with the same image-space direction);
* ``"free_prob"``: with probability ``p(t)`` an environment step executes the free (unbounded) noisy action;
  otherwise the exact bounds. The target action is unbounded for the same share of the sampled batch.

``m(t)``, ``b(t)`` and ``p(t)`` rise linearly from 0 at ``relax_start`` to ``relax_max`` at ``relax_end`` steps and stay
there (monotone in progress). ``relax="none"`` (or ``relax_max = 0``) is the exact method above.

**Projected actor** (``projected_actor=True``, HP): the actor loss is ``−Q₁(s, proj_R(π(s)))`` through a
differentiable form of the exact projection (:func:`project_through_face`) rather than ``−Q₁(s, π(s))`` at a raw
output the critic never saw executed.

**Deployment** (:meth:`AORLDTD3.deployed_predict`): ``"bounded"`` executes the deterministic actor output with the
rule the run was trained under at its last step (exact hull/box, or the inflated one at the final margin;
``free_prob`` deploys the exact bounds), ``"free"`` the actor's own output (within the action box, i.e. the
robot's velocity limits).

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
RELAX_KINDS: tuple[str, ...] = ("none", "margin", "boost", "free_prob")
DEPLOY_MODES: tuple[str, ...] = ("bounded", "free")
EXPERT_KEY = "expert_actions"


def relax_level(t: float, start: float, end: float, maximum: float) -> float:
    """Linear ramp ``0 → maximum`` between ``start`` and ``end`` steps (a step at ``end`` when they are equal)."""
    if t < start:
        return 0.0
    if end <= start or t >= end:
        return float(maximum)
    return float(maximum) * (t - start) / (end - start)


def boosted_points(P: Any, boost: float) -> Any:
    """The expert set with the consensus point ``(1 + boost)·mean_k p_k`` appended: (…, K, n) → (…, K + 1, n).

    ``conv`` of it contains ``conv(P)`` (at ``boost = 0`` the extra point is the centroid, inside the hull, and
    the region *is* the hull) and grows monotonically with ``boost``: ``(1 + b)p̄`` lies on the segment from
    ``p̄`` to ``(1 + b′)p̄`` for ``b ≤ b′``. Works on numpy arrays and torch tensors.
    """
    c = P.mean(axis=-2, keepdims=True) if isinstance(P, np.ndarray) else P.mean(dim=-2, keepdim=True)
    extra = (1.0 + boost) * c
    return np.concatenate([P, extra], axis=-2) if isinstance(P, np.ndarray) else th.cat([P, extra], dim=-2)


def project_through_face(a: th.Tensor, P: th.Tensor, margin: float = 0.0) -> th.Tensor:
    r"""The exact projection of ``a`` (B, n) onto ``conv(P) ⊕ B(margin)`` (P: (B, K, n)) as a torch expression of
    ``a``: differentiable wherever the active face is locally constant (almost everywhere).

    The active face ``S`` of each row (the experts with positive weight in :func:`hull.project_with_weights`) is
    found without gradients; on it the projection is affine in ``a``,
    ``y = p_0 + D (DᵀD + εI)⁻¹ Dᵀ (a − p_0)`` with ``D = [p_k − p_0]_{k ∈ S∖0}``, so ``∂y/∂a`` is the orthogonal
    projector onto the face's direction (zero at a vertex, the identity inside the hull). The margin adds
    ``(a − y)·min(1, m/‖a − y‖)``. Values equal :func:`inflated_projection`.
    """
    a_np = a.detach().cpu().numpy().astype(float)
    P_np = P.detach().cpu().numpy().astype(float)
    _, w = hull.project_with_weights(a_np, P_np)
    active = w > 1e-9
    y = th.empty_like(a)
    patterns, inverse = np.unique(active, axis=0, return_inverse=True)
    for j, pat in enumerate(patterns):
        rows = th.as_tensor(np.nonzero(inverse.reshape(-1) == j)[0], device=a.device)
        S = np.nonzero(pat)[0]
        Pr = P[rows][:, S, :].to(a.dtype)
        p0 = Pr[:, 0, :]
        if len(S) == 1:
            y[rows] = p0
            continue
        D = (Pr[:, 1:, :] - p0[:, None, :]).transpose(1, 2)  # (b, n, s−1)
        G = D.transpose(1, 2) @ D
        eps = 1e-9 * (G.diagonal(dim1=1, dim2=2).sum(dim=1) + 1e-12)[:, None, None]
        rhs = D.transpose(1, 2) @ (a[rows] - p0)[:, :, None]
        c = th.linalg.solve(G + eps * th.eye(len(S) - 1, dtype=a.dtype, device=a.device), rhs)
        y[rows] = p0 + (D @ c)[:, :, 0]
    if margin > 0.0:
        d = a - y
        n = d.norm(dim=1, keepdim=True)
        y = y + d * th.clamp(margin / n.clamp_min(1e-12), max=1.0)
    return y


def inflated_projection(a: np.ndarray, P: np.ndarray, margin: float) -> np.ndarray:
    r"""Exact Euclidean projection of ``a`` (B, n) onto ``conv(P) ⊕ B(margin)`` (P: (B, K, n)).

    For a convex set ``C`` and the ball ``B(m)``, the nearest point of ``C ⊕ B(m)`` to ``a`` is ``a`` when
    ``dist(a, C) ≤ m`` and ``proj_C(a) + m (a − proj_C(a)) / ‖a − proj_C(a)‖`` otherwise.
    """
    if not (np.isfinite(margin) and margin >= 0.0):
        raise ValueError(f"margin must be ≥ 0, got {margin}")
    proj = hull.project_onto_hull(a, P)
    if margin == 0.0:
        return proj
    d = a - proj
    n = np.linalg.norm(d, axis=-1, keepdims=True)
    f = np.where(n > margin, margin / np.maximum(n, 1e-300), 1.0)
    return proj + d * f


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
        relax: bound relaxation schedule, one of :data:`RELAX_KINDS` (module docstring).
        relax_max: final margin (``margin``, normalized action units, ≤ 4), boost (``boost``, ≤ 4) or free-action
            probability (``free_prob``, ≤ 1).
        relax_start, relax_end: environment steps at which the ramp starts and reaches ``relax_max``.
        region_coef: β of an actor penalty ``β‖π − proj_R(π)‖²`` towards the current region ``R`` (the hull or
            box inflated by the margin) for ``hp``/``hf``/``filter`` (0 = the standard loss). Without it the
            actor's own output is free to sit anywhere outside the region, since only its projection is executed
            and evaluated; with it the actor learns actions inside the region, so the free and the bounded
            deployments agree as the region grows.
        projected_actor: ``hp`` only — the actor loss evaluates the critic at the *executed* action
            ``proj_R(π(s))`` (differentiable almost everywhere, :func:`project_through_face`) instead of at the raw
            output ``π(s)``. The critic only ever saw actions inside ``R``; at a raw output outside it its value is an
            extrapolation, so the standard HP loss climbs a gradient that says little about the executed action.
    """

    def __init__(self, *args: Any, variant: Variant = "none", penalty_coef: float = 2.5, max_tries: int = 10,
                 hp_mode: Literal["exact", "legacy_alg7"] = "exact", normalize_q: bool = True,
                 random_warmup: bool = True, execute_in_bounds: bool = True, actor_burn_in: int = 0,
                 relax: str = "none", relax_max: float = 0.0, relax_start: int = 0, relax_end: int = 0,
                 region_coef: float = 0.0, projected_actor: bool = False, **kwargs: Any) -> None:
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
        if relax not in RELAX_KINDS:
            raise ValueError(f"relax must be one of {RELAX_KINDS}, got {relax!r}")
        if relax != "none" and variant == "none":
            raise ValueError("relax needs a bounded variant (plain TD3 has no bounds to relax)")
        top = 1.0 if relax == "free_prob" else 4.0
        if not (np.isfinite(relax_max) and 0.0 <= relax_max <= top):
            raise ValueError(f"relax_max must be within [0, {top}] for relax={relax!r}, got {relax_max}")
        if not 0 <= int(relax_start) <= int(relax_end) <= 10**10:
            raise ValueError(f"relax_start and relax_end must satisfy 0 ≤ start ≤ end, got {relax_start}, {relax_end}")
        if relax in ("margin", "boost") and hp_mode != "exact":
            raise ValueError(f"relax={relax!r} needs hp_mode='exact' (Algorithm 7 is not a projection to widen)")
        if relax == "free_prob" and variant == "hf":
            raise ValueError("relax='free_prob' combines with hp, cl, hl or filter (hf's resampling has no free share)")
        if not (np.isfinite(region_coef) and region_coef >= 0.0):
            raise ValueError(f"region_coef must be ≥ 0, got {region_coef}")
        if region_coef > 0.0 and variant not in ("hp", "hf", "filter"):
            raise ValueError("region_coef applies to hp, hf and filter (cl and hl have their own penalty)")
        self.region_coef = float(region_coef)
        if projected_actor and variant != "hp":
            raise ValueError("projected_actor applies to variant 'hp' (the exact projection)")
        if projected_actor and hp_mode != "exact":
            raise ValueError("projected_actor needs hp_mode='exact'")
        self.projected_actor = bool(projected_actor)
        self.relax, self.relax_max = relax, float(relax_max)
        self.relax_start, self.relax_end = int(relax_start), int(relax_end)
        self.bound_stats = {"violations": 0, "projected": 0, "resampled": 0, "actions": 0, "free": 0}
        super().__init__(*args, **kwargs)
        if variant != "none":
            space = self.observation_space
            if not hasattr(space, "spaces") or EXPERT_KEY not in space.spaces:  # type: ignore[union-attr]
                raise ValueError(f"variant {variant!r} needs a Dict observation with key {EXPERT_KEY!r}")
        self._bound_rng = np.random.default_rng(self.seed)

    # ------------------------------------------------------------------------------------------ schedule
    def relax_now(self, t: int | None = None) -> float:
        """``m(t)`` or ``p(t)`` at environment step ``t`` (default: now); 0 without relaxation."""
        if getattr(self, "relax", "none") == "none":
            return 0.0
        return relax_level(self.num_timesteps if t is None else t, self.relax_start, self.relax_end, self.relax_max)

    def _margin(self) -> float:
        return self.relax_now() if self.relax == "margin" else 0.0

    def _region(self, P: Any) -> Any:
        """The points whose hull (or box) is the current region: the experts, plus the boosted consensus."""
        return boosted_points(P, self.relax_now()) if getattr(self, "relax", "none") == "boost" else P

    # ------------------------------------------------------------------------------------------ geometry
    def _project(self, a: np.ndarray, P: np.ndarray, margin: float = 0.0) -> np.ndarray:
        if self.hp_mode == "legacy_alg7":
            return np.stack([hull.legacy_alg7(a[i], P[i]) for i in range(a.shape[0])])
        return inflated_projection(a, P, margin)

    @staticmethod
    def _inside_and_projection(a: np.ndarray, P: np.ndarray, margin: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """Membership of the (inflated) hull (as :func:`hull.in_hull`, tol 1e-6) and the exact projection onto it,
        from one projection."""
        proj = hull.project_onto_hull(a, P)
        scale = np.maximum(1.0, np.abs(P).max(axis=(-2, -1)))
        d = a - proj
        dist = np.linalg.norm(d, axis=-1)
        if margin > 0.0:
            proj = proj + d * np.where(dist > margin, margin / np.maximum(dist, 1e-300), 1.0)[:, None]
        return dist <= margin + 1e-6 * scale, proj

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
        P = self._region(P)
        lo, hi = P.min(axis=1), P.max(axis=1)

        def noisy() -> np.ndarray:
            eps = action_noise() if action_noise is not None else 0.0
            return np.clip(mean + eps, -1.0, 1.0)

        a = noisy()
        a_free = a.copy()
        m = self._margin()
        self.bound_stats["actions"] += n_envs
        if self.variant == "filter":
            a = np.clip(a, lo - m, hi + m)
        elif self.variant in ("hf", "hp"):
            inside, proj = self._inside_and_projection(a, P, m)
            self.bound_stats["violations"] += int((~inside).sum())
            if self.variant == "hf":
                tries = 1
                while not inside.all() and tries < self.max_tries:
                    b = noisy()
                    a = np.where(inside[:, None], a, b)
                    inside, proj = self._inside_and_projection(a, P, m)
                    self.bound_stats["resampled"] += 1
                    tries += 1
            if not inside.all():
                a = np.where(inside[:, None], a, proj if self.hp_mode == "exact" else self._project(a, P))
                self.bound_stats["projected"] += int((~inside).sum())
        else:  # cl / hl: the loss shapes the policy; the executed action is clipped to the box by default
            outside = hull.box_violation(a, lo - m, hi + m) > 1e-12
            self.bound_stats["violations"] += int(outside.sum())
            if self.execute_in_bounds:
                a = np.clip(a, lo - m, hi + m)
                self.bound_stats["projected"] += int(outside.sum())
        if self.relax == "free_prob":
            free = rng.random(n_envs) < self.relax_now()
            a = np.where(free[:, None], a_free, a)
            self.bound_stats["free"] = self.bound_stats.get("free", 0) + int(free.sum())
        a = np.clip(a, -1.0, 1.0).astype(np.float32)
        return self.policy.unscale_action(a), a

    def deployed_predict(self, observation: dict[str, np.ndarray], deploy: str = "bounded") -> np.ndarray:
        """Deterministic deployed action (no noise).

        ``deploy="bounded"``: the actor's output with the variant's execution rule at the run's current (final)
        step — ``hp``/``hf`` project onto the expert hull (inflated by the final margin under ``relax="margin"``;
        HF's fallback for a mean outside it), ``filter`` and (with ``execute_in_bounds``) ``cl``/``hl`` clip to the
        (inflated) expert box; ``none`` returns the actor's output. ``deploy="free"``: the actor's output, which
        the action box [−1, 1] (the robot's velocity limits) bounds.
        """
        if deploy not in DEPLOY_MODES:
            raise ValueError(f"deploy must be one of {DEPLOY_MODES}, got {deploy!r}")
        a, _ = self.predict(observation, deterministic=True)
        if deploy == "free":
            return a
        if self.variant not in ("hf", "hp", "filter") and not (self.variant in ("cl", "hl") and self.execute_in_bounds):
            return a
        single = np.asarray(a).ndim == 1
        a2 = np.atleast_2d(self.policy.scale_action(np.asarray(a, dtype=np.float32)))
        P = np.asarray(observation[EXPERT_KEY], dtype=float).reshape(a2.shape[0], *self.observation_space[EXPERT_KEY].shape)  # type: ignore[index]
        P = self._region(P)
        m = self._margin()
        if self.variant in ("filter", "cl", "hl"):
            out = np.clip(a2, P.min(axis=1) - m, P.max(axis=1) + m)
        else:
            out = self._project(a2.astype(float), P, m)
        out = self.policy.unscale_action(np.clip(out, -1, 1).astype(np.float32))
        return out[0] if single else out

    def bounded_predict(self, observation: dict[str, np.ndarray]) -> np.ndarray:
        """:meth:`deployed_predict` with ``deploy="bounded"`` (the rule the run was trained under)."""
        return self.deployed_predict(observation, "bounded")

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
        if self.relax == "free_prob":  # the same share of targets as of executed actions is free
            free = th.rand(valid.shape[0], device=valid.device) < self.relax_now()
            valid = valid & ~free
            if not bool(valid.any()):
                return a
        out = a.clone()
        m = self._margin()
        P_t = self._region(P_t)
        if self.variant in ("cl", "hl", "filter"):
            P_v = P_t[valid]
            lo, hi = P_v.min(dim=1).values - m, P_v.max(dim=1).values + m
            out[valid] = th.minimum(th.maximum(a[valid], lo), hi).clamp(-1, 1)
            return out
        proj = self._project(a[valid].cpu().numpy().astype(float), P_t[valid].cpu().numpy().astype(float), m)
        out[valid] = th.as_tensor(proj, dtype=a.dtype, device=a.device).clamp(-1, 1)
        return out

    def _through_region(self, pi: th.Tensor, obs: Any) -> th.Tensor:
        """``proj_R(π)`` as a differentiable function of ``π`` (rows without valid bounds pass unchanged)."""
        P = obs[EXPERT_KEY]
        valid = ~th.isnan(P).any(dim=2).any(dim=1) & (P.abs().sum(dim=(1, 2)) > 0)
        if not bool(valid.any()):
            return pi
        out = pi.clone()
        out[valid] = project_through_face(pi[valid], self._region(P[valid]), self._margin())
        return out

    def _penalty(self, pi: th.Tensor, obs: Any) -> th.Tensor | None:
        """The bound penalty of the actor loss (``None``: the standard loss); under ``relax="free_prob"`` it is
        weighted by the bounded share ``1 − p(t)``."""
        if self.variant not in ("cl", "hl") and getattr(self, "region_coef", 0.0) == 0.0:
            return None
        P = obs[EXPERT_KEY]
        valid = ~th.isnan(P).any(dim=2).any(dim=1)  # HER-relabelled samples carry no valid bounds
        if not bool(valid.any()):
            return pi.sum() * 0.0
        P, pv = self._region(P[valid]), pi[valid]
        m = self._margin()
        if self.variant in ("cl", "filter"):
            lo, hi = P.min(dim=1).values - m, P.max(dim=1).values + m
            per = (F.relu(pv - hi) ** 2 + F.relu(lo - pv) ** 2).sum(dim=1)
        else:
            target = inflated_projection(pv.detach().cpu().numpy().astype(float), P.cpu().numpy().astype(float), m)
            per = ((pv - th.as_tensor(target, dtype=pi.dtype, device=pi.device)) ** 2).sum(dim=1)
        weight = 1.0 - self.relax_now() if getattr(self, "relax", "none") == "free_prob" else 1.0
        return weight * per.sum() / pi.shape[0]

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
                pi_q = self._through_region(pi, replay_data.observations) if self.projected_actor else pi
                q = self.critic.q1_forward(replay_data.observations, pi_q)
                penalty = self._penalty(pi, replay_data.observations)  # edit 2
                if penalty is None:
                    actor_loss = -q.mean()
                else:
                    scale = q.abs().mean().detach().clamp_min(1e-6) if self.normalize_q else 1.0
                    beta = self.penalty_coef if self.variant in ("cl", "hl") else self.region_coef
                    actor_loss = -q.mean() / scale + beta * penalty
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
        if self.relax != "none":
            self.logger.record("train/relax_level", self.relax_now())

    def _excluded_save_params(self) -> list[str]:
        return [*super()._excluded_save_params(), "_bound_rng"]

    def _setup_model(self) -> None:
        super()._setup_model()
        self._bound_rng = np.random.default_rng(self.seed)
