r"""``visuomotor bench contact``: the chapter-4 benchmark — case studies (Table 4.3, Figs. 4.4–4.7), heightmap
paths (Fig. 4.9), demonstration-bounded workspaces (Figs. 4.10–4.12, Table 4.6), training cost and env speed.

Stages (each result is kept in ``DIR/results.json``, written atomically after every stage; a rerun with the same
configuration skips finished stages and training runs resume from their checkpoints):

1. ``throughput`` — env steps/s without learning (random actions, resets included).
2. ``demonstrations`` — imperfect human-like demonstrators (delay, overshoot, noise) on random heightmaps with
   random stiffness/friction, stored in ``DIR/demonstrations.h5`` (:mod:`visuomotor.contact.demonstrations`);
   convex hull and MATLAB-style ``boundary`` volumes (s = 0.1, 0.4 under both shrink conventions, deviation A11).
3. ``training`` — TD3 on ContactPath-v0 (case 1) and ContactPathHeightmap-v0 (case 2), and four heightmap runs
   bounded by the hull / boundary s = 0.4 / s = 0.1 / nothing (case 3), ``jobs`` at a time in processes.
4. ``lbmpc`` — ~100k transitions from a family of admittance controllers, an LSTM dynamics model, CEM control.
5. ``cases`` — RL, LBMPC, FDM-H, FDM-L, the hybrid force/position controller and an admittance controller on
   the four stiffness/friction pairs of Table 4.3 (cases 3–4 are out of the training distribution, A12).
6. ``heightmaps`` — RL and the hybrid controller on generated heightmaps.
7. ``bounded_trials`` — Table 4.6: the four case-3 policies on ``trials`` randomized workpieces.

Metrics: tracking error = distance of the TCP to the true surface-path point. ``rmse_mm`` is over the whole
episode (including the approach from ``start_height`` above the surface); ``rmse_tracking_mm`` starts at the
first contact (the path-following phase the thesis' figures show). Completion time = time to the path's end
(``None`` if not reached within the episode).
"""

from __future__ import annotations

import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Callable

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from visuomotor.bench.contact_records import BOUNDED, STAGES, save_trace
from visuomotor.io import write_json_atomic


class ContactBenchConfig(BaseModel):
    """Sizes of the benchmark; ``quick()`` gives a CI-sized variant of the same code paths."""

    model_config = ConfigDict(extra="forbid")

    seed: int = Field(0, ge=0, le=2**31 - 1)
    reward: str = Field("tracking", description="reward preset the agents are trained and judged with")
    preset: str = "contact_fast"
    rl_episodes: int = Field(3000, ge=1, le=100_000, description="case 1 (thesis: 3000)")
    heightmap_episodes: int = Field(2000, ge=1, le=100_000, description="case 2 (thesis: 2000)")
    bounded_episodes: int = Field(900, ge=1, le=100_000, description="case 3, per workspace (thesis: 900–6000)")
    bounded_steps: int = Field(400, ge=10, le=100_000, description="episode length of case 3 (deviation A17)")
    jobs: int = Field(2, ge=1, le=64, description="training runs in parallel")
    demonstrations: int = Field(12, ge=2, le=10_000)
    lbmpc_samples: int = Field(100_000, ge=200, le=10_000_000)
    lbmpc_epochs: int = Field(30, ge=1, le=10_000)
    lbmpc_hidden: int = Field(64, ge=4, le=1024)
    cem_samples: int = Field(256, ge=8, le=100_000)
    cem_iterations: int = Field(3, ge=1, le=50)
    cem_horizon: int = Field(8, ge=1, le=100)
    heightmaps: int = Field(3, ge=1, le=100)
    trials: int = Field(20, ge=1, le=10_000)
    throughput_steps: int = Field(5000, ge=100, le=10_000_000)

    @classmethod
    def quick(cls, **overrides: Any) -> "ContactBenchConfig":
        base = dict(rl_episodes=3, heightmap_episodes=2, bounded_episodes=2, bounded_steps=60, jobs=1, demonstrations=3,
                    lbmpc_samples=600, lbmpc_epochs=2, lbmpc_hidden=16, cem_samples=16, cem_iterations=1, cem_horizon=3,
                    heightmaps=1, trials=2, throughput_steps=300)
        base.update(overrides)
        return cls(**base)


