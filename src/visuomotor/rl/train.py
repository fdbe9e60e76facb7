r"""Training runs: AORLD agents on ``visuomotor/VisualServo-v0`` (``task="vs"``) and TD3 on the contact
path-following envs (``task="contact"`` / ``"contact_heightmap"``): presets, progress, checkpoints, resume, logs.

A run directory holds::

    config.json          the validated TrainConfig (a resume must match it)
    monitor.csv          one row per finished episode (return r, length l, wall time t) — SB3 Monitor format
    progress.csv         SB3 logger (losses, violation rate, rollout stats); progress/ has TensorBoard files
                         when tensorboard is installed and ``tensorboard=True``
    checkpoints/         model.zip + replay_buffer.pkl + checkpoint.json, replaced atomically every
                         ``checkpoint_every`` steps
    model.zip            the final policy
    evaluations.csv      periodic deterministic evaluation on fixed starts (timesteps, mean/std return, failures)
    summary.json         steps/episodes/wall time to the return threshold, final moving average, timings

Resume (``resume=True``, the default): the last checkpoint's model *and* replay buffer are loaded and episodes
logged after it are dropped from ``monitor.csv`` (they are re-collected), so an interruption loses at most
``checkpoint_every`` steps of work and no data the agent learned from. The episode that was running when the
process stopped starts afresh.
"""

from __future__ import annotations

import csv
import json
import os
import time
from collections import deque
from pathlib import Path
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, model_validator

from visuomotor.io import write_json_atomic

Algo = Literal["td3", "ddpg"]
Task = Literal["vs", "contact", "contact_heightmap"]
RUN_VARIANTS = ("none", "cl", "hl", "hf", "hp", "filter", "residual")
TASK_ENV_IDS = {"vs": "visuomotor/VisualServo-v0", "contact": "visuomotor/ContactPath-v0",
                "contact_heightmap": "visuomotor/ContactPathHeightmap-v0"}

#: hyper-parameter presets. ``thesis`` = Tables 3.1/3.3 (+ the 400-300 networks and batch 512 of the author's
#: MATLAB RL-toolbox template); ``fast`` = the budget used for the ≤ 1 h-per-run benchmark on 2 CPU cores.
PRESETS: dict[str, dict[str, Any]] = {
    "thesis": {"net_arch": [400, 300], "learning_rate": 5e-4, "batch_size": 512, "gamma": 0.95, "tau": 1e-3,
               "buffer_size": 1_000_000, "learning_starts": 1000, "train_freq": 1, "gradient_steps": 1,
               "noise": "ou", "noise_sigma": 0.5, "ou_theta": 5.0, "ou_decay": 1e-5},
    "fast": {"net_arch": [64, 64], "learning_rate": 1e-3, "batch_size": 128, "gamma": 0.95, "tau": 0.005,
             "buffer_size": 200_000, "learning_starts": 1000, "train_freq": 1, "gradient_steps": 1,
             "noise": "gaussian", "noise_sigma": 0.1, "ou_theta": 5.0, "ou_decay": 0.0},
    # chapter 4, Tables 4.1/4.5: 400-300, lr 5e-4, batch 512, γ 0.99, τ 0.001, OU (σ 0.5, mean attraction 2.5,
    # variance decay 1e-5); buffer 5e5 as in the author's code
    "contact_thesis": {"net_arch": [400, 300], "learning_rate": 5e-4, "batch_size": 512, "gamma": 0.99, "tau": 1e-3,
                       "buffer_size": 500_000, "learning_starts": 1000, "train_freq": 1, "gradient_steps": 1,
                       "noise": "ou", "noise_sigma": 0.5, "ou_theta": 2.5, "ou_decay": 1e-5},
    # the ≤ 1 h budget for 3000 episodes on 2 cores: one gradient step per 4 env steps, 256-256
    "contact_fast": {"net_arch": [256, 256], "learning_rate": 1e-3, "batch_size": 256, "gamma": 0.99, "tau": 0.005,
                     "buffer_size": 1_000_000, "learning_starts": 2000, "train_freq": 4, "gradient_steps": 1,
                     "noise": "gaussian", "noise_sigma": 0.2, "ou_theta": 2.5, "ou_decay": 0.0},
}


