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
from visuomotor.spatial.transforms import _exp_map

FloatArray = NDArray[np.float64]

#: reprojection RMS (normalized units, ≈ 3 px at 600 px focal length) above which a tracked pose is re-checked
#: against a fresh homography seed
TRACKING_RMS = 5e-3


class PoseEstimationError(ValueError):
    """The pose could not be estimated (too few points, degenerate geometry, target behind the camera)."""


def _homography_error(s: FloatArray, P: FloatArray) -> str:
    """Why :func:`homography_pose` cannot use these inputs (``""`` when it can)."""
    n = P.shape[0]
    if P.ndim != 2 or P.shape[1] != 3 or n < 4 or s.shape != (n, 2):
        return f"homography pose needs ≥ 4 points with matching (N, 2) image points, got {n}"
    if np.max(np.abs(P[:, 2])) > 1e-9 * max(1.0, float(np.abs(P).max())):
        return "homography pose needs model points in the object z = 0 plane"
    return ""


def homography_pose(s: FloatArray, points_o: FloatArray) -> FloatArray:
    """Closed-form ``cMo`` of a target whose points lie in its ``z = 0`` plane (≥ 4 points, no 3 collinear)."""
    s = np.ascontiguousarray(s, dtype=float)
    P = np.ascontiguousarray(points_o, dtype=float)
    why = _homography_error(s, P)
    if why:
        raise PoseEstimationError(why)
    T, ok = _homography(s, P)
    if not ok:
        raise PoseEstimationError("degenerate point configuration for the homography")
    return T


@jit
def _homography(s: FloatArray, P: FloatArray) -> tuple[FloatArray, bool]:
    """Kernel of :func:`homography_pose` (inputs already validated): ``(cMo, ok)``, ``ok`` False if degenerate.

    DLT ``A h = 0`` (``h`` = rows of ``H``, the right singular vector of the smallest singular value), scale from
    the mean norm of the first two columns, sign from positive depths, ``R`` re-orthonormalised by SVD.
    """
    n = P.shape[0]
    A = np.zeros((2 * n, 9))
    for i in range(n):
        X, Y, x, y = P[i, 0], P[i, 1], s[i, 0], s[i, 1]
        A[2 * i, 0], A[2 * i, 1], A[2 * i, 2] = X, Y, 1.0
        A[2 * i, 6], A[2 * i, 7], A[2 * i, 8] = -x * X, -x * Y, -x
        A[2 * i + 1, 3], A[2 * i + 1, 4], A[2 * i + 1, 5] = X, Y, 1.0
        A[2 * i + 1, 6], A[2 * i + 1, 7], A[2 * i + 1, 8] = -y * X, -y * Y, -y
    _, sv, Vt = np.linalg.svd(A)
    T = np.eye(4)
    if sv[sv.shape[0] - 2] < 1e-12 * sv[0]:
        return T, False
    H = Vt[8].copy().reshape(3, 3)
    n0 = math.sqrt(H[0, 0] * H[0, 0] + H[1, 0] * H[1, 0] + H[2, 0] * H[2, 0])
    n1 = math.sqrt(H[0, 1] * H[0, 1] + H[1, 1] * H[1, 1] + H[2, 1] * H[2, 1])
    H *= 2.0 / (n0 + n1)
    depth = 0.0
    for i in range(n):
        depth += H[2, 0] * P[i, 0] + H[2, 1] * P[i, 1] + H[2, 2]
    if depth / n < 0.0:  # the points' depths must be positive (in front)
        H = -H
    R = np.empty((3, 3))
    for i in range(3):
        R[i, 0], R[i, 1] = H[i, 0], H[i, 1]
    R[0, 2] = H[1, 0] * H[2, 1] - H[2, 0] * H[1, 1]  # r1 × r2
    R[1, 2] = H[2, 0] * H[0, 1] - H[0, 0] * H[2, 1]
    R[2, 2] = H[0, 0] * H[1, 1] - H[1, 0] * H[0, 1]
    U, _, Wt = np.linalg.svd(R)
    D = np.eye(3)
    D[2, 2] = np.linalg.det(U @ Wt)
    T[:3, :3] = U @ D @ Wt
    for i in range(3):
        T[i, 3] = H[i, 2]
    return T, True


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


#: :func:`_estimate_pose` status codes (0 = a pose was found)
POSE_OK, POSE_DEGENERATE, POSE_BEHIND, POSE_SVD_FAILED, POSE_NO_SEED = 0, 1, 2, 3, 4


@jit
def _estimate_pose(s: FloatArray, P: FloatArray, previous: FloatArray, has_previous: bool, seed: bool,
                   iterations: int) -> tuple[FloatArray, int]:
    """Kernel of :func:`estimate_pose` for finite ``s``: ``(cMo, status)``, status ``POSE_OK`` when found.

    ``previous`` seeds the tracking refinement when ``has_previous``; ``seed=False`` forbids the homography seed
    (the inputs do not allow one). On failure the returned matrix is meaningless and the status says why.
    """
    tracked = previous
    tracked_ok = False
    rms_tracked = np.inf
    if has_previous:
        tracked, rms_tracked, tracked_ok = _refine(s, P, previous.copy(), iterations, 1e-10)
        if tracked_ok and rms_tracked < TRACKING_RMS:
            return tracked, POSE_OK
        if not tracked_ok:
            rms_tracked = np.inf
    # no previous pose, or tracking looks suspicious (a wrong local minimum): re-seed and keep the better one
    if not seed:
        return tracked, POSE_OK if tracked_ok else POSE_NO_SEED
    try:
        H, ok = _homography(s, P)
        status = POSE_OK if ok else POSE_DEGENERATE
    except Exception:  # np.linalg.LinAlgError: the SVD did not converge
        H, status = previous, POSE_SVD_FAILED
    if status == POSE_OK:
        cMo, rms, ok = _refine(s, P, H, iterations, 1e-10)
        if not ok:
            status = POSE_BEHIND
    if status != POSE_OK:
        return tracked, POSE_OK if tracked_ok else status
    if tracked_ok and rms_tracked < rms:
        return tracked, POSE_OK
    return cMo, POSE_OK


def estimate_pose(
    s: FloatArray, points_o: FloatArray, previous: FloatArray | None = None, iterations: int = 20
) -> FloatArray:
    """``cMo`` from normalized image points ``s`` (N, 2) of model ``points_o`` (N, 3).

    Seeds Gauss–Newton with ``previous`` when given (tracking), otherwise with :func:`homography_pose`.
    Falls back to the homography seed if tracking from ``previous`` fails (or looks like a wrong local minimum,
    reprojection RMS ≥ :data:`TRACKING_RMS`) and keeps the better of the two.
    """
    s = np.ascontiguousarray(s, dtype=float)
    points_o = np.ascontiguousarray(points_o, dtype=float)
    if not math.isfinite(float(s.sum())):
        raise PoseEstimationError("image points must be finite to estimate a pose")
    why = _homography_error(s, points_o)
    has_previous = previous is not None
    if why and not has_previous:
        raise PoseEstimationError(why)
    prev = np.array(previous, dtype=float) if has_previous else np.eye(4)
    cMo, status = _estimate_pose(s, points_o, prev, has_previous, not why, int(iterations))
    if status == POSE_NO_SEED:
        raise PoseEstimationError(why)
    if status == POSE_DEGENERATE:
        raise PoseEstimationError("degenerate point configuration for the homography")
    if status == POSE_BEHIND:
        raise PoseEstimationError("pose refinement put the target behind the camera")
    if status == POSE_SVD_FAILED:
        raise np.linalg.LinAlgError("SVD did not converge")
    return cMo
