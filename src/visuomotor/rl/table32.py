r"""The thesis' Table 3.2 protocol: learned policies against the experts they learned from.

Thesis §3.4: "averaging 50 trials with 10 different initial positions of the robot … chosen randomly with the
condition of having all four features visible in the image frame. All experiments are duplicated under the same
conditions for IBVS, PBVS, HDVS, agent-1 and agent-2." Here:

* **Starts.** ``starts`` start poses (joints and tag pose) are drawn by the environment's own start sampler from
  ``seed``; a candidate is kept only if :meth:`~visuomotor.envs.visual_servo.VisualServoEnv.start_visible` holds
  (all four corners in front of the true camera and inside the image less the border).
* **Trials.** Each start is run ``trials`` times; a trial redraws what the thesis calls "the same conditions"
  would leave random — the miscalibration of the believed camera and the pixel noise — from its own seed
  (:func:`trial_seed`), identical for every method. Every method therefore meets the same 50 episodes.
* **Methods.** The three experts (deterministic given the trial) and every trained run, deployed ``bounded``
  (as trained) and ``free`` (the actor's own action within the robot's limits). Runs of the same configuration
  and different training seeds form a **group**; the group's statistics are over seeds.
* **Statistics.** Per method: every metric of :func:`visuomotor.rl.evaluate.rollout` averaged over the trials,
  the failure rate with its Wilson interval, and for the average reward a bootstrap 95 % interval — over trials
  for an expert, over training seeds (of the seed means) for a group. The **improvement** of a mean reward
  ``R`` over the best expert's ``R*`` is ``(R − R*) / |R*|`` — the thesis' "agent-2 performs 33.1 % better than
  HDVS" is (−184.21 + 275.19) / 275.19.
* **Target.** A group meets it when its deterministic policy improves on the best expert by ≥ 10 % in at least
  ``min_seeds`` of its seeds (4 of 5), with no failure (no loss of features, no joint limit) in any episode.
"""

from __future__ import annotations

from typing import Any, Callable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from visuomotor.stats import rate_with_ci
from visuomotor.rl.evaluate import METRICS, Policy, rollout

#: Table 3.2 of the thesis (means of its 50 trials; RMSE of 2-D errors and the feature-error range in normalized
#: image coordinates, orientation RMSE in degrees).
THESIS_TABLE32: dict[str, dict[str, Any]] = {
    "IBVS": {"rmse_2d_norm": 0.0222, "error_range": (-0.36, 0.31), "position_rmse_m": 0.036, "orientation_rmse_deg": 9.43,
             "camera_path_m": 0.942, "manipulability_mean": 0.0407, "manipulability_range": (0.014, 0.081),
             "iterations": 292, "return": -309.42},
    "PBVS": {"rmse_2d_norm": 0.0383, "error_range": (-0.44, 0.51), "position_rmse_m": 0.022, "orientation_rmse_deg": 6.54,
             "camera_path_m": 0.722, "manipulability_mean": 0.0446, "manipulability_range": (0.024, 0.080),
             "iterations": 387, "return": -316.23},
    "HDVS": {"rmse_2d_norm": 0.0273, "error_range": (-0.45, 0.49), "position_rmse_m": 0.034, "orientation_rmse_deg": 8.41,
             "camera_path_m": 0.917, "manipulability_mean": 0.0396, "manipulability_range": (0.021, 0.081),
             "iterations": 424, "return": -275.19},
    "Agent-1": {"rmse_2d_norm": 0.0458, "error_range": (-0.52, 0.62), "position_rmse_m": 0.046, "orientation_rmse_deg": 15.3,
                "camera_path_m": 1.140, "manipulability_mean": 0.0321, "manipulability_range": (0.013, 0.075),
                "iterations": 383, "return": -223.03},
    "Agent-2": {"rmse_2d_norm": 0.0258, "error_range": (-0.34, 0.34), "position_rmse_m": 0.030, "orientation_rmse_deg": 7.82,
                "camera_path_m": 0.839, "manipulability_mean": 0.0492, "manipulability_range": (0.029, 0.082),
                "iterations": 253, "return": -184.21},
}


class Table32Config(BaseModel):
    """The protocol's size and seeds (defaults: the thesis' 10 starts × 5 trials)."""

    model_config = ConfigDict(extra="forbid")

    starts: int = Field(10, ge=1, le=10_000, description="random start poses")
    trials: int = Field(5, ge=1, le=1000, description="trials per start (miscalibration and noise redrawn)")
    seed: int = Field(0, ge=0, le=2**20, description="protocol seed (start poses and trial seeds)")
    target_improvement: float = Field(0.10, ge=0.0, le=10.0, description="required (R − R*)/|R*|")
    min_seeds: int = Field(4, ge=1, le=1000, description="seeds of a group that must meet the improvement")
    bootstrap: int = Field(4000, ge=100, le=100_000)


def trial_seed(cfg: Table32Config, start: int, trial: int) -> int:
    """Seed of trial ``trial`` of start ``start`` (disjoint from the start draws and from training seeds)."""
    return 50_000_000 + cfg.seed * 1_000_000 + start * 1000 + trial


def draw_starts(env: Any, cfg: Table32Config, max_candidates: int | None = None) -> list[dict[str, Any]]:
    """``cfg.starts`` start poses whose four features are visible, from the env's own start sampler."""
    base = env.unwrapped
    out: list[dict[str, Any]] = []
    limit = max_candidates if max_candidates is not None else 100 * cfg.starts
    k = 0
    while len(out) < cfg.starts:
        if k >= limit:
            raise RuntimeError(f"only {len(out)} of {cfg.starts} start poses with all features visible in {limit} "
                               "candidates; widen the environment's start ranges or lower 'starts'")
        env.reset(seed=40_000_000 + cfg.seed * 1_000_000 + k)
        start = base.start_pose()
        if base.start_visible(start["q"], start["wMo"]):
            out.append(start)
        k += 1
    return out


