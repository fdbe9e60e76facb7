r"""Partitioned IBVS of Corke & Hutchinson (2001): ``v_z`` and ``ω_z`` decoupled from the image Jacobian.

Two scalar image features drive the decoupled axes: ``σ = √area`` of the feature polygon (for ``v_z``,
``σ ∝ 1/Z``) and the angle ``θ`` of the segment from point 1 to point 2 (for ``ω_z``). With ``v = −λ d``:

.. math::
    d_{v_z} = \bar Z \ln(σ/σ^*), \qquad d_{ω_z} = -\operatorname{wrap}(θ - θ^*)

(``d ln σ/dt = v_z/Z`` and ``θ̇ = −ω_z``), and the remaining four axes use the other columns of the point
interaction matrix, ``d_{xy} = L_{xy}^+ (e − L_z d_z)`` with ``L_xy`` = columns (v_x, v_y, ω_x, ω_y) and ``L_z``
= columns (v_z, ω_z). This solves the 180° roll by rotating about the optical axis without retreat.
"""

from __future__ import annotations

import numpy as np

from visuomotor.servo.base import ControlLaw, FloatArray, Measurement, pinv
from visuomotor.servo.ibvs import Interaction, interaction_matrix


def polygon_area(xy: FloatArray) -> float:
    """Absolute area of the polygon with vertices ``xy`` (N, 2) in order (shoelace formula)."""
    x, y = xy[:, 0], xy[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))


class PartitionedIBVS(ControlLaw):
    """Corke–Hutchinson XY/Z-partitioned IBVS (an extra baseline beside IBVS/PBVS/HVS/HDVS)."""

    name = "partitioned"
    needs_pose = False

    def __init__(self, interaction: Interaction = "current", pinv_threshold: float = 1e-6) -> None:
        self.interaction = interaction
        self.pinv_threshold = pinv_threshold

    def error(self, m: Measurement) -> FloatArray:
        return m.image_error()

    def direction(self, m: Measurement, e: FloatArray) -> FloatArray:
        sigma = np.sqrt(polygon_area(m.s))
        sigma_star = np.sqrt(polygon_area(m.s_star))
        d = np.zeros(6)
        if sigma > 0.0 and sigma_star > 0.0:
            d[2] = float(np.mean(m.Z)) * np.log(sigma / sigma_star)
        seg, seg_star = m.s[1] - m.s[0], m.s_star[1] - m.s_star[0]
        dtheta = np.arctan2(seg[1], seg[0]) - np.arctan2(seg_star[1], seg_star[0])
        d[5] = -float(np.arctan2(np.sin(dtheta), np.cos(dtheta)))
        L = interaction_matrix(m, self.interaction)
        free, fixed = [0, 1, 3, 4], [2, 5]
        d[free] = pinv(L[:, free], self.pinv_threshold) @ (e - L[:, fixed] @ d[fixed])
        return d
