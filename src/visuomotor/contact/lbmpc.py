r"""Learning-based MPC (LBMPC) baseline for contact-rich path following — thesis-described, parameters ours.

Thesis ch. 4 (eqs. 4.4–4.5, 4.8–4.9) compares its RL agent with an LBMPC controller: a
recurrent (LSTM) model of the contact dynamics ``x_{k+1} = f(x_k, u_k)`` is trained offline on trajectories
collected by admittance controllers (~100k samples), and at every control step the trajectory optimisation

    minimise  J(U) = Σ_{i=0}^{N-1} L(x_{k+i}, u_{k+i})   s.t.  x_{k+i+1} = f(x_{k+i}, u_{k+i}),  ‖u_{k+i}‖₁ ≤ u_max

is solved approximately by forward shooting with sample-based optimisation, in receding horizon, with
``L = −r`` and ``r = −w_d d² − w_s|s|/‖c‖ − w_u‖u‖²`` (w_d = 1000, w_s = 10, w_u = 1e-6).

The thesis does not give the horizon, sample count, ``u_max`` or network sizes; everything below that is not in
the list above is **ours** (common choices for a learned-model CEM planner):

* :class:`LSTMDynamics` — 1-layer LSTM (64 units) over normalised ``(x_k, u_k)`` with a linear head predicting the
  normalised increment ``Δx = x_{k+1} − x_k``; the normalisation statistics live in module buffers (saved with
  the weights). :meth:`LSTMDynamics.rollout` propagates a batch of K action sequences open loop, batched over K.
* :func:`fit_dynamics` — windows of ``warmup + rollout_horizon`` steps cut from the episodes; the first
  ``warmup`` steps are teacher-forced (true states in), the next ``rollout_horizon`` are open loop (own
  predictions in) starting from the true state — exactly what the planner does online. The loss is the mean
  squared state error in units of the Δx standard deviation over all steps; Adam, gradient clipping, early
  stopping on episodes held out for validation, deterministic under a seed.
* :class:`CEMPlanner` — the cross-entropy method (N = 8, K = 512, 4 iterations, 10 % elites) over action
  sequences; every sample is projected exactly (Euclidean) onto the feasible set ``[-1, 1]^m ∩ {‖u‖₁ ≤ u_max}``
  (:func:`project_box_l1`; :func:`project_l1_ball` is the sort-based ℓ1-ball projection); the mean is warm
  started by shifting the previous plan; the LSTM state is warmed up on the planner's own recent (x, u) history.
* :func:`make_path_following_cost` — eq. 4.9 as a cost for a given observation layout.

Everything is generic over the observation ``x ∈ R^n`` and the normalised action ``u ∈ [-1, 1]^m``.
"""

from __future__ import annotations

import copy
import json
import math
import os
import pickle
import tempfile
import time
from collections import deque
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator
from torch import nn

from visuomotor.io import chmod_default

FloatArray = NDArray[np.float64]
Hidden = tuple[torch.Tensor, torch.Tensor]
CostFn = Callable[[Any, Any], Any]

_FORMAT = "visuomotor.contact.lbmpc.LSTMDynamics/1"

__all__ = [
    "CEMConfig",
    "CEMPlanner",
    "DynamicsDataset",
    "DynamicsTrainConfig",
    "FitHistory",
    "LBMPCConfig",
    "LSTMDynamics",
    "NormStats",
    "episode_arrays",
    "fit_dynamics",
    "make_path_following_cost",
    "multi_step_error",
    "normalization_stats",
    "project_box_l1",
    "project_l1_ball",
    "split_episodes",
]


# ----------------------------------------------------------------------------------------------------------------
# configuration
# ----------------------------------------------------------------------------------------------------------------


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False, validate_default=True)


class DynamicsTrainConfig(_Strict):
    """Model size and training of :func:`fit_dynamics` (parameters ours)."""

    hidden_size: int = Field(64, ge=1, le=4096, description="LSTM units")
    num_layers: int = Field(1, ge=1, le=8, description="stacked LSTM layers")
    warmup: int = Field(4, ge=0, le=1000, description="teacher-forced steps per training window")
    rollout_horizon: int = Field(8, ge=1, le=1000, description="open-loop steps per training window")
    stride: int = Field(1, ge=1, le=10_000, description="step between consecutive windows of an episode")
    batch_size: int = Field(64, ge=1, le=1_000_000)
    learning_rate: float = Field(1e-3, gt=0.0, le=1.0)
    weight_decay: float = Field(0.0, ge=0.0, le=1.0)
    grad_clip: float = Field(1.0, gt=0.0, le=1e6, description="max global gradient norm")
    max_epochs: int = Field(100, ge=1, le=1_000_000)
    patience: int = Field(10, ge=1, le=1_000_000, description="epochs without validation improvement")
    min_delta: float = Field(1e-4, ge=0.0, lt=1.0, description="relative improvement that counts")
    val_fraction: float = Field(0.2, ge=0.0, lt=1.0, description="fraction of episodes held out")
    std_floor: float = Field(1e-6, gt=0.0, le=1.0, description="lower bound of normalisation std")
    seed: int = Field(0, ge=0, le=2**63 - 1)
    progress: bool = Field(False, description="tqdm progress bar over epochs")
    num_threads: int = Field(1, ge=1, le=1024, description="torch threads while fitting (1 = deterministic)")