def run_method(policy: Policy, env: Any, starts: list[dict[str, Any]], cfg: Table32Config,
               keep_traces: int = 1) -> list[dict[str, Any]]:
    """Every trial of every start with ``policy``; episodes carry ``start`` and ``trial`` indices."""
    eps = []
    for i, start in enumerate(starts):
        for j in range(cfg.trials):
            e = rollout(env, policy, trial_seed(cfg, i, j), options={"start": start})
            e["start"], e["trial"] = i, j
            if len(eps) >= keep_traces:
                e.pop("trace")
            eps.append(e)
    return eps


def _mean(eps: list[dict[str, Any]], key: str) -> float | None:
    vals = [e[key] for e in eps if e.get(key) is not None]
    return float(np.mean(vals)) if vals else None


def summarize_episodes(eps: list[dict[str, Any]]) -> dict[str, Any]:
    """Means of every metric over the episodes, the failure rate (Wilson 95 %) and the causes."""
    causes: dict[str, int] = {}
    for e in eps:
        if e["termination"]:
            causes[e["termination"]] = causes.get(e["termination"], 0) + 1
    out: dict[str, Any] = {k: _mean(eps, k) for k in METRICS}
    out["orientation_rmse_deg"] = None if out["orientation_rmse_rad"] is None else float(np.degrees(out["orientation_rmse_rad"]))
    out["converged"] = sum(1 for e in eps if e["iterations"] is not None)
    out["episodes"] = len(eps)
    out["failures"] = rate_with_ci(sum(1 for e in eps if e["termination"]), len(eps))
    out["failure_causes"] = causes
    return out


def bootstrap_mean_ci(values: list[float], rng: np.random.Generator, n: int) -> list[float | None]:
    """Percentile bootstrap 95 % interval of the mean (``None`` for fewer than two values)."""
    arr = np.asarray(values, dtype=float)
    if arr.size < 2:
        return [None, None]
    means = rng.choice(arr, size=(n, arr.size), replace=True).mean(axis=1)
    return [float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))]


def improvement(r: float, r_best: float) -> float:
    """``(r − r*) / |r*|`` (positive: more reward than the reference)."""
    if r_best == 0.0:
        raise ValueError("the reference reward is 0: the relative improvement is undefined")
    return (r - r_best) / abs(r_best)


def evaluate_protocol(experts: dict[str, tuple[Policy, Any]], groups: dict[str, dict[int, tuple[Policy, Any]]],
                      cfg: Table32Config, progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """Run the protocol. ``experts``: name → (policy, env); ``groups``: label → {training seed → (policy, env)}
    (one label per configuration and deployment mode). Returns the JSON-ready result (see the module docstring)."""
    if not experts:
        raise ValueError("the protocol needs at least one expert (the reference of the improvement)")
    rng = np.random.default_rng(cfg.seed)
    first_env = next(iter(experts.values()))[1]
    starts = draw_starts(first_env, cfg)
    res: dict[str, Any] = {"config": cfg.model_dump(), "starts": starts, "experts": {}, "groups": {}}
    for name, (policy, env) in experts.items():
        if progress:
            progress(name)
        eps = run_method(policy, env, starts, cfg)
        summ = summarize_episodes(eps)
        summ["return_ci95"] = bootstrap_mean_ci([e["return"] for e in eps], rng, cfg.bootstrap)
        res["experts"][name] = {"summary": summ, "episodes": eps}
    best = max(res["experts"], key=lambda k: res["experts"][k]["summary"]["return"])
    r_best = res["experts"][best]["summary"]["return"]
    res["best_expert"] = {"name": best, "return": r_best}
    for label, seeds in groups.items():
        per_seed: dict[str, Any] = {}
        all_eps: list[dict[str, Any]] = []
        for seed, (policy, env) in sorted(seeds.items()):
            if progress:
                progress(f"{label} seed {seed}")
            eps = run_method(policy, env, starts, cfg)
            summ = summarize_episodes(eps)
            summ["improvement"] = improvement(summ["return"], r_best)
            summ["meets_improvement"] = bool(summ["improvement"] >= cfg.target_improvement)
            summ["no_failure"] = summ["failures"]["k"] == 0
            per_seed[str(seed)] = {"summary": summ, "episodes": eps}
            all_eps += eps
        seed_returns = [v["summary"]["return"] for v in per_seed.values()]
        agg = summarize_episodes(all_eps)
        agg["return_seed_mean"] = float(np.mean(seed_returns))
        agg["return_ci95"] = bootstrap_mean_ci(seed_returns, rng, cfg.bootstrap)
        agg["improvement"] = improvement(agg["return_seed_mean"], r_best)
        agg["improvement_per_seed"] = {k: v["summary"]["improvement"] for k, v in per_seed.items()}
        agg["seeds"] = len(per_seed)
        agg["seeds_meeting"] = sum(1 for v in per_seed.values() if v["summary"]["meets_improvement"])
        agg["target_met"] = bool(agg["seeds_meeting"] >= min(cfg.min_seeds, len(per_seed))
                                 and len(per_seed) >= cfg.min_seeds and agg["failures"]["k"] == 0)
        res["groups"][label] = {"summary": agg, "seeds": per_seed}
    met = [k for k, v in res["groups"].items() if v["summary"]["target_met"]]
    best_group = max(res["groups"], key=lambda k: res["groups"][k]["summary"]["return_seed_mean"]) if res["groups"] else None
    res["verdict"] = {"best_group": best_group, "groups_meeting_target": met, "target_met": bool(met)}
    return res
