r"""Grids of AORLD training runs (variants × seeds) and the headline steps-to-threshold measurement.

``run_sweep`` (CLI ``visuomotor sweep vs``):

1. evaluates the three experts; unless a threshold is given, the threshold is the best expert's mean episode
   return on the runs' periodic-evaluation starts ("as good as the best classical controller");
2. trains every (variant, seed) run; a run reaches the threshold when its periodic deterministic evaluation
   (``eval_every`` steps, ``eval_episodes`` fixed starts, the deployed action rule, no exploration noise) first
   does — the training moving average (noisy actions) is recorded too. Then the final policy is evaluated on
   ``eval_seeds``, other starts than the periodic ones — each run is one task for
   the chosen backend: ``sequential`` (in process), ``processes`` (a local process pool) or ``ray``
   (``ray.remote`` tasks on a local instance, or an existing cluster with ``ray_address``). Ray stays
   optional: nothing imports it unless that backend is chosen;
3. aggregates per variant the median steps-to-threshold with a bootstrap 95 % interval over seeds (runs that
   never reach the threshold count as +∞: a censored median is reported as "> budget"), the reduction of the
   best AORLD variant relative to plain TD3, and the evaluation metrics against the experts;
4. writes ``sweep.json`` and ``report.md`` / ``report.html`` with training curves (Fig. 3.12 style) and the
   metric comparison (Figs. 3.13–3.15 style).

Runs resume from their checkpoints, so a re-launched sweep continues where it stopped.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, field_validator, model_validator

from visuomotor.io import write_json_atomic
from visuomotor.jobs import Backend, execute_jobs



class SweepConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")

    variants: list[str] = Field(default_factory=lambda: ["none", "cl", "hl", "hf", "hp", "residual"],
                                description="variants of RUN_VARIANTS or labels of 'configs'")
    configs: dict[str, dict[str, Any]] = Field(
        default_factory=dict, description="named configurations: label → TrainConfig fields (with 'variant'), e.g. "
                                          "{'hp-boost3': {'variant': 'hp', 'relax': 'boost', 'relax_max': 3}}")
    seeds: list[int] = Field(default_factory=lambda: [0, 1, 2, 3, 4])
    algo: Literal["td3", "ddpg"] = "td3"
    total_timesteps: int = Field(30_000, ge=1, le=100_000_000)
    preset: Literal["thesis", "fast"] = "fast"
    train: dict[str, Any] = Field(default_factory=dict, description="extra TrainConfig fields for every run")
    env: dict[str, Any] = Field(default_factory=dict)
    eval_seeds: list[int] = Field(default_factory=lambda: list(range(100_000, 100_020)))
    threshold: float | None = None
    window: int = Field(20, ge=1, le=10_000)
    backend: Backend = "sequential"
    workers: int = Field(2, ge=1, le=1024)
    ray_address: str | None = None

    @model_validator(mode="after")
    def _variants(self) -> "SweepConfig":
        from visuomotor.rl.train import RUN_VARIANTS

        bad = [x for x in self.variants if x not in RUN_VARIANTS and x not in self.configs]
        if bad or not self.variants or len(set(self.variants)) != len(self.variants):
            raise ValueError(f"variants must be distinct names of {RUN_VARIANTS} or of 'configs' "
                             f"({sorted(self.configs)}), got {self.variants}")
        for label, fields in self.configs.items():
            if label in RUN_VARIANTS or fields.get("variant") not in RUN_VARIANTS:
                raise ValueError(f"configs[{label!r}] needs a label that is not a variant name and a 'variant' of "
                                 f"{RUN_VARIANTS}")
        return self

    def run_fields(self, label: str) -> dict[str, Any]:
        """TrainConfig fields of one sweep entry (a variant, or a named configuration)."""
        return dict(self.configs[label]) if label in self.configs else {"variant": label}

    @field_validator("seeds", "eval_seeds")
    @classmethod
    def _seeds(cls, v: list[int]) -> list[int]:
        if not v or any(s < 0 for s in v) or len(set(v)) != len(v):
            raise ValueError(f"seeds must be a non-empty list of distinct non-negative integers, got {v}")
        return v


def _run_one(cfg_dict: dict[str, Any], run_dir: str, eval_seeds: list[int]) -> dict[str, Any]:
    """Train one run (resuming if possible) and evaluate its final policy: the unit of work of every backend."""
    import torch as th

    from visuomotor.rl.evaluate import evaluate, load_run_policy
    from visuomotor.rl.train import TrainConfig, train

    th.set_num_threads(1)
    cfg = TrainConfig(**cfg_dict)
    t0 = time.perf_counter()
    summary = train(cfg, run_dir, resume=True, progress=False)
    summary["wall_s_total"] = time.perf_counter() - t0
    policy, env = load_run_policy(run_dir)
    ev = evaluate({"policy": (policy, env)}, eval_seeds, keep_traces=1)["policy"]
    write_json_atomic(Path(run_dir) / "eval.json", ev)
    return {"summary": summary, "eval": ev["summary"], "trace": ev["episodes"][0].get("trace")}


def _bootstrap_median_ci(values: list[float], rng: np.random.Generator, n: int = 4000) -> tuple[float, float]:
    arr = np.asarray(values, dtype=float)
    meds = np.sort(rng.choice(arr, size=(n, arr.size), replace=True), axis=1)[:, (arr.size - 1) // 2 : arr.size // 2 + 1]
    meds = np.where(np.isinf(meds).any(axis=1), np.inf, meds.mean(axis=1))  # +∞ (censored) propagates exactly
    return float(np.percentile(meds, 2.5, method="lower")), float(np.percentile(meds, 97.5, method="higher"))


def _first_hit_train(monitor: Path, threshold: float, window: int) -> int | None:
    """First step at which the moving average of ``window`` training-episode returns reaches ``threshold``."""
    from visuomotor.rl.train import read_monitor

    eps = read_monitor(monitor)
    r = np.array([e["r"] for e in eps])
    for i in range(window - 1, len(r)):
        if r[i - window + 1:i + 1].mean() >= threshold:
            return int(eps[i]["steps"])
    return None


def _first_hit_eval(evaluations: Path, threshold: float) -> int | None:
    from visuomotor.rl.train import read_evaluations

    for row in read_evaluations(evaluations):
        if row["mean_return"] >= threshold:
            return int(row["timesteps"])
    return None


def _censored_stats(steps: list[float], rng: np.random.Generator) -> dict[str, Any]:
    med = float(np.median(steps)) if steps else None
    lo, hi = _bootstrap_median_ci(steps, rng) if steps else (None, None)
    return {"steps": steps, "reached": int(np.sum(np.isfinite(steps))), "median_steps": med, "ci95": [lo, hi]}


def aggregate(cfg: SweepConfig, results: dict[str, dict[str, Any]], experts: dict[str, Any], threshold_eval: float,
              out: Path) -> dict[str, Any]:
    """Steps to threshold, two ways, per variant (censored runs count as +∞):

    * ``train`` (the headline, the issue's definition): the moving average of ``window`` training-episode returns
      first reaching ``threshold_train`` = the best expert's mean return on the final evaluation starts (drawn
      from the training start distribution);
    * ``eval`` (stricter): the periodic deterministic evaluation first reaching ``threshold_eval`` = the best
      expert's mean return on those very periodic starts.
    """
    rng = np.random.default_rng(0)
    best_expert = max(experts, key=lambda k: experts[k]["return"]["mean"])
    threshold_train = float(experts[best_expert]["return"]["mean"]) if cfg.threshold is None else float(cfg.threshold)
    per_variant: dict[str, Any] = {}
    for v in cfg.variants:
        names = [k for k in results if results[k].get("label", results[k]["summary"]["variant"]) == v]
        runs = [results[k] for k in names]
        train_steps = [float(h) if (h := _first_hit_train(out / "runs" / k / "monitor.csv", threshold_train, cfg.window)) is not None
                       else float("inf") for k in names]
        eval_steps = [float(h) if (h := _first_hit_eval(out / "runs" / k / "evaluations.csv", threshold_eval)) is not None
                      else float("inf") for k in names]
        rets = [r["eval"]["return"]["mean"] for r in runs]
        per_variant[v] = {
            "runs": len(runs), "budget_steps": [int(r["summary"]["timesteps"]) for r in runs],
            "train": _censored_stats(train_steps, rng), "eval": _censored_stats(eval_steps, rng),
            "eval_return_mean": float(np.mean(rets)) if rets else None, "eval_return_per_seed": rets,
            "eval_failures": int(sum(r["eval"]["failures"] for r in runs)),
            "wall_s_mean": float(np.mean([r["summary"]["wall_s_total"] for r in runs])) if runs else None,
        }
    agg: dict[str, Any] = {"threshold_train": threshold_train, "threshold_eval": threshold_eval, "variants": per_variant,
                           "best_expert": best_expert, "best_expert_return": experts[best_expert]["return"]["mean"]}
    for kind in ("train", "eval"):
        if "none" not in per_variant:
            break
        base = per_variant["none"][kind]["median_steps"]
        budget = min(per_variant["none"]["budget_steps"])
        bounded = {v: d for v, d in per_variant.items() if v != "none"}
        if not bounded:
            break
        best = min(bounded, key=lambda v: (bounded[v][kind]["median_steps"], -(bounded[v]["eval_return_mean"] or -1e18)))
        b = bounded[best][kind]["median_steps"]
        if np.isfinite(b) and np.isfinite(base):
            red: float | None = 1.0 - b / base
            note = f"{best}: {100 * red:.0f} % fewer steps than plain TD3 (medians {b:.0f} vs {base:.0f})"
        elif np.isfinite(b):
            red = None
            note = (f"{best}: median {b:.0f} steps; plain TD3 did not reach the threshold within its {budget} steps "
                    f"(median censored), so the reduction is > {100 * (1 - b / budget):.0f} %")
        else:
            red, note = None, "no bounded variant reached the threshold in the median"
        agg[kind + "_best_variant"], agg[kind + "_reduction_vs_td3"], agg[kind + "_reduction_note"] = best, red, note
    for v, d in per_variant.items():  # does the trained policy beat HDVS on the final evaluation starts?
        d["beats_hdvs_on_eval"] = d["eval_return_mean"] is not None and d["eval_return_mean"] > experts["hdvs"]["return"]["mean"]
    return agg


def rebuild_sweep(out: str | Path) -> dict[str, Any]:
    """Re-read every run folder of a finished (or extended) sweep, re-aggregate and rewrite sweep.json + report."""
    from visuomotor.rl.report import write_sweep_report

    out = Path(out)
    data = load_sweep(out)
    cfg = SweepConfig(**data["config"])
    for name in data["runs"]:
        rd = out / "runs" / name
        data["runs"][name]["summary"] = {**data["runs"][name]["summary"], **json.loads((rd / "summary.json").read_text())}
        data["runs"][name]["eval"] = json.loads((rd / "eval.json").read_text())["summary"]
    data["aggregate"] = aggregate(cfg, data["runs"], data["experts"], data["threshold"], out)
    write_json_atomic(out / "sweep.json", data)
    write_sweep_report(data, out)
    return data


def run_sweep(cfg: SweepConfig, out: str | Path, progress: bool = True) -> dict[str, Any]:
    from visuomotor.rl.evaluate import evaluate, expert_methods

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_json_atomic(out / "sweep_config.json", cfg.model_dump(mode="json"))
    from visuomotor.rl.train import TrainConfig, evaluation_seeds

    ref = TrainConfig(**{**cfg.train, "env": cfg.env, "preset": cfg.preset})
    exp = evaluate(expert_methods(cfg.env), cfg.eval_seeds, keep_traces=1)
    experts = {k: v["summary"] for k, v in exp.items()}
    if ref.threshold_on == "eval":  # the experts on the very starts of the runs' periodic evaluation
        periodic = evaluate(expert_methods(cfg.env), evaluation_seeds(ref), keep_traces=0)
        expert_threshold = {k: v["summary"]["return"]["mean"] for k, v in periodic.items()}
    else:
        expert_threshold = {k: v["return"]["mean"] for k, v in experts.items()}
    threshold = cfg.threshold if cfg.threshold is not None else max(expert_threshold.values())
    jobs: dict[str, tuple[dict[str, Any], str]] = {}
    for v in cfg.variants:
        for s in cfg.seeds:
            name = f"{cfg.algo}-{v}-s{s}"
            tc = {**cfg.train, **cfg.run_fields(v), "algo": cfg.algo, "seed": s, "total_timesteps": cfg.total_timesteps,
                  "preset": cfg.preset, "env": cfg.env, "threshold": threshold, "window": cfg.window}
            jobs[name] = (tc, str(out / "runs" / name))
    for tc, _ in jobs.values():
        TrainConfig(**tc)  # fail fast on a bad grid
    t0 = time.perf_counter()
    results = _execute(cfg, jobs, progress)
    for v in cfg.variants:
        for s in cfg.seeds:
            results[f"{cfg.algo}-{v}-s{s}"]["label"] = v
    wall = time.perf_counter() - t0
    agg = aggregate(cfg, results, experts, threshold, out)
    data = {"config": cfg.model_dump(mode="json"), "threshold": threshold, "experts": experts,
            "expert_threshold_returns": expert_threshold, "threshold_on": ref.threshold_on,
            "periodic_eval_seeds": evaluation_seeds(ref),
            "expert_traces": {k: v["episodes"][0].get("trace") for k, v in exp.items()},
            "runs": results, "aggregate": agg, "wall_s": wall}
    write_json_atomic(out / "sweep.json", data)
    from visuomotor.rl.report import write_sweep_report

    write_sweep_report(data, out)
    return data


def _execute(cfg: SweepConfig, jobs: dict[str, tuple[dict[str, Any], str]], progress: bool) -> dict[str, dict[str, Any]]:
    eval_seeds = list(cfg.eval_seeds)
    return execute_jobs(_run_one, {k: (tc, rd, eval_seeds) for k, (tc, rd) in jobs.items()}, cfg.backend, cfg.workers,
                        cfg.ray_address, progress)


def load_sweep(out: str | Path) -> dict[str, Any]:
    return json.loads((Path(out) / "sweep.json").read_text())