# ----------------------------------------------------------------------------------------------- helpers
def _env(task: str, **cfg: Any) -> Any:
    import gymnasium as gym

    import visuomotor.envs  # noqa: F401
    from visuomotor.rl.train import TASK_ENV_IDS

    return gym.make(TASK_ENV_IDS[task], config=cfg)


def episode_metrics(ep: dict[str, Any], ts: float) -> dict[str, Any]:
    """RMSE (whole episode and from the first contact), completion time, forces of one :func:`run_episode`."""
    e = np.asarray(ep["tracking_error"], dtype=float)
    contact = np.asarray(ep["in_contact"], dtype=bool)
    first = int(np.argmax(contact)) if contact.any() else len(e)
    track = e[first:]
    return {
        "rmse_mm": float(1e3 * np.sqrt(np.mean(e**2))) if e.size else None,
        "rmse_tracking_mm": float(1e3 * np.sqrt(np.mean(track**2))) if track.size else None,
        "max_error_mm": float(1e3 * e.max()) if e.size else None,
        "completion_s": float(ep["steps"] * ts) if ep["success"] else None,
        "steps": int(ep["steps"]), "success": bool(ep["success"]), "failure": ep["failure"],
        "contact_fraction": float(contact[first:].mean()) if track.size else 0.0,
        "mean_force_n": float(np.mean(ep["force_norm"][first:])) if track.size else 0.0,
        "max_force_n": float(np.max(ep["force_norm"])) if e.size else 0.0,
        "safety_steps": int(np.sum(ep["safety"])), "return": float(ep["return_"]),
        "reward_terms": {k: float(v) for k, v in ep["reward_terms"].items()},
        "stiffness": float(ep["stiffness"]), "friction": float(ep["friction"]),
    }


# ----------------------------------------------------------------------------------------------- training
def training_configs(cfg: ContactBenchConfig, out: Path) -> dict[str, Any]:
    """The TrainConfigs of the benchmark's runs (name → config)."""
    from visuomotor.rl.train import TrainConfig

    common = dict(algo="td3", seed=cfg.seed, preset=cfg.preset, threshold_on="train", eval_every=0,
                  checkpoint_every=20_000)
    runs = {
        "rl_planar": TrainConfig(task="contact", max_episodes=cfg.rl_episodes, total_timesteps=cfg.rl_episodes * 500,
                                 env={"reward": cfg.reward}, **common),
        "rl_heightmap": TrainConfig(task="contact_heightmap", max_episodes=cfg.heightmap_episodes,
                                    total_timesteps=cfg.heightmap_episodes * 500, env={"reward": cfg.reward}, **common),
    }
    demos = str(out / "demonstrations.h5")
    for name in BOUNDED:
        ws = None if name == "none" else ({"demonstrations": demos, "method": "hull"} if name == "hull" else
                                          {"demonstrations": demos, "method": "boundary", "shrink": float(name[1:])})
        runs[f"bounded_{name}"] = TrainConfig(
            task="contact_heightmap", max_episodes=cfg.bounded_episodes,
            total_timesteps=cfg.bounded_episodes * cfg.bounded_steps,
            env={"reward": cfg.reward, "max_episode_steps": cfg.bounded_steps}, workspace=ws, **common)
    return runs


def _train_job(args: tuple[str, dict[str, Any], str]) -> tuple[str, dict[str, Any]]:
    from visuomotor.rl.train import TrainConfig, train

    name, cfg_json, run_dir = args
    summary = train(TrainConfig(**cfg_json), run_dir, resume=True, progress=False)
    return name, summary