class TrainConfig(BaseModel):
    """One training run. Preset values fill every hyper-parameter left as ``None``."""

    model_config = ConfigDict(extra="forbid")

    task: Task = "vs"
    algo: Algo = "td3"
    variant: str = "none"
    seed: int = Field(0, ge=0, le=2**31 - 1)
    total_timesteps: int = Field(20_000, ge=1, le=100_000_000)
    preset: Literal["thesis", "fast", "contact_thesis", "contact_fast"] = "fast"
    net_arch: list[int] | None = None
    learning_rate: float | None = Field(None, gt=0.0, le=1.0)
    batch_size: int | None = Field(None, ge=1, le=65536)
    buffer_size: int | None = Field(None, ge=100, le=100_000_000)
    gamma: float | None = Field(None, gt=0.0, le=1.0)
    tau: float | None = Field(None, gt=0.0, le=1.0)
    learning_starts: int | None = Field(None, ge=0, le=10_000_000)
    train_freq: int | None = Field(None, ge=1, le=100_000)
    gradient_steps: int | None = Field(None, ge=-1, le=100_000)
    noise: Literal["gaussian", "ou"] | None = None
    noise_sigma: float | None = Field(None, ge=0.0, le=2.0)
    ou_theta: float | None = Field(None, ge=0.0, le=1e3)
    ou_decay: float | None = Field(None, ge=0.0, lt=1.0)
    penalty_coef: float = Field(2.5, ge=0.0, le=1e4)
    residual_scale: float = Field(0.3, gt=0.0, le=2.0)
    actor_burn_in: int | None = Field(None, ge=0, le=10**9, description="critic-only steps (default: 5000 for "
                                                                       "residual, 0 otherwise)")
    residual_expert: Literal["ibvs", "pbvs", "hdvs"] = "hdvs"
    hp_mode: Literal["exact", "legacy_alg7"] = "exact"
    execute_in_bounds: bool = Field(True, description="clip executed CL/HL actions to the expert box")
    relax: Literal["none", "margin", "boost", "free_prob"] = Field(
        "none", description="bound relaxation schedule (visuomotor.rl.aorld): an inflated hull/box, a boosted "
                            "consensus vertex or a share of free actions, ramped linearly in environment steps")
    relax_max: float = Field(0.0, ge=0.0, le=4.0, description="final margin (normalized action units), boost, or "
                                                             "free-action probability (≤ 1)")
    region_coef: float = Field(0.0, ge=0.0, le=1e4, description="hp/hf/filter: β of the actor penalty towards the "
                                                               "current (inflated) region; 0 = standard loss")
    projected_actor: bool = Field(False, description="hp: the actor loss evaluates the critic at the executed "
                                                     "(projected) action, differentiably")
    relax_start: float = Field(0.1, ge=0.0, le=1.0, description="ramp start, fraction of total_timesteps")
    relax_end: float = Field(0.7, ge=0.0, le=1.0, description="ramp end, fraction of total_timesteps")
    deploy: Literal["bounded", "free"] = Field(
        "bounded", description="action rule of the periodic evaluation and the deployed policy: the bounds the run "
                               "trained under, or the actor's own action")
    n_envs: int = Field(1, ge=1, le=64, description="environments stepped together (SB3 VecEnv)")
    vec_env: Literal["dummy", "subproc"] = Field("dummy", description="dummy: in process; subproc: one process each")
    env: dict[str, Any] = Field(default_factory=dict, description="VisualServoConfig / ContactPathConfig overrides")
    threshold: float | None = Field(None, description="return that counts as 'learned' (see threshold_on)")
    threshold_on: Literal["eval", "train"] = Field(
        "eval", description="eval: mean return of the periodic deterministic evaluation; train: moving average of "
                            "the training episodes (includes exploration noise)")
    window: int = Field(20, ge=1, le=10_000, description="episodes in the moving average")
    eval_every: int = Field(2000, ge=0, le=100_000_000, description="steps between periodic evaluations (0 = off)")
    eval_episodes: int = Field(10, ge=1, le=1000)
    eval_first_seed: int = Field(200_000, ge=0, le=2**31 - 1000)
    stop_at_threshold: bool = False
    max_episodes: int | None = Field(None, ge=1, le=10**8, description="also stop after this many training episodes")
    workspace: dict[str, Any] | None = Field(None, description="contact tasks: bound the TCP to a demonstration "
                                             "region, {'demonstrations': file.h5, 'method': 'hull'|'boundary', "
                                             "'shrink': s, 'convention': 'matlab'|'thesis'}")
    her: bool = Field(False, description="hindsight relabelling on VisualServoGoal-v0 (stale bounds masked)")
    her_n_sampled_goal: int = Field(4, ge=1, le=64)
    checkpoint_every: int = Field(5000, ge=100, le=100_000_000)
    torch_threads: int = Field(1, ge=1, le=256)
    tensorboard: bool = False

    @model_validator(mode="after")
    def _check(self) -> "TrainConfig":
        if self.variant not in RUN_VARIANTS:
            raise ValueError(f"variant must be one of {RUN_VARIANTS}, got {self.variant!r}")
        if self.threshold_on == "eval" and self.threshold is not None and self.eval_every == 0:
            raise ValueError("threshold_on='eval' needs eval_every > 0")
        if self.relax_end < self.relax_start:
            raise ValueError(f"relax_end ({self.relax_end}) must be ≥ relax_start ({self.relax_start})")
        if self.relax != "none" and self.variant in ("none", "residual"):
            raise ValueError(f"relax needs a bounded variant (cl, hl, hf, hp, filter), got variant {self.variant!r}")
        if self.region_coef > 0.0 and self.variant not in ("hp", "hf", "filter"):
            raise ValueError(f"region_coef applies to the hp, hf and filter variants, got variant {self.variant!r}")
        if self.projected_actor and (self.variant != "hp" or self.relax == "free_prob"):
            raise ValueError("projected_actor applies to variant 'hp' with relax 'none', 'margin' or 'boost'")
        if self.relax == "free_prob" and self.relax_max > 1.0:
            raise ValueError(f"relax_max is a probability for relax='free_prob': within [0, 1], got {self.relax_max}")
        if self.n_envs > 1 and (self.her or self.task != "vs"):
            raise ValueError("n_envs > 1 is supported on the visual-servoing task without HER")
        if self.her and self.variant == "residual":
            raise ValueError("her=True does not combine with variant 'residual' (its prior follows the episode's goal)")
        if self.net_arch is not None and (not self.net_arch or any(not 1 <= h <= 4096 for h in self.net_arch)):
            raise ValueError(f"net_arch must be a non-empty list of layer widths within [1, 4096], got {self.net_arch}")
        if self.task != "vs":
            if self.variant != "none" or self.her:
                raise ValueError(f"task {self.task!r} trains plain TD3/DDPG: variant must be 'none' and her False "
                                 "(the expert-bounded variants need the visual-servoing experts)")
            from visuomotor.envs.contact_path import ContactPathConfig, ContactPathHeightmapEnv

            base = ContactPathHeightmapEnv._defaults if self.task == "contact_heightmap" else {}
            ContactPathConfig(**{**base, **self.env})
            if self.workspace is not None:
                ws = self.workspace
                if ws.get("method", "hull") not in ("hull", "boundary") or "demonstrations" not in ws:
                    raise ValueError("workspace needs 'demonstrations' (an HDF5 file) and method 'hull' or 'boundary'")
                if ws.get("method") == "boundary" and not 0.0 <= float(ws.get("shrink", -1)) <= 1.0:
                    raise ValueError("workspace method 'boundary' needs 'shrink' within [0, 1]")
            return self
        if self.workspace is not None:
            raise ValueError("workspace applies to the contact tasks only")
        from visuomotor.envs.visual_servo import VisualServoConfig

        env_cfg = VisualServoConfig(**self.env)  # validate the env overrides now, with their own messages
        if self.her and self.resolved()["learning_starts"] <= env_cfg.max_episode_steps:
            raise ValueError(f"with her=True learning_starts must exceed one episode ({env_cfg.max_episode_steps} "
                             "steps): HER samples goals from finished episodes")
        return self

    def resolved(self) -> dict[str, Any]:
        """Hyper-parameters after filling ``None`` from the preset."""
        out = dict(PRESETS[self.preset])
        for k in out:
            v = getattr(self, k)
            if v is not None:
                out[k] = v
        return out


