r"""FDM baseline of thesis ch. 4: forward-dynamics (virtual-model) Cartesian control of a position-servoed arm.

Thesis eqs. 4.6–4.7: :math:`\ddot q = H^{-1}J^\top f` (no gravity, no Coriolis, the model's ``q̇ ≈ 0``),
:math:`f = K_p e + K_d \dot e`. Gains: FDM-H ``K_p = diag(100, 100, 1000, 10, 10, 10)``, FDM-L
``K_p = diag(10, 10, 200, 1, 1, 1)``, both ``K_d = diag(1, 1, 1, 0.1, 0.1, 0.1)`` (:func:`fdm_h`,
:func:`fdm_l`).

The loop is the one of the FZI ``cartesian_controllers`` forward-dynamics solver (a public ROS package),
written from its description. Each call of :meth:`FDMController.command`:

1. synchronise the internal model with the measured joints, ``q = q_last = q_measured`` (the internal joint
   velocity ``q̇_last`` is kept);
2. ``iterations`` times, with the fixed internal period ``dt_int`` (0.02 s, independent of the call period):

   a. error in world (= base) axes: ``e = (p_target − p, θu(R_target Rᵀ))`` with the norms of the two halves
      clamped to ``max_distance`` (m) and ``max_angle`` (rad);
   b. per-axis PD: ``u = K_p e + K_d (e − e_prev)/dt_int`` (``e_prev = e`` on the first iteration after
      :meth:`~FDMController.reset`, i.e. no derivative kick), ``f = error_scale · u``;
   c. ``q̈ = H(q)⁻¹ J(q)ᵀ f`` with ``J`` the TCP Jacobian in world axes and ``H`` the chosen mass model;
   d. explicit Euler with global damping: ``q = q_last + q̇_last dt_int``, ``q̇ = (q̇_last + q̈ dt_int)·damping``;
   e. clamp ``q`` to the joint limits (and zero the velocity components that point further out — so that a
      joint parked at its limit does not wind up; FZI only clamps the position);
      ``q_last, q̇_last = q, q̇``;

3. joint-speed limit: the step ``q − q_measured`` is scaled uniformly (keeping its direction) so that no joint
   moves more than ``qd_max · dt`` in this call, and ``q̇_last`` is scaled by the same factor (anti-windup);
   the result is the position command.

Mass models (``FDMConfig.mass_model``): ``"iiwa"`` — the rigid-body H of the LBR iiwa 14 with a 0.5 kg tool
(:func:`visuomotor.robots.dynamics.iiwa14_inertia`); ``"fzi"`` — FZI's conditioned model (0.1 kg links, 1 kg /
1 kg·m² end link, :func:`~visuomotor.robots.dynamics.fzi_inertia`). A custom model can be passed to the
controller.

Stability: along one Cartesian axis with effective mass ``m`` the update is the linear map
of :func:`axis_iteration_matrix` on ``(x_k, v_k, e_{k−1})``. With ``dt_int = 0.02``, ``damping = 0.9``, FDM-H's
z gain (K_p = 1000, K_d = 1) has spectral radius 1.118 for FZI's 1 kg end mass — unstable — and 0.984 for 5 kg
(stable from ≈ 3.4 kg). The real iiwa has Λ_zz ≈ 4.2 kg at the test pose (stable) but only ≈ 0.001 kg·m² about
the tool axis (the bare link-7 + tool inertia, no motor inertia in the rigid-body model), where both thesis
rotational gains are unstable; see :func:`axis_spectral_radius` and the module tests.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from visuomotor.robots.dynamics import (
    LinkInertia,
    MassModel,
    _mass_matrix_kernel,
    armature_vector,
    as_mass_model,
    fzi_inertia,
    iiwa14_inertia,
)
from visuomotor.robots.serial import SerialChain
from visuomotor.spatial import thetau_from_rotation

FloatArray = NDArray[np.float64]
MassModelName = Literal["iiwa", "fzi"]

FDM_H_KP = (100.0, 100.0, 1000.0, 10.0, 10.0, 10.0)
FDM_L_KP = (10.0, 10.0, 200.0, 1.0, 1.0, 1.0)
FDM_KD = (1.0, 1.0, 1.0, 0.1, 0.1, 0.1)


def _positive(name: str, value: float, *, strict: bool = True, upper: float | None = None) -> float:
    v = float(value)
    ok = math.isfinite(v) and (v > 0.0 if strict else v >= 0.0) and (upper is None or v <= upper)
    if not ok:
        rng = f"{'(' if strict else '['}0, {upper if upper is not None else '∞'}{']' if upper is not None else ')'}"
        raise ValueError(f"{name} must be finite and in {rng}, got {value!r}")
    return v


@dataclass(frozen=True, eq=False)
class FDMConfig:
    """Parameters of the FDM loop (see the module docstring).

    Attributes:
        K_p: (6,) stiffness, > 0 — N/m for the translation rows, N·m/rad for the rotation rows.
        K_d: (6,) damping, ≥ 0 — N·s/m, N·m·s/rad (multiplies the finite-difference error rate).
        dt_int: internal integration period, s, > 0 (FZI: 0.02, independent of the call period).
        iterations: internal iterations per call, integer ≥ 1 (FZI default 1).
        damping: velocity factor per iteration, in (0, 1] (FZI: 0.9).
        error_scale: overall gain on the PD output, > 0 (FZI default 1.0).
        max_distance: clamp of the translational error norm, m, > 0 (FZI: 1.0).
        max_angle: clamp of the rotational error norm, rad, in (0, π] (FZI: 1.0).
        mass_model: ``"iiwa"`` (rigid-body LBR iiwa 14 + tool) or ``"fzi"`` (conditioned).
        tool_mass: tool mass (kg, ≥ 0) of the ``"iiwa"`` model, a point mass at the TCP.
    """

    K_p: FloatArray
    K_d: FloatArray
    dt_int: float = 0.02
    iterations: int = 1
    damping: float = 0.9
    error_scale: float = 1.0
    max_distance: float = 1.0
    max_angle: float = 1.0
    mass_model: MassModelName = "iiwa"
    tool_mass: float = 0.5
    armature: float | tuple[float, ...] = 0.0

    def __post_init__(self) -> None:
        for name, strict in (("K_p", True), ("K_d", False)):
            g = np.array(getattr(self, name), dtype=float)
            if g.shape != (6,):
                raise ValueError(f"{name} must have shape (6,) (x, y, z, rx, ry, rz), got {g.shape}")
            if not np.isfinite(g).all() or not (np.all(g > 0.0) if strict else np.all(g >= 0.0)):
                raise ValueError(f"{name} must be finite and {'> 0' if strict else '>= 0'} on every axis, got {g}")
            g.setflags(write=False)
            object.__setattr__(self, name, g)
        object.__setattr__(self, "dt_int", _positive("dt_int", self.dt_int, upper=1.0))
        if isinstance(self.iterations, bool) or not isinstance(self.iterations, (int, np.integer)) or not (
            1 <= self.iterations <= 1000
        ):
            raise ValueError(f"iterations must be an integer in [1, 1000], got {self.iterations!r}")
        object.__setattr__(self, "iterations", int(self.iterations))
        object.__setattr__(self, "damping", _positive("damping", self.damping, upper=1.0))
        object.__setattr__(self, "error_scale", _positive("error_scale", self.error_scale))
        object.__setattr__(self, "max_distance", _positive("max_distance", self.max_distance))
        object.__setattr__(self, "max_angle", _positive("max_angle", self.max_angle, upper=math.pi))
        if self.mass_model not in ("iiwa", "fzi"):
            raise ValueError(f"mass_model must be 'iiwa' or 'fzi', got {self.mass_model!r}")
        object.__setattr__(self, "tool_mass", _positive("tool_mass", self.tool_mass, strict=False))
        a = np.array(self.armature, dtype=float)
        if a.ndim > 1 or not np.isfinite(a).all() or np.any(a < 0.0):
            raise ValueError(f"armature must be a finite scalar or per-joint vector >= 0 (kg·m²), got {self.armature!r}")
        object.__setattr__(self, "armature", float(a) if a.ndim == 0 else tuple(float(x) for x in a))

    def with_(self, **changes: object) -> FDMConfig:
        """A validated copy with some fields replaced."""
        return replace(self, **changes)


def fdm_h(**overrides: object) -> FDMConfig:
    """Thesis FDM-H: ``K_p = diag(100, 100, 1000, 10, 10, 10)``, ``K_d = diag(1, 1, 1, 0.1, 0.1, 0.1)``."""
    return FDMConfig(**{"K_p": FDM_H_KP, "K_d": FDM_KD, **overrides})  # type: ignore[arg-type]


def fdm_l(**overrides: object) -> FDMConfig:
    """Thesis FDM-L: ``K_p = diag(10, 10, 200, 1, 1, 1)``, ``K_d = diag(1, 1, 1, 0.1, 0.1, 0.1)``."""
    return FDMConfig(**{"K_p": FDM_L_KP, "K_d": FDM_KD, **overrides})  # type: ignore[arg-type]


# ---------------------------------------------------------------------------------------------------------
# one-axis linear analysis (see the module docstring)
# ---------------------------------------------------------------------------------------------------------
def axis_iteration_matrix(mass: float, kp: float, kd: float, dt_int: float = 0.02, damping: float = 0.9) -> FloatArray:
    r"""3×3 matrix ``A`` of one internal iteration along one axis of effective mass ``mass`` (kg or kg·m²),
    target at 0, state ``s_k = (x_k, v_k, e_{k−1})`` with ``e_k = −x_k``:

    .. math::
        x_{k+1} = x_k + v_k\,dt, \quad
        v_{k+1} = d\,\big(v_k + \tfrac{dt}{m}\,(K_p e_k + K_d (e_k - e_{k-1})/dt)\big), \quad e_k^{prev} = e_k,

    exactly steps 2a–2d of the loop (``error_scale`` = 1, no clamps)."""
    m = _positive("mass", mass)
    kp, kd = _positive("kp", kp), _positive("kd", kd, strict=False)
    dt, d = _positive("dt_int", dt_int), _positive("damping", damping, upper=1.0)
    return np.array([
        [1.0, dt, 0.0],
        [-d * dt / m * (kp + kd / dt), d, -d * kd / m],
        [-1.0, 0.0, 0.0],
    ])


def axis_spectral_radius(mass: float, kp: float, kd: float, dt_int: float = 0.02, damping: float = 0.9) -> float:
    """Spectral radius of :func:`axis_iteration_matrix` (< 1: the axis converges)."""
    return float(np.max(np.abs(np.linalg.eigvals(axis_iteration_matrix(mass, kp, kd, dt_int, damping)))))


# ---------------------------------------------------------------------------------------------------------
# the controller
# ---------------------------------------------------------------------------------------------------------
def _clamp_norm(v: FloatArray, limit: float) -> FloatArray:
    n = math.sqrt(float(v @ v))
    return v * (limit / n) if n > limit else v


class FDMController:
    """Forward-dynamics Cartesian position controller (thesis FDM baseline, FZI loop).

    Args:
        chain: the arm; its flange is the controlled TCP (``iiwa14_r820(tool_length=0.36017)`` for the cutter).
        config: :class:`FDMConfig` (default :func:`fdm_h`).
        inertias: optional explicit mass model (one :class:`LinkInertia` per joint in the chain's joint
            frames, or a :class:`MassModel`); overrides ``config.mass_model``.

    Usage: ``reset(q0)`` then, every control period ``dt``, ``q_cmd = command(q_measured, wMt_target, dt)``.
    """

    def __init__(
        self,
        chain: SerialChain,
        config: FDMConfig | None = None,
        inertias: Sequence[LinkInertia] | MassModel | None = None,
    ) -> None:
        if not isinstance(chain, SerialChain):
            raise TypeError(f"chain must be a SerialChain, got {type(chain).__name__}")
        self.chain = chain
        self.config = fdm_h() if config is None else config
        if not isinstance(self.config, FDMConfig):
            raise TypeError(f"config must be an FDMConfig, got {type(self.config).__name__}")
        if inertias is None:
            if self.config.mass_model == "fzi":
                inertias = fzi_inertia(chain.n)
            else:
                if chain.n != 7:
                    raise ValueError(f"mass_model 'iiwa' needs the 7-joint iiwa14_r820 chain, got n={chain.n}")
                inertias = iiwa14_inertia(float(chain.d[-1]), tool_mass=self.config.tool_mass)
        self.model = as_mass_model(inertias, chain.n)
        try:
            self._armature = armature_vector(self.config.armature, chain.n)
        except ValueError as exc:
            raise ValueError(f"config.armature: {exc}") from None
        self._q: FloatArray | None = None
        self._qd = np.zeros(chain.n)
        self._e_prev: FloatArray | None = None

    # -----------------------------------------------------------------------------------------------
    @property
    def q(self) -> FloatArray | None:
        """Internal joint positions after the last call (rad), ``None`` before :meth:`reset`."""
        return None if self._q is None else self._q.copy()

    @property
    def qd(self) -> FloatArray:
        """Internal joint velocities (rad/s of internal time)."""
        return self._qd.copy()

    def reset(self, q: ArrayLike) -> None:
        """Start from joint positions ``q`` (rad) at rest: ``q̇ = 0``, no previous error."""
        self._q = self.chain.validate_q(q, "q").copy()
        self._qd = np.zeros(self.chain.n)
        self._e_prev = None

    def error(self, q: ArrayLike, wMt_target: ArrayLike) -> FloatArray:
        """Clamped pose error ``(p_t − p, θu(R_t Rᵀ))`` (6,) in world axes at joint positions ``q``."""
        wMf = self.chain.fk(q)
        T = np.asarray(wMt_target, dtype=float)
        return self._error(wMf, T)

    def _error(self, wMf: FloatArray, T: FloatArray) -> FloatArray:
        c = self.config
        e = np.empty(6)
        e[:3] = _clamp_norm(T[:3, 3] - wMf[:3, 3], c.max_distance)
        e[3:] = _clamp_norm(thetau_from_rotation(T[:3, :3] @ wMf[:3, :3].T), c.max_angle)
        return e

    def _check_target(self, wMt_target: ArrayLike) -> FloatArray:
        T = np.asarray(wMt_target, dtype=float)
        if T.shape != (4, 4):
            raise ValueError(f"wMt_target must be a 4x4 homogeneous matrix, got shape {T.shape}")
        if not np.isfinite(T).all():
            raise ValueError(f"wMt_target must be finite, got\n{T}")
        R = T[:3, :3]
        if not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0.0:
            raise ValueError(f"wMt_target must be a rigid transform (orthonormal rotation, det +1), got\n{T}")
        return T

    def command(self, q_measured: ArrayLike, wMt_target: ArrayLike, dt: float) -> FloatArray:
        """Joint position command (7,) for the target TCP pose ``wMt_target`` (4×4, world), given the measured
        joint positions (rad) and the control period ``dt`` (s, > 0; only used for the joint-speed limit)."""
        chain, c = self.chain, self.config
        qm = chain.validate_q(q_measured, "q_measured")
        T = self._check_target(wMt_target)
        dt = _positive("dt", dt, upper=10.0)
        if self._q is None:
            self.reset(qm)
        model = self.model
        q_last = qm.copy()
        qd_last = self._qd
        e_prev = self._e_prev
        h, d = c.dt_int, c.damping
        Kp, Kd = c.K_p, c.K_d
        diag, arm = np.diag_indices(chain.n), self._armature
        for _ in range(c.iterations):
            X = chain.fk_all(q_last)
            e = self._error(X[-1], T)
            de = np.zeros(6) if e_prev is None else (e - e_prev) / h
            e_prev = e
            f = c.error_scale * (Kp * e + Kd * de)
            H = _mass_matrix_kernel(X, model.masses, model.coms, model.inertias)
            H[diag] += arm
            J = _tcp_jacobian(X)
            qdd = np.linalg.solve(H, J.T @ f)
            q = q_last + qd_last * h
            qd = (qd_last + qdd * h) * d
            lo, hi = q < chain.q_min, q > chain.q_max
            if lo.any() or hi.any():
                q = np.clip(q, chain.q_min, chain.q_max)
                qd = np.where((lo & (qd < 0.0)) | (hi & (qd > 0.0)), 0.0, qd)
            q_last, qd_last = q, qd
        step = q_last - qm
        allowed = chain.qd_max * dt
        big = np.abs(step) > allowed
        if big.any():
            s = float(np.min(allowed[big] / np.abs(step[big])))
            step = step * s
            qd_last = qd_last * s
        q_cmd = qm + step
        self._q, self._qd, self._e_prev = q_cmd.copy(), qd_last, e_prev
        return q_cmd


def _tcp_jacobian(X: FloatArray) -> FloatArray:
    """World geometric Jacobian (6×n) of the flange/TCP from the frames of ``fk_all``."""
    z = X[:-1, :3, 2]
    r = X[-1, :3, 3] - X[:-1, :3, 3]
    J = np.empty((6, z.shape[0]))
    J[0] = z[:, 1] * r[:, 2] - z[:, 2] * r[:, 1]
    J[1] = z[:, 2] * r[:, 0] - z[:, 0] * r[:, 2]
    J[2] = z[:, 0] * r[:, 1] - z[:, 1] * r[:, 0]
    J[3:] = z.T
    return J