class CEMConfig(_Strict):
    """Cross-entropy planner of :class:`CEMPlanner` (parameters ours)."""

    horizon: int = Field(8, ge=1, le=1000, description="N, steps (50 Hz)")
    samples: int = Field(512, ge=1, le=1_000_000, description="K, sequences per iteration")
    iterations: int = Field(4, ge=1, le=1000)
    elite_frac: float = Field(0.1, gt=0.0, le=1.0)
    u_max: float = Field(1.0, gt=0.0, le=1e6, description="ℓ1 radius of each action, ≤ action dimension m")
    init_std: float = Field(0.5, gt=0.0, le=10.0, description="sampling std at the start of every act()")
    min_std: float = Field(0.02, ge=0.0, le=10.0, description="lower bound of the sampling std")
    momentum: float = Field(0.1, ge=0.0, lt=1.0, description="weight of the previous mean/std in each update")
    warm_start: bool = Field(True, description="start from the previous plan shifted by one step")
    include_mean: bool = Field(True, description="evaluate the current mean as one of the K samples")
    return_mode: Literal["mean", "best"] = Field("mean", description="execute the final mean or the best sample")
    history_length: int = Field(4, ge=0, le=10_000, description="(x, u) pairs used to warm up the LSTM state")
    cost_input: Literal["numpy", "torch"] = Field("numpy", description="type of X, U handed to cost_fn")
    num_threads: int | None = Field(1, ge=1, le=1024, description="torch threads during act(); None = as is")
    seed: int = Field(0, ge=0, le=2**63 - 1)

    @model_validator(mode="after")
    def _std_order(self) -> CEMConfig:
        if self.min_std > self.init_std:
            raise ValueError(f"min_std must be ≤ init_std ({self.init_std}), got {self.min_std}")
        return self


class LBMPCConfig(_Strict):
    """The whole LBMPC baseline: dynamics model/training and planner."""

    dynamics: DynamicsTrainConfig = Field(default_factory=DynamicsTrainConfig)
    planner: CEMConfig = Field(default_factory=CEMConfig)


def _as_config(config: Any, cls: type[_Strict], attr: str) -> Any:
    if config is None:
        return cls()
    if isinstance(config, cls):
        return config
    if isinstance(config, LBMPCConfig):
        return getattr(config, attr)
    if isinstance(config, Mapping):
        return cls(**config)
    raise TypeError(f"expected {cls.__name__}, LBMPCConfig, a dict or None, got {type(config).__name__}")


# ----------------------------------------------------------------------------------------------------------------
# projections
# ----------------------------------------------------------------------------------------------------------------


def _to_torch(v: Any) -> tuple[torch.Tensor, bool]:
    if isinstance(v, torch.Tensor):
        return v, False
    return torch.as_tensor(np.asarray(v, dtype=np.float64)), True


def _check_radius(radius: float) -> float:
    r = float(radius)
    if not (math.isfinite(r) and r > 0.0):
        raise ValueError(f"radius must be a finite number > 0, got {radius}")
    return r


def project_l1_ball(v: Any, radius: float = 1.0) -> Any:
    """Euclidean projection of each row (last axis) of ``v`` onto ``{u : ‖u‖₁ ≤ radius}``.

    Sort-based algorithm (Duchi et al., ICML 2008): with ``a = sort(|v|)`` descending and ``S_j = Σ_{i≤j} a_i``,
    ``ρ = max{j : a_j > (S_j − r)/j}``, ``θ = (S_ρ − r)/ρ`` and ``p = sign(v)·max(|v| − θ, 0)``; rows already
    inside the ball are returned unchanged. Vectorised over all leading axes; numpy in → numpy out, torch in →
    torch out (same dtype). O(m log m) per row.
    """
    r = _check_radius(radius)
    t, was_np = _to_torch(v)
    if t.shape[-1] == 0:
        return v
    a = t.abs()
    inside = a.sum(-1, keepdim=True) <= r
    srt = torch.sort(a, dim=-1, descending=True).values
    cs = srt.cumsum(-1) - r
    j = torch.arange(1, t.shape[-1] + 1, dtype=t.dtype, device=t.device)
    cond = srt * j > cs  # true on a prefix; ρ = its length (≥ 1 whenever the row is outside)
    rho = cond.sum(-1, keepdim=True).clamp(min=1)
    theta = (cs.gather(-1, rho - 1) / rho.to(t.dtype)).clamp(min=0.0)
    theta = torch.where(inside, torch.zeros_like(theta), theta)
    p = torch.sign(t) * (a - theta).clamp(min=0.0)
    return p.numpy() if was_np else p


