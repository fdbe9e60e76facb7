r"""Position-based visual servoing (PBVS), thesis eqs. 2.3–2.5 with the θu sign of deviation A2.

Features ``s = (c*t_c, θu(c*Rc))`` from the estimated pose, desired value 0, so ``e_p = s``:

.. math::
    L_P = \begin{bmatrix} {}^{c^*}R_c & 0 \\ 0 & L_ω \end{bmatrix},\qquad
    v_c = -λ L_P^{-1} e_p = -λ\,({}^{c^*}R_c^{\top}\,{}^{c^*}t_c,\; θu)

(``L_ω θu = θu``). The camera follows a straight line in the desired frame; the image features are not
controlled and may leave the field of view. ``translation="cMcd"`` uses ``s = c t_c*`` instead (straight line of
the target in the camera frame).
"""

from __future__ import annotations

from typing import Literal

import numpy as np

from visuomotor._jit import jit
from visuomotor.features import L_omega, translation_interaction
from visuomotor.features.thetau import _L_omega
from visuomotor.servo.base import ControlLaw, FloatArray, Measurement
from visuomotor.spatial import inverse, thetau_from_rotation
from visuomotor.spatial.transforms import _thetau


def pose_error(cdMc: FloatArray) -> FloatArray:
    """``e_p = (c*t_c, θu(c*Rc))`` (m, rad)."""
    return np.concatenate([cdMc[:3, 3], thetau_from_rotation(cdMc[:3, :3])])


def pose_interaction(cdMc: FloatArray, thetau: FloatArray) -> FloatArray:
    """``L_P = blockdiag(c*Rc, L_ω)`` (6×6) for ``e_p = (c*t_c, θu(c*Rc))``."""
    L = np.zeros((6, 6))
    L[:3, :3] = cdMc[:3, :3]
    L[3:, 3:] = L_omega(thetau)
    return L


@jit
def _pbvs_direction(cdMc: FloatArray) -> FloatArray:
    """``L_P⁻¹ e_p`` for ``e_p = (c*t_c, θu(c*Rc))`` and ``L_P = blockdiag(c*Rc, L_ω)`` (the PBVS direction)."""
    R = cdMc[:3, :3].copy()
    w = _thetau(R)
    e_p = np.empty(6)
    e_p[:3] = cdMc[:3, 3]
    e_p[3:] = w
    L = np.zeros((6, 6))
    L[:3, :3] = R
    L[3:, 3:] = _L_omega(w)
    return np.linalg.solve(L, e_p)


class PBVS(ControlLaw):
    """PBVS on ``(c*t_c, θu)`` (default) or ``(c t_c*, θu)``."""

    needs_pose = True

    def __init__(self, translation: Literal["cdMc", "cMcd"] = "cdMc") -> None:
        if translation not in ("cdMc", "cMcd"):
            raise ValueError(f"translation must be 'cdMc' or 'cMcd', got {translation!r}")
        self.translation = translation
        self.name = "pbvs" if translation == "cdMc" else "pbvs_cMcd"

    def error(self, m: Measurement) -> FloatArray:
        cdMc = m.cdMc()
        if self.translation == "cdMc":
            return pose_error(cdMc)
        return np.concatenate([inverse(cdMc)[:3, 3], thetau_from_rotation(cdMc[:3, :3])])

    def direction(self, m: Measurement, e: FloatArray) -> FloatArray:
        cdMc = m.cdMc()
        if self.translation == "cdMc":
            return _pbvs_direction(np.ascontiguousarray(cdMc, dtype=float))
        else:
            L = np.vstack([translation_interaction(inverse(cdMc), "cMcd"), np.zeros((3, 6))])
            L[3:, 3:] = L_omega(e[3:])
        return np.linalg.solve(L, e)