def _train_all(cfg: ContactBenchConfig, out: Path, log: Callable[[str], None]) -> dict[str, Any]:
    runs = training_configs(cfg, out)
    jobs = [(name, c.model_dump(mode="json"), str(out / "runs" / name)) for name, c in runs.items()]
    results: dict[str, Any] = {}
    if cfg.jobs == 1:
        for j in jobs:
            name, summary = _train_job(j)
            results[name] = summary
            log(f"trained {name}: {summary['episodes']} episodes, {summary['timesteps']} steps")
    else:
        import multiprocessing as mp

        import os
        from visuomotor.jobs import die_with_parent

        with ProcessPoolExecutor(max_workers=cfg.jobs, mp_context=mp.get_context("spawn"),
                                 initializer=die_with_parent, initargs=(os.getpid(),)) as pool:
            for name, summary in pool.map(_train_job, jobs):
                results[name] = summary
                log(f"trained {name}: {summary['episodes']} episodes, {summary['timesteps']} steps")
    return results


def _load_policy(run_dir: Path) -> Any:
    from visuomotor.contact.baselines import PolicyController
    from visuomotor.rl.aorld import AORLDTD3

    return PolicyController(AORLDTD3.load(run_dir / "model.zip", device="cpu"))


# ----------------------------------------------------------------------------------------------- demonstrations
def make_demonstrators(n: int, seed: int) -> list[Any]:
    """``n`` imperfect demonstrators: different reaction delays, overshoot, noise, force and speed (fast enough,
    0.035–0.05 m/s, that every demonstration reaches the end of the path: the region must contain the goal)."""
    from visuomotor.contact.baselines import AdmittanceController, HumanLikeDemonstrator

    rng = np.random.default_rng(seed)
    out = []
    for i in range(n):
        inner = AdmittanceController(force=float(rng.uniform(3, 10)), speed=float(rng.uniform(0.035, 0.05)),
                                     admittance=float(rng.uniform(0.001, 0.004)))
        out.append(HumanLikeDemonstrator(inner, delay_steps=int(rng.integers(2, 9)), omega=float(rng.uniform(8, 16)),
                                         zeta=float(rng.uniform(0.3, 0.8)), noise=float(rng.uniform(0.05, 0.25)),
                                         seed=seed * 1000 + i))
    return out


def record_demonstrations(cfg: ContactBenchConfig, path: Path) -> list[dict[str, Any]]:
    """Demonstrations on random heightmaps, random stiffness/friction; written to ``path`` (HDF5)."""
    from visuomotor.contact.baselines import run_episode
    from visuomotor.contact.demonstrations import save_episodes

    env = _env("contact_heightmap", dr="uniform", reward=cfg.reward)
    episodes = []
    for i, demo in enumerate(make_demonstrators(cfg.demonstrations, cfg.seed)):
        ep = run_episode(env, demo, seed=10_000 + cfg.seed * 1000 + i)
        arrays = {k: ep[k] for k in ("tcp", "action", "observation", "reward", "force", "tracking_error")}
        attrs = {"stiffness": ep["stiffness"], "friction": ep["friction"], "demonstrator": "human_like",
                 "delay_steps": demo.delay_steps, "zeta": demo.zeta, "noise": demo.noise, "seed": 10_000 + i,
                 "success": ep["success"]}
        episodes.append({**arrays, "attrs": attrs})
    save_episodes(path, episodes, {"env": "visuomotor/ContactPathHeightmap-v0", "reward": cfg.reward})
    return episodes


def workspace_volumes(points: np.ndarray) -> dict[str, Any]:
    from visuomotor.contact.workspace import AlphaShapeWorkspace, ConvexHullWorkspace

    hull = ConvexHullWorkspace(points)
    out: dict[str, Any] = {"hull": {"volume_m3": hull.volume, "ratio": 1.0}}
    for conv in ("matlab", "thesis"):
        for s in (0.1, 0.4):
            w = AlphaShapeWorkspace.from_boundary(points, shrink=s, shrink_convention=conv)
            out[f"{conv}_s{s}"] = {"volume_m3": w.volume, "ratio": w.volume / hull.volume,
                                   "alpha_radius_m": w.alpha_radius}
    return out


