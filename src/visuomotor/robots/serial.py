r"""Serial revolute manipulators described by Denavit–Hartenberg parameters.

Frames and notation (ViSP style, see :mod:`visuomotor.spatial`): ``aMb`` is the pose of frame *b* in frame
*a*. ``w`` is the world, ``b`` the robot base (joint-1 reference frame), ``f`` the flange. Lengths are in
metres, angles in radians, joint velocities in rad/s. All joints are revolute, ``θ_i = q_i + theta_offset_i``.

Two conventions are supported, each with per-link parameters ``(a_i, d_i, α_i, θ_i)``, ``i = 1 … n``:

* ``"dh"`` — standard (distal) DH: :math:`{}^{i-1}T_i = R_z(θ_i)\,T_z(d_i)\,T_x(a_i)\,R_x(α_i)`; joint *i*
  rotates about :math:`z_{i-1}`.
* ``"mdh"`` — Craig's modified (proximal) DH: :math:`{}^{i-1}T_i = R_x(α_i)\,T_x(a_i)\,R_z(θ_i)\,T_z(d_i)`,
  where ``a_i, α_i`` are Craig's :math:`a_{i-1}, α_{i-1}` (the row of the table that carries joint *i*, as
  in Franka's and most published MDH tables); joint *i* rotates about :math:`z_i`.

Internally both are evaluated as one MDH chain. A standard-DH chain
:math:`\prod_i R_z T_z T_x R_x` regroups as
:math:`[R_z T_z]_1 \,[T_x R_x]_1 [R_z T_z]_2 \cdots [T_x R_x]_{n-1}[R_z T_z]_n\;[T_x R_x]_n`, i.e. an MDH
chain with ``α'_i = α_{i-1}``, ``a'_i = a_{i-1}`` (``α'_1 = a'_1 = 0``) followed by the constant
:math:`T_x(a_n) R_x(α_n)` that is folded into the flange. In that form the *joint frame* of joint *i* (the
frame returned by :meth:`SerialChain.fk_all`) is the frame attached to link *i* whose z axis is the joint
axis and whose origin lies on it: Craig's frame {i} for ``"mdh"``, and
:math:`{}^{b}T_{i-1} R_z(θ_i) T_z(d_i)` for ``"dh"``.

The MDH link transform written out is

.. math::
    {}^{i-1}T_i = \begin{bmatrix} c_θ & -s_θ & 0 & a \\ s_θ c_α & c_θ c_α & -s_α & -s_α d \\
                  s_θ s_α & c_θ s_α & c_α & c_α d \\ 0&0&0&1\end{bmatrix},

so only the first two columns depend on ``q``; everything else is precomputed once.

Geometric Jacobian (world axes) of the flange twist ``(v, ω)`` — ``v`` the velocity of the flange origin,
``ω`` the angular velocity, both in ``w`` — for revolute joints:
:math:`J_i = \begin{bmatrix} z_i \times (p_f - p_i) \\ z_i \end{bmatrix}`, with :math:`z_i, p_i` the world
axis and origin of joint frame *i*. In flange axes (ViSP ``eJe``) both halves are rotated by
:math:`{}^wR_f^{\top}` (the velocity is still that of the flange origin).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Literal

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visuomotor._jit import jit

FloatArray = NDArray[np.float64]
Convention = Literal["dh", "mdh"]
JacobianFrame = Literal["world", "flange"]

#: Manipulability below which :func:`manipulability_gradient_from_jacobian` returns zeros (the gradient of
#: ``w`` is undefined — a kink — exactly at a singularity and numerically meaningless right next to it).
MANIPULABILITY_EPS = 1e-12

_RIGID_TOL = 1e-6



# ---------------------------------------------------------------------------------------------------------
# validation helpers
# ---------------------------------------------------------------------------------------------------------
def _as_vector(value: ArrayLike, name: str, size: int | None = None) -> FloatArray:
    arr = np.array(value, dtype=float)  # copy: the chain owns its parameters
    if arr.ndim != 1 or (size is not None and arr.shape[0] != size):
        expected = f"({size},)" if size is not None else "(n,)"
        raise ValueError(f"{name} must have shape {expected}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr}")
    arr.setflags(write=False)
    return arr


def _as_rigid(value: ArrayLike, name: str) -> FloatArray:
    T = np.array(value, dtype=float)
    if T.shape != (4, 4):
        raise ValueError(f"{name} must be a 4x4 homogeneous matrix, got shape {T.shape}")
    if not np.all(np.isfinite(T)):
        raise ValueError(f"{name} must be finite, got\n{T}")
    R = T[:3, :3]
    if (
        not np.allclose(R.T @ R, np.eye(3), atol=_RIGID_TOL)
        or np.linalg.det(R) < 0.0
        or not np.allclose(T[3], [0.0, 0.0, 0.0, 1.0], atol=_RIGID_TOL)
    ):
        raise ValueError(f"{name} must be a rigid transform (orthonormal R, det +1, last row 0 0 0 1), got\n{T}")
    T.setflags(write=False)
    return T


def _identity4() -> FloatArray:
    T = np.eye(4)
    T.setflags(write=False)
    return T


def _as_jacobian(J: ArrayLike) -> FloatArray:
    J = np.asarray(J, dtype=float)
    if J.ndim != 2 or J.shape[0] != 6 or J.shape[1] < 1:
        raise ValueError(f"J must have shape (6, n), got {J.shape}")
    return J


# ---------------------------------------------------------------------------------------------------------
# manipulability on a precomputed Jacobian (hot path)
# ---------------------------------------------------------------------------------------------------------
def manipulability_from_jacobian(J: ArrayLike) -> float:
    r"""Yoshikawa manipulability :math:`w = \sqrt{\det(J J^\top)}` of a 6×n geometric Jacobian.

    ``w`` is invariant to the frame the Jacobian is expressed in (world or flange axes), since
    :math:`\det(\mathrm{diag}(R,R) J J^\top \mathrm{diag}(R,R)^\top) = \det(J J^\top)`. For ``n < 6``,
    :math:`JJ^\top` is always singular and :math:`\sqrt{\det(J^\top J)}` is returned instead (the product of the
    singular values in both cases). Units: m³ for a full-rank 6-row Jacobian with ``n ≥ 6`` (three rows in m/rad,
    three in rad/rad).
    """
    return _manipulability(np.ascontiguousarray(_as_jacobian(J)))


@jit
def _manipulability(J: FloatArray) -> float:
    M = J @ J.T if J.shape[1] >= 6 else J.T @ J
    return float(np.sqrt(max(np.linalg.det(M), 0.0)))


def _cross_rows(a: FloatArray, b: FloatArray) -> FloatArray:
    """Row-wise cross product of (..., 3) arrays (``np.cross`` is ~20 µs on small inputs)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


