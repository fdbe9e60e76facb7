r"""HDVS-NN: the learned HDVS law of thesis §2.3.3 (networks replace lines 7–17 of Algorithm 1).

``v_c = −λ · f(e)`` with ``f`` a LoLiMoT network (one tree per camera velocity, :mod:`visuomotor.learn.lolimot`)
trained on the analytic HDVS direction of a *calibrated* camera (:mod:`visuomotor.learn.hdvs_data`). The law
uses only the image error ``e = s − s*``: no pose estimate, no interaction matrix.

Limit (thesis §6.2.1): ``f`` is the HDVS law *for the desired configuration it was trained on* (desired
features ``s*`` of the tag seen by the calibrated camera). :meth:`HDVSNN.check_goal` refuses, with a clear
error, a task whose desired features differ from the training ones by more than ``goal_tolerance``
(normalized coordinates); the simulator calls it with the true desired features of the scenario, so a
miscalibrated controller may still run the network (that is the robustness the thesis claims).

A regression network is not exactly zero at ``e = 0``, so the raw law (the thesis') settles where ``f(e) = 0``,
off the goal. ``zero_at_goal=True`` (beyond the thesis) uses ``f(e) − f(0)``, which makes the goal an
equilibrium; both are benchmarked.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Sequence

import numpy as np

from visuomotor.learn.lolimot import LolimotRegressor
from visuomotor.servo.base import ControlLaw, FloatArray, Measurement


PREMISES = ("camera", "errors")


def fit_hdvs_model(data: dict[str, Any], max_models: int | Sequence[int] = 10, premise: str = "camera",
                   refit: str = "global", progress: Any = None, **kwargs: Any) -> LolimotRegressor:
    """Fit the six HDVS networks on a dataset of :func:`visuomotor.learn.hdvs_data.generate`.

    ``premise="errors"`` with ``refit="local"`` is the thesis' network (partition on the 8 raw errors, Nelles'
    local estimation). The default, ``premise="camera"`` (partition on ``L(s*)⁺ e``, see
    :func:`~visuomotor.learn.hdvs_data.camera_premise`) with ``refit="global"``, is ours: the same model class
    (local linear models in ``e`` with normalized Gaussian validities), split along the camera's degrees of
    freedom and with jointly estimated local models. The goal (``s_star``, ``Z_star``) is stored with the model.
    """
    from visuomotor.learn.hdvs_data import camera_premise

    if premise not in PREMISES:
        raise ValueError(f"premise must be one of {PREMISES}, got {premise!r}")
    meta = data["meta"]
    T = camera_premise(meta["s_star"], meta["Z_star"]) if premise == "camera" else None
    model = LolimotRegressor(max_models=max_models, refit=refit, premise_transform=T, **kwargs)
    model.fit(data["X_train"], data["y_train"], progress=progress, eval_set=(data["X_test"], data["y_test"]))
    model.metadata_ = {"s_star": meta["s_star"], "Z_star": meta["Z_star"], "data_config": meta["config"],
                       "targets": meta.get("targets"), "premise": premise}
    return model


class GoalMismatch(ValueError):
    """The scenario's desired features are not those the network was trained for."""


class HDVSNN(ControlLaw):
    """Learned HDVS. ``model`` is a fitted 6-output :class:`LolimotRegressor` or the path of a saved one."""

    name = "hdvs_nn"
    needs_pose = False

    def __init__(self, model: LolimotRegressor | str | Path, goal_tolerance: float = 2e-3,
                 zero_at_goal: bool = False) -> None:
        self.model = model if isinstance(model, LolimotRegressor) else LolimotRegressor.load(model)
        if getattr(self.model, "n_outputs_", None) != 6 or self.model.n_features_in_ != 8:
            raise ValueError("hdvs_nn needs a model with 8 inputs (feature errors) and 6 outputs (camera velocities)")
        meta = getattr(self.model, "metadata_", {}) or {}
        if "s_star" not in meta:
            raise ValueError("hdvs_nn model has no training desired features (metadata 's_star'); fit it with "
                             "`visuomotor lolimot fit`")
        self.s_star_train = np.asarray(meta["s_star"], dtype=float)
        if not 0.0 < goal_tolerance <= 1.0:
            raise ValueError(f"goal_tolerance must be within (0, 1] (normalized units), got {goal_tolerance}")
        self.goal_tolerance = goal_tolerance
        # the network's output at e = 0 is its steady-state bias; subtracting it makes the goal an equilibrium
        self.zero_at_goal = zero_at_goal
        self.bias = np.asarray(self.model.predict_one(np.zeros(8)), dtype=float) if zero_at_goal else np.zeros(6)
        self.name = "hdvs_nn_zeroed" if zero_at_goal else "hdvs_nn"

    def check_goal(self, s_star: FloatArray) -> None:
        """Raise :class:`GoalMismatch` if ``s_star`` (N, 2) differs from the training desired features."""
        s_star = np.asarray(s_star, dtype=float)
        if s_star.shape != self.s_star_train.shape:
            raise GoalMismatch(f"hdvs_nn was trained for {self.s_star_train.shape[0]} points, the task has {s_star.shape[0]}")
        dev = float(np.max(np.abs(s_star - self.s_star_train)))
        if dev > self.goal_tolerance:
            raise GoalMismatch(
                f"hdvs_nn was trained for other desired features (max deviation {dev:.4f} > tolerance "
                f"{self.goal_tolerance} in normalized coordinates); retrain it for this goal with "
                "`visuomotor lolimot generate --desired ...`"
            )

    def error(self, m: Measurement) -> FloatArray:
        return m.image_error()

    def direction(self, m: Measurement, e: FloatArray) -> FloatArray:
        return np.asarray(self.model.predict_one(e), dtype=float) - self.bias