# ---------------------------------------------------------------------------------------------- construction
def make_env(cfg: TrainConfig, monitor_path: str | Path | None = None, append: bool = False,
             evaluation: bool = False) -> gym.Env:
    """The env of a run in a Monitor: VisualServo-v0 (+ residual wrapper) or a contact env. ``evaluation=True``
    samples contact workpieces from the full DR range (a curriculum's counter would start narrow)."""
    from stable_baselines3.common.monitor import Monitor

    import visuomotor.envs  # noqa: F401  (registration)

    if cfg.task != "vs":
        env_cfg = dict(cfg.env)
        if evaluation and env_cfg.get("dr", "curriculum") == "curriculum":
            env_cfg["dr"] = "uniform"
        env = gym.make(TASK_ENV_IDS[cfg.task], config=env_cfg)
        if cfg.workspace is not None:
            from visuomotor.envs.workspace_bound import WorkspaceBoundWrapper, workspace_from_spec

            env = WorkspaceBoundWrapper(env, workspace_from_spec(cfg.workspace))
        return Monitor(env, None if monitor_path is None else str(monitor_path), override_existing=not append)
    env = gym.make("visuomotor/VisualServoGoal-v0" if cfg.her else "visuomotor/VisualServo-v0", config=cfg.env)
    if cfg.variant == "residual":
        from visuomotor.rl.residual import ResidualExpertWrapper

        env = ResidualExpertWrapper(env, cfg.residual_expert, cfg.residual_scale)
    return Monitor(env, None if monitor_path is None else str(monitor_path), override_existing=not append)


