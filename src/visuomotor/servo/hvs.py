r"""Classical 2.5-D hybrid visual servoing (Malis, Chaumette & Boudet 1999), thesis eqs. 2.6–2.11.

Features of one reference point (the target centre) plus the rotation:
``e = (x − x*, y − y*, log(Z/Z*), θu(c*Rc))``. In ViSP sign convention (deviation A1)

.. math::
    L = \begin{bmatrix} L_v & L_{vω} \\ 0 & L_ω \end{bmatrix},\quad
    L_v = \frac{1}{Z}\begin{bmatrix} -1 & 0 & x \\ 0 & -1 & y \\ 0 & 0 & -1 \end{bmatrix},\quad
    L_{vω} = \begin{bmatrix} xy & -(1+x^2) & y \\ 1+y^2 & -xy & -x \\ -y & x & 0 \end{bmatrix}

and ``v_c = −λ L^{-1} e``, i.e. ``ω = −λθu`` and ``v = −λ L_v^{-1}(e_v − L_{vω} θu)`` (eqs. 2.10–2.11). The
thesis obtains ``Z/Z*`` and ``c*Rc`` by homography decomposition; here they come from the same pose estimate as
PBVS/HDVS (for a planar target the homography and the pose carry the same information), and ``Z`` is the
estimated depth of the reference point.
"""

from __future__ import annotations

import numpy as np

from visuomotor.features import L_omega
from visuomotor.servo.base import ControlLaw, FeaturesUnavailable, FloatArray, Measurement
from visuomotor.spatial import thetau_from_rotation


class HVS(ControlLaw):
    """2.5-D VS with the reference point at ``reference_point`` in the object frame (default: model centroid)."""

    name = "hvs"
    needs_pose = True

    def __init__(self, reference_point: FloatArray | None = None) -> None:
        self.reference_point = None if reference_point is None else np.asarray(reference_point, dtype=float)

    def _reference(self, m: Measurement) -> FloatArray:
        if self.reference_point is not None:
            return self.reference_point
        if m.points_o is None:
            raise FeaturesUnavailable("hvs needs the object model points (or an explicit reference_point)")
        return m.points_o.mean(axis=0)

    def _state(self, m: Measurement) -> tuple[FloatArray, FloatArray, FloatArray]:
        if m.cMo is None or m.cdMo is None:
            raise FeaturesUnavailable("hvs needs the pose estimate cMo and the desired pose cdMo")
        P = self._reference(m)
        Pc = m.cMo[:3, :3] @ P + m.cMo[:3, 3]
        Pd = m.cdMo[:3, :3] @ P + m.cdMo[:3, 3]
        if Pc[2] <= 0.0 or Pd[2] <= 0.0:
            raise FeaturesUnavailable("hvs reference point must be in front of the camera (Z > 0)")
        return Pc, Pd, m.cdMc()

    def error(self, m: Measurement) -> FloatArray:
        Pc, Pd, cdMc = self._state(m)
        return np.array(
            [
                Pc[0] / Pc[2] - Pd[0] / Pd[2],
                Pc[1] / Pc[2] - Pd[1] / Pd[2],
                np.log(Pc[2] / Pd[2]),
                *thetau_from_rotation(cdMc[:3, :3]),
            ]
        )

    def direction(self, m: Measurement, e: FloatArray) -> FloatArray:
        Pc, _, _ = self._state(m)
        Z = Pc[2]
        x, y = Pc[0] / Z, Pc[1] / Z
        L = np.zeros((6, 6))
        L[:3, :3] = np.array([[-1.0, 0.0, x], [0.0, -1.0, y], [0.0, 0.0, -1.0]]) / Z
        L[:3, 3:] = np.array([[x * y, -(1.0 + x * x), y], [1.0 + y * y, -x * y, -x], [-y, x, 0.0]])
        L[3:, 3:] = L_omega(e[3:])
        return np.linalg.solve(L, e)
