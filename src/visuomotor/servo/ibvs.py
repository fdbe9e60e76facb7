r"""Image-based visual servoing (IBVS) on point features, thesis eq. 2.2 in ViSP sign convention.

.. math:: e = s - s^*, \qquad v_c = -λ\,\hat L^+ e

with ``L̂`` the interaction matrix (:func:`~visuomotor.features.point_interaction`) evaluated, like ViSP's
``vpServoIteractionMatrixType``, at

* ``"current"``: the current features and depth estimates ``L(s, Z)`` (exponential decrease of ``e``; the camera
  retreats for large rolls about the optical axis and, at exactly 180°, translates backward forever);
* ``"desired"``: ``L(s*, Z*)`` (the ViSP default; the camera advances and may cross the target plane);
* ``"mean"``: ``(L(s, Z) + L(s*, Z*))/2`` (Malis' ESM-like compromise; rank 4 at exactly 180°).
"""

from __future__ import annotations

from typing import Literal


import numpy as np

from visuomotor._jit import jit
from visuomotor.features import point_interaction
from visuomotor.features.point import _point_interaction
from visuomotor.servo.base import ControlLaw, FloatArray, Measurement, _pinv, pinv

Interaction = Literal["current", "desired", "mean"]
INTERACTIONS: tuple[str, ...] = ("current", "desired", "mean")


def interaction_matrix(m: Measurement, interaction: Interaction) -> FloatArray:
    """Point interaction matrix ``(2N, 6)`` of the requested type for measurement ``m``."""
    if interaction == "current":
        return point_interaction(m.s, m.Z)
    if interaction == "desired":
        return point_interaction(m.s_star, m.Z_star)
    if interaction == "mean":
        return 0.5 * (point_interaction(m.s, m.Z) + point_interaction(m.s_star, m.Z_star))
    raise ValueError(f"interaction must be one of {INTERACTIONS}, got {interaction!r}")


@jit
def _current_direction(s: FloatArray, Z: FloatArray, e: FloatArray, threshold: float) -> FloatArray:
    """``L(s, Z)⁺ e`` with the current point interaction matrix (the IBVS direction)."""
    return _pinv(_point_interaction(s, Z), threshold) @ e


class IBVS(ControlLaw):
    """Point-feature IBVS. ``pinv_threshold`` is relative to the largest singular value (ViSP: 1e-6)."""

    needs_pose = False

    def __init__(self, interaction: Interaction = "current", pinv_threshold: float = 1e-6) -> None:
        if interaction not in INTERACTIONS:
            raise ValueError(f"interaction must be one of {INTERACTIONS}, got {interaction!r}")
        self.interaction = interaction
        self.pinv_threshold = pinv_threshold
        self.name = f"ibvs_{interaction}"
        self._cache_key: bytes | None = None
        self._cache_Lp: FloatArray | None = None

    def error(self, m: Measurement) -> FloatArray:
        return m.image_error()

    def direction(self, m: Measurement, e: FloatArray) -> FloatArray:
        if self.interaction == "desired":  # constant while the goal is: cache its pseudo-inverse
            key = m.s_star.tobytes() + m.Z_star.tobytes()
            if key != self._cache_key:
                self._cache_Lp = pinv(interaction_matrix(m, "desired"), self.pinv_threshold)
                self._cache_key = key
            assert self._cache_Lp is not None
            return self._cache_Lp @ e
        if self.interaction == "current":
            return _current_direction(np.ascontiguousarray(m.s, dtype=float), np.ascontiguousarray(m.Z, dtype=float),
                                      np.ascontiguousarray(e, dtype=float), float(self.pinv_threshold))
        return pinv(interaction_matrix(m, self.interaction), self.pinv_threshold) @ e