# ----------------------------------------------------------------------------------------------- LBMPC
def lbmpc_cost(weights: Any, K: float, v_step: float) -> Callable[[Any, Any], Any]:
    """``L = −r`` (eq. 4.8) of the env's reward evaluated on predicted *extended* observations (torch): deviation
    from the signed components (/1 cm), slicing from the remaining fraction, progress from ``Δs·K``, effort, and
    the pressing force from the tool-frame ``f_z`` (/20 N)."""
    import torch

    def cost(X: Any, U: Any) -> Any:
        d2 = (X[..., 0] ** 2 + X[..., 1] ** 2) * 1e-4
        progress = -X[..., 3] / K  # m
        fz = -X[..., 9] * 20.0
        fnorm = torch.sqrt((X[..., 7:10] * 20.0).pow(2).sum(-1))
        r = (-weights.w_d * d2 - weights.w_s * X[..., 2].abs() - weights.w_u * (U**2).sum(-1)
             + weights.w_c * (fz > weights.f_min).float()
             - weights.w_f * (torch.clamp(fnorm, min=weights.f_max) - weights.f_max) + weights.w_progress * progress)
        return -r.sum(-1)

    return cost


class LBMPCController:
    """The CEM planner over the learned LSTM in the runner's controller interface."""

    joint_space = False

    def __init__(self, planner: Any) -> None:
        self.planner = planner

    def reset(self, env: Any) -> None:
        self.planner.reset()

    def act_obs(self, obs: np.ndarray) -> np.ndarray:
        return self.planner.act(np.asarray(obs, dtype=float))


def collect_lbmpc_data(cfg: ContactBenchConfig) -> list[dict[str, Any]]:
    """Transitions of "a series of manually designed admittance controllers" (varied force, gain, speed, lateral
    gain, plus exploration noise) on ContactPath-v0 with the full DR range, until ``lbmpc_samples``."""
    from visuomotor.contact.baselines import AdmittanceController, HumanLikeDemonstrator, run_episode

    env = _env("contact", dr="uniform", reward=cfg.reward)
    rng = np.random.default_rng(cfg.seed + 77)
    episodes, n, i = [], 0, 0
    while n < cfg.lbmpc_samples:
        inner = AdmittanceController(force=float(rng.uniform(1, 15)), admittance=float(rng.uniform(5e-4, 5e-3)),
                                     speed=float(rng.uniform(0.01, 0.05)), xy_gain=float(rng.uniform(0.5, 4)))
        ctrl = HumanLikeDemonstrator(inner, delay_steps=int(rng.integers(0, 3)), omega=30.0, zeta=1.0,
                                     noise=float(rng.uniform(0.0, 0.3)), seed=int(rng.integers(2**31)))
        ep = run_episode(env, ctrl, seed=50_000 + i)
        episodes.append({"observation": ep["observation"], "next_observation": ep["next_observation"],
                         "action": ep["action"]})
        n += ep["steps"]
        i += 1
    return episodes


def build_lbmpc(cfg: ContactBenchConfig, out: Path) -> tuple[Any, dict[str, Any]]:
    from visuomotor.contact.lbmpc import CEMConfig, CEMPlanner, DynamicsTrainConfig, LSTMDynamics, fit_dynamics
    from visuomotor.contact.rewards import reward_weights

    t0 = time.perf_counter()
    path = out / "lbmpc_model.pt"
    info: dict[str, Any] = {}
    if path.exists():
        model = LSTMDynamics.load(path)
        info = json.loads((out / "lbmpc_fit.json").read_text())
    else:
        eps = collect_lbmpc_data(cfg)
        info["samples"] = int(sum(len(e["action"]) for e in eps))
        info["episodes"] = len(eps)
        info["collect_s"] = time.perf_counter() - t0
        dcfg = DynamicsTrainConfig(hidden_size=cfg.lbmpc_hidden, max_epochs=cfg.lbmpc_epochs, batch_size=256,
                                   patience=5, seed=cfg.seed, stride=4)
        model, hist = fit_dynamics(eps, dcfg)
        info["fit"] = {k: v for k, v in hist.to_dict().items() if k not in ("train_loss", "val_loss")}
        info["val_loss"] = list(hist.val_loss)
        info["train_loss"] = list(hist.train_loss)
        model.save(path)
        write_json_atomic(out / "lbmpc_fit.json", info)
    env = _env("contact")
    base = env.unwrapped
    w = reward_weights(cfg.reward)
    planner = CEMPlanner(model, lbmpc_cost(w, base._K, base.cfg.v_limit * base.cfg.ts),
                         CEMConfig(horizon=cfg.cem_horizon, samples=cfg.cem_samples, iterations=cfg.cem_iterations,
                                   u_max=3.0, cost_input="torch", seed=cfg.seed))
    return LBMPCController(planner), info


