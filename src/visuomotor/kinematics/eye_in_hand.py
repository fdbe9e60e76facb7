r"""Eye-in-hand camera twist → joint velocities (thesis §2.3.2, eqs. 2.21–2.26, deviation A5/A6).

.. math::
    \dot q = J_e^{†λ}\,{}^eV_c\,v_c + P\,k_0 \Big(\frac{∂w}{∂q}\Big)^{\!\top},\qquad
    w(q) = \sqrt{\det(J J^\top)}

* ``ᵉV_c = twist_transform(eMc)`` (eq. 2.22) maps the camera twist to the flange frame, where ``J_e`` (ViSP
  ``eJe``) expresses the flange twist;
* ``J_e^{†λ}`` is a damped inverse (:mod:`visuomotor.kinematics.dls`);
* ``P`` is the exact projector ``I − J⁺J`` by default, or the thesis' leaky ``I − J^{†λ}J``; the leakage
  ``‖J P q̇₀‖`` is reported each step; ``q̇₀`` may also carry a joint-limit avoidance term
  (:func:`~visuomotor.kinematics.limits.joint_limit_avoidance`, off by default as in the thesis);
* the result is scaled into the joint velocity limits and clamped so one step never crosses a position limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from visuomotor._jit import jit
from visuomotor.kinematics.dls import _MODE_CODES, DAMPING_MODES, DampingMode, _dls_and_projector
from visuomotor.kinematics.limits import _enforce, _scale, joint_limit_avoidance
from visuomotor.kinematics.nullspace import dls_projector
from visuomotor.robots.serial import MANIPULABILITY_EPS, _w_and_gradient
from visuomotor.spatial import twist_transform

FloatArray = NDArray[np.float64]


class _Kin(Protocol):
    wMf: FloatArray
    J_world: FloatArray
    J_flange: FloatArray


class _Chain(Protocol):
    q_min: FloatArray
    q_max: FloatArray
    qd_max: FloatArray

    def kinematics(self, q: FloatArray) -> _Kin: ...


@dataclass
class JointCommand:
    """One joint-velocity command and its diagnostics."""

    qd: FloatArray  # (n,) rad/s, within limits
    manipulability: float
    leakage: float  # ‖J P q̇0‖ of the secondary task (m/s and rad/s mixed, as a 6-vector norm)
    velocity_scale: float  # ≥ 1 if q̇ was scaled into the velocity limits
    clamped: NDArray[np.bool_]  # joints clamped by the position limits this step
    wMf: FloatArray  # flange pose at q (before the step)


@dataclass
class EyeInHandController:
    """Maps a camera twist to joint velocities for a camera rigidly mounted on the flange (``eMc``)."""

    robot: _Chain
    eMc: FloatArray
    damping: float = 0.1
    damping_mode: DampingMode = "absolute_squared"
    null_space_gain: float = 0.0  # k0 of eq. 2.25; 0 disables the manipulability task
    projector: Literal["exact", "dls"] = "exact"
    joint_limit_margin: float = 0.01
    joint_limit_gain: float = 0.0  # gain of the joint-limit avoidance secondary task; 0 disables it
    joint_limit_band: float = 0.1  # activation band, fraction of each joint range

    def __post_init__(self) -> None:
        self.eVc = twist_transform(self.eMc)

    def command(self, q: FloatArray, v_c: FloatArray, dt: float, kinematics: _Kin | None = None) -> JointCommand:
        """Joint velocities (rad/s) realising camera twist ``v_c`` (camera frame) from configuration ``q``.

        ``kinematics`` may pass ``robot.kinematics(q)`` when the caller has already computed it.
        """
        return self.command_many(q, np.asarray(v_c, dtype=float)[None, :], dt, kinematics)[0]

    def command_many(self, q: FloatArray, V_c: FloatArray, dt: float, kinematics: _Kin | None = None) -> list[JointCommand]:
        """:meth:`command` for several camera twists (rows of ``V_c``, shape (k, 6)) at the same ``q``: one SVD,
        one manipulability gradient and one projector serve all of them (e.g. several experts' proposals)."""
        if self.damping_mode not in _MODE_CODES:
            raise ValueError(f"damping mode must be one of {DAMPING_MODES}, got {self.damping_mode!r}")
        ks = self.robot.kinematics(q) if kinematics is None else kinematics
        q = np.ascontiguousarray(q, dtype=float)
        J_e = np.ascontiguousarray(ks.J_flange, dtype=float)
        n = J_e.shape[1]
        qd0_extra = np.zeros(n)
        if self.joint_limit_gain > 0.0:
            qd0_extra += self.joint_limit_gain * joint_limit_avoidance(q, self.robot.q_min, self.robot.q_max,
                                                                       self.joint_limit_band)
        P_dls = dls_projector(J_e, self.damping) if self.projector == "dls" else _NO_MATRIX
        QD, scale, clamped, w, leak = _joint_commands(
            J_e, np.ascontiguousarray(ks.J_world, dtype=float), self.eVc,
            np.ascontiguousarray(np.atleast_2d(np.asarray(V_c, dtype=float))), q, float(dt), float(self.damping),
            _MODE_CODES[self.damping_mode], float(self.null_space_gain), qd0_extra,
            self.null_space_gain > 0.0 or self.joint_limit_gain > 0.0, P_dls,
            np.asarray(self.robot.q_min, dtype=float), np.asarray(self.robot.q_max, dtype=float),
            np.asarray(self.robot.qd_max, dtype=float), float(self.joint_limit_margin))
        return [JointCommand(qd=QD[i], manipulability=w, leakage=leak, velocity_scale=float(scale[i]),
                             clamped=clamped[i], wMf=ks.wMf) for i in range(QD.shape[0])]


_NO_MATRIX = np.zeros((0, 0))  # "no DLS projector: use the exact one"
_NO_MATRIX.setflags(write=False)


@jit
def _joint_commands(
    J_e: FloatArray, J_world: FloatArray, eVc: FloatArray, V_c: FloatArray, q: FloatArray, dt: float,
    damping: float, mode: int, null_space_gain: float, qd0_extra: FloatArray, secondary: bool, P_dls: FloatArray,
    q_min: FloatArray, q_max: FloatArray, qd_max: FloatArray, margin: float,
) -> tuple[FloatArray, FloatArray, NDArray[np.bool_], float, float]:
    """Kernel of :meth:`EyeInHandController.command_many` (eqs. 2.21–2.26).

    ``J_e`` / ``J_world``: the flange Jacobian in flange / world axes (6 × n); ``eVc`` (6 × 6); ``V_c`` (k, 6)
    camera twists (m/s, rad/s, camera frame). With ``secondary``, ``q̇₀ = k₀ ∂w/∂q + qd0_extra`` is projected by
    the exact ``I − J⁺J`` (or by ``P_dls`` when that is n × n) and added to every solution; then each row is
    scaled into ``qd_max`` and clamped to the position limits (``margin``, one step ``dt``).

    Returns ``(q̇ (k, n) rad/s, velocity scale (k,), clamped (k, n), w = Π σᵢ(J_e), leakage ‖J_e P q̇₀‖)``.
    """
    m, k = J_e.shape[0], V_c.shape[0]
    X = np.zeros((m, k))  # the twists in the flange frame, as columns: eVc V_cᵀ (products written out)
    for i in range(m):
        for j in range(k):
            for c in range(V_c.shape[1]):
                X[i, j] += eVc[i, c] * V_c[j, c]
    QD, P, w = _dls_and_projector(J_e, X, damping, mode, 0.05, 1e-6)
    n = QD.shape[0]
    Pqd0 = np.zeros(n)
    leak = 0.0
    if secondary:
        qd0 = null_space_gain * _w_and_gradient(J_world, MANIPULABILITY_EPS)[1] if null_space_gain > 0.0 \
            else np.zeros(n)
        qd0 = qd0 + qd0_extra
        if P_dls.shape[0] == n:
            P = P_dls
        for i in range(n):
            for j in range(n):
                Pqd0[i] += P[i, j] * qd0[j]
        sq = 0.0  # ‖J P q̇0‖², see visuomotor.kinematics.nullspace.leakage
        for i in range(m):
            acc = 0.0
            for j in range(n):
                acc += J_e[i, j] * Pqd0[j]
            sq += acc * acc
        leak = math.sqrt(sq)
    out = np.empty((k, n))
    scale = np.empty(k)
    clamped = np.empty((k, n), dtype=np.bool_)
    for i in range(k):
        qd, scale[i] = _scale(QD[:, i] + Pqd0, qd_max)
        out[i], clamped[i] = _enforce(q, qd, dt, q_min, q_max, margin)
    return out, scale, clamped, w, leak