def project_box_l1(v: Any, radius: float, bound: float = 1.0) -> Any:
    """Exact Euclidean projection of each row of ``v`` onto ``[-bound, bound]^m ∩ {‖u‖₁ ≤ radius}``.

    KKT: ``p_i = sign(v_i)·clip(|v_i| − θ, 0, bound)`` with ``θ = 0`` if the clipped point is feasible, else the
    root of the piecewise-linear, non-increasing ``g(θ) = Σ clip(|v_i| − θ, 0, bound) = radius``. Its breakpoints
    ``max(|v_i| − bound, 0)`` (coordinate i starts shrinking, slope −1) and ``|v_i|`` (it reaches 0, slope +1)
    are sorted, g is accumulated segment by segment and θ interpolated in the bracketing segment — O(m log m)
    per row, vectorised. Note that clipping to the box and then projecting onto the ball is *not* this
    projection when some ``|v_i| > bound``. numpy in → numpy out, torch in → torch out.
    """
    r = _check_radius(radius)
    b = float(bound)
    if not (math.isfinite(b) and b > 0.0):
        raise ValueError(f"bound must be a finite number > 0, got {bound}")
    t, was_np = _to_torch(v)
    m = t.shape[-1]
    if m == 0:
        return v
    a = t.abs()
    clipped = a.clamp(max=b)
    if r >= m * b:  # the ball contains the box
        p = torch.sign(t) * clipped
        return p.numpy() if was_np else p
    g0 = clipped.sum(-1, keepdim=True)
    inside = g0 <= r
    pos = torch.cat([(a - b).clamp(min=0.0), a], dim=-1)
    delta = torch.cat([-torch.ones_like(a), torch.ones_like(a)], dim=-1)
    pos, order = torch.sort(pos, dim=-1, stable=True)
    delta = delta.gather(-1, order)
    slope = delta.cumsum(-1)  # slope of g on [pos_j, pos_{j+1}]
    seg = pos[..., 1:] - pos[..., :-1]
    g = torch.cat([g0, g0 + (slope[..., :-1] * seg).cumsum(-1)], dim=-1)  # g(pos_j); g(pos_0) = g(0)
    # first breakpoint with g ≤ r (exists: g(max|v|) = 0 < r); j ≥ 1 for rows outside (g(pos_0) = g0 > r)
    below = g <= r
    j = torch.argmax(below.to(torch.int8), dim=-1, keepdim=True).clamp(min=1)
    g_prev = g.gather(-1, j - 1)
    p_prev = pos.gather(-1, j - 1)
    s_prev = slope.gather(-1, j - 1)
    s_safe = torch.where(s_prev < 0, s_prev, -torch.ones_like(s_prev))
    theta = (p_prev + (g_prev - r) / (-s_safe)).clamp(min=0.0)
    theta = torch.where(inside, torch.zeros_like(theta), theta)
    p = torch.sign(t) * (a - theta).clamp(min=0.0, max=b)
    return p.numpy() if was_np else p


def _strict_feasible(u: FloatArray, radius: float, bound: float = 1.0) -> FloatArray:
    """Final float64 cleanup so that ``‖u‖₁ ≤ radius`` and ``|u| ≤ bound`` hold to the last bit."""
    u = np.clip(np.asarray(u, dtype=np.float64), -bound, bound)
    n1 = float(np.abs(u).sum())
    if n1 > radius:
        u = project_box_l1(u, radius, bound)
        n1 = float(np.abs(u).sum())
        if n1 > radius:
            u = u * (radius / n1) * (1.0 - 1e-15)
    return u


# ----------------------------------------------------------------------------------------------------------------
# data
# ----------------------------------------------------------------------------------------------------------------


def episode_arrays(episode: Mapping[str, Any]) -> tuple[FloatArray, FloatArray]:
    """``(X (T+1, n), U (T, m))`` from an episode dict.

    Accepted layouts: ``observation`` (T+1, n) and ``action`` (T, m); or ``observation`` (T, n),
    ``next_observation`` (T, n) and ``action`` (T, m), in which case ``next_observation[t]`` must equal
    ``observation[t+1]`` (an episode must be one contiguous trajectory — split it at resets).
    """
    if "observation" not in episode or "action" not in episode:
        raise ValueError(f"episode needs 'observation' and 'action' arrays, got keys {sorted(episode)}")
    obs = np.asarray(episode["observation"], dtype=np.float64)
    act = np.asarray(episode["action"], dtype=np.float64)
    if act.ndim == 1:
        act = act[:, None]
    if obs.ndim == 1:
        obs = obs[:, None]
    if obs.ndim != 2 or act.ndim != 2:
        raise ValueError(f"observation/action must be 2-D arrays, got shapes {obs.shape}, {act.shape}")
    T = act.shape[0]
    if "next_observation" in episode and obs.shape[0] == T:
        nxt = np.asarray(episode["next_observation"], dtype=np.float64).reshape(T, -1)
        if nxt.shape != obs.shape:
            raise ValueError(f"next_observation shape {nxt.shape} != observation shape {obs.shape}")
        if T > 1 and not np.allclose(nxt[:-1], obs[1:], rtol=1e-6, atol=1e-9):
            raise ValueError("next_observation[t] != observation[t+1]: the episode is not contiguous; split it")
        obs = np.concatenate([obs, nxt[-1:]], axis=0)
    if obs.shape[0] != T + 1:
        raise ValueError(
            f"observation must have T+1 = {T + 1} rows for T = {T} actions (or T rows plus next_observation), "
            f"got {obs.shape[0]}"
        )
    if not (np.all(np.isfinite(obs)) and np.all(np.isfinite(act))):
        raise ValueError("episode contains NaN or inf")
    return obs, act


@dataclass(frozen=True)
class NormStats:
    """Per-dimension mean/std of states, actions and state increments (float64 arrays)."""

    x_mean: FloatArray
    x_std: FloatArray
    u_mean: FloatArray
    u_std: FloatArray
    dx_mean: FloatArray
    dx_std: FloatArray


