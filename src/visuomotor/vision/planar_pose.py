r"""Pose of a planar point target from its image: homography initialisation + Gauss–Newton refinement.

Given model points ``P_i = (X_i, Y_i, 0)`` in the object frame and their normalized image coordinates
``s_i``, find ``cMo`` minimising the reprojection error ``Σ‖π(cMo P_i) − s_i‖²`` (ViSP's virtual visual
servoing, ``vpPose::VIRTUAL_VS``):

1. **Homography** (DLT on ≥ 4 points): ``s ~ H (X, Y, 1)ᵀ`` with ``H ∝ [r₁ r₂ t]``; scale from ``‖r₁‖, ‖r₂‖``,
   sign from ``t_z > 0``, rotation re-orthonormalised by SVD.
2. **Gauss–Newton** on the camera twist: ``v = −(LᵀL)⁻¹Lᵀ r`` with ``L`` the point interaction matrix and
   ``r = π(cMo P) − s``; ``cMo ← exp(v)⁻¹ cMo``. A previous estimate may seed step 2 (tracking).

Because the controller converts pixels with its *believed* intrinsics, a calibration error becomes a pose error
here, which is what makes PBVS-type laws sensitive to calibration.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from visuomotor._jit import jit
from visuomotor.features.point import _point_interaction
from visuomotor.spatial import homogeneous
from visuomotor.spatial.transforms import _exp_map

FloatArray = NDArray[np.float64]

#: reprojection RMS (normalized units, ≈ 3 px at 600 px focal length) above which a tracked pose is re-checked
#: against a fresh homography seed
TRACKING_RMS = 5e-3


class PoseEstimationError(ValueError):
    """The pose could not be estimated (too few points, degenerate geometry, target behind the camera)."""


def homography_pose(s: FloatArray, points_o: FloatArray) -> FloatArray:
    """Closed-form ``cMo`` of a target whose points lie in its ``z = 0`` plane (≥ 4 points, no 3 collinear)."""
    s = np.asarray(s, dtype=float)
    P = np.asarray(points_o, dtype=float)
    n = P.shape[0]
    if n < 4 or s.shape != (n, 2):
        raise PoseEstimationError(f"homography pose needs ≥ 4 points with matching (N, 2) image points, got {n}")
    if np.max(np.abs(P[:, 2])) > 1e-9 * max(1.0, float(np.abs(P).max())):
        raise PoseEstimationError("homography pose needs model points in the object z = 0 plane")
    X, Y = P[:, 0], P[:, 1]
    x, y = s[:, 0], s[:, 1]
    A = np.zeros((2 * n, 9))
    A[0::2, 0], A[0::2, 1], A[0::2, 2] = X, Y, 1.0
    A[0::2, 6], A[0::2, 7], A[0::2, 8] = -x * X, -x * Y, -x
    A[1::2, 3], A[1::2, 4], A[1::2, 5] = X, Y, 1.0
    A[1::2, 6], A[1::2, 7], A[1::2, 8] = -y * X, -y * Y, -y
    _, sv, Vt = np.linalg.svd(A)
    if sv[-2] < 1e-12 * sv[0]:
        raise PoseEstimationError("degenerate point configuration for the homography")
    H = Vt[-1].reshape(3, 3)
    scale = 2.0 / (np.linalg.norm(H[:, 0]) + np.linalg.norm(H[:, 1]))
    H = H * scale
    if np.mean(H[2, 0] * X + H[2, 1] * Y + H[2, 2]) < 0:  # the points' depths must be positive (in front)
        H = -H
    r1, r2, t = H[:, 0], H[:, 1], H[:, 2]
    R = np.column_stack([r1, r2, np.cross(r1, r2)])
    U, _, Vt = np.linalg.svd(R)
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    return homogeneous(R, t)


@jit
def _solve_spd6(A: FloatArray, b: FloatArray) -> FloatArray:
    """Solve the 6×6 symmetric positive-definite system ``A x = b`` by Cholesky (``A`` is overwritten)."""
    n = 6
    for j in range(n):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        d = math.sqrt(d)
        A[j, j] = d
        for i in range(j + 1, n):
            v = A[i, j]
            for k in range(j):
                v -= A[i, k] * A[j, k]
            A[i, j] = v / d
    y = np.empty(n)
    for i in range(n):
        v = b[i]
        for k in range(i):
            v -= A[i, k] * y[k]
        y[i] = v / A[i, i]
    x = np.empty(n)
    for i in range(n - 1, -1, -1):
        v = y[i]
        for k in range(i + 1, n):
            v -= A[k, i] * x[k]
        x[i] = v / A[i, i]
    return x


@jit
def _transform(T: FloatArray, P: FloatArray, i: int) -> tuple[float, float, float]:
    """Point ``P[i]`` expressed in the frame of ``T`` (``T @ [P[i], 1]``)."""
    x, y, z = P[i, 0], P[i, 1], P[i, 2]
    return (T[0, 0] * x + T[0, 1] * y + T[0, 2] * z + T[0, 3], T[1, 0] * x + T[1, 1] * y + T[1, 2] * z + T[1, 3],
            T[2, 0] * x + T[2, 1] * y + T[2, 2] * z + T[2, 3])


@jit
def _refine(s: FloatArray, P: FloatArray, cMo: FloatArray, iterations: int, tol: float) -> tuple[FloatArray, float, bool]:
    """Gauss–Newton on the reprojection error (normal equations of the point interaction matrix, Cholesky)."""
    n = P.shape[0]
    xy = np.empty((n, 2))
    Z = np.empty(n)
    r = np.empty(2 * n)
    for _ in range(iterations):
        for i in range(n):
            X, Y, Z[i] = _transform(cMo, P, i)
            if Z[i] <= 0.0:
                return cMo, np.inf, False
            xy[i, 0], xy[i, 1] = X / Z[i], Y / Z[i]
            r[2 * i], r[2 * i + 1] = xy[i, 0] - s[i, 0], xy[i, 1] - s[i, 1]
        L = _point_interaction(xy, Z)
        A = L.T @ L
        g = L.T @ r
        for a in range(6):
            A[a, a] += 1e-12
        v = _solve_spd6(A, g)
        cMo = _exp_map(v, 1.0) @ cMo  # camera moved by −v: cMo ← exp(−v)⁻¹·cMo = exp(v)·cMo
        if v @ v < tol:
            break
    sq = 0.0
    for i in range(n):
        X, Y, Zi = _transform(cMo, P, i)
        if Zi <= 0.0:
            return cMo, np.inf, False
        sq += (X / Zi - s[i, 0]) ** 2 + (Y / Zi - s[i, 1]) ** 2
    return cMo, math.sqrt(sq / (2 * n)), True


def refine_pose(
    s: FloatArray, points_o: FloatArray, cMo: FloatArray, iterations: int = 20, tol: float = 1e-10
) -> tuple[FloatArray, float]:
    """Gauss–Newton refinement of ``cMo``; returns ``(cMo, residual RMS in normalized units)``.

    Stops when the update ``‖v‖² < tol`` (default: steps below 10 µm / 10 µrad, far below the pose error that
    pixel noise causes; with noisy corners Gauss–Newton converges linearly, so a tighter tolerance only costs
    iterations)."""
    out, rms, ok = _refine(np.ascontiguousarray(s, dtype=float), np.ascontiguousarray(points_o, dtype=float),
                           np.array(cMo, dtype=float), int(iterations), float(tol))
    if not ok:
        raise PoseEstimationError("pose refinement put the target behind the camera")
    return out, rms


def estimate_pose(
    s: FloatArray, points_o: FloatArray, previous: FloatArray | None = None, iterations: int = 20
) -> FloatArray:
    """``cMo`` from normalized image points ``s`` (N, 2) of model ``points_o`` (N, 3).

    Seeds Gauss–Newton with ``previous`` when given (tracking), otherwise with :func:`homography_pose`.
    Falls back to the homography seed if tracking from ``previous`` fails.
    """
    s = np.ascontiguousarray(s, dtype=float)
    points_o = np.ascontiguousarray(points_o, dtype=float)
    if not math.isfinite(float(s.sum())):
        raise PoseEstimationError("image points must be finite to estimate a pose")
    tracked: FloatArray | None = None
    rms_tracked = np.inf
    if previous is not None:
        tracked, rms_tracked, ok = _refine(s, points_o, np.array(previous, dtype=float), int(iterations), 1e-10)
        if ok and rms_tracked < TRACKING_RMS:
            return tracked
        if not ok:
            tracked, rms_tracked = None, np.inf
    # no previous pose, or tracking looks suspicious (a wrong local minimum): re-seed and keep the better one
    try:
        cMo, rms = refine_pose(s, points_o, homography_pose(s, points_o), iterations=iterations)
    except (PoseEstimationError, np.linalg.LinAlgError):
        if tracked is None:
            raise
        return tracked
    return tracked if tracked is not None and rms_tracked < rms else cMo
