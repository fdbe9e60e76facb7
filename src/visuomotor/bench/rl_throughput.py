r"""Training throughput of AORLD on the 2 cores: environment steps/s and gradient updates/s per configuration.

``visuomotor bench rl-throughput`` trains each configuration of a grid — vectorised environments (``n_envs``
copies in one SB3 ``VecEnv``) × gradient steps per environment step — for a short, fixed number of steps after
its warm-up and measures

* ``env_steps_per_s`` — environment steps per second of wall time while learning (acting, projecting, updating);
* ``updates_per_s`` — gradient updates (one critic step, and the delayed actor step) per second of the same run;
* ``update_only_per_s`` — gradient updates per second of ``train()`` alone on the filled buffer (the learner's
  ceiling, without acting).

The alternative backend is **sbx** (Stable-Baselines-Jax, ``pip install sbx-rl``): its TD3 with the same network
and batch is timed on the same observations (the 71-vector; sbx has no AORLD, so plain TD3 against plain SB3
TD3 is the like-for-like comparison of the learner). When sbx is not installed the report says so.
"""

from __future__ import annotations

import importlib.util
import time
from pathlib import Path
from typing import Any

import numpy as np

from visuomotor.io import write_json_atomic, write_text_atomic

#: (n_envs, gradient steps per env step) of the default grid
DEFAULT_GRID: tuple[tuple[int, float], ...] = ((1, 1.0), (4, 1.0), (4, 0.5), (4, 0.25), (8, 0.25))


def _train_cfg(variant: str, n_envs: int, ratio: float, steps: int, seed: int, warmup: int = 1000) -> Any:
    from visuomotor.rl.train import TrainConfig

    g = ratio * n_envs
    if abs(g - round(g)) > 1e-9 or round(g) < 1:
        raise ValueError(f"gradient steps per env step {ratio} × n_envs {n_envs} must be a positive integer")
    return TrainConfig(variant=variant, n_envs=n_envs, gradient_steps=int(round(g)), train_freq=1, seed=seed,
                       total_timesteps=steps, eval_every=0, learning_starts=warmup)


def measure_sb3(variant: str, n_envs: int, ratio: float, steps: int = 4000, seed: int = 0,
                update_probe: int = 500, warmup: int = 1000) -> dict[str, Any]:
    """Learn ``steps`` environment steps after a ``warmup``-step warm-up; rates of that phase and of ``train()``."""
    import torch as th

    from visuomotor.rl.train import build_model, make_env, make_vec_env

    th.set_num_threads(1)
    cfg = _train_cfg(variant, n_envs, ratio, steps + warmup, seed, warmup)
    env = make_env(cfg) if n_envs == 1 else make_vec_env(cfg)
    model = build_model(cfg, env)
    model.learn(total_timesteps=warmup)  # warm-up: fills the buffer, no updates
    n0, t0 = model._n_updates, time.perf_counter()
    model.learn(total_timesteps=steps, reset_num_timesteps=False)
    wall = time.perf_counter() - t0
    updates = model._n_updates - n0
    t1 = time.perf_counter()
    model.train(gradient_steps=update_probe, batch_size=model.batch_size)
    probe = time.perf_counter() - t1
    env.close()
    return {"backend": "sb3", "variant": variant, "n_envs": n_envs, "updates_per_env_step": ratio, "steps": steps,
            "wall_s": wall, "env_steps_per_s": steps / wall, "updates_per_s": updates / wall,
            "update_only_per_s": update_probe / probe}


def measure_sbx_pair(steps: int = 4000, seed: int = 0, update_probe: int = 500) -> dict[str, Any]:
    """Plain TD3 in sbx and in SB3 on the 71-vector observation, same network (64-64), batch 128, one update per
    env step; ``{"installed": False}`` without sbx."""
    if importlib.util.find_spec("sbx") is None:
        return {"installed": False, "note": "sbx is not installed (pip install sbx-rl); nothing measured"}
    import gymnasium as gym
    import torch as th
    from stable_baselines3 import TD3 as SB3TD3

    import sbx  # type: ignore[import-not-found]
    import visuomotor.envs  # noqa: F401

    th.set_num_threads(1)
    out: dict[str, Any] = {"installed": True, "version": getattr(sbx, "__version__", "?")}
    for name, cls in (("sbx", sbx.TD3), ("sb3", SB3TD3)):
        env = gym.wrappers.FilterObservation(gym.make("visuomotor/VisualServo-v0"), ["observation"])
        env = gym.wrappers.FlattenObservation(env)
        model = cls("MlpPolicy", env, learning_rate=1e-3, batch_size=128, buffer_size=200_000, learning_starts=1000,
                    gamma=0.95, tau=0.005, train_freq=1, gradient_steps=1, seed=seed, verbose=0,
                    policy_kwargs={"net_arch": [64, 64]})
        model.learn(total_timesteps=1000)
        t0 = time.perf_counter()
        model.learn(total_timesteps=steps, reset_num_timesteps=False)
        wall = time.perf_counter() - t0
        t1 = time.perf_counter()
        model.train(gradient_steps=update_probe, batch_size=128)
        probe = time.perf_counter() - t1
        out[name] = {"env_steps_per_s": steps / wall, "update_only_per_s": update_probe / probe, "wall_s": wall}
        env.close()
    out["update_speedup"] = out["sbx"]["update_only_per_s"] / out["sb3"]["update_only_per_s"]
    out["learn_speedup"] = out["sbx"]["env_steps_per_s"] / out["sb3"]["env_steps_per_s"]
    return out