def kinematic_hessian(J_world: ArrayLike) -> FloatArray:
    r"""Kinematic Hessian ``H[j, :, i] = ∂J_i/∂q_j`` (shape ``(n, 6, n)``) of an all-revolute chain.

    Only the world-frame geometric Jacobian is needed (Haviland & Corke, *Manipulator differential kinematics
    part II*, 2023). With columns :math:`J_i = [J_{v,i};\, z_i] = [z_i\times(p_f-p_i);\, z_i]`, and
    :math:`\partial z_i/\partial q_j = z_j\times z_i`, :math:`\partial p_i/\partial q_j = z_j \times (p_i - p_j)`
    for ``j < i`` (joint *j* moves frame *i*, zero otherwise):

    .. math::
        \frac{\partial J_i}{\partial q_j} =
        \begin{cases} \begin{bmatrix} z_j \times J_{v,i} \\ z_j \times z_i \end{bmatrix} & j \le i \\[4pt]
                      \begin{bmatrix} z_i \times J_{v,j} \\ 0 \end{bmatrix} & j > i \end{cases}

    (for ``j > i`` the linear block follows from symmetry of the position Hessian,
    :math:`\partial J_{v,i}/\partial q_j = \partial J_{v,j}/\partial q_i`). This dense form is O(n²); the
    gradient below avoids building it.
    """
    J = _as_jacobian(J_world)
    n = J.shape[1]
    Jv = J[:3].T  # (n, 3)
    z = J[3:].T
    # C[j, i] = z_j × Jv_i   and   D[j, i] = z_j × z_i
    C = _cross_rows(z[:, None, :], Jv[None, :, :])
    D = _cross_rows(z[:, None, :], z[None, :, :])
    upper = (np.arange(n)[:, None] <= np.arange(n)[None, :])[..., None]  # j <= i
    Hv = np.where(upper, C, np.swapaxes(C, 0, 1))  # j > i: z_i × Jv_j = C[i, j]
    Hw = np.where(upper, D, 0.0)
    H = np.empty((n, 6, n))
    H[:, :3, :] = np.swapaxes(Hv, 1, 2)
    H[:, 3:, :] = np.swapaxes(Hw, 1, 2)
    return H