def normalization_stats(episodes: Sequence[Mapping[str, Any]], std_floor: float = 1e-6) -> NormStats:
    """Normalisation statistics over all transitions of ``episodes`` (std floored at ``std_floor``)."""
    pairs = [episode_arrays(e) for e in episodes]
    if not pairs or sum(len(u) for _, u in pairs) == 0:
        raise ValueError("no transitions to compute normalisation statistics from")
    xs = np.concatenate([x[:-1] for x, _ in pairs])
    us = np.concatenate([u for _, u in pairs])
    dxs = np.concatenate([np.diff(x, axis=0) for x, _ in pairs])

    def ms(a: FloatArray) -> tuple[FloatArray, FloatArray]:
        return a.mean(0), np.maximum(a.std(0), std_floor)

    (xm, xsd), (um, usd), (dm, dsd) = ms(xs), ms(us), ms(dxs)
    return NormStats(xm, xsd, um, usd, dm, dsd)


def split_episodes(
    episodes: Sequence[Mapping[str, Any]], val_fraction: float, seed: int = 0
) -> tuple[list[Mapping[str, Any]], list[Mapping[str, Any]]]:
    """Random train/validation split **by episode** (no window straddles the two sets).

    At least one episode is held out whenever ``val_fraction > 0`` and there are ≥ 2 episodes; at least one is
    always kept for training.
    """
    n = len(episodes)
    if n == 0:
        raise ValueError("no episodes")
    n_val = round(val_fraction * n)
    if val_fraction > 0 and n >= 2:
        n_val = min(max(n_val, 1), n - 1)
    else:
        n_val = 0
    perm = np.random.default_rng(seed).permutation(n)
    val_idx = set(perm[:n_val].tolist())
    return [e for i, e in enumerate(episodes) if i not in val_idx], [episodes[i] for i in sorted(val_idx)]


class DynamicsDataset(torch.utils.data.Dataset):
    """Fixed-length training windows cut from episodes.

    Item ``i`` is ``(x (W+1, n), u (W, m))`` float32 tensors with ``W = window``: states ``x_t … x_{t+W}`` and
    actions ``u_t … u_{t+W-1}``. Windows start every ``stride`` steps; episodes shorter than ``W`` contribute
    nothing. ``self.x`` / ``self.u`` hold all windows stacked.
    """

    def __init__(self, episodes: Sequence[Mapping[str, Any]], window: int, stride: int = 1) -> None:
        if window < 1 or stride < 1:
            raise ValueError(f"window and stride must be ≥ 1, got {window}, {stride}")
        self.window = int(window)
        xs: list[FloatArray] = []
        us: list[FloatArray] = []
        n = m = None
        for ep in episodes:
            x, u = episode_arrays(ep)
            if n is None:
                n, m = x.shape[1], u.shape[1]
            elif (x.shape[1], u.shape[1]) != (n, m):
                raise ValueError(f"inconsistent dimensions across episodes: {(x.shape[1], u.shape[1])} vs {(n, m)}")
            T = u.shape[0]
            for t in range(0, T - window + 1, stride):
                xs.append(x[t : t + window + 1])
                us.append(u[t : t + window])
        self.obs_dim = int(n or 0)
        self.act_dim = int(m or 0)
        if xs:
            self.x = torch.as_tensor(np.stack(xs), dtype=torch.float32)
            self.u = torch.as_tensor(np.stack(us), dtype=torch.float32)
        else:
            self.x = torch.zeros((0, window + 1, self.obs_dim))
            self.u = torch.zeros((0, window, self.act_dim))

    def __len__(self) -> int:
        return int(self.x.shape[0])

    def __getitem__(self, i: int) -> tuple[torch.Tensor, torch.Tensor]:
        return self.x[i], self.u[i]


# ----------------------------------------------------------------------------------------------------------------
# model
# ----------------------------------------------------------------------------------------------------------------


