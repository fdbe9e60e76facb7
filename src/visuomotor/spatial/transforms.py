r"""Homogeneous transforms, θu (axis-angle) rotations, twist transforms and the SE(3) exponential map.

Notation follows ViSP: ``aMb`` is the pose of frame *b* expressed in frame *a* (a 4×4 homogeneous matrix),
so a point ``p_b`` in *b* maps to ``p_a = aMb @ [p_b, 1]``. A pose vector is ``(tx, ty, tz, θux, θuy, θuz)``
in metres and radians, the rotation being a θu (Rodrigues) vector, as ``vpHomogeneousMatrix(tx, …, tuz)``.

The two rotation conversions are written out (Rodrigues' formula) because they run in every control step,
where ``scipy.spatial.transform.Rotation`` costs ~10 µs per call; the tests check them against scipy.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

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


def rotation_from_thetau(thetau: ArrayLike) -> FloatArray:
    r"""Rotation matrix from a θu vector (Rodrigues):
    :math:`R = I + \frac{\sin θ}{θ}[θu]_× + \frac{1-\cos θ}{θ^2}[θu]_×^2`."""
    w = np.asarray(thetau, dtype=float)
    theta2 = float(w @ w)
    K = skew(w)
    if theta2 < _SMALL_ANGLE**2:
        return np.eye(3) + K + 0.5 * (K @ K)
    theta = np.sqrt(theta2)
    return np.eye(3) + (np.sin(theta) / theta) * K + ((1.0 - np.cos(theta)) / theta2) * (K @ K)


def thetau_from_rotation(R: ArrayLike) -> FloatArray:
    r"""θu vector of a rotation matrix, θ ∈ [0, π].

    Uses the antisymmetric part away from θ = π and the symmetric part near π (where ``sin θ → 0``), the axis
    sign being fixed by the antisymmetric part when it is informative.
    """
    R = np.asarray(R, dtype=float)
    r = R.tolist()
    cos_t = min(1.0, max(-1.0, 0.5 * (r[0][0] + r[1][1] + r[2][2] - 1.0)))
    ax, ay, az = 0.5 * (r[2][1] - r[1][2]), 0.5 * (r[0][2] - r[2][0]), 0.5 * (r[1][0] - r[0][1])  # sinθ·u
    sin_t = math.sqrt(ax * ax + ay * ay + az * az)
    theta = math.atan2(sin_t, cos_t)
    if theta < 1e-6:
        return np.array([ax, ay, az])  # θu ≈ sinθ·u to second order
    if theta < math.pi - 1e-3:
        k = theta / sin_t
        return np.array([k * ax, k * ay, k * az])
    # Near π use the symmetric part B = (R + Rᵀ)/2 − cosθ I = (1 − cosθ) u uᵀ.
    a = np.array([ax, ay, az])
    B = 0.5 * (R + R.T) - cos_t * np.eye(3)
    i = int(np.argmax(np.diag(B)))
    u = B[:, i] / math.sqrt(max(B[i, i], 1e-300))
    u /= np.linalg.norm(u)
    if float(u @ a) < 0.0:
        u = -u
    return theta * u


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


def inverse(T: ArrayLike) -> FloatArray:
    """Inverse of a rigid transform: ``bMa = inverse(aMb)``."""
    T = np.asarray(T, dtype=float)
    Ti = np.empty((4, 4))
    Rt = T[:3, :3].T
    Ti[:3, :3] = Rt
    Ti[:3, 3] = -Rt @ T[:3, 3]
    Ti[3] = (0.0, 0.0, 0.0, 1.0)
    return Ti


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


def exp_map(twist: ArrayLike, dt: float) -> FloatArray:
    r"""SE(3) exponential of a constant body twist applied for ``dt`` seconds (ViSP ``vpExponentialMap::direct``).

    With ``v`` and ``ω`` expressed in the moving frame, ``wMc(t+dt) = wMc(t) @ exp_map((v, ω), dt)``. For
    ``φ = ω dt`` and ``θ = ‖φ‖``:  ``R = exp([φ]×)`` and ``t = V v dt`` with
    :math:`V = I + \frac{1-\cos θ}{θ^2}[φ]_× + \frac{θ-\sin θ}{θ^3}[φ]_×^2`.
    """
    vx, vy, vz, wx, wy, wz = (float(c) * dt for c in twist)
    theta2 = wx * wx + wy * wy + wz * wz
    if theta2 < 1e-16:
        a, b, c = 1.0, 0.5, 1.0 / 6.0
    else:
        theta = math.sqrt(theta2)
        st, ct = math.sin(theta), math.cos(theta)
        a, b, c = st / theta, (1.0 - ct) / theta2, (theta - st) / (theta2 * theta)
    # K = [φ]×, K² = φφᵀ − θ² I
    K = np.array([[0.0, -wz, wy], [wz, 0.0, -wx], [-wy, wx, 0.0]])
    K2 = np.array(
        [
            [-(wy * wy + wz * wz), wx * wy, wx * wz],
            [wx * wy, -(wx * wx + wz * wz), wy * wz],
            [wx * wz, wy * wz, -(wx * wx + wy * wy)],
        ]
    )
    T = np.empty((4, 4))
    T[:3, :3] = _I3 + a * K + b * K2
    V = _I3 + b * K + c * K2
    T[:3, 3] = V @ np.array([vx, vy, vz])
    T[3] = (0.0, 0.0, 0.0, 1.0)
    return T
