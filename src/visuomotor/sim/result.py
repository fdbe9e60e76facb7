"""The record of one servo run: per-iteration arrays and the summary (the ``run.json`` schema)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from visuomotor.sim.scenario import Scenario
from visuomotor.spatial import pose_to_vector

FloatArray = NDArray[np.float64]


@dataclass
class RunResult:
    """Per-iteration records (arrays of length ``iterations + 1``) and the run summary."""

    scenario: Scenario
    summary: dict[str, Any]
    error: FloatArray  # (T, 2N) controller-visible feature error s − s*
    error_sq: FloatArray  # (T,) Σ e²
    twist: FloatArray  # (T, 6) commanded camera twist (0 on the last record, where no command is computed)
    wMc: FloatArray  # (T, 4, 4) true camera pose
    cMo: FloatArray  # (T, 4, 4) true target pose in the camera frame
    pixels: FloatArray  # (T, N, 2) measured pixels (with noise)
    desired_pixels: FloatArray  # (N, 2) teach-image pixels (true camera at c*Mo)
    visible: NDArray[np.bool_]  # (T,)
    q: FloatArray | None = None  # (T, n) joints
    qd: FloatArray | None = None  # (T, n)
    manipulability: FloatArray | None = None  # (T,)
    leakage: FloatArray | None = None  # (T,)
    step_time_us: FloatArray = field(default_factory=lambda: np.zeros(0))  # (T,) NaN where no command
    true_pixels: FloatArray | None = None  # (T, N, 2) noise-free pixels of the true camera
    goal_cdMo: FloatArray | None = None  # the true goal used (the π-twin when the guard flipped it)
    evaluated: NDArray[np.bool_] | None = None  # (T,) records whose measurement was taken

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dictionary (the ``run.json`` schema)."""
        out: dict[str, Any] = {
            "scenario": self.scenario.model_dump(mode="json"),
            "summary": self.summary,
            "iterations": {
                "error": self.error,
                "error_sq": self.error_sq,
                "twist": self.twist,
                "camera_pose_wMc": np.array([pose_to_vector(T) for T in self.wMc]),
                "target_pose_cMo": np.array([pose_to_vector(T) for T in self.cMo]),
                "pixels": self.pixels,
                "visible": self.visible,
                "step_time_us": self.step_time_us,
            },
            "desired_pixels": self.desired_pixels,
        }
        if self.q is not None:
            out["iterations"].update(
                {"joints": self.q, "joint_velocities": self.qd, "manipulability": self.manipulability,
                 "null_space_leakage": self.leakage}
            )
        return out
