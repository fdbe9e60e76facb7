r"""Image-point features ``s = (x₁, y₁, …, x_N, y_N)`` in normalized coordinates.

For a point at normalized ``(x, y)`` with depth ``Z`` (Chaumette & Hutchinson 2006; ViSP ``vpFeaturePoint``):

.. math::
    L = \begin{bmatrix} -1/Z & 0 & x/Z & xy & -(1+x^2) & y \\
                        0 & -1/Z & y/Z & 1+y^2 & -xy & -x \end{bmatrix}

Thesis eq. 2.1 prints the negative of this matrix (deviation A1); with ``e = s − s*`` and ``v = −λL⁺e`` its sign
would drive the camera away from the goal, so the standard sign is used. The pixel form is
``diag(px, py) L``.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visuomotor._jit import jit

FloatArray = NDArray[np.float64]


def check_points(xy: ArrayLike, Z: ArrayLike | None = None, *, min_points: int = 1) -> tuple[FloatArray, FloatArray | None]:
    """Validate point features: ``xy`` shape ``(N, 2)`` finite, ``Z`` shape ``(N,)`` finite and > 0.

    ``min_points=3`` additionally requires three non-collinear points (a full-rank 2N×6 interaction matrix).
    Raises ``ValueError`` naming the field and the accepted range.
    """
    xy = np.asarray(xy, dtype=float)
    if xy.ndim != 2 or xy.shape[1] != 2:
        raise ValueError(f"features xy must have shape (N, 2), got {xy.shape}")
    if xy.shape[0] < min_points:
        raise ValueError(f"features need at least {min_points} points, got {xy.shape[0]}")
    if not np.all(np.isfinite(xy)):
        raise ValueError("features xy must be finite (got NaN or infinity)")
    Zarr = None
    if Z is not None:
        Zarr = np.asarray(Z, dtype=float)
        if Zarr.shape != (xy.shape[0],):
            raise ValueError(f"depth Z must have shape ({xy.shape[0]},) to match xy, got {Zarr.shape}")
        if not np.all(np.isfinite(Zarr)) or np.any(Zarr <= 0.0):
            raise ValueError(f"depth Z must be finite and > 0 m, got {Zarr}")
    if min_points >= 3:
        d = xy - xy.mean(axis=0)
        if np.linalg.svd(d, compute_uv=False)[-1] < 1e-9:
            raise ValueError("features need at least 3 non-collinear points (all given points are collinear)")
    return xy, Zarr


@jit
def _point_interaction(xy: FloatArray, Z: FloatArray) -> FloatArray:
    n = xy.shape[0]
    L = np.empty((2 * n, 6))
    for i in range(n):
        x, y, iz = xy[i, 0], xy[i, 1], 1.0 / Z[i]
        r0, r1 = 2 * i, 2 * i + 1
        L[r0, 0], L[r0, 1], L[r0, 2] = -iz, 0.0, x * iz
        L[r0, 3], L[r0, 4], L[r0, 5] = x * y, -(1.0 + x * x), y
        L[r1, 0], L[r1, 1], L[r1, 2] = 0.0, -iz, y * iz
        L[r1, 3], L[r1, 4], L[r1, 5] = 1.0 + y * y, -x * y, -x
    return L


def point_interaction(xy: ArrayLike, Z: ArrayLike) -> FloatArray:
    """Stacked interaction matrix ``(2N, 6)`` of ``N`` image points (rows ordered x₁, y₁, x₂, y₂, …).

    ``xy``: ``(N, 2)`` normalized coordinates; ``Z``: ``(N,)`` depths in metres (> 0). No validation here
    (hot path); use :func:`check_points` on untrusted input.
    """
    return _point_interaction(np.asarray(xy, dtype=float), np.asarray(Z, dtype=float))