def manipulability_and_gradient_from_jacobian(
    J_world: ArrayLike, eps: float = MANIPULABILITY_EPS
) -> tuple[float, FloatArray]:
    r"""Manipulability ``w`` and its analytic gradient ``∂w/∂q`` (shape ``(n,)``, units of ``w`` per rad).

    ``J_world`` must be the geometric Jacobian in **world axes** of an all-revolute chain (rows
    ``(v, ω)``), since the kinematic Hessian (:func:`kinematic_hessian`) is built from its columns.

    Derivation. With :math:`M = JJ^\top` and :math:`w = \sqrt{\det M}`, Jacobi's formula
    :math:`\partial \det M = \det M\,\mathrm{tr}(M^{-1}\partial M)` and
    :math:`\partial M = \partial J\,J^\top + J\,\partial J^\top` give, using the symmetry of :math:`M^{-1}`
    (:math:`\mathrm{tr}(M^{-1}J\,\partial J^\top) = \mathrm{tr}(M^{-1}\partial J\,J^\top)`),

    .. math::
        \frac{\partial w}{\partial q_j} = \frac{1}{2w}\det M\cdot 2\,\mathrm{tr}\!\left(M^{-1}
        \frac{\partial J}{\partial q_j} J^\top\right)
        = w\,\mathrm{tr}\!\left((JJ^\top)^{-1}\frac{\partial J}{\partial q_j}J^\top\right)
        = w \sum_{a,i} K_{ai}\,\Big(\frac{\partial J}{\partial q_j}\Big)_{ai},
        \qquad K = (JJ^\top)^{-1}J = (J^{+})^\top .

    (For ``n < 6`` the same steps with :math:`w=\sqrt{\det J^\top J}` give :math:`K = J(J^\top J)^{-1}`,
    again :math:`(J^+)^\top`.) Inserting the Hessian columns and the triple-product identity
    :math:`a\cdot(b\times c) = b\cdot(c\times a)` turns the double sum into prefix/suffix sums, so the gradient
    costs O(n) and the (n, 6, n) Hessian is never formed. Writing :math:`K_i = [K_{v,i}; K_{ω,i}]`:

    .. math::
        \frac{\partial w}{\partial q_j} = w\Big[\, z_j\cdot\!\sum_{i\ge j} J_{v,i}\times K_{v,i}
        \;+\; J_{v,j}\cdot\!\sum_{i<j} K_{v,i}\times z_i
        \;+\; z_j\cdot\!\sum_{i>j} z_i\times K_{ω,i} \Big].

    Returns ``(0.0, zeros)`` — never NaN — when ``w < eps`` or :math:`JJ^\top` is numerically singular: at a
    singularity ``w`` has a kink and no gradient.
    """
    J = np.ascontiguousarray(_as_jacobian(J_world))
    w, g = _w_and_gradient(J, float(eps))
    return float(w), g


@jit
def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


