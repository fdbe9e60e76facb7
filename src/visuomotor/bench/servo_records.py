"""The records of ``visuomotor bench servo`` as the runner writes them and the report reads them back.

* :data:`RECORD_KEYS` — the fields of a run's summary that a record keeps (beside its id, suite, scenario, method,
  seed and the case's tags).
* :func:`summarize_records` — one row per suite × scenario × method (success rate with its Wilson 95 % interval,
  metric statistics), the ``summary`` of ``results.json``.
* :func:`save_trace` / :func:`load_trace` — the per-run traces the figures need, ``DIR/traces/<id>.npz``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Iterable

import numpy as np

from visuomotor.bench.stats import describe, wilson_interval
from visuomotor.io import load_npz, save_npz_atomic

RECORD_KEYS = [
    "status", "success", "converged", "iterations", "final_error", "final_pixel_error", "final_position_error_m",
    "final_orientation_error_deg", "rmse_image", "rmse_image_px", "feature_error_range", "rmse_position_m",
    "rmse_orientation_deg", "camera_path_m", "max_retreat_m", "min_depth_m", "manipulability_mean",
    "manipulability_min", "manipulability_max", "null_space_leakage_max", "fov_fraction", "joint_limit_violations",
    "clamped_steps", "velocity_scaled_steps", "lost_steps", "guard_flipped", "step_time_us", "time_s",
    "render_ms", "detect_ms", "detection_rate",
]


def trace_path(out: Path, case_id: str) -> Path:
    """Where the trace of run ``case_id`` lives under the benchmark folder ``out``."""
    return Path(out) / "traces" / (case_id.replace("/", "__") + ".npz")


def save_trace(out: Path, case_id: str, trace: dict[str, np.ndarray]) -> None:
    """Write the trace of run ``case_id`` atomically."""
    save_npz_atomic(trace_path(out, case_id), trace)


def load_trace(out: Path, case_id: str) -> dict[str, np.ndarray] | None:
    """The trace of run ``case_id``, or ``None`` when it was not kept."""
    return load_npz(trace_path(out, case_id))


def summarize_records(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    """One row per suite × scenario × method: success rate with Wilson 95 % CI and metric statistics."""
    groups: dict[tuple[str, str, str], list[dict[str, Any]]] = {}
    for r in records:
        groups.setdefault((r["suite"], r["scenario"], r["method"]), []).append(r)
    rows = []
    for (suite, scen, method), rs in sorted(groups.items()):
        k = sum(bool(r.get("success")) for r in rs)
        lo, hi = wilson_interval(k, len(rs))
        ok = [r for r in rs if r.get("success")]
        row: dict[str, Any] = {
            "suite": suite, "scenario": scen, "method": method, "n": len(rs), "successes": k,
            "success_rate": k / len(rs), "success_ci95": [lo, hi],
            "statuses": {s: sum(r.get("status") == s for r in rs) for s in sorted({str(r.get("status")) for r in rs})},
        }
        for key in ("iterations", "rmse_image", "rmse_position_m", "rmse_orientation_deg", "camera_path_m",
                    "max_retreat_m", "manipulability_mean", "manipulability_min", "final_position_error_m",
                    "final_orientation_error_deg", "fov_fraction", "step_time_us"):
            row[key] = describe(r.get(key) for r in (ok if key.startswith("final") or key == "iterations" else rs))
        lows = [r["feature_error_range"][0] for r in rs if r.get("feature_error_range") and r["feature_error_range"][0] is not None]
        highs = [r["feature_error_range"][1] for r in rs if r.get("feature_error_range") and r["feature_error_range"][1] is not None]
        row["feature_error_range"] = [float(np.mean(lows)) if lows else None, float(np.mean(highs)) if highs else None]
        row["joint_limit_violations"] = int(sum(r.get("joint_limit_violations") or 0 for r in rs))
        rows.append(row)
    return rows