def run(out: str | Path, variant: str = "hp", grid: tuple[tuple[int, float], ...] = DEFAULT_GRID, steps: int = 4000,
        seed: int = 0, sbx: bool = True, log: Any = print, warmup: int = 1000, update_probe: int = 500) -> dict[str, Any]:
    """Measure the grid (and sbx), write ``rl_throughput.json`` and ``report.md`` / ``report.html``."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for n_envs, ratio in grid:
        r = measure_sb3(variant, n_envs, ratio, steps=steps, seed=seed, update_probe=update_probe, warmup=warmup)
        log(f"  {variant} n_envs={n_envs} updates/env step={ratio:g}: {r['env_steps_per_s']:.0f} env steps/s, "
            f"{r['updates_per_s']:.0f} updates/s (train() alone {r['update_only_per_s']:.0f}/s)")
        rows.append(r)
    pair = measure_sbx_pair(steps=steps, seed=seed) if sbx else {"installed": None, "note": "not requested"}
    if pair.get("installed"):
        log(f"  sbx TD3 {pair['sbx']['update_only_per_s']:.0f} updates/s vs SB3 TD3 {pair['sb3']['update_only_per_s']:.0f}"
            f" (×{pair['update_speedup']:.2f}); learning {pair['learn_speedup']:.2f}× the env steps/s")
    else:
        log(f"  sbx: {pair.get('note')}")
    base = rows[0]["env_steps_per_s"]
    for r in rows:
        r["env_steps_speedup"] = r["env_steps_per_s"] / base
    data = {"variant": variant, "steps": steps, "warmup": warmup, "seed": seed, "grid": rows, "sbx": pair}
    write_json_atomic(out / "rl_throughput.json", data)
    _report(data, out)
    return data


def _report(data: dict[str, Any], out: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from visuomotor.reporting import Heading, Image, Para, Table, render_html, render_markdown

    rows = data["grid"]
    (out / "figures").mkdir(exist_ok=True)
    fig, ax = plt.subplots(figsize=(7, 3.5))
    labels = [f"{r['n_envs']} env, {r['updates_per_env_step']:g}" for r in rows]
    x = np.arange(len(rows))
    ax.bar(x - 0.2, [r["env_steps_per_s"] for r in rows], 0.4, label="env steps/s")
    ax.bar(x + 0.2, [r["updates_per_s"] for r in rows], 0.4, label="updates/s")
    ax.set_xticks(x, labels, fontsize=8)
    ax.set_xlabel("n_envs, gradient steps per env step")
    ax.legend()
    ax.grid(alpha=0.3, axis="y")
    fig.tight_layout()
    fig.savefig(out / "figures" / "throughput.png", dpi=110)
    plt.close(fig)
    table = Table(["n_envs", "updates / env step", "env steps/s", "updates/s", "train() alone (updates/s)",
                   "env steps/s vs first row"],
                  [[str(r["n_envs"]), f"{r['updates_per_env_step']:g}", f"{r['env_steps_per_s']:.0f}",
                    f"{r['updates_per_s']:.0f}", f"{r['update_only_per_s']:.0f}", f"{r['env_steps_speedup']:.2f}×"]
                   for r in rows], f"AORLD-{data['variant'].upper()}, {data['steps']} learning steps after a "
                                   f"{data['warmup']}-step warm-up, one process, one torch thread.")
    pair = data["sbx"]
    if pair.get("installed"):
        sbx_text = (f"sbx {pair['version']} TD3: {pair['sbx']['update_only_per_s']:.0f} updates/s against SB3 TD3's "
                    f"{pair['sb3']['update_only_per_s']:.0f} (×{pair['update_speedup']:.2f}) in the same process "
                    f"and network; while learning, ×{pair['learn_speedup']:.2f} the environment steps per second.")
    else:
        sbx_text = f"sbx: {pair.get('note')}."
    blocks = [Heading("AORLD training throughput", 1),
              Para("Rates are wall-time rates on this machine; compare rows of the same run only."), table,
              Image("figures/throughput.png", "Environment steps and gradient updates per second."),
              Heading("Alternative backend"), Para(sbx_text)]
    write_text_atomic(out / "report.md", render_markdown(blocks))
    write_text_atomic(out / "report.html", render_html(blocks, "AORLD training throughput"))
