r"""Null-space projectors for a secondary task and their leakage into the primary task (deviation A6).

Thesis eq. 2.24 writes ``q̇ = J^{†λ} ξ v + (I − J^{†λ}J) q̇₀``. With damping, ``I − J^{†λ}J`` is not a projector
onto the null space of ``J``: ``J(I − J^{†λ}J) q̇₀ ≠ 0``, so the secondary task moves the camera. The exact
projector ``P = I − J⁺J`` (undamped SVD pseudo-inverse) satisfies ``JP = 0``. :func:`leakage` measures
``‖J P q̇₀‖`` of whichever projector is used, so the deviation is a number in every run.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from visuomotor.kinematics.dls import damped_pinv

FloatArray = NDArray[np.float64]


def exact_projector(J: FloatArray, threshold: float = 1e-6) -> FloatArray:
    """``I − J⁺J`` with the SVD pseudo-inverse (singular values below ``threshold·σ_max`` dropped)."""
    _, sigma, Vt = np.linalg.svd(J, full_matrices=True)
    rank = int(np.sum(sigma > threshold * sigma[0]))
    V_range = Vt[:rank]
    return np.eye(J.shape[1]) - V_range.T @ V_range


def dls_projector(J: FloatArray, damping: float = 0.1) -> FloatArray:
    """The thesis' ``I − J^{†λ}J`` with ``J^{†λ} = Jᵀ(JJᵀ + λ²I)⁻¹`` (not an exact projector)."""
    return np.eye(J.shape[1]) - damped_pinv(J, damping, "absolute_squared") @ J


def leakage(J: FloatArray, P: FloatArray, qd0: FloatArray) -> float:
    """``‖J P q̇₀‖``: the task-space velocity the secondary task produces through projector ``P``."""
    return float(np.linalg.norm(J @ (P @ qd0)))