class LSTMDynamics(nn.Module):
    """LSTM model ``x_{k+1} = x_k + Δx(x_{≤k}, u_{≤k})`` (thesis eq. 4.4 with memory).

    Input per step: ``[(x_k − x_mean)/x_std, (u_k − u_mean)/u_std]``; output: the normalised increment
    ``(Δx − dx_mean)/dx_std``. Statistics are buffers (saved in the state dict). The hidden state ``h`` is the
    ``(h, c)`` tuple of :class:`torch.nn.LSTM`, each ``(num_layers, B, hidden_size)``; ``None`` means zeros.
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden_size: int = 64, num_layers: int = 1) -> None:
        super().__init__()
        if obs_dim < 1 or act_dim < 1 or hidden_size < 1 or num_layers < 1:
            raise ValueError(
                f"obs_dim, act_dim, hidden_size, num_layers must be ≥ 1, got {obs_dim}, {act_dim}, "
                f"{hidden_size}, {num_layers}"
            )
        self.obs_dim, self.act_dim = int(obs_dim), int(act_dim)
        self.hidden_size, self.num_layers = int(hidden_size), int(num_layers)
        self.lstm = nn.LSTM(self.obs_dim + self.act_dim, self.hidden_size, self.num_layers, batch_first=True)
        self.head = nn.Linear(self.hidden_size, self.obs_dim)
        for name in ("x_mean", "u_mean", "dx_mean"):
            self.register_buffer(name, torch.zeros(self.obs_dim if name != "u_mean" else self.act_dim))
        for name in ("x_std", "u_std", "dx_std"):
            self.register_buffer(name, torch.ones(self.obs_dim if name != "u_std" else self.act_dim))

    # -- configuration / statistics ------------------------------------------------------------------------------
    @property
    def config(self) -> dict[str, int]:
        return {
            "obs_dim": self.obs_dim,
            "act_dim": self.act_dim,
            "hidden_size": self.hidden_size,
            "num_layers": self.num_layers,
        }

    def set_normalization(self, stats: NormStats) -> None:
        with torch.no_grad():
            for k, v in asdict(stats).items():
                buf = getattr(self, k)
                arr = torch.as_tensor(np.asarray(v), dtype=buf.dtype)
                if arr.shape != buf.shape:
                    raise ValueError(f"{k} has shape {tuple(arr.shape)}, expected {tuple(buf.shape)}")
                buf.copy_(arr)

    # -- core -------------------------------------------------------------------------------------------------------
    def _inputs(self, x: torch.Tensor, u: torch.Tensor) -> torch.Tensor:
        return torch.cat([(x - self.x_mean) / self.x_std, (u - self.u_mean) / self.u_std], dim=-1)

    def forward(
        self, x: torch.Tensor, u: torch.Tensor, h: Hidden | None = None
    ) -> tuple[torch.Tensor, Hidden]:
        """Teacher-forced pass: ``x`` (B, T, n), ``u`` (B, T, m) → normalised Δx predictions (B, T, n), state."""
        y, h_new = self.lstm(self._inputs(x, u), h)
        return self.head(y), h_new

    def step(self, x: torch.Tensor, u: torch.Tensor, h: Hidden | None = None) -> tuple[torch.Tensor, Hidden]:
        """One step: ``x`` (B, n), ``u`` (B, m) → predicted ``x_{k+1}`` (B, n) in physical units, new state."""
        out, h_new = self.forward(x[:, None, :], u[:, None, :], h)
        return x + self.dx_mean + self.dx_std * out[:, 0, :], h_new

    def _expand(self, h: Hidden | None, batch: int) -> Hidden | None:
        if h is None:
            return None
        hh, cc = h
        if hh.shape[1] == batch:
            return hh, cc
        if hh.shape[1] != 1:
            raise ValueError(f"hidden state batch {hh.shape[1]} is neither 1 nor {batch}")
        return hh.expand(-1, batch, -1).contiguous(), cc.expand(-1, batch, -1).contiguous()

    def rollout(self, h: Hidden | None, x0: torch.Tensor, U: torch.Tensor) -> torch.Tensor:
        """Open-loop prediction for K action sequences at once.

        ``h``: state after the history (batch 1 or K, or ``None``); ``x0``: current state (n,), (1, n) or (K, n);
        ``U``: (K, N, m). Returns the predicted ``x_{k+1} … x_{k+N}`` as (K, N, n). The only loop is over N.
        """
        if U.ndim != 3 or U.shape[-1] != self.act_dim:
            raise ValueError(f"U must be (K, N, {self.act_dim}), got {tuple(U.shape)}")
        dtype = self.head.weight.dtype
        U = U.to(dtype)
        K, N, _ = U.shape
        x = torch.as_tensor(x0, dtype=dtype).reshape(-1, self.obs_dim).expand(K, -1)
        hk = self._expand(h, K)
        out = []
        for i in range(N):
            x, hk = self.step(x, U[:, i, :], hk)
            out.append(x)
        return torch.stack(out, dim=1)

    def warmup(self, X: Any, U: Any) -> Hidden | None:
        """Hidden state after teacher-forcing the history pairs ``(x_t, u_t)``, X (T, n) / U (T, m) (batch 1);
        ``None`` for an empty history."""
        Xt = torch.as_tensor(np.asarray(X, dtype=np.float32)).reshape(1, -1, self.obs_dim)
        Ut = torch.as_tensor(np.asarray(U, dtype=np.float32)).reshape(1, -1, self.act_dim)
        if Xt.shape[1] != Ut.shape[1]:
            raise ValueError(f"history has {Xt.shape[1]} states but {Ut.shape[1]} actions")
        if Xt.shape[1] == 0:
            return None
        _, h = self.forward(Xt, Ut)
        return h

    @torch.no_grad()
    def predict(self, x0: Any, U: Any, history: tuple[Any, Any] | None = None) -> FloatArray:
        """numpy convenience: states (N, n) predicted from ``x0`` (n,) under ``U`` (N, m) after ``history``."""
        h = self.warmup(*history) if history is not None else None
        Ut = torch.as_tensor(np.asarray(U, dtype=np.float32)).reshape(1, -1, self.act_dim)
        x = torch.as_tensor(np.asarray(x0, dtype=np.float32))
        return self.rollout(h, x, Ut)[0].double().numpy()

    # -- persistence ------------------------------------------------------------------------------------------------
    def save(self, path: str | Path) -> Path:
        """Write weights + statistics + config JSON to one torch file, atomically (temp file + ``os.replace``);
        a human-readable copy of the config goes to ``<path>.json``."""
        p = Path(path)
        p.parent.mkdir(parents=True, exist_ok=True)
        cfg = json.dumps(self.config)
        payload = {
            "format": _FORMAT,
            "config": cfg,
            "state_dict": {k: v.detach().cpu().clone() for k, v in self.state_dict().items()},
        }
        _atomic(p, lambda f: torch.save(payload, f), binary=True)
        _atomic(p.with_name(p.name + ".json"), lambda f: f.write(json.dumps(self.config, indent=1)), binary=False)
        return p

    @classmethod
    def load(cls, path: str | Path) -> LSTMDynamics:
        """Inverse of :meth:`save` (``weights_only`` loading; the model is returned in eval mode)."""
        try:
            payload = torch.load(Path(path), map_location="cpu", weights_only=True)
        except (pickle.UnpicklingError, RuntimeError, EOFError) as e:
            raise ValueError(f"{path} is not a saved LSTMDynamics ({_FORMAT}): {e}") from e
        if not isinstance(payload, dict) or payload.get("format") != _FORMAT:
            raise ValueError(f"{path} is not a saved LSTMDynamics ({_FORMAT})")
        model = cls(**json.loads(payload["config"]))
        model.load_state_dict(payload["state_dict"])
        return model.eval()


def _atomic(path: Path, write: Callable[[Any], Any], binary: bool) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb" if binary else "w") as f:
            write(f)
            f.flush()
            os.fsync(f.fileno())
        chmod_default(tmp)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


# ----------------------------------------------------------------------------------------------------------------
# training
# ----------------------------------------------------------------------------------------------------------------


@dataclass
class FitHistory:
    """Per-epoch losses of :func:`fit_dynamics` (the loss is a squared error in units of the Δx std)."""

    train_loss: list[float] = field(default_factory=list)
    val_loss: list[float] = field(default_factory=list)  # empty when nothing was held out
    best_epoch: int = -1
    best_loss: float = math.inf  # the monitored loss (validation if any, else training) at best_epoch
    stopped_early: bool = False
    fit_time_s: float = 0.0
    n_train_windows: int = 0
    n_val_windows: int = 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def _window_loss(model: LSTMDynamics, x: torch.Tensor, u: torch.Tensor, warmup: int) -> torch.Tensor:
    """Teacher-forced for the first ``warmup`` steps, then open loop from the true ``x_warmup``."""
    W = u.shape[1]
    h = None
    preds = []
    if warmup > 0:
        out, h = model(x[:, :warmup], u[:, :warmup])
        preds.append(x[:, :warmup] + model.dx_mean + model.dx_std * out)
    xc = x[:, warmup]
    for t in range(warmup, W):
        xc, h = model.step(xc, u[:, t], h)
        preds.append(xc[:, None, :])
    pred = torch.cat(preds, dim=1)
    return (((pred - x[:, 1:]) / model.dx_std) ** 2).mean()


def _eval_loss(model: LSTMDynamics, ds: DynamicsDataset, warmup: int, batch: int = 4096) -> float:
    with torch.no_grad():
        tot = 0.0
        for i in range(0, len(ds), batch):
            xb, ub = ds.x[i : i + batch], ds.u[i : i + batch]
            tot += float(_window_loss(model, xb, ub, warmup)) * xb.shape[0]
        return tot / max(len(ds), 1)


def fit_dynamics(
    episodes: Sequence[Mapping[str, Any]], config: DynamicsTrainConfig | LBMPCConfig | Mapping[str, Any] | None = None
) -> tuple[LSTMDynamics, FitHistory]:
    """Train an :class:`LSTMDynamics` on ``episodes`` (see :func:`episode_arrays` for their layout).

    Episodes are split by episode (``val_fraction``); normalisation statistics come from the training episodes;
    the multi-step loss is described in :func:`_window_loss`. Early stopping restores the best weights. The
    global torch RNG state and thread count are restored afterwards; with ``num_threads = 1`` two calls with the
    same seed give bit-identical models.
    """
    cfg: DynamicsTrainConfig = _as_config(config, DynamicsTrainConfig, "dynamics")
    t_start = time.perf_counter()
    train_eps, val_eps = split_episodes(episodes, cfg.val_fraction, cfg.seed)
    window = cfg.warmup + cfg.rollout_horizon
    train_ds = DynamicsDataset(train_eps, window, cfg.stride)
    val_ds = DynamicsDataset(val_eps, window, cfg.stride) if val_eps else None
    if len(train_ds) == 0:
        raise ValueError(
            f"no training windows: every training episode is shorter than warmup + rollout_horizon = {window} steps"
        )
    if val_ds is not None and len(val_ds) == 0:
        val_ds = None
    stats = normalization_stats(train_eps, cfg.std_floor)

    old_threads = torch.get_num_threads()
    hist = FitHistory(n_train_windows=len(train_ds), n_val_windows=len(val_ds) if val_ds is not None else 0)
    try:
        torch.set_num_threads(cfg.num_threads)
        with torch.random.fork_rng(devices=[]):
            torch.manual_seed(cfg.seed)
            gen = torch.Generator().manual_seed(cfg.seed)
            model = LSTMDynamics(train_ds.obs_dim, train_ds.act_dim, cfg.hidden_size, cfg.num_layers)
            model.set_normalization(stats)
            opt = torch.optim.Adam(model.parameters(), lr=cfg.learning_rate, weight_decay=cfg.weight_decay)
            best_state = copy.deepcopy(model.state_dict())
            bad = 0
            epochs: Any = range(cfg.max_epochs)
            bar = None
            if cfg.progress:
                from tqdm.auto import tqdm

                bar = tqdm(epochs, desc="fit LSTM dynamics", unit="epoch")
                epochs = bar
            for epoch in epochs:
                model.train()
                perm = torch.randperm(len(train_ds), generator=gen)
                tot = 0.0
                for i in range(0, len(perm), cfg.batch_size):
                    idx = perm[i : i + cfg.batch_size]
                    loss = _window_loss(model, train_ds.x[idx], train_ds.u[idx], cfg.warmup)
                    opt.zero_grad(set_to_none=True)
                    loss.backward()
                    nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
                    opt.step()
                    tot += float(loss.detach()) * len(idx)
                model.eval()
                train_loss = tot / len(train_ds)
                hist.train_loss.append(train_loss)
                monitored = train_loss
                if val_ds is not None:
                    monitored = _eval_loss(model, val_ds, cfg.warmup)
                    hist.val_loss.append(monitored)
                if not math.isfinite(monitored):
                    raise FloatingPointError(f"loss became {monitored} at epoch {epoch}; lower learning_rate")
                if monitored < hist.best_loss * (1.0 - cfg.min_delta) or hist.best_epoch < 0:
                    hist.best_loss, hist.best_epoch = monitored, epoch
                    best_state = copy.deepcopy(model.state_dict())
                    bad = 0
                else:
                    bad += 1
                if bar is not None:
                    bar.set_postfix(train=f"{train_loss:.3g}", val=f"{monitored:.3g}" if val_ds else "-")
                if bad >= cfg.patience:
                    hist.stopped_early = True
                    break
            if bar is not None:
                bar.close()
            model.load_state_dict(best_state)
    finally:
        torch.set_num_threads(old_threads)
    hist.fit_time_s = time.perf_counter() - t_start
    return model.eval(), hist


@torch.no_grad()
def multi_step_error(
    model: LSTMDynamics, episodes: Sequence[Mapping[str, Any]], warmup: int, horizon: int, stride: int = 1
) -> FloatArray:
    """Open-loop RMS state error per prediction step (horizon, n): warm up on ``warmup`` true pairs, then
    predict ``horizon`` steps from the true state under the recorded actions."""
    ds = DynamicsDataset(episodes, warmup + horizon, stride)
    if len(ds) == 0:
        raise ValueError("no windows of warmup + horizon steps in the episodes")
    x, u = ds.x, ds.u
    h = None
    if warmup > 0:
        _, h = model(x[:, :warmup], u[:, :warmup])
    pred = model.rollout(h, x[:, warmup], u[:, warmup:])
    err = (pred - x[:, warmup + 1 :]).double()
    return torch.sqrt((err**2).mean(0)).numpy()


# ----------------------------------------------------------------------------------------------------------------
# planner
# ----------------------------------------------------------------------------------------------------------------


class CEMPlanner:
    """Receding-horizon cross-entropy planner over the learned model (thesis eq. 4.5, solver parameters ours).

    ``cost_fn(X, U) -> (K,)`` gets the predicted states ``X = x_{k+1} … x_{k+N}`` (K, N, n) and the actions
    ``U`` (K, N, m) — numpy float32 arrays or torch tensors (``cost_input``) — and may return either; NaN costs
    count as +inf. Per :meth:`act`: the LSTM state is warmed up on the last ``history_length`` (x, u) pairs;
    the mean starts at the previous plan shifted one step (zeros appended) and the std at ``init_std``; each
    iteration samples K Gaussian sequences (sample 0 = the mean if ``include_mean``), projects every action onto
    ``[-1, 1]^m ∩ {‖u‖₁ ≤ u_max}``, rolls the model out, and refits mean/std to the ``elite_frac`` best with
    ``new = momentum·old + (1 − momentum)·elite``. Means of feasible samples are feasible (convex set), so the
    plan always satisfies the constraints. Deterministic given ``seed`` (torch generator, reset by
    :meth:`reset`).
    """

    def __init__(
        self,
        model: LSTMDynamics,
        cost_fn: CostFn,
        config: CEMConfig | LBMPCConfig | Mapping[str, Any] | None = None,
    ) -> None:
        self.config: CEMConfig = _as_config(config, CEMConfig, "planner")
        self.model = model.eval()
        self.cost_fn = cost_fn
        self.n, self.m = model.obs_dim, model.act_dim
        if self.config.u_max > self.m:
            raise ValueError(
                f"u_max must be in (0, m = {self.m}] (the ℓ1 radius of a [-1, 1]^{self.m} action), "
                f"got {self.config.u_max}"
            )
        self.n_elite = max(1, math.ceil(self.config.elite_frac * self.config.samples))
        self._gen = torch.Generator()
        self.last_plan: FloatArray | None = None  # (N, m) mean sequence of the last act()
        self.last_cost: float = math.nan  # cost of the best sample of the last act()
        self.reset()

    # -- state ----------------------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the history and the warm start; reseed the sampler."""
        c = self.config
        self._gen.manual_seed(c.seed)
        self._mean = torch.zeros(c.horizon, self.m)
        self._hx: deque[FloatArray] = deque(maxlen=max(c.history_length, 1))
        self._hu: deque[FloatArray] = deque(maxlen=max(c.history_length, 1))
        self.last_plan = None
        self.last_cost = math.nan

    def observe(self, x: Any, u: Any) -> None:
        """Record the pair (state x_t, action u_t applied at it) in the warm-up history."""
        if self.config.history_length == 0:
            return
        x = np.asarray(x, dtype=np.float64).reshape(self.n)
        u = np.asarray(u, dtype=np.float64).reshape(self.m)
        self._hx.append(x.copy())
        self._hu.append(u.copy())

    @property
    def history(self) -> tuple[FloatArray, FloatArray]:
        """The kept (X (T, n), U (T, m)) warm-up history."""
        if not self._hx:
            return np.zeros((0, self.n)), np.zeros((0, self.m))
        return np.stack(self._hx), np.stack(self._hu)

    # -- planning -------------------------------------------------------------------------------------------------
    def _cost(self, X: torch.Tensor, U: torch.Tensor) -> torch.Tensor:
        if self.config.cost_input == "numpy":
            c = self.cost_fn(X.numpy(), U.numpy())
        else:
            c = self.cost_fn(X, U)
        ct = torch.as_tensor(np.asarray(c) if not isinstance(c, torch.Tensor) else c, dtype=torch.float64)
        ct = ct.reshape(-1)
        if ct.shape[0] != X.shape[0]:
            raise ValueError(f"cost_fn must return one cost per sample ({X.shape[0]},), got shape {tuple(ct.shape)}")
        return torch.nan_to_num(ct, nan=math.inf)

    def plan(self, x: Any, history: tuple[Any, Any] | None = None) -> FloatArray:
        """Optimise and return the action sequence (N, m) from state ``x``; does not record anything."""
        nt = self.config.num_threads
        old = torch.get_num_threads()
        try:
            if nt is not None and nt != old:
                torch.set_num_threads(nt)
            with torch.inference_mode():
                return self._plan(x, history)
        finally:
            if nt is not None and nt != old:
                torch.set_num_threads(old)

    def _plan(self, x: Any, history: tuple[Any, Any] | None) -> FloatArray:
        c = self.config
        x = np.asarray(x, dtype=np.float64).reshape(self.n)
        if not np.all(np.isfinite(x)):
            raise ValueError("state x contains NaN or inf")
        hx, hu = self.history if history is None else history
        hx = np.asarray(hx, dtype=np.float64).reshape(-1, self.n)
        hu = np.asarray(hu, dtype=np.float64).reshape(-1, self.m)
        if c.history_length == 0:
            hx, hu = hx[:0], hu[:0]
        elif len(hx) > c.history_length:
            hx, hu = hx[-c.history_length :], hu[-c.history_length :]
        h = self.model.warmup(hx, hu)
        x0 = torch.as_tensor(x, dtype=torch.float32)

        K, N, m = c.samples, c.horizon, self.m
        mean = self._mean.clone() if c.warm_start else torch.zeros(N, m)
        std = torch.full((N, m), c.init_std)
        best_u, best_c = mean.clone(), math.inf
        for _ in range(c.iterations):
            eps = torch.randn((K, N, m), generator=self._gen)
            U = mean + std * eps
            if c.include_mean:
                U[0] = mean
            U = project_box_l1(U, c.u_max, 1.0)
            X = self.model.rollout(h, x0, U)
            cost = self._cost(X, U)
            vals, idx = torch.topk(cost, self.n_elite, largest=False, sorted=True)
            if float(vals[0]) < best_c:
                best_c, best_u = float(vals[0]), U[idx[0]].clone()
            elite = U[idx]
            e_mean = elite.mean(0)
            e_std = elite.std(0, unbiased=False) if self.n_elite > 1 else torch.zeros_like(e_mean)
            mean = c.momentum * mean + (1.0 - c.momentum) * e_mean
            std = (c.momentum * std + (1.0 - c.momentum) * e_std).clamp(min=c.min_std)
        mean = project_box_l1(mean, c.u_max, 1.0)  # already feasible up to rounding
        seq = mean if c.return_mode == "mean" or not math.isfinite(best_c) else best_u
        self._mean = torch.cat([seq[1:], torch.zeros(1, m)], dim=0)
        self.last_cost = best_c
        out = np.stack([_strict_feasible(s, c.u_max) for s in seq.double().numpy()])
        self.last_plan = out
        return out

    def act(self, x: Any, history: tuple[Any, Any] | None = None, record: bool = True) -> FloatArray:
        """Receding-horizon action ``u`` (m,) for state ``x`` (n,), with ``‖u‖₁ ≤ u_max`` and ``|u_i| ≤ 1``.

        ``history``: explicit ``(X (T, n), U (T, m))`` warm-up pairs, replacing the planner's own. With
        ``record`` the pair ``(x, u)`` is appended to the planner's history (call ``act(x, record=False)`` and
        :meth:`observe` when the executed action differs from the returned one).
        """
        u = self.plan(x, history)[0].copy()
        if record:
            self.observe(x, u)
        return u