# ----------------------------------------------------------------------------------------------- evaluation
def _controllers(cfg: ContactBenchConfig, out: Path, lbmpc: Any) -> dict[str, Any]:
    from visuomotor.contact.baselines import AdmittanceController, FDMPathFollower, ForceBandController

    ctrls: dict[str, Any] = {}
    if (out / "runs" / "rl_planar" / "model.zip").exists():
        ctrls["rl"] = _load_policy(out / "runs" / "rl_planar")
    if lbmpc is not None:
        ctrls["lbmpc"] = lbmpc
    ctrls.update(fdm_h=FDMPathFollower("high"), fdm_l=FDMPathFollower("low"), hybrid=ForceBandController(),
                 admittance=AdmittanceController())
    return ctrls


def run_cases(cfg: ContactBenchConfig, out: Path, ctrls: dict[str, Any]) -> dict[str, Any]:
    from visuomotor.contact.baselines import run_episode
    from visuomotor.contact.domain import CASE_STUDIES

    env = _env("contact", reward=cfg.reward)
    ts = env.unwrapped.cfg.ts
    (out / "traces").mkdir(parents=True, exist_ok=True)
    res: dict[str, Any] = {}
    for case, c in CASE_STUDIES.items():
        res[case] = {"stiffness": c["stiffness"], "friction": c["friction"], "in_distribution": c["in_distribution"],
                     "methods": {}}
        for name, ctrl in ctrls.items():
            t0 = time.perf_counter()
            ep = run_episode(env, ctrl, seed=cfg.seed + 123, options={"stiffness": c["stiffness"], "friction": c["friction"]})
            m = episode_metrics(ep, ts)
            m["wall_s"] = time.perf_counter() - t0
            m["ms_per_step"] = 1e3 * m["wall_s"] / max(1, ep["steps"])
            res[case]["methods"][name] = m
            save_trace(out / "traces" / f"{case}_{name}.npz", ep)
    return res


def run_heightmaps(cfg: ContactBenchConfig, out: Path) -> dict[str, Any]:
    from visuomotor.contact.baselines import ForceBandController, run_episode

    env = _env("contact_heightmap", dr="uniform", reward=cfg.reward)
    ts = env.unwrapped.cfg.ts
    ctrls: dict[str, Any] = {"hybrid": ForceBandController()}
    if (out / "runs" / "rl_heightmap" / "model.zip").exists():
        ctrls = {"rl": _load_policy(out / "runs" / "rl_heightmap"), **ctrls}
    res: dict[str, Any] = {}
    for i in range(cfg.heightmaps):
        res[str(i)] = {}
        for name, ctrl in ctrls.items():
            ep = run_episode(env, ctrl, seed=cfg.seed + 900 + i, options={"surface_seed": 900 + i})
            res[str(i)][name] = episode_metrics(ep, ts)
            save_trace(out / "traces" / f"heightmap{i}_{name}.npz", ep)
            surf = env.unwrapped.surface
            np.savez_compressed(out / "traces" / f"heightmap{i}_surface.npz", heights=surf.heights,
                                resolution=surf.resolution, origin=np.array(surf.origin))
    return res


