r"""Eye-in-hand camera twist → joint velocities (thesis §2.3.2, eqs. 2.21–2.26, errata A5/A6).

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

from dataclasses import dataclass
from typing import Literal, Protocol

import numpy as np
from numpy.typing import NDArray

from visuomotor.kinematics.dls import DampingMode, dls_solve_and_projector
from visuomotor.kinematics.limits import _enforce, _scale, joint_limit_avoidance
from visuomotor.kinematics.nullspace import dls_projector
from visuomotor.robots.serial import manipulability_gradient_from_jacobian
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
        ks = self.robot.kinematics(q) if kinematics is None else kinematics
        J_e = ks.J_flange
        QD, P_exact, w = dls_solve_and_projector(J_e, self.eVc @ np.asarray(V_c, dtype=float).T, self.damping,
                                                 self.damping_mode)
        Pqd0 = None
        leak = 0.0
        if self.null_space_gain > 0.0 or self.joint_limit_gain > 0.0:
            qd0 = (self.null_space_gain * manipulability_gradient_from_jacobian(ks.J_world)
                   if self.null_space_gain > 0.0 else np.zeros(J_e.shape[1]))
            if self.joint_limit_gain > 0.0:
                qd0 += self.joint_limit_gain * joint_limit_avoidance(
                    q, self.robot.q_min, self.robot.q_max, self.joint_limit_band
                )
            P = P_exact if self.projector == "exact" else dls_projector(J_e, self.damping)
            Pqd0 = P @ qd0
            leak = float(np.linalg.norm(J_e @ Pqd0))  # ‖J P q̇0‖, see visuomotor.kinematics.nullspace.leakage
        out = []
        for i in range(QD.shape[1]):
            qd = QD[:, i] if Pqd0 is None else QD[:, i] + Pqd0
            qd, scale = _scale(qd, self.robot.qd_max)
            qd, clamped = _enforce(q, qd, float(dt), self.robot.q_min, self.robot.q_max, self.joint_limit_margin)
            out.append(JointCommand(qd=qd, manipulability=w, leakage=leak, velocity_scale=scale, clamped=clamped,
                                    wMf=ks.wMf))
        return out
