r"""Homogeneous transforms, θu (axis-angle) rotations, twist transforms and the SE(3) exponential map.

Notation follows ViSP: ``aMb`` is the pose of frame *b* expressed in frame *a* (a 4×4 homogeneous matrix),
so a point ``p_b`` in *b* maps to ``p_a = aMb @ [p_b, 1]``. A pose vector is ``(tx, ty, tz, θux, θuy, θuz)``
in metres and radians, the rotation being a θu (Rodrigues) vector, as ``vpHomogeneousMatrix(tx, …, tuz)``.

The rotation conversions, the inverse and the exponential map run in every control step, where
``scipy.spatial.transform.Rotation`` costs ~10 µs per call; they are written out and compiled
(:mod:`visuomotor._jit`) and the tests check them against scipy.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visuomotor._jit import jit

FloatArray = NDArray[np.float64]

_SMALL_ANGLE = 1e-8
_I3 = np.eye(3)
_I3.setflags(write=False)


def _as_vector(v: ArrayLike, size: int, name: str) -> FloatArray:
    arr = np.asarray(v, dtype=float)
    if arr.shape != (size,):
        raise ValueError(f"{name} must have shape ({size},), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    return arr


def skew(v: ArrayLike) -> FloatArray:
    r"""Skew-symmetric matrix ``[v]×`` such that ``[v]× w = v × w``."""
    x, y, z = np.asarray(v, dtype=float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def unskew(S: ArrayLike) -> FloatArray:
    """Inverse of :func:`skew` (uses the antisymmetric part of ``S``)."""
    S = np.asarray(S, dtype=float)
    return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])


@jit
def _rodrigues(wx: float, wy: float, wz: float) -> FloatArray:
    theta2 = wx * wx + wy * wy + wz * wz
    if theta2 < _SMALL_ANGLE * _SMALL_ANGLE:
        a, b = 1.0, 0.5
    else:
        theta = math.sqrt(theta2)
        a, b = math.sin(theta) / theta, (1.0 - math.cos(theta)) / theta2
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - b * (wy * wy + wz * wz)
    R[1, 1] = 1.0 - b * (wx * wx + wz * wz)
    R[2, 2] = 1.0 - b * (wx * wx + wy * wy)
    R[0, 1] = -a * wz + b * wx * wy
    R[1, 0] = a * wz + b * wx * wy
    R[0, 2] = a * wy + b * wx * wz
    R[2, 0] = -a * wy + b * wx * wz
    R[1, 2] = -a * wx + b * wy * wz
    R[2, 1] = a * wx + b * wy * wz
    return R


def rotation_from_thetau(thetau: ArrayLike) -> FloatArray:
    r"""Rotation matrix from a θu vector (Rodrigues):
    :math:`R = I + \frac{\sin θ}{θ}[θu]_× + \frac{1-\cos θ}{θ^2}[θu]_×^2`."""
    w = np.asarray(thetau, dtype=float)
    return _rodrigues(float(w[0]), float(w[1]), float(w[2]))


@jit
def _thetau(R: FloatArray) -> FloatArray:
    cos_t = min(1.0, max(-1.0, 0.5 * (R[0, 0] + R[1, 1] + R[2, 2] - 1.0)))
    a = np.empty(3)
    a[0] = 0.5 * (R[2, 1] - R[1, 2])  # sinθ·u
    a[1] = 0.5 * (R[0, 2] - R[2, 0])
    a[2] = 0.5 * (R[1, 0] - R[0, 1])
    sin_t = math.sqrt(a[0] * a[0] + a[1] * a[1] + a[2] * a[2])
    theta = math.atan2(sin_t, cos_t)
    if theta < 1e-6:
        return a  # θu ≈ sinθ·u to second order
    if theta < math.pi - 1e-3:
        return (theta / sin_t) * a
    # near π use the symmetric part B = (R + Rᵀ)/2 − cosθ I = (1 − cosθ) u uᵀ
    B = 0.5 * (R + R.T)
    for i in range(3):
        B[i, i] -= cos_t
    k = 0
    for i in range(1, 3):
        if B[i, i] > B[k, k]:
            k = i
    u = B[:, k] / math.sqrt(max(B[k, k], 1e-300))
    u = u / math.sqrt(u[0] * u[0] + u[1] * u[1] + u[2] * u[2])
    if u[0] * a[0] + u[1] * a[1] + u[2] * a[2] < 0.0:
        u = -u
    return theta * u


def quaternion_wxyz(R: ArrayLike) -> FloatArray:
    """Unit quaternion ``(w, x, y, z)`` of a rotation matrix (MuJoCo's order)."""
    from scipy.spatial.transform import Rotation

    x, y, z, w = Rotation.from_matrix(np.asarray(R, dtype=float)[:3, :3]).as_quat()
    return np.array([w, x, y, z])


def thetau_from_rotation(R: ArrayLike) -> FloatArray:
    r"""θu vector of a rotation matrix, θ ∈ [0, π].

    Uses the antisymmetric part away from θ = π and the symmetric part near π (where ``sin θ → 0``), the axis
    sign being fixed by the antisymmetric part when it is informative.
    """
    return _thetau(np.asarray(R, dtype=float)[:3, :3])


def homogeneous(R: ArrayLike | None = None, t: ArrayLike | None = None) -> FloatArray:
    """4×4 homogeneous matrix from a rotation ``R`` (3×3, default I) and translation ``t`` (3, default 0)."""
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if t is not None:
        T[:3, 3] = t
    return T


def pose_from_vector(p: ArrayLike) -> FloatArray:
    """Homogeneous matrix from a ViSP pose vector ``(tx, ty, tz, θux, θuy, θuz)`` (m, rad)."""
    p = _as_vector(p, 6, "pose vector (tx, ty, tz, θux, θuy, θuz)")
    return homogeneous(rotation_from_thetau(p[3:]), p[:3])


def pose_to_vector(T: ArrayLike) -> FloatArray:
    """ViSP pose vector ``(tx, ty, tz, θux, θuy, θuz)`` of a homogeneous matrix."""
    T = np.asarray(T, dtype=float)
    return np.concatenate([T[:3, 3], thetau_from_rotation(T[:3, :3])])


@jit
def _inverse(T: FloatArray) -> FloatArray:
    Ti = np.empty((4, 4))
    for i in range(3):
        for j in range(3):
            Ti[i, j] = T[j, i]
    for i in range(3):
        Ti[i, 3] = -(T[0, i] * T[0, 3] + T[1, i] * T[1, 3] + T[2, i] * T[2, 3])
    Ti[3, 0] = Ti[3, 1] = Ti[3, 2] = 0.0
    Ti[3, 3] = 1.0
    return Ti


def inverse(T: ArrayLike) -> FloatArray:
    """Inverse of a rigid transform: ``bMa = inverse(aMb)``."""
    return _inverse(np.asarray(T, dtype=float))


def twist_transform(aMb: ArrayLike) -> FloatArray:
    r"""Velocity twist matrix ``aVb`` (thesis eq. 2.22, ViSP ``vpVelocityTwistMatrix``).

    Maps a twist ``(v, ω)`` of frame *b* expressed in *b* to the same rigid motion expressed in *a*, with the
    velocity taken at the origin of *a*:  :math:`{}^a\xi_b = \begin{bmatrix} R & [t]_× R \\ 0 & R\end{bmatrix}`,
    ``R, t`` from ``aMb``. For eye-in-hand servoing ``eVc = twist_transform(eMc)``.
    """
    T = np.asarray(aMb, dtype=float)
    R = T[:3, :3]
    V = np.zeros((6, 6))
    V[:3, :3] = R
    V[3:, 3:] = R
    V[:3, 3:] = skew(T[:3, 3]) @ R
    return V


@jit
def _exp_map(xi: FloatArray, dt: float) -> FloatArray:
    vx, vy, vz = xi[0] * dt, xi[1] * dt, xi[2] * dt
    wx, wy, wz = xi[3] * dt, xi[4] * dt, xi[5] * dt
    theta2 = wx * wx + wy * wy + wz * wz
    if theta2 < 1e-16:
        a, b, c = 1.0, 0.5, 1.0 / 6.0
    else:
        theta = math.sqrt(theta2)
        st, ct = math.sin(theta), math.cos(theta)
        a, b, c = st / theta, (1.0 - ct) / theta2, (theta - st) / (theta2 * theta)
    # K = [φ]×, K² = φφᵀ − θ² I; R = I + aK + bK², V = I + bK + cK²
    T = np.zeros((4, 4))
    k2 = np.empty((3, 3))
    k2[0, 0], k2[1, 1], k2[2, 2] = -(wy * wy + wz * wz), -(wx * wx + wz * wz), -(wx * wx + wy * wy)
    k2[0, 1] = k2[1, 0] = wx * wy
    k2[0, 2] = k2[2, 0] = wx * wz
    k2[1, 2] = k2[2, 1] = wy * wz
    K = np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])
    V = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            eye = 1.0 if i == j else 0.0
            T[i, j] = eye + a * K[i, j] + b * k2[i, j]
            V[i, j] = eye + b * K[i, j] + c * k2[i, j]
    for i in range(3):
        T[i, 3] = V[i, 0] * vx + V[i, 1] * vy + V[i, 2] * vz
    T[3, 3] = 1.0
    return T


def exp_map(twist: ArrayLike, dt: float) -> FloatArray:
    r"""SE(3) exponential of a constant body twist applied for ``dt`` seconds (ViSP ``vpExponentialMap::direct``).

    With ``v`` and ``ω`` expressed in the moving frame, ``wMc(t+dt) = wMc(t) @ exp_map((v, ω), dt)``. For
    ``φ = ω dt`` and ``θ = ‖φ‖``:  ``R = exp([φ]×)`` and ``t = V v dt`` with
    :math:`V = I + \frac{1-\cos θ}{θ^2}[φ]_× + \frac{θ-\sin θ}{θ^3}[φ]_×^2`.
    """
    return _exp_map(np.asarray(twist, dtype=float), float(dt))