# ----------------------------------------------------------------------------------------------------------------
# thesis cost (eq. 4.9)
# ----------------------------------------------------------------------------------------------------------------


def make_path_following_cost(
    d_index: int | Sequence[int],
    s_index: int,
    path_length: float,
    w_d: float = 1000.0,
    w_s: float = 10.0,
    w_u: float = 1e-6,
) -> Callable[[Any, Any], Any]:
    """``cost(X, U) = Σ_i w_d d_i² + w_s |s_i|/‖c‖ + w_u ‖u_i‖²`` (= −r, thesis eqs. 4.8–4.9) summed over the
    horizon, for observations whose deviation ``d`` sits at ``d_index`` (an index, or several whose squares are
    summed) and the signed distance to the end point ``s`` at ``s_index``; ``path_length`` is ‖c‖.
    Works on numpy arrays and torch tensors alike."""
    if not (math.isfinite(path_length) and path_length > 0):
        raise ValueError(f"path_length must be a finite number > 0, got {path_length}")
    for name, w in (("w_d", w_d), ("w_s", w_s), ("w_u", w_u)):
        if not (math.isfinite(w) and w >= 0):
            raise ValueError(f"{name} must be a finite number ≥ 0, got {w}")
    d_idx = [d_index] if isinstance(d_index, int) else list(d_index)

    def cost(X: Any, U: Any) -> Any:
        d2 = (X[..., d_idx] ** 2).sum(-1)
        s = abs(X[..., s_index])
        uu = (U**2).sum(-1)
        return (w_d * d2 + w_s * s / path_length + w_u * uu).sum(-1)

    return cost
