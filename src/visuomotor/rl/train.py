r"""Training runs of AORLD agents on ``visuomotor/VisualServo-v0``: presets, progress, checkpoints, resume, logs.

A run directory holds::

    config.json          the validated TrainConfig (a resume must match it)
    monitor.csv          one row per finished episode (return r, length l, wall time t) — SB3 Monitor format
    progress.csv         SB3 logger (losses, violation rate, rollout stats); progress/ has TensorBoard files
                         when tensorboard is installed and ``tensorboard=True``
    checkpoints/         model.zip + replay_buffer.pkl + checkpoint.json, replaced atomically every
                         ``checkpoint_every`` steps
    model.zip            the final policy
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
RUN_VARIANTS = ("none", "cl", "hl", "hf", "hp", "filter", "residual")

#: hyper-parameter presets. ``thesis`` = Tables 3.1/3.3 (+ the 400-300 networks and batch 512 of the author's
#: MATLAB template, rl.md §1.1); ``fast`` = the budget used for the ≤ 1 h-per-run benchmark on 2 CPU cores.
PRESETS: dict[str, dict[str, Any]] = {
    "thesis": {"net_arch": [400, 300], "learning_rate": 5e-4, "batch_size": 512, "gamma": 0.95, "tau": 1e-3,
               "buffer_size": 1_000_000, "learning_starts": 1000, "train_freq": 1, "gradient_steps": 1,
               "noise": "ou", "noise_sigma": 0.5, "ou_theta": 5.0, "ou_decay": 1e-5},
    "fast": {"net_arch": [64, 64], "learning_rate": 1e-3, "batch_size": 128, "gamma": 0.95, "tau": 0.005,
             "buffer_size": 200_000, "learning_starts": 1000, "train_freq": 1, "gradient_steps": 1,
             "noise": "gaussian", "noise_sigma": 0.1, "ou_theta": 5.0, "ou_decay": 0.0},
}


class TrainConfig(BaseModel):
    """One training run. Preset values fill every hyper-parameter left as ``None``."""

    model_config = ConfigDict(extra="forbid")

    algo: Algo = "td3"
    variant: str = "none"
    seed: int = Field(0, ge=0, le=2**31 - 1)
    total_timesteps: int = Field(20_000, ge=1, le=100_000_000)
    preset: Literal["thesis", "fast"] = "fast"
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
    residual_scale: float = Field(0.5, gt=0.0, le=2.0)
    residual_expert: Literal["ibvs", "pbvs", "hdvs"] = "hdvs"
    hp_mode: Literal["exact", "legacy_alg7"] = "exact"
    env: dict[str, Any] = Field(default_factory=dict, description="VisualServoConfig overrides")
    threshold: float | None = Field(None, description="moving-average episode return that counts as 'learned'")
    window: int = Field(20, ge=1, le=10_000, description="episodes in the moving average")
    stop_at_threshold: bool = False
    her: bool = Field(False, description="hindsight relabelling on VisualServoGoal-v0 (stale bounds masked)")
    her_n_sampled_goal: int = Field(4, ge=1, le=64)
    checkpoint_every: int = Field(5000, ge=100, le=100_000_000)
    torch_threads: int = Field(1, ge=1, le=256)
    tensorboard: bool = False

    @model_validator(mode="after")
    def _check(self) -> "TrainConfig":
        if self.variant not in RUN_VARIANTS:
            raise ValueError(f"variant must be one of {RUN_VARIANTS}, got {self.variant!r}")
        if self.her and self.variant == "residual":
            raise ValueError("her=True does not combine with variant 'residual' (its prior follows the episode's goal)")
        if self.net_arch is not None and (not self.net_arch or any(not 1 <= h <= 4096 for h in self.net_arch)):
            raise ValueError(f"net_arch must be a non-empty list of layer widths within [1, 4096], got {self.net_arch}")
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
def make_env(cfg: TrainConfig, monitor_path: str | Path | None = None, append: bool = False) -> gym.Env:
    """The training env of a run: VisualServo-v0 (+ residual wrapper) in a Monitor."""
    from stable_baselines3.common.monitor import Monitor

    import visuomotor.envs  # noqa: F401  (registration)

    env = gym.make("visuomotor/VisualServoGoal-v0" if cfg.her else "visuomotor/VisualServo-v0", config=cfg.env)
    if cfg.variant == "residual":
        from visuomotor.rl.residual import ResidualExpertWrapper

        env = ResidualExpertWrapper(env, cfg.residual_expert, cfg.residual_scale)
    return Monitor(env, None if monitor_path is None else str(monitor_path), override_existing=not append)


def build_model(cfg: TrainConfig, env: gym.Env, log_dir: Path | None = None) -> Any:
    """The SB3 algorithm for ``cfg`` (AORLD TD3/DDPG)."""
    import torch as th
    from stable_baselines3.common.noise import NormalActionNoise

    from visuomotor.rl.aorld import AORLDTD3, aorld_ddpg_kwargs
    from visuomotor.rl.policies import DecayingOrnsteinUhlenbeckNoise, ObservationOnlyExtractor

    th.set_num_threads(cfg.torch_threads)
    h = cfg.resolved()
    n = int(np.prod(env.action_space.shape))
    dt = float(cfg.env.get("dt", 0.025))
    if h["noise"] == "ou":
        noise: Any = DecayingOrnsteinUhlenbeckNoise(n, theta=h["ou_theta"], sigma=h["noise_sigma"], dt=dt,
                                                    decay=h["ou_decay"], seed=cfg.seed)
    else:
        noise = NormalActionNoise(np.zeros(n), np.full(n, h["noise_sigma"]))
    kwargs: dict[str, Any] = dict(
        learning_rate=h["learning_rate"], buffer_size=h["buffer_size"], learning_starts=h["learning_starts"],
        batch_size=h["batch_size"], tau=h["tau"], gamma=h["gamma"], train_freq=h["train_freq"],
        gradient_steps=h["gradient_steps"], action_noise=noise, seed=cfg.seed, device="cpu", verbose=0,
        policy_kwargs={"net_arch": list(h["net_arch"]), "features_extractor_class": ObservationOnlyExtractor},
        variant="none" if cfg.variant == "residual" else cfg.variant, penalty_coef=cfg.penalty_coef,
        hp_mode=cfg.hp_mode, random_warmup=cfg.variant != "residual",
    )
    if cfg.her:
        from visuomotor.rl.her import AORLDHerReplayBuffer

        kwargs["replay_buffer_class"] = AORLDHerReplayBuffer
        kwargs["replay_buffer_kwargs"] = {"n_sampled_goal": cfg.her_n_sampled_goal, "goal_selection_strategy": "future",
                                          "copy_info_dict": True}
    if cfg.algo == "ddpg":
        kwargs.update(aorld_ddpg_kwargs())
        kwargs["policy_kwargs"]["n_critics"] = 1
    model = AORLDTD3("MultiInputPolicy", env, **kwargs)
    if cfg.variant == "residual":  # residual starts at "follow the expert": zero output layer (Silver et al.)
        for actor in (model.actor, model.actor_target):
            last = [m for m in actor.mu.modules() if isinstance(m, th.nn.Linear)][-1]
            th.nn.init.zeros_(last.weight)
            th.nn.init.zeros_(last.bias)
    return model


# ---------------------------------------------------------------------------------------------- callbacks
def _callbacks(cfg: TrainConfig, run_dir: Path, start_returns: list[tuple[int, float]], progress: bool) -> Any:
    from stable_baselines3.common.callbacks import BaseCallback

    class RunCallback(BaseCallback):
        """Progress bar, moving-average threshold tracking and atomic checkpoints."""

        def __init__(self) -> None:
            super().__init__()
            self.returns: deque[float] = deque(maxlen=cfg.window)
            self.episodes = 0
            self.hit: dict[str, Any] | None = None
            self.t0 = time.perf_counter()
            self.bar = None
            self.steps_done = 0
            for steps, r in start_returns:
                self._episode(r, steps)

        def _episode(self, r: float, steps: int) -> None:
            self.returns.append(r)
            self.episodes += 1
            if (self.hit is None and cfg.threshold is not None and len(self.returns) == cfg.window
                    and float(np.mean(self.returns)) >= cfg.threshold):
                self.hit = {"timesteps": int(steps), "episodes": self.episodes,
                            "wall_s": time.perf_counter() - self.t0, "moving_average": float(np.mean(self.returns))}

        def _on_training_start(self) -> None:
            if progress:
                from tqdm import tqdm

                self.bar = tqdm(total=cfg.total_timesteps, initial=self.model.num_timesteps, unit="step",
                                desc=f"{cfg.algo}-{cfg.variant} seed {cfg.seed}", dynamic_ncols=True)

        def _on_step(self) -> bool:
            for info in self.locals.get("infos", []):
                ep = info.get("episode")
                if ep is not None:
                    self._episode(float(ep["r"]), self.model.num_timesteps)
            if self.bar is not None:
                self.bar.update(self.model.num_timesteps - self.bar.n)
                if self.returns:
                    self.bar.set_postfix(avg_return=f"{np.mean(self.returns):.1f}", refresh=False)
            if self.model.num_timesteps % cfg.checkpoint_every == 0:
                save_checkpoint(self.model, run_dir)
            return not (cfg.stop_at_threshold and self.hit is not None)

        def _on_training_end(self) -> None:
            if self.bar is not None:
                self.bar.close()

    return RunCallback()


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
    if resuming:
        done = int(json.loads(ck.read_text())["timesteps"])
        prior = _truncate_monitor(monitor_csv, done)
        env = make_env(cfg, monitor_csv, append=True)
        model = AORLDTD3.load(run_dir / "checkpoints" / "model.zip", env=env, device="cpu")
        model.load_replay_buffer(run_dir / "checkpoints" / "replay_buffer.pkl")  # (HER: re-attaches the env)
        import torch as th

        th.set_num_threads(cfg.torch_threads)
    else:
        done = 0
        env = make_env(cfg, monitor_csv)
        model = build_model(cfg, env)
    formats = ["csv"]
    if cfg.tensorboard:
        try:
            import tensorboard  # noqa: F401

            formats.append("tensorboard")
        except ImportError:
            pass
    model.set_logger(configure(str(run_dir / "progress"), formats))
    callback = _callbacks(cfg, run_dir, prior, progress)
    remaining = cfg.total_timesteps - done
    if remaining > 0 and not (cfg.stop_at_threshold and callback.hit is not None):
        model.learn(total_timesteps=remaining, callback=callback, reset_num_timesteps=not resuming, log_interval=10)
    model.save(run_dir / "model.tmp.zip")
    os.replace(run_dir / "model.tmp.zip", run_dir / "model.zip")
    save_checkpoint(model, run_dir)
    episodes = read_monitor(monitor_csv)
    rets = [e["r"] for e in episodes]
    summary = {
        "algo": cfg.algo, "variant": cfg.variant, "seed": cfg.seed, "timesteps": int(model.num_timesteps),
        "episodes": len(episodes), "threshold": cfg.threshold, "window": cfg.window,
        "threshold_hit": callback.hit, "resumed_from": done if resuming else None,
        "final_moving_average": float(np.mean(rets[-cfg.window:])) if rets else None,
        "wall_s_this_session": time.perf_counter() - t_start, "hyperparameters": cfg.resolved(),
        "bound_stats": dict(model.bound_stats),
    }
    write_json_atomic(run_dir / "summary.json", summary)
    env.close()
    return summary
