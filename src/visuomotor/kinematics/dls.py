r"""Damped least-squares (DLS) inverses of a task Jacobian ``J`` (m × n), thesis eq. 2.23 and deviation A5.

With the SVD ``J = U Σ Vᵀ`` every form below is ``J^† = V diag(σᵢ/(σᵢ² + μ)) Uᵀ`` for a damping ``μ``:

* ``"absolute_squared"`` (thesis): ``J^{†λ} = Jᵀ(JJᵀ + λ²I)⁻¹``, i.e. ``μ = λ²`` — minimises
  ``‖Jq̇ − ẋ‖² + λ²‖q̇‖²``;
* ``"relative_to_sigma_max"`` (ViSP ``vpMatrix::dampedInverse``): ``(JᵀJ + λ'I)⁻¹Jᵀ`` with
  ``λ' = ratio·σ_max``, i.e. ``μ = ratio·σ_max``;
* ``"variable"`` (Nakamura & Hanafusa 1986; Chiaverini 1997): ``μ = λ_max²(1 − (σ_min/ε)²)`` when
  ``σ_min < ε``, else 0 — no damping away from singularities;
* ``"none"``: the SVD pseudo-inverse (``σᵢ < 1e-6·σ_max`` dropped). This is what the author's code does in
  effect: its damping is an ``int`` initialised to 0.02 (deviation A5).
"""

from __future__ import annotations

from typing import Literal

import numpy as np
from numpy.typing import NDArray

from visuomotor._jit import jit

FloatArray = NDArray[np.float64]
DampingMode = Literal["absolute_squared", "relative_to_sigma_max", "variable", "none"]
DAMPING_MODES: tuple[str, ...] = ("absolute_squared", "relative_to_sigma_max", "variable", "none")


def damping_value(sigma: FloatArray, mode: DampingMode, damping: float, epsilon: float = 0.05) -> float:
    """The ``μ`` of the chosen mode for singular values ``sigma`` (descending)."""
    if mode == "absolute_squared":
        return damping * damping
    if mode == "relative_to_sigma_max":
        return damping * float(sigma[0])
    if mode == "variable":
        smin = float(sigma[-1])
        return damping * damping * (1.0 - (smin / epsilon) ** 2) if smin < epsilon else 0.0
    if mode == "none":
        return 0.0
    raise ValueError(f"damping mode must be one of {DAMPING_MODES}, got {mode!r}")


def damped_pinv(
    J: FloatArray, damping: float = 0.1, mode: DampingMode = "absolute_squared", epsilon: float = 0.05
) -> FloatArray:
    """Damped inverse ``(n × m)`` of ``J`` (m × n). ``damping`` is λ (or the ratio for the relative mode)."""
    if not np.isfinite(damping) or damping < 0.0:
        raise ValueError(f"damping must be finite and ≥ 0, got {damping}")
    U, sigma, Vt = np.linalg.svd(J, full_matrices=False)
    mu = damping_value(sigma, mode, damping, epsilon)
    if mu > 0.0:
        inv_s = sigma / (sigma * sigma + mu)
    else:
        keep = sigma > 1e-6 * sigma[0]
        inv_s = np.where(keep, 1.0 / np.where(keep, sigma, 1.0), 0.0)
    return (Vt.T * inv_s) @ U.T


_MODE_CODES = {"absolute_squared": 0, "relative_to_sigma_max": 1, "variable": 2, "none": 3}


@jit
def _dls_and_projector(
    J: FloatArray, X: FloatArray, damping: float, mode: int, epsilon: float, threshold: float
) -> tuple[FloatArray, FloatArray, float]:
    """One thin SVD of ``J`` (m × n, m ≤ n) → ``(J^† X, exact projector I − J⁺J, Π σᵢ)`` for ``X`` (m, k).

    Only the first m right singular vectors enter both the solution and the projector, so the thin SVD suffices.
    """
    m, n = J.shape
    U, sigma, Vt = np.linalg.svd(J, full_matrices=False)
    if mode == 0:
        mu = damping * damping
    elif mode == 1:
        mu = damping * sigma[0]
    elif mode == 2:
        smin = sigma[m - 1]
        mu = damping * damping * (1.0 - (smin / epsilon) ** 2) if smin < epsilon else 0.0
    else:
        mu = 0.0
    UtX = U.T @ X
    c = X.shape[1]
    Y = np.zeros((n, c))
    P = np.eye(n)
    w = 1.0
    for k in range(m):  # rank-one updates written out (np.outer would allocate twice per singular value)
        w *= sigma[k]
        if mu > 0.0 or sigma[k] > 1e-6 * sigma[0]:
            for j in range(c):
                y = UtX[k, j] * (sigma[k] / (sigma[k] * sigma[k] + mu)) if mu > 0.0 else UtX[k, j] / sigma[k]
                for i in range(n):
                    Y[i, j] += Vt[k, i] * y
        if sigma[k] > threshold * sigma[0]:
            for i in range(n):
                for j in range(n):
                    P[i, j] -= Vt[k, i] * Vt[k, j]
    return Y, P, w


def dls_solve_and_projector(
    J: FloatArray, x: FloatArray, damping: float = 0.1, mode: DampingMode = "absolute_squared",
    epsilon: float = 0.05, threshold: float = 1e-6,
) -> tuple[FloatArray, FloatArray, float]:
    """``(J^†λ x, I − J⁺J, √det(JJᵀ))`` from a single SVD (the eye-in-hand hot path; m ≤ n).

    ``x`` may be one task vector (m,) or several as the columns of an (m, k) array (one SVD for all of them).
    """
    if mode not in _MODE_CODES:
        raise ValueError(f"damping mode must be one of {DAMPING_MODES}, got {mode!r}")
    x = np.asarray(x, dtype=float)
    X = np.ascontiguousarray(x.reshape(x.shape[0], -1))
    Y, P, w = _dls_and_projector(np.ascontiguousarray(J, dtype=float), X, float(damping), _MODE_CODES[mode],
                                 float(epsilon), float(threshold))
    return (Y[:, 0] if x.ndim == 1 else Y), P, w
