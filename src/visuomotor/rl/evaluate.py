r"""Evaluation of trained AORLD policies and the classical experts on the same starts (Table 3.2, Figs. 3.13–3.15).

Every method is rolled out deterministically from ``env.reset(seed=s)`` for the same seeds ``s``, so start pose,
target pose, miscalibration and pixel-noise level are identical across methods. Metrics per episode:

* ``rmse_2d_px`` — RMS over the episode of the true corner error (pixels, all 8 components); ``rmse_2d_norm`` the
  same in normalized image coordinates (pixels / focal length, the unit of Table 3.2);
* ``error_range_px`` — max − min of the corner-error components over the episode (pixels); ``error_min_norm`` /
  ``error_max_norm`` its ends in normalized coordinates (Table 3.2's "feature error range");
* ``position_rmse_m`` / ``orientation_rmse_rad`` — RMS over the episode of the camera's position / rotation
  (‖θu‖) error to the goal pose;
* ``final_position_error_m`` — camera distance to the goal pose at the end; ``camera_path_m`` — distance the
  camera travelled;
* ``manipulability_mean`` / ``_min`` / ``_max``;
* ``iterations`` — first step at which the RMS corner error is below ``converged_px`` (2 px), ``None`` if never;
* ``return`` — the episode return ("average reward" of the thesis is its mean over episodes);
* ``failure`` — ``True`` when the episode terminated (features lost, joint limit, low manipulability);
* ``termination`` — failure reason or ``""`` when the episode ran to the step limit.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Callable

import numpy as np

from visuomotor.envs.visual_servo import EXPERTS

Policy = Callable[[dict[str, np.ndarray], Any], np.ndarray]
METRICS = ("return", "rmse_2d_px", "rmse_2d_norm", "error_range_px", "error_min_norm", "error_max_norm",
           "position_rmse_m", "orientation_rmse_rad",
           "final_position_error_m", "camera_path_m", "manipulability_mean", "manipulability_min",
           "manipulability_max", "iterations")


def expert_policy(name: str) -> Policy:
    if name not in EXPERTS:
        raise ValueError(f"expert must be one of {EXPERTS}, got {name!r}")
    return lambda obs, env: env.unwrapped.expert_action(name)


def model_policy(model: Any, deploy: str = "bounded") -> Policy:
    """The deterministic policy of a trained model with the ``deploy`` action rule (``bounded`` or ``free``,
    :meth:`visuomotor.rl.aorld.AORLDTD3.deployed_predict`)."""
    if hasattr(model, "deployed_predict"):
        return lambda obs, env: model.deployed_predict(obs, deploy)
    return lambda obs, env: model.predict(obs, deterministic=True)[0]


def rollout(env: Any, policy: Policy, seed: int, converged_px: float = 2.0,
            options: dict[str, Any] | None = None) -> dict[str, Any]:
    """One deterministic episode from ``env.reset(seed=seed, options=options)``; the metrics above and traces."""
    obs, info = env.reset(seed=int(seed), options=options)
    base = env.unwrapped
    err, pos, rot, w, rew, cam = [], [], [], [], [], []
    uv_hist = []

    def record(info: dict[str, Any]) -> None:
        e = (base.uv_true - base.desired_pixels).ravel()
        err.append(e)
        pos.append(info["camera_position_error"])
        rot.append(info["camera_rotation_error"])
        w.append(info["manipulability"])
        cam.append((base.ks.wMf @ base.eMc)[:3, 3].copy())
        uv_hist.append(base.uv_true.copy())

    record(info)
    term_reason = ""
    while True:
        obs, r, terminated, truncated, info = env.step(policy(obs, env))
        rew.append(r)
        record(info)
        if terminated or truncated:
            term_reason = info.get("termination", "") if terminated else ""
            break
    E = np.array(err)
    rms_t = np.sqrt(np.mean(E**2, axis=1))
    below = np.nonzero(rms_t < converged_px)[0]
    path = np.sum(np.linalg.norm(np.diff(np.array(cam), axis=0), axis=1))
    En = E / np.tile([base.camera.px, base.camera.py], E.shape[1] // 2)
    return {
        "seed": int(seed), "return": float(np.sum(rew)), "steps": len(rew), "termination": term_reason,
        "failure": bool(term_reason),
        "rmse_2d_px": float(np.sqrt(np.mean(E**2))), "error_range_px": float(E.max() - E.min()),
        "rmse_2d_norm": float(np.sqrt(np.mean(En**2))), "error_min_norm": float(En.min()),
        "error_max_norm": float(En.max()),
        "position_rmse_m": float(np.sqrt(np.mean(np.square(pos)))),
        "orientation_rmse_rad": float(np.sqrt(np.mean(np.square(rot)))),
        "final_position_error_m": float(pos[-1]), "camera_path_m": float(path),
        "manipulability_mean": float(np.mean(w)), "manipulability_min": float(np.min(w)),
        "manipulability_max": float(np.max(w)),
        "iterations": int(below[0]) if below.size else None,
        "trace": {"rms_px": rms_t.tolist(), "manipulability": list(map(float, w)), "uv": np.array(uv_hist).tolist(),
                  "reward": list(map(float, rew))},
    }


def summarize(episodes: list[dict[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {"episodes": len(episodes),
                           "failures": sum(1 for e in episodes if e["termination"]),
                           "converged": sum(1 for e in episodes if e["iterations"] is not None)}
    for k in METRICS:
        vals = np.array([e[k] for e in episodes if e[k] is not None], dtype=float)
        out[k] = {"mean": float(vals.mean()) if vals.size else None, "std": float(vals.std()) if vals.size else None,
                  "n": int(vals.size)}
    return out


def load_run_policy(run_dir: str | Path, deploy: str | None = None) -> tuple[Policy, Any]:
    """(policy, env) of a training run folder (its config decides the env wrapper, e.g. residual); ``deploy``
    defaults to the run's own ``deploy`` setting."""
    from visuomotor.rl.aorld import AORLDTD3
    from visuomotor.rl.train import TrainConfig, make_env

    run_dir = Path(run_dir)
    cfg = TrainConfig(**json.loads((run_dir / "config.json").read_text()))
    env = make_env(cfg)
    model_path = run_dir / "model.zip"
    if not model_path.exists():
        model_path = run_dir / "checkpoints" / "model.zip"
    if not model_path.exists():
        raise FileNotFoundError(f"no model.zip in {run_dir} or its checkpoints/")
    model = AORLDTD3.load(model_path, device="cpu")
    return model_policy(model, deploy or cfg.deploy), env


def evaluate(methods: dict[str, tuple[Policy, Any]], seeds: list[int], keep_traces: int = 1) -> dict[str, Any]:
    """Roll every ``name → (policy, env)`` out on ``seeds``; ``keep_traces`` episodes keep their traces."""
    results: dict[str, Any] = {}
    for name, (policy, env) in methods.items():
        eps = [rollout(env, policy, s) for s in seeds]
        for i, e in enumerate(eps):
            if i >= keep_traces:
                e.pop("trace")
        results[name] = {"summary": summarize(eps), "episodes": eps}
    return results


def expert_methods(env_config: dict[str, Any] | None = None) -> dict[str, tuple[Policy, Any]]:
    import gymnasium as gym

    import visuomotor.envs  # noqa: F401

    out = {}
    for name in EXPERTS:
        env = gym.make("visuomotor/VisualServo-v0", config=dict(env_config or {}))
        out[name] = (expert_policy(name), env)
    return out
