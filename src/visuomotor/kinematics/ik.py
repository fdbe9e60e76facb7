r"""Numerical inverse kinematics by damped least squares, within joint limits.

Iterates ``q ← clip(q + J_e^{†λ} e, limits)`` with the flange-frame pose error
``e = (ᶠt_f*, θu(ᶠR_f*))`` (the twist, in the flange frame, that moves the flange onto the target in one unit of
time). Used to check that a benchmark goal is reachable before running a servo towards it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from visuomotor.kinematics.dls import damped_pinv
from visuomotor.spatial import inverse, thetau_from_rotation

FloatArray = NDArray[np.float64]


@dataclass
class IKResult:
    q: FloatArray
    success: bool
    position_error_m: float
    orientation_error_rad: float
    iterations: int


def solve_ik(
    robot: object, wMf_target: FloatArray, q0: FloatArray, *, damping: float = 0.05, max_iterations: int = 500,
    tol_position: float = 1e-5, tol_orientation: float = 1e-4, step: float = 0.5, limit_margin: float = 0.0,
) -> IKResult:
    """Flange pose ``wMf_target`` from start ``q0``; ``success`` if both tolerances are met inside the limits."""
    q = np.array(q0, dtype=float)
    lo = robot.q_min + limit_margin  # type: ignore[attr-defined]
    hi = robot.q_max - limit_margin  # type: ignore[attr-defined]
    pe = oe = np.inf
    k = 0
    for k in range(1, max_iterations + 1):
        ks = robot.kinematics(q)  # type: ignore[attr-defined]
        fMt = inverse(ks.wMf) @ wMf_target
        e = np.concatenate([fMt[:3, 3], thetau_from_rotation(fMt[:3, :3])])
        pe, oe = float(np.linalg.norm(e[:3])), float(np.linalg.norm(e[3:]))
        if pe < tol_position and oe < tol_orientation:
            break
        q = np.clip(q + step * (damped_pinv(ks.J_flange, damping) @ e), lo, hi)
    return IKResult(q=q, success=bool(pe < tol_position and oe < tol_orientation), position_error_m=pe,
                    orientation_error_rad=oe, iterations=k)