def make_vec_env(cfg: TrainConfig, monitor_path: str | Path | None = None, append: bool = False) -> Any:
    """``cfg.n_envs`` copies of the run's env in an SB3 ``VecEnv`` (``dummy``: in process, ``subproc``: one process
    each), with one ``monitor.csv`` for all of them (episodes in the order they finish). SB3 seeds copy ``i`` with
    ``seed + i``."""
    from stable_baselines3.common.monitor import ResultsWriter
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv, VecMonitor

    single = cfg.model_copy(update={"n_envs": 1})
    fns = [lambda: make_env(single).env for _ in range(cfg.n_envs)]  # the inner env, without its Monitor
    venv = SubprocVecEnv(fns) if cfg.vec_env == "subproc" else DummyVecEnv(fns)
    mon = VecMonitor(venv)
    if monitor_path is not None:  # VecMonitor always truncates its file; a resume appends
        mon.results_writer = ResultsWriter(str(monitor_path), header={"t_start": mon.t_start, "env_id": "vec"},
                                           override_existing=not append)
    return mon


def build_model(cfg: TrainConfig, env: gym.Env, log_dir: Path | None = None) -> Any:
    """The SB3 algorithm for ``cfg`` (AORLD TD3/DDPG)."""
    import torch as th
    from stable_baselines3.common.noise import NormalActionNoise

    from visuomotor.rl.aorld import AORLDTD3, aorld_ddpg_kwargs
    from visuomotor.rl.policies import DecayingOrnsteinUhlenbeckNoise, ObservationOnlyExtractor

    th.set_num_threads(cfg.torch_threads)
    h = cfg.resolved()
    n = int(np.prod(env.action_space.shape))
    dt = float(cfg.env.get("dt", 0.025)) if cfg.task == "vs" else float(cfg.env.get("ts", 0.02))
    if h["noise"] == "ou":
        noise: Any = DecayingOrnsteinUhlenbeckNoise(n, theta=h["ou_theta"], sigma=h["noise_sigma"], dt=dt,
                                                    decay=h["ou_decay"], seed=cfg.seed)
    else:
        noise = NormalActionNoise(np.zeros(n), np.full(n, h["noise_sigma"]))
    kwargs: dict[str, Any] = dict(
        learning_rate=h["learning_rate"], buffer_size=h["buffer_size"], learning_starts=h["learning_starts"],
        batch_size=h["batch_size"], tau=h["tau"], gamma=h["gamma"], train_freq=h["train_freq"],
        gradient_steps=h["gradient_steps"], action_noise=noise, seed=cfg.seed, device="cpu", verbose=0,
        policy_kwargs={"net_arch": list(h["net_arch"])},
        variant="none" if cfg.variant == "residual" else cfg.variant, penalty_coef=cfg.penalty_coef,
        hp_mode=cfg.hp_mode, random_warmup=cfg.variant != "residual", execute_in_bounds=cfg.execute_in_bounds,
        actor_burn_in=cfg.actor_burn_in if cfg.actor_burn_in is not None else (5000 if cfg.variant == "residual" else 0),
        relax=cfg.relax, relax_max=cfg.relax_max, region_coef=cfg.region_coef,
        projected_actor=cfg.projected_actor, relax_start=int(round(cfg.relax_start * cfg.total_timesteps)),
        relax_end=int(round(cfg.relax_end * cfg.total_timesteps)),
    )
    dict_obs = isinstance(env.observation_space, gym.spaces.Dict)  # (a VecEnv has the same attribute)
    if dict_obs:
        kwargs["policy_kwargs"]["features_extractor_class"] = ObservationOnlyExtractor
    if cfg.her:
        from visuomotor.rl.her import AORLDHerReplayBuffer

        kwargs["replay_buffer_class"] = AORLDHerReplayBuffer
        kwargs["replay_buffer_kwargs"] = {"n_sampled_goal": cfg.her_n_sampled_goal, "goal_selection_strategy": "future",
                                          "copy_info_dict": True}
    if cfg.algo == "ddpg":
        kwargs.update(aorld_ddpg_kwargs())
        kwargs["policy_kwargs"]["n_critics"] = 1
    model = AORLDTD3("MultiInputPolicy" if dict_obs else "MlpPolicy", env, **kwargs)
    if cfg.variant == "residual":  # residual starts at "follow the expert": zero output layer (Silver et al.)
        for actor in (model.actor, model.actor_target):
            last = [m for m in actor.mu.modules() if isinstance(m, th.nn.Linear)][-1]
            th.nn.init.zeros_(last.weight)
            th.nn.init.zeros_(last.bias)
    return model


