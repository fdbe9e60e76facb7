r"""Joint velocity and position limit enforcement, so no command exceeds a robot's limits.

Enforcement (always on):

1. :func:`scale_joint_velocity` divides the whole ``q̇`` by ``max_i |q̇_i|/q̇_max,i`` when that exceeds 1
   (direction preserved, like the twist saturation).
2. :func:`enforce_joint_limits` then clamps each joint so that one step ``q + q̇·dt`` stays inside
   ``[q_min + margin, q_max − margin]`` (a joint already at its bound can only move back inside).

Avoidance (optional secondary task, :func:`joint_limit_avoidance`): the gradient of a cost that is zero in the
middle of each range and grows quadratically inside an activation band of width ``ρ·Δq`` at either end
(gradient projection, Liégeois 1977, with an activation band as in Marey & Chaumette 2010),

.. math::
    H(q) = \sum_i \Big(\frac{\max(0,\, q_{l,i} - q_i) + \max(0,\, q_i - q_{u,i})}{ρ Δq_i}\Big)^2,\quad
    q_{l} = q_{min} + ρΔq,\; q_{u} = q_{max} − ρΔq,

and the secondary velocity ``−∂H/∂q`` is projected into the null space of the primary task like the
manipulability gradient.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from visuomotor._jit import jit

FloatArray = NDArray[np.float64]


@jit
def _scale(qd: FloatArray, qd_max: FloatArray) -> tuple[FloatArray, float]:
    ratio = 0.0
    for i in range(qd.shape[0]):
        ratio = max(ratio, abs(qd[i]) / qd_max[i])
    if ratio > 1.0:
        return qd / ratio, ratio
    return qd.copy(), 1.0


@jit
def _enforce(
    q: FloatArray, qd: FloatArray, dt: float, q_min: FloatArray, q_max: FloatArray, margin: float
) -> tuple[FloatArray, NDArray[np.bool_]]:
    out = qd.copy()
    clamped = np.zeros(qd.shape[0], dtype=np.bool_)
    for i in range(qd.shape[0]):
        lo = min((q_min[i] + margin - q[i]) / dt, 0.0)  # a joint outside the band may always move back
        hi = max((q_max[i] - margin - q[i]) / dt, 0.0)
        if out[i] < lo:
            out[i], clamped[i] = lo, True
        elif out[i] > hi:
            out[i], clamped[i] = hi, True
    return out, clamped


def scale_joint_velocity(qd: FloatArray, qd_max: FloatArray) -> tuple[FloatArray, float]:
    """Uniformly scale ``qd`` into ``|qd_i| ≤ qd_max_i``; returns ``(qd, scale ≥ 1)``."""
    out, ratio = _scale(np.asarray(qd, dtype=float), np.asarray(qd_max, dtype=float))
    return out, float(ratio)


def enforce_joint_limits(
    q: FloatArray, qd: FloatArray, dt: float, q_min: FloatArray, q_max: FloatArray, margin: float = 0.0
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """Clamp ``qd`` so that ``q + qd·dt ∈ [q_min + margin, q_max − margin]``; returns ``(qd, clamped mask)``."""
    return _enforce(np.asarray(q, dtype=float), np.asarray(qd, dtype=float), float(dt),
                    np.asarray(q_min, dtype=float), np.asarray(q_max, dtype=float), float(margin))


def joint_limit_avoidance(q: FloatArray, q_min: FloatArray, q_max: FloatArray, band: float = 0.1) -> FloatArray:
    """``−∂H/∂q`` of the activation-band cost above (rad⁻¹ units; 0 away from the limits, smooth at the band)."""
    if not 0.0 < band < 0.5:
        raise ValueError(f"joint-limit avoidance band must be within (0, 0.5) of the range, got {band}")
    width = band * (q_max - q_min)
    lower = np.maximum(0.0, q_min + width - q)
    upper = np.maximum(0.0, q - (q_max - width))
    return 2.0 * (lower - upper) / (width * width)
