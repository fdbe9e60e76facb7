r"""Joint velocity and position limit enforcement, so no command exceeds a robot's limits.

1. :func:`scale_joint_velocity` divides the whole ``q̇`` by ``max_i |q̇_i|/q̇_max,i`` when that exceeds 1
   (direction preserved, like the twist saturation).
2. :func:`enforce_joint_limits` then clamps each joint so that one step ``q + q̇·dt`` stays inside
   ``[q_min + margin, q_max − margin]`` (a joint already at its bound can only move back inside).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]


def scale_joint_velocity(qd: FloatArray, qd_max: FloatArray) -> tuple[FloatArray, float]:
    """Uniformly scale ``qd`` into ``|qd_i| ≤ qd_max_i``; returns ``(qd, scale ≥ 1)``."""
    ratio = float(np.max(np.abs(qd) / qd_max))
    if ratio > 1.0:
        return qd / ratio, ratio
    return qd, 1.0


def enforce_joint_limits(
    q: FloatArray, qd: FloatArray, dt: float, q_min: FloatArray, q_max: FloatArray, margin: float = 0.0
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Clamp ``qd`` so that ``q + qd·dt ∈ [q_min + margin, q_max − margin]``; returns ``(qd, clamped mask)``."""
    lo = (q_min + margin - q) / dt
    hi = (q_max - margin - q) / dt
    lo = np.minimum(lo, 0.0)  # a joint outside the band may always move back towards it
    hi = np.maximum(hi, 0.0)
    out = np.clip(qd, lo, hi)
    return out, out != qd