# ---------------------------------------------------------------------------------------------- callbacks
def evaluation_seeds(cfg: TrainConfig) -> list[int]:
    """The fixed starts of a run's periodic evaluation."""
    return list(range(cfg.eval_first_seed, cfg.eval_first_seed + cfg.eval_episodes))


def evaluate_returns(model: Any, env: gym.Env, seeds: list[int], deploy: str = "bounded") -> tuple[float, float, int]:
    """Mean and std of deterministic episode returns (``deploy`` action rule) and the number of failures."""
    rets, fails = [], 0
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        total = 0.0
        while True:
            obs, r, term, trunc, _ = env.step(model.deployed_predict(obs, deploy))
            total += float(r)
            if term or trunc:
                fails += int(term)
                break
        rets.append(total)
    return float(np.mean(rets)), float(np.std(rets)), fails


def _callbacks(cfg: TrainConfig, run_dir: Path, start_returns: list[tuple[int, float]], start_evals: list[dict[str, float]],
               progress: bool) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    eval_csv = run_dir / "evaluations.csv"

    class RunCallback(BaseCallback):
        """Progress bar, periodic deterministic evaluation, threshold tracking and atomic checkpoints."""

        def __init__(self) -> None:
            super().__init__()
            self.returns: deque[float] = deque(maxlen=cfg.window)
            self.episodes = 0
            self.train_hit: dict[str, Any] | None = None
            self.eval_hit: dict[str, Any] | None = None
            self.t0 = time.perf_counter()
            self.bar = None
            self.eval_env: gym.Env | None = None
            self.last_eval: float | None = None
            self.last_eval_step = -1
            self.last_checkpoint_step = -1
            for steps, r in start_returns:
                self._episode(r, steps)
            for row in start_evals:
                self._eval_row(row)

        @property
        def hit(self) -> dict[str, Any] | None:
            return self.eval_hit if cfg.threshold_on == "eval" else self.train_hit

        def _episode(self, r: float, steps: int) -> None:
            self.returns.append(r)
            self.episodes += 1
            if (self.train_hit is None and cfg.threshold is not None and len(self.returns) == cfg.window
                    and float(np.mean(self.returns)) >= cfg.threshold):
                self.train_hit = {"timesteps": int(steps), "episodes": self.episodes,
                                  "wall_s": time.perf_counter() - self.t0, "moving_average": float(np.mean(self.returns))}

        def _eval_row(self, row: dict[str, float]) -> None:
            self.last_eval = row["mean_return"]
            if self.eval_hit is None and cfg.threshold is not None and row["mean_return"] >= cfg.threshold:
                self.eval_hit = {"timesteps": int(row["timesteps"]), "episodes": self.episodes,
                                 "wall_s": time.perf_counter() - self.t0, "eval_return": row["mean_return"]}

        def _evaluate(self) -> None:
            if self.eval_env is None:
                self.eval_env = make_env(cfg, evaluation=True)
            mean, std, fails = evaluate_returns(self.model, self.eval_env, evaluation_seeds(cfg), cfg.deploy)
            row = {"timesteps": float(self.model.num_timesteps), "mean_return": mean, "std_return": std,
                   "failures": float(fails)}
            new = not eval_csv.exists()
            with eval_csv.open("a") as f:
                if new:
                    f.write("timesteps,mean_return,std_return,failures\n")
                f.write(f"{int(row['timesteps'])},{mean:.6f},{std:.6f},{fails}\n")
            self._eval_row(row)

        def _on_training_start(self) -> None:
            if progress:
                from tqdm import tqdm

                self.bar = tqdm(total=cfg.total_timesteps, initial=self.model.num_timesteps, unit="step",
                                desc=f"{cfg.algo}-{cfg.variant} seed {cfg.seed}", dynamic_ncols=True)
            self.last_eval_step = self.last_checkpoint_step = self.model.num_timesteps
            if cfg.eval_every and self.model.num_timesteps == 0:
                self._evaluate()

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                ep = info.get("episode")
                if ep is not None:
                    self._episode(float(ep["r"]), self.model.num_timesteps)
            t = self.model.num_timesteps  # with n_envs > 1 it grows by n_envs: act on crossing a multiple
            if cfg.eval_every and t // cfg.eval_every > self.last_eval_step // cfg.eval_every:
                self.last_eval_step = t
                self._evaluate()
            if self.bar is not None:
                self.bar.update(self.model.num_timesteps - self.bar.n)
                post = {}
                if self.returns:
                    post["train_avg"] = f"{np.mean(self.returns):.0f}"
                if self.last_eval is not None:
                    post["eval"] = f"{self.last_eval:.0f}"
                self.bar.set_postfix(post, refresh=False)
            if t // cfg.checkpoint_every > self.last_checkpoint_step // cfg.checkpoint_every:
                self.last_checkpoint_step = t
                save_checkpoint(self.model, run_dir)
            if cfg.max_episodes is not None and self.episodes >= cfg.max_episodes:
                return False
            return not (cfg.stop_at_threshold and self.hit is not None)

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()
            if self.eval_env is not None:
                self.eval_env.close()

    return RunCallback()


