r"""Run metrics (thesis Tables 2.1–2.3 and the metric definitions below, ours where the thesis
gives none).

* ``rmse_image``: RMS over iterations and components of the controller-visible error ``s − s*`` (normalized
  coordinates); ``rmse_image_px`` / ``final_pixel_error``: RMS over components of the noise-free true pixel
  error against the teach image (over the run / at the end);
* ``feature_error_range``: ``[min, max]`` of the error components (normalized);
* ``rmse_position_m`` / ``rmse_orientation_deg``: RMS over iterations of the true ``‖c*t_c‖`` and of the angle of
  ``c*Rc`` (true camera against the true desired camera pose ``wMo·(c*Mo)⁻¹``);
* ``final_position_error_m`` / ``final_orientation_deg`` / ``final_pixel_error``: the same at the end;
* ``camera_path_m``: length of the true camera path; ``max_retreat_m``: how far the target centre (centroid of
  the model points) got beyond both its initial and desired depth along the optical axis;
* ``manipulability_mean`` / ``manipulability_min`` (robot runs), ``fov_fraction`` (steps with all features in
  the image), ``joint_limit_violations`` (steps with a joint beyond a position or velocity limit; expect 0),
  ``step_time_us`` (mean controller time per step: pose estimation + law + joint mapping).
"""

from __future__ import annotations

from typing import Any, Protocol

import numpy as np

from visuomotor.sim.result import RunResult
from visuomotor.sim.scenario import Scenario
from visuomotor.sim.target import TargetMotion


class RunSetup(Protocol):
    """What :func:`summarize` reads from the simulation that produced a run (a :class:`~visuomotor.sim.loop.Simulation`)."""

    sc: Scenario
    cdMo: np.ndarray  # (4, 4) desired target pose in the camera frame
    points: np.ndarray  # (N, 3) model points in the target frame
    target: TargetMotion


def _rms(x: np.ndarray) -> float:
    x = x[np.isfinite(x)]
    return float(np.sqrt(np.mean(x * x))) if x.size else float("nan")


def summarize(result: RunResult, sim: RunSetup, **extra: Any) -> dict[str, Any]:
    """Summary dictionary of a finished run (``run.json["summary"]`` and one bench record)."""
    sc = sim.sc
    n = result.wMc.shape[0]
    evaluated = result.evaluated if result.evaluated is not None else np.ones(n, dtype=bool)
    goal = result.goal_cdMo if result.goal_cdMo is not None else sim.cdMo
    # true c*Mc = c*Mo·(cMo)⁻¹ with the recorded true cMo (also right for a moving target)
    R, t = result.cMo[:, :3, :3], result.cMo[:, :3, 3]
    Rd, td = goal[:3, :3], goal[:3, 3]
    pos = td[None, :] - np.einsum("ij,klj,kl->ki", Rd, R, t)  # c*t_c = t* − R* Rᵀ t
    pos_err = np.linalg.norm(pos, axis=1)
    cos_angle = 0.5 * (np.einsum("ij,kij->k", Rd, R) - 1.0)  # tr(R* Rᵀ) = Σ R*_ij R_ij
    rot_err = np.rad2deg(np.arccos(np.clip(cos_angle, -1.0, 1.0)))
    err = result.error
    finite = np.isfinite(err).all(axis=1)
    true_px = result.true_pixels if result.true_pixels is not None else result.pixels
    pix_err = (true_px - result.desired_pixels[None]).reshape(n, -1)  # noise-free, per component
    path = float(np.sum(np.linalg.norm(np.diff(result.wMc[:, :3, 3], axis=0), axis=1))) if n > 1 else 0.0
    centre = sim.points.mean(axis=0)
    depth = np.einsum("kj,j->k", result.cMo[:, 2, :3], centre) + result.cMo[:, 2, 3]  # target centre depth
    z_goal = float(goal[2, :3] @ centre + goal[2, 3])
    status = extra.pop("status")
    iterations = int(extra.pop("iterations"))
    last_finite = np.where(finite)[0]
    final_e = err[last_finite[-1]] if last_finite.size else np.full(err.shape[1], np.nan)
    final_px = pix_err[-1] if evaluated[-1] else pix_err[max(0, n - 2)]
    step_times = result.step_time_us[np.isfinite(result.step_time_us)]
    summary: dict[str, Any] = {
        "method": sc.method if sc.method != "ibvs" else f"ibvs_{sc.interaction}",
        "status": status,
        "converged": status == "converged",
        "success": status in ("converged", "tracked"),
        "iterations": iterations,
        "final_error": float(final_e @ final_e),
        "final_pixel_error": _rms(final_px),
        "final_position_error_m": float(pos_err[-1]),
        "final_orientation_error_deg": float(rot_err[-1]),
        "rmse_image": _rms(err),
        "rmse_image_px": _rms(pix_err[evaluated]),
        "feature_error_range": [float(np.nanmin(err)), float(np.nanmax(err))] if finite.any() else [None, None],
        "rmse_position_m": _rms(pos_err),
        "rmse_orientation_deg": _rms(rot_err),
        "camera_path_m": path,
        "max_retreat_m": float(max(0.0, np.max(depth) - max(depth[0], z_goal))),
        "min_depth_m": float(np.min(depth)),
        "fov_fraction": float(np.mean(result.visible[evaluated])) if evaluated.any() else 0.0,
        "step_time_us": float(np.mean(step_times)) if step_times.size else None,
        "time_s": iterations * sc.dt,
    }
    if sim.target.moving:
        half = err[n // 2:]
        summary["tracking_rmse_image"] = _rms(half)  # second half of the run, after the initial transient
    if result.manipulability is not None:
        w = result.manipulability
        summary.update(
            {
                "manipulability_mean": float(np.mean(w)),
                "manipulability_min": float(np.min(w)),
                "manipulability_max": float(np.max(w)),
                "null_space_leakage_max": float(np.max(result.leakage)) if result.leakage is not None else 0.0,
            }
        )
    else:
        summary.update({"manipulability_mean": None, "manipulability_min": None, "joint_limit_violations": 0})
    summary.update(extra)
    return summary