def run_bounded_trials(cfg: ContactBenchConfig, out: Path) -> dict[str, Any]:
    """Table 4.6: each case-3 policy (with its workspace bound) on the same ``trials`` random workpieces."""
    from visuomotor.contact.baselines import run_episode
    from visuomotor.envs.workspace_bound import WorkspaceBoundWrapper, workspace_from_spec

    res: dict[str, Any] = {}
    specs = {name: c.workspace for name, c in ((n[8:], c) for n, c in training_configs(cfg, out).items()
                                                if n.startswith("bounded_"))}
    for name, ws in specs.items():
        run_dir = out / "runs" / f"bounded_{name}"
        if not (run_dir / "model.zip").exists():
            continue
        pol = _load_policy(run_dir)
        env = _env("contact_heightmap", dr="uniform", reward=cfg.reward, max_episode_steps=cfg.bounded_steps)
        if ws is not None:
            env = WorkspaceBoundWrapper(env, workspace_from_spec(ws))
        rows = []
        for t in range(cfg.trials):
            ep = run_episode(env, pol, seed=70_000 + t)
            m = episode_metrics(ep, env.unwrapped.cfg.ts)
            rows.append(m)
        terms = {k: float(np.mean([r["reward_terms"].get(k, 0.0) for r in rows]))
                 for k in rows[0]["reward_terms"]}
        res[name] = {"reward_terms": terms, "return": float(np.mean([r["return"] for r in rows])),
                     "success_rate": float(np.mean([r["success"] for r in rows])),
                     "rmse_tracking_mm": (float(np.mean(touched)) if (touched := [r["rmse_tracking_mm"] for r in rows
                                                                                   if r["rmse_tracking_mm"] is not None])
                                          else None),
                     "no_contact_trials": int(sum(r["rmse_tracking_mm"] is None for r in rows)),
                     "max_force_n": float(np.max([r["max_force_n"] for r in rows]))}
    return res


# ----------------------------------------------------------------------------------------------- seed sweep
def _sweep_one(cfg_json: dict[str, Any], run_dir: str) -> dict[str, Any]:
    """Train one seed (resuming) and evaluate its policy on the four case studies: a sweep's unit of work."""
    import torch as th

    from visuomotor.contact.baselines import run_episode
    from visuomotor.contact.domain import CASE_STUDIES
    from visuomotor.rl.train import TrainConfig, train

    th.set_num_threads(1)
    cfg = TrainConfig(**cfg_json)
    summary = train(cfg, run_dir, resume=True, progress=False)
    pol = _load_policy(Path(run_dir))
    env = _env(cfg.task, **{k: v for k, v in cfg.env.items() if k != "dr"})
    cases = {}
    for case, c in CASE_STUDIES.items():
        ep = run_episode(env, pol, seed=123, options={"stiffness": c["stiffness"], "friction": c["friction"]})
        cases[case] = episode_metrics(ep, env.unwrapped.cfg.ts)
    out = {"summary": summary, "cases": cases}
    write_json_atomic(Path(run_dir) / "cases.json", out)
    return out