@jit
def _w_and_gradient(J: FloatArray, eps: float) -> tuple[float, FloatArray]:
    """Compiled kernel of :func:`manipulability_and_gradient_from_jacobian` (prefix/suffix-sum form)."""
    n = J.shape[1]
    M = J @ J.T if n >= 6 else J.T @ J
    detM = np.linalg.det(M)
    grad = np.zeros(n)
    if not detM > eps * eps:  # singular (or NaN): no gradient
        return (math.sqrt(detM) if detM > 0.0 else 0.0), grad
    w = math.sqrt(detM)
    K = np.linalg.solve(M, J) if n >= 6 else np.ascontiguousarray(np.linalg.solve(M, np.ascontiguousarray(J.T)).T)
    a = np.empty((n, 3))
    b = np.empty((n, 3))
    c = np.empty((n, 3))
    for i in range(n):
        Jv, z, Kv, Kw = J[:3, i].copy(), J[3:, i].copy(), K[:3, i].copy(), K[3:, i].copy()
        a[i] = _cross(Jv, Kv)
        b[i] = _cross(Kv, z)
        c[i] = _cross(z, Kw)
    suffix_a = np.zeros(3)  # Σ_{i ≥ j} a_i
    suffix_c = np.zeros(3)  # Σ_{i > j} c_i
    for j in range(n - 1, -1, -1):
        suffix_a += a[j]
        grad[j] = J[3, j] * (suffix_a[0] + suffix_c[0]) + J[4, j] * (suffix_a[1] + suffix_c[1]) \
            + J[5, j] * (suffix_a[2] + suffix_c[2])
        suffix_c += c[j]
    prefix_b = np.zeros(3)  # Σ_{i < j} b_i
    for j in range(n):
        grad[j] += J[0, j] * prefix_b[0] + J[1, j] * prefix_b[1] + J[2, j] * prefix_b[2]
        prefix_b += b[j]
    return w, w * grad


def manipulability_gradient_from_jacobian(J_world: ArrayLike, eps: float = MANIPULABILITY_EPS) -> FloatArray:
    r"""Analytic gradient ``∂w/∂q`` (shape ``(n,)``) of the Yoshikawa manipulability from the world Jacobian.

    :math:`\partial w/\partial q_j = w\,\mathrm{tr}((JJ^\top)^{-1}(\partial J/\partial q_j)J^\top)` with the
    revolute kinematic Hessian; see :func:`manipulability_and_gradient_from_jacobian` for the derivation.
    Zeros (not NaN) when ``w < eps``.
    """
    return manipulability_and_gradient_from_jacobian(J_world, eps)[1]


# ---------------------------------------------------------------------------------------------------------
# the chain
# ---------------------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class KinematicState:
    """Result of one forward-kinematics pass (:meth:`SerialChain.kinematics`).

    Attributes:
        wMf: flange pose in the world, 4×4.
        J_world: 6×n geometric Jacobian, rows ``(v, ω)`` of the flange (velocity of the flange origin, m/s per
            rad/s; angular velocity, rad/s per rad/s) in world axes.
        J_flange: the same twist in flange axes (ViSP ``eJe``).
    """

    wMf: FloatArray
    J_world: FloatArray
    J_flange: FloatArray


