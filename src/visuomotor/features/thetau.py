r"""Rotation feature ``s = θu`` (ViSP ``vpFeatureThetaU``).

For ``θu`` of ``c*Rc`` (rotation from the desired to the current camera frame), with ω in the current frame:

.. math::
    L = [\,0_3 \;\; L_ω\,],\quad
    L_ω = I + \frac{θ}{2}[u]_× + \Big(1 - \frac{\operatorname{sinc} θ}{\operatorname{sinc}^2(θ/2)}\Big)[u]_×^2

Thesis eq. 2.5 prints ``−θ/2`` (deviation A2); the ``+`` sign is the one that matches finite differences for this
convention (see ``tests/test_features.py``). For ``θu`` of ``cRc*``: ``L = [0₃  −I + (θ/2)[u]× − (…)[u]×²]``.
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visuomotor._jit import jit

FloatArray = NDArray[np.float64]


@jit
def _L_omega(w: FloatArray) -> FloatArray:
    wx, wy, wz = w[0], w[1], w[2]
    theta2 = wx * wx + wy * wy + wz * wz
    if theta2 < 1e-12:
        c = 1.0 / 12.0
    else:
        theta = math.sqrt(theta2)
        half = 0.5 * theta
        sinc = math.sin(theta) / theta
        sinc_half = math.sin(half) / half
        c = (1.0 - sinc / (sinc_half * sinc_half)) / theta2
    # I + K/2 + c K², with K = [θu]× and K² = wwᵀ − θ² I
    L = np.empty((3, 3))
    L[0, 0] = 1.0 - c * (wy * wy + wz * wz)
    L[1, 1] = 1.0 - c * (wx * wx + wz * wz)
    L[2, 2] = 1.0 - c * (wx * wx + wy * wy)
    L[0, 1] = -0.5 * wz + c * wx * wy
    L[1, 0] = 0.5 * wz + c * wx * wy
    L[0, 2] = 0.5 * wy + c * wx * wz
    L[2, 0] = -0.5 * wy + c * wx * wz
    L[1, 2] = -0.5 * wx + c * wy * wz
    L[2, 1] = 0.5 * wx + c * wy * wz
    return L


def L_omega(thetau: ArrayLike) -> FloatArray:
    """``L_ω`` (3×3) of ``θu(c*Rc)``; smooth at θ = 0 (limit ``I + [θu]×/2 + [θu]×²/12``)."""
    return _L_omega(np.asarray(thetau, dtype=float))


def thetau_interaction(
    thetau: ArrayLike, convention: Literal["cdRc", "cRcd"] = "cdRc"
) -> FloatArray:
    """Interaction matrix ``(3, 6)`` of θu for ``convention`` ``"cdRc"`` (θu of c*Rc) or ``"cRcd"``."""
    L = np.zeros((3, 6))
    if convention == "cdRc":
        L[:, 3:] = L_omega(thetau)
    elif convention == "cRcd":
        # θu(cRc*) = −θu(c*Rc) expressed the same way; d/dt(−w) = −L_ω(w') ω with w' = −w.
        L[:, 3:] = -L_omega(-np.asarray(thetau, dtype=float))
    else:
        raise ValueError(f"thetau convention must be 'cdRc' or 'cRcd', got {convention!r}")
    return L