def sweep_contact(seeds: list[int], out: str | Path, episodes: int = 3000, surface: str = "planar",
                  reward: str = "tracking", preset: str = "contact_fast", backend: str = "sequential", workers: int = 2,
                  ray_address: str | None = None, progress: bool = True) -> dict[str, Any]:
    """TD3 with the curriculum DR for several seeds (one run each, resumable) on the ``sequential``, ``processes``
    or ``ray`` backend; per-seed case-study RMSEs and their median in ``out/sweep.json``."""
    from visuomotor.jobs import execute_jobs
    from visuomotor.rl.train import TrainConfig

    if not seeds or len(set(seeds)) != len(seeds) or min(seeds) < 0:
        raise ValueError(f"seeds must be distinct non-negative integers, got {seeds}")
    if surface not in ("planar", "heightmap"):
        raise ValueError(f"surface must be 'planar' or 'heightmap', got {surface!r}")
    out = Path(out)
    task = "contact" if surface == "planar" else "contact_heightmap"
    jobs = {}
    for seed in seeds:
        tc = TrainConfig(task=task, algo="td3", seed=seed, preset=preset, max_episodes=episodes,  # type: ignore[arg-type]
                         total_timesteps=episodes * 500, env={"reward": reward}, threshold_on="train", eval_every=0,
                         checkpoint_every=20_000)
        jobs[f"seed{seed}"] = (tc.model_dump(mode="json"), str(out / f"seed{seed}"))
    res = execute_jobs(_sweep_one, jobs, backend, workers, ray_address, progress)  # type: ignore[arg-type]
    agg: dict[str, Any] = {}
    for case in next(iter(res.values()))["cases"]:
        vals = [r["cases"][case]["rmse_tracking_mm"] for r in res.values()]
        ok = [v for v in vals if v is not None]
        agg[case] = {"rmse_tracking_mm_median": float(np.median(ok)) if ok else None,
                     "rmse_tracking_mm": vals,
                     "success": [r["cases"][case]["success"] for r in res.values()]}
    data = {"seeds": seeds, "episodes": episodes, "surface": surface, "reward": reward, "preset": preset,
            "backend": backend, "runs": res, "aggregate": agg,
            "wall_s": {k: r["summary"]["wall_s_this_session"] for k, r in res.items()}}
    write_json_atomic(out / "sweep.json", data)
    return data


# ----------------------------------------------------------------------------------------------- driver
def run_contact_bench(cfg: ContactBenchConfig, out: str | Path, stages: tuple[str, ...] | None = None,
                      log: Callable[[str], None] = print) -> dict[str, Any]:
    """Run (or continue) the benchmark in ``out``; returns the results also in ``results.json``."""
    from visuomotor.bench.contact_report import write_contact_report
    from visuomotor.bench.env_perf import env_throughput

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rpath = out / "results.json"
    cfg_json = cfg.model_dump(mode="json")
    results: dict[str, Any] = json.loads(rpath.read_text()) if rpath.exists() else {}
    if results.get("config") != cfg_json:
        results = {"config": cfg_json}
    order = STAGES
    todo = order if stages is None else tuple(s for s in order if s in stages)

    def done(stage: str, value: Any, t0: float) -> None:
        results[stage] = value
        results.setdefault("timings_s", {})[stage] = time.perf_counter() - t0
        write_json_atomic(rpath, results)
        log(f"[{stage}] done in {time.perf_counter() - t0:.1f} s")

    lbmpc = None
    for stage in todo:
        t0 = time.perf_counter()
        if stage in results and stage not in ("lbmpc",):
            continue
        if stage == "throughput":
            done(stage, {task: env_throughput(f"visuomotor/{eid}", steps=cfg.throughput_steps, driver="random")
                         for task, eid in (("contact", "ContactPath-v0"), ("contact_heightmap", "ContactPathHeightmap-v0"))}, t0)
        elif stage == "demonstrations":
            from visuomotor.contact.demonstrations import all_tcp_points, load_episodes

            path = out / "demonstrations.h5"
            if not path.exists():
                record_demonstrations(cfg, path)
            eps, _ = load_episodes(path)
            done(stage, {"file": path.name, "episodes": len(eps), "points": int(sum(len(e) for e in eps)),
                         "reached_end": int(sum(bool(e.attrs.get("success")) for e in eps)),
                         "volumes": workspace_volumes(all_tcp_points(eps))}, t0)
        elif stage == "training":
            done(stage, _train_all(cfg, out, log), t0)
        elif stage == "lbmpc":
            lbmpc, info = build_lbmpc(cfg, out)
            if "lbmpc" not in results:
                done(stage, info, t0)
        elif stage == "cases":
            if lbmpc is None:
                lbmpc, _ = build_lbmpc(cfg, out)
            done(stage, run_cases(cfg, out, _controllers(cfg, out, lbmpc)), t0)
        elif stage == "heightmaps":
            done(stage, run_heightmaps(cfg, out), t0)
        elif stage == "bounded_trials":
            done(stage, run_bounded_trials(cfg, out), t0)
    write_contact_report(out, results, cfg)
    return results