@dataclass(frozen=True, eq=False)
class SerialChain:
    r"""An all-revolute serial arm given by a DH or modified-DH table (see the module docstring for the maths).

    ``fk(q) = wMb · Π_i {}^{i-1}T_i(q_i) · flange`` is the flange pose ``wMf`` in the world.

    Attributes:
        name: human-readable model name.
        convention: ``"dh"`` (standard) or ``"mdh"`` (Craig's modified DH).
        a, d: link lengths / offsets, shape ``(n,)``, m.
        alpha: link twists, shape ``(n,)``, rad.
        theta_offset: joint-angle offsets, ``θ_i = q_i + theta_offset_i``, rad.
        q_min, q_max: joint position limits, rad (``q_min < q_max``).
        qd_max: joint speed limits, rad/s (> 0).
        flange: fixed transform from the last joint frame to the flange (for ``"dh"``: from DH frame {n}).
        base: world-to-base mounting transform ``wMb``.
        q_home: a non-singular home configuration, rad (default zeros; need not be within limits).
        tau_max: joint torque limits, N·m (> 0), or ``None`` when the model has none (kinematic use only).

    Array attributes are stored as read-only float copies.
    """

    name: str
    convention: Convention
    a: FloatArray
    d: FloatArray
    alpha: FloatArray
    theta_offset: FloatArray
    q_min: FloatArray
    q_max: FloatArray
    qd_max: FloatArray
    flange: FloatArray = field(default_factory=_identity4)
    base: FloatArray = field(default_factory=_identity4)
    q_home: FloatArray = None  # type: ignore[assignment]  # None -> zeros(n)
    tau_max: FloatArray | None = None

    # precomputed in __post_init__, not part of the constructor
    _basis: FloatArray = field(init=False, repr=False)  # (n, 3, 16): link_i = [cos θ, sin θ, 1] @ _basis[i]
    _trig_scale: FloatArray = field(init=False, repr=False)  # (n, 3)
    _trig_shift: FloatArray = field(init=False, repr=False)  # (n, 3)
    _flange_eff: FloatArray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        if self.convention not in ("dh", "mdh"):
            raise ValueError(f"convention must be 'dh' or 'mdh', got {self.convention!r}")
        a = _as_vector(self.a, "a")
        n = a.shape[0]
        if n == 0:
            raise ValueError("a must have shape (n,) with n >= 1, got (0,)")
        values: dict[str, FloatArray] = {"a": a}
        for name in ("d", "alpha", "theta_offset", "q_min", "q_max", "qd_max"):
            values[name] = _as_vector(getattr(self, name), name, n)
        bad = np.flatnonzero(~(values["q_min"] < values["q_max"]))
        if bad.size:
            i = int(bad[0])
            raise ValueError(
                f"q_min must be < q_max for every joint; joint {i} has q_min={values['q_min'][i]}, "
                f"q_max={values['q_max'][i]}"
            )
        if not np.all(values["qd_max"] > 0.0):
            raise ValueError(f"qd_max must be > 0 for every joint, got {values['qd_max']}")
        values["q_home"] = (
            _as_vector(np.zeros(n), "q_home", n) if self.q_home is None else _as_vector(self.q_home, "q_home", n)
        )
        if self.tau_max is not None:
            values["tau_max"] = _as_vector(self.tau_max, "tau_max", n)
            if not np.all(values["tau_max"] > 0.0):
                raise ValueError(f"tau_max must be > 0 N·m for every joint, got {values['tau_max']}")
        flange = _as_rigid(self.flange, "flange")
        base = _as_rigid(self.base, "base")
        for name, value in values.items():
            object.__setattr__(self, name, value)
        object.__setattr__(self, "flange", flange)
        object.__setattr__(self, "base", base)

        # --- everything below is the MDH form used by the hot path --------------------------------------
        d, alpha = values["d"], values["alpha"]
        if self.convention == "dh":
            alpha_m = np.concatenate(([0.0], alpha[:-1]))
            a_m = np.concatenate(([0.0], a[:-1]))
            ca, sa = np.cos(alpha[-1]), np.sin(alpha[-1])
            tail = np.array([[1.0, 0.0, 0.0, a[-1]], [0.0, ca, -sa, 0.0], [0.0, sa, ca, 0.0], [0.0, 0.0, 0.0, 1.0]])
            flange_eff = tail @ flange
        else:
            alpha_m, a_m, flange_eff = alpha, a, flange.copy()
        ca, sa = np.cos(alpha_m), np.sin(alpha_m)
        # link_i = cos θ_i · Wc_i + sin θ_i · Ws_i + W1_i  (the MDH matrix of the module docstring)
        basis = np.zeros((n, 3, 4, 4))
        basis[:, 0, 0, 0] = 1.0  # cos θ terms
        basis[:, 0, 1, 1] = ca
        basis[:, 0, 2, 1] = sa
        basis[:, 1, 1, 0] = ca  # sin θ terms
        basis[:, 1, 2, 0] = sa
        basis[:, 1, 0, 1] = -1.0
        basis[:, 2, 0, 3] = a_m  # constant terms
        basis[:, 2, 1, 2] = -sa
        basis[:, 2, 2, 2] = ca
        basis[:, 2, 1, 3] = -sa * d
        basis[:, 2, 2, 3] = ca * d
        basis[:, 2, 3, 3] = 1.0
        basis[0] = np.matmul(base, basis[0])  # fold wMb into link 1 (the map is linear in (cos, sin, 1))
        basis = basis.reshape(n, 3, 16)
        # [cos θ, sin θ, 1] = cos(q * [1, 1, 0] + [off, off − π/2, 0])
        trig_scale = np.tile([1.0, 1.0, 0.0], (n, 1))
        off = values["theta_offset"]
        trig_shift = np.stack((off, off - 0.5 * np.pi, np.zeros(n)), axis=1)
        for arr in (basis, trig_scale, trig_shift, flange_eff):
            arr.setflags(write=False)
        object.__setattr__(self, "_basis", basis)
        object.__setattr__(self, "_trig_scale", trig_scale)
        object.__setattr__(self, "_trig_shift", trig_shift)
        object.__setattr__(self, "_flange_eff", flange_eff)

    # ---------------------------------------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of joints."""
        return int(self.a.shape[0])

    def validate_q(self, q: ArrayLike, name: str = "q") -> FloatArray:
        """``q`` as a float array of shape ``(n,)``; ``ValueError`` naming ``name`` if the shape is wrong or a
        value is not finite. Limits are *not* checked (see :meth:`check_within_limits`)."""
        arr = np.asarray(q, dtype=float)
        if arr.shape != self.a.shape:
            raise ValueError(f"{name} must have shape ({self.a.shape[0]},) for {self.name}, got {arr.shape}")
        if not np.isfinite(arr).all():
            raise ValueError(f"{name} must be finite, got {arr}")
        return arr

    def _frames(self, q: ArrayLike) -> FloatArray:
        """World poses, shape ``(n+1, 4, 4)``: joint frames 1…n, then the flange."""
        q = self.validate_q(q)
        return _chain_frames(q, self._trig_scale, self._trig_shift, self._basis, self._flange_eff)

    @staticmethod
    def _world_jacobian(X: FloatArray) -> FloatArray:
        return _world_jacobian_kernel(X)

    @staticmethod
    def _to_flange(J: FloatArray, wMf: FloatArray) -> FloatArray:
        return _to_flange_kernel(J, wMf)

    def fk(self, q: ArrayLike) -> FloatArray:
        """Flange pose ``wMf = wMb · Π_i {}^{i-1}T_i(q_i) · flange`` (4×4) for joint angles ``q`` (rad)."""
        return self._frames(q)[-1]

    def fk_all(self, q: ArrayLike) -> FloatArray:
        """World poses of the joint frames 1…n (z axis = joint axis, origin on it) and finally of the flange,
        shape ``(n+1, 4, 4)``."""
        return self._frames(q)

    def jacobian(self, q: ArrayLike, frame: JacobianFrame = "world") -> FloatArray:
        """6×n geometric Jacobian of the flange twist ``(v, ω)``: ``v`` the linear velocity of the flange
        origin (m/s), ``ω`` the angular velocity (rad/s), per joint rate (rad/s).

        ``frame="world"`` expresses both in world axes; ``frame="flange"`` in flange axes (ViSP ``eJe``).
        """
        if frame not in ("world", "flange"):
            raise ValueError(f"frame must be 'world' or 'flange', got {frame!r}")
        X = self._frames(q)
        J = self._world_jacobian(X)
        return J if frame == "world" else self._to_flange(J, X[-1])

    def kinematics(self, q: ArrayLike) -> KinematicState:
        """Flange pose and both Jacobians from a single forward-kinematics pass (the per-control-step call)."""
        X = self._frames(q)
        J = _world_jacobian_kernel(X)
        wMf = X[-1]
        return KinematicState(wMf, J, _to_flange_kernel(J, wMf))

    def manipulability(self, q: ArrayLike) -> float:
        r"""Yoshikawa manipulability :math:`w = \sqrt{\det(JJ^\top)}` at ``q`` (frame-invariant)."""
        return manipulability_from_jacobian(self._world_jacobian(self._frames(q)))

    def manipulability_gradient(self, q: ArrayLike) -> FloatArray:
        r"""Analytic :math:`\partial w/\partial q` at ``q``, shape ``(n,)`` (zeros at a singularity)."""
        return manipulability_gradient_from_jacobian(self._world_jacobian(self._frames(q)))

    def limit_violation(self, q: ArrayLike) -> FloatArray:
        """How far (rad, ≥ 0) each joint is outside ``[q_min, q_max]``; 0 inside. Shape ``(n,)``."""
        q = self.validate_q(q)
        return np.maximum(self.q_min - q, 0.0) + np.maximum(q - self.q_max, 0.0)

    def within_limits(self, q: ArrayLike) -> bool:
        """Whether every joint is inside ``[q_min, q_max]`` (inclusive)."""
        return not bool(np.any(self.limit_violation(q) > 0.0))

    def check_within_limits(self, q: ArrayLike) -> None:
        """Raise ``ValueError`` naming every joint outside its range (index, value, accepted range, rad)."""
        q = self.validate_q(q)
        bad = np.flatnonzero(self.limit_violation(q) > 0.0)
        if bad.size:
            parts = [
                f"joint {int(i)} (q[{int(i)}]) = {q[i]:.6g} rad outside [{self.q_min[i]:.6g}, {self.q_max[i]:.6g}] rad"
                for i in bad
            ]
            raise ValueError(f"{self.name}: " + "; ".join(parts))

    def with_base(self, base: ArrayLike) -> SerialChain:
        """A copy mounted at ``wMb = base``."""
        return replace(self, base=base)

    def with_flange(self, flange: ArrayLike) -> SerialChain:
        """A copy with another last-joint-to-flange transform (e.g. a tool)."""
        return replace(self, flange=flange)