def read_evaluations(path: Path) -> list[dict[str, float]]:
    """Rows of a run's ``evaluations.csv`` (timesteps, mean_return, std_return, failures)."""
    if not path.exists():
        return []
    with path.open() as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def _truncate_evaluations(path: Path, max_steps: int) -> list[dict[str, float]]:
    rows = [r for r in read_evaluations(path) if r["timesteps"] <= max_steps]
    if path.exists():
        tmp = path.with_suffix(".tmp")
        tmp.write_text("timesteps,mean_return,std_return,failures\n" + "".join(
            f"{int(r['timesteps'])},{r['mean_return']:.6f},{r['std_return']:.6f},{int(r['failures'])}\n" for r in rows))
        os.replace(tmp, path)
    return rows


def save_checkpoint(model: Any, run_dir: Path) -> None:
    """Model + replay buffer + a small index, each replaced atomically (the index last)."""
    ck = run_dir / "checkpoints"
    ck.mkdir(parents=True, exist_ok=True)
    model.save(ck / "model.tmp.zip")
    os.replace(ck / "model.tmp.zip", ck / "model.zip")
    model.save_replay_buffer(ck / "replay_buffer.tmp.pkl")
    os.replace(ck / "replay_buffer.tmp.pkl", ck / "replay_buffer.pkl")
    write_json_atomic(ck / "checkpoint.json", {"timesteps": int(model.num_timesteps), "time": time.time()})