# ---------------------------------------------------------------------------------------------------------
# compiled kernels of the hot path (see visuomotor._jit)
# ---------------------------------------------------------------------------------------------------------
@jit
def _chain_frames(
    q: FloatArray, trig_scale: FloatArray, trig_shift: FloatArray, basis: FloatArray, flange_eff: FloatArray
) -> FloatArray:
    """Joint frames and flange pose: link_i = cos θ_i·Wc_i + sin θ_i·Ws_i + W1_i, chained from the base."""
    n = q.shape[0]
    X = np.empty((n + 1, 4, 4))
    prev = np.eye(4)
    for i in range(n):
        c0 = math.cos(q[i] * trig_scale[i, 0] + trig_shift[i, 0])
        c1 = math.cos(q[i] * trig_scale[i, 1] + trig_shift[i, 1])
        c2 = math.cos(q[i] * trig_scale[i, 2] + trig_shift[i, 2])
        link = (c0 * basis[i, 0] + c1 * basis[i, 1] + c2 * basis[i, 2]).reshape(4, 4)
        prev = prev @ link
        X[i] = prev
    X[n] = prev @ flange_eff
    return X


@jit
def _world_jacobian_kernel(X: FloatArray) -> FloatArray:
    n = X.shape[0] - 1
    J = np.empty((6, n))
    for i in range(n):
        zx, zy, zz = X[i, 0, 2], X[i, 1, 2], X[i, 2, 2]
        rx, ry, rz = X[n, 0, 3] - X[i, 0, 3], X[n, 1, 3] - X[i, 1, 3], X[n, 2, 3] - X[i, 2, 3]
        J[0, i] = zy * rz - zz * ry
        J[1, i] = zz * rx - zx * rz
        J[2, i] = zx * ry - zy * rx
        J[3, i], J[4, i], J[5, i] = zx, zy, zz
    return J


@jit
def _to_flange_kernel(J: FloatArray, wMf: FloatArray) -> FloatArray:
    Rt = np.ascontiguousarray(wMf[:3, :3].T)
    out = np.empty_like(J)
    out[:3] = Rt @ np.ascontiguousarray(J[:3])
    out[3:] = Rt @ np.ascontiguousarray(J[3:])
    return out