def read_monitor(path: Path) -> list[dict[str, float]]:
    """Episodes of an SB3 monitor file as dicts with r, l, t and the cumulative step count ``steps``."""
    if not path.exists():
        return []
    rows: list[dict[str, float]] = []
    with path.open() as f:
        lines = [ln for ln in f if not ln.startswith("#")]
    total = 0
    for row in csv.DictReader(lines):
        total += int(float(row["l"]))
        rows.append({"r": float(row["r"]), "l": float(row["l"]), "t": float(row["t"]), "steps": float(total)})
    return rows


def _truncate_monitor(path: Path, max_steps: int) -> list[tuple[int, float]]:
    """Keep only the episodes completed by ``max_steps`` (they are in the checkpointed buffer)."""
    if not path.exists():
        return []
    with path.open() as f:
        header = f.readline()
        cols = f.readline()
        body = f.readlines()
    kept, total, out = [], 0, []
    names = cols.strip().split(",")
    for ln in body:
        rec = dict(zip(names, ln.strip().split(",")))
        total += int(float(rec["l"]))
        if total > max_steps:
            break
        kept.append(ln)
        out.append((total, float(rec["r"])))
    tmp = path.with_suffix(".tmp")
    tmp.write_text(header + cols + "".join(kept))
    os.replace(tmp, path)
    return out


def _update_ratio(cfg: TrainConfig) -> float:
    """Gradient steps per environment step (SB3: ``gradient_steps`` after every ``train_freq`` steps of all envs;
    ``-1`` means as many as were collected)."""
    h = cfg.resolved()
    g = h["gradient_steps"]
    return 1.0 if g == -1 else g / (h["train_freq"] * cfg.n_envs)


# ---------------------------------------------------------------------------------------------- entry point
def train(cfg: TrainConfig, run_dir: str | Path, resume: bool = True, progress: bool = True) -> dict[str, Any]:
    """Train (or resume) one run; returns the summary also written to ``summary.json``."""
    from stable_baselines3.common.logger import configure

    from visuomotor.rl.aorld import AORLDTD3

    run_dir = Path(run_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    cfg_json = cfg.model_dump(mode="json")
    cfg_path = run_dir / "config.json"
    ck = run_dir / "checkpoints" / "checkpoint.json"
    monitor_csv = run_dir / "monitor.csv"
    resuming = resume and ck.exists()
    if resuming:
        saved = json.loads(cfg_path.read_text())
        if {k: v for k, v in saved.items() if k != "total_timesteps"} != {k: v for k, v in cfg_json.items() if k != "total_timesteps"}:
            raise ValueError(f"{run_dir} holds a run with a different configuration; use another folder or resume=False")
    write_json_atomic(cfg_path, cfg_json)
    t_start = time.perf_counter()
    prior: list[tuple[int, float]] = []
    prior_evals: list[dict[str, float]] = []
    if resuming:
        done = int(json.loads(ck.read_text())["timesteps"])
        prior = _truncate_monitor(monitor_csv, done)
        prior_evals = _truncate_evaluations(run_dir / "evaluations.csv", done)
        env = make_env(cfg, monitor_csv, append=True) if cfg.n_envs == 1 else make_vec_env(cfg, monitor_csv, append=True)
        if cfg.n_envs == 1 and hasattr(env.unwrapped, "episode"):  # the DR curriculum continues where the checkpoint was
            env.unwrapped.episode = len(prior)
        model = AORLDTD3.load(run_dir / "checkpoints" / "model.zip", env=env, device="cpu")
        model.load_replay_buffer(run_dir / "checkpoints" / "replay_buffer.pkl")  # (HER: re-attaches the env)
        import torch as th

        th.set_num_threads(cfg.torch_threads)
    else:
        done = 0
        (run_dir / "evaluations.csv").unlink(missing_ok=True)
        env = make_env(cfg, monitor_csv) if cfg.n_envs == 1 else make_vec_env(cfg, monitor_csv)
        model = build_model(cfg, env)
    formats = ["csv"]
    if cfg.tensorboard:
        try:
            import tensorboard  # noqa: F401

            formats.append("tensorboard")
        except ImportError:
            pass
    model.set_logger(configure(str(run_dir / "progress"), formats))
    callback = _callbacks(cfg, run_dir, prior, prior_evals, progress)
    remaining = cfg.total_timesteps - done
    more_episodes = cfg.max_episodes is None or len(prior) < cfg.max_episodes
    if remaining > 0 and more_episodes and not (cfg.stop_at_threshold and callback.hit is not None):
        model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=not resuming, log_interval=10)
    model.save(run_dir / "model.tmp.zip")
    os.replace(run_dir / "model.tmp.zip", run_dir / "model.zip")
    save_checkpoint(model, run_dir)
    episodes = read_monitor(monitor_csv)
    rets = [e["r"] for e in episodes]
    summary = {
        "task": cfg.task, "algo": cfg.algo, "variant": cfg.variant, "seed": cfg.seed, "timesteps": int(model.num_timesteps),
        "episodes": len(episodes), "threshold": cfg.threshold, "window": cfg.window,
        "threshold_on": cfg.threshold_on, "threshold_hit": callback.hit, "eval_threshold_hit": callback.eval_hit,
        "train_threshold_hit": callback.train_hit, "last_eval_return": callback.last_eval,
        "resumed_from": done if resuming else None,
        "final_moving_average": float(np.mean(rets[-cfg.window:])) if rets else None,
        "wall_s_this_session": time.perf_counter() - t_start, "hyperparameters": cfg.resolved(),
        "bound_stats": dict(model.bound_stats), "deploy": cfg.deploy,
        "relax": {"kind": model.relax, "max": model.relax_max, "start_step": model.relax_start,
                  "end_step": model.relax_end, "final_level": model.relax_now()},
        "n_envs": cfg.n_envs, "gradient_steps_per_env_step": _update_ratio(cfg),
        "env_steps_per_s": (int(model.num_timesteps) - done) / max(time.perf_counter() - t_start, 1e-9),
    }
    write_json_atomic(run_dir / "summary.json", summary)
    env.close()
    return summary
