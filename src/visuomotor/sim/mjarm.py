r"""Arms in MuJoCo dynamics: torque-actuated chains and the torque controllers that drive them.

An arm is generated from its kinematic table (:func:`~visuomotor.sim.mujoco_scene.chain_mjcf`) with link inertias
(:func:`~visuomotor.robots.dynamics.link_inertias`), a reflected rotor inertia (armature) and viscous friction per
joint, and one ``<motor>`` per joint whose ``ctrlrange`` is the joint torque limit. :class:`MjArm` binds such an
arm inside a compiled model and applies torques; every controller here adds **gravity and Coriolis
compensation** — MuJoCo's bias force ``qfrc_bias`` of the arm's own degrees of freedom, plus the gravity of a
declared payload held by the tool (as Franka's "set load") — and every torque is clipped to ``tau_max``.

Controllers (torque ``τ`` in N·m, world-frame Jacobian ``J`` of the tool-centre point, ``ξ = (v, ω)``):

* :class:`JointImpedance` — :math:`τ = K_q (q_r - q) + D_q (\dot q_r - \dot q) + b(q, \dot q)`, the interface a
  velocity-commanding visual servo uses (the reference is integrated from the commanded joint velocities);
* :class:`CartesianImpedance` — :math:`τ = J^\top\big(K (x_r ⊖ x) - D\,J\dot q\big) + N\,τ_0 + b`, with
  :math:`x_r ⊖ x = (p_r - p,\; θu(R_r R^\top))` in world axes, :math:`D = 2ζ\sqrt{K}` (unit-mass convention of
  Franka's example controllers) and :math:`N = I - J^\top (J^\top)^+` projecting a joint-posture task ``τ_0``.

Limits: both controllers add a spring that pushes a joint back once it is within ``limit_band`` rad of its range
(MuJoCo's joint limits stay as hard stops behind it) and a damping torque on any joint faster than
``velocity_fraction · qd_max``; :class:`LimitMonitor` counts what still gets through (torque saturation, joint
range, joint speed), so a benchmark can report violations instead of hiding them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from visuomotor._jit import jit
from visuomotor.robots.serial import SerialChain, _chain_frames, _world_jacobian_kernel
from visuomotor.spatial.transforms import _thetau

FloatArray = NDArray[np.float64]
GRAVITY = np.array([0.0, 0.0, -9.81])

#: default reflected rotor inertia (kg·m²) and viscous joint friction (N·m·s/rad) by robot
ARMATURE = {"panda": 0.1, "iiwa": 0.2, "ur10e": 0.2}
JOINT_DAMPING = {"panda": 0.5, "iiwa": 1.0, "ur10e": 1.0}


def actuators_mjcf(robot: SerialChain, prefix: str) -> str:
    """One torque ``<motor>`` per joint of ``robot`` (names ``{prefix}tau{i}``), ``ctrlrange = ±tau_max``."""
    if robot.tau_max is None:
        raise ValueError(f"{robot.name} has no torque limits (tau_max): it cannot be simulated in dynamics")
    return "\n".join(
        f'<motor name="{prefix}tau{i + 1}" joint="{prefix}q{i + 1}" ctrlrange="{-t:.6g} {t:.6g}" ctrllimited="true"/>'
        for i, t in enumerate(robot.tau_max))


@dataclass
class LimitMonitor:
    """Counts of control steps in which a limit was reached (after the controller's own guards)."""

    torque_saturated: int = 0  # a commanded torque was clipped to tau_max
    joint_range: int = 0  # a joint beyond its range (MuJoCo's hard stop engaged)
    joint_speed: int = 0  # a joint faster than qd_max
    steps: int = 0
    max_speed_ratio: float = 0.0  # max |q̇_i| / qd_max_i seen
    max_torque_ratio: float = 0.0  # max |τ_i| / tau_max_i commanded before clipping

    def as_dict(self) -> dict[str, Any]:
        return dict(self.__dict__)


class MjArm:
    """One serial arm inside a compiled MuJoCo model (joints ``{prefix}q{i}``, motors ``{prefix}tau{i}``).

    ``robot`` must be the chain the MJCF was generated from (mounted at the same base): :meth:`kinematics` uses
    its analytic forward kinematics, which equals MuJoCo's (``tests/test_mjarm.py``). ``fMt`` is the tool-centre
    point in the flange frame.
    """

    def __init__(self, model: Any, data: Any, robot: SerialChain, prefix: str, fMt: FloatArray | None = None) -> None:
        import mujoco

        if robot.tau_max is None:
            raise ValueError(f"{robot.name} has no torque limits (tau_max)")
        self.model, self.data, self.robot, self.prefix = model, data, robot, prefix
        n = robot.n
        jid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, f"{prefix}q{i + 1}") for i in range(n)]
        aid = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{prefix}tau{i + 1}") for i in range(n)]
        if min(jid) < 0 or min(aid) < 0:
            raise ValueError(f"model has no arm with prefix {prefix!r} (joints {prefix}q1…, motors {prefix}tau1…)")
        self.qpos_idx = _as_index([model.jnt_qposadr[j] for j in jid])
        self.dof_idx = _as_index([model.jnt_dofadr[j] for j in jid])
        self.act_idx = _as_index(aid)
        self.flange_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, f"{prefix}flange")
        self.fMt = np.ascontiguousarray(np.eye(4) if fMt is None else np.asarray(fMt, dtype=float))
        self.tau_max = np.asarray(robot.tau_max, dtype=float)
        self.payload_mass = 0.0  # kg held by the tool beyond its own mass (declared by the skill)
        self.payload_com_f = np.zeros(3)  # payload centre of mass in the flange frame
        self.last_tau = np.zeros(n)
        self._stats = np.zeros(6)  # torque_saturated, joint_range, joint_speed, steps, max speed, max torque ratio
        self._chain = (robot._trig_scale, robot._trig_shift, robot._basis, robot._flange_eff)

    # ------------------------------------------------------------------------------------------ state
    @property
    def n(self) -> int:
        return self.robot.n

    @property
    def q(self) -> FloatArray:
        return self.data.qpos[self.qpos_idx].copy()

    @property
    def qd(self) -> FloatArray:
        return self.data.qvel[self.dof_idx].copy()

    def set_q(self, q: FloatArray) -> None:
        """Place the arm at ``q`` at rest (call ``mj_forward`` afterwards)."""
        self.data.qpos[self.qpos_idx] = q
        self.data.qvel[self.dof_idx] = 0.0

    def frames(self, q: FloatArray | None = None) -> FloatArray:
        """World poses of the joint frames and the flange, ``(n+1, 4, 4)`` (the chain's analytic FK)."""
        return _chain_frames(np.ascontiguousarray(self.q if q is None else q, dtype=float), *self._chain)

    def tcp_state(self, q: FloatArray | None = None) -> tuple[FloatArray, FloatArray]:
        """TCP pose ``wMt`` and its 6×n world Jacobian (velocity of the TCP point, angular velocity)."""
        return _tcp_state(self.frames(q), self.fMt)

    def wMt(self) -> FloatArray:
        """Current TCP pose in the world."""
        return self.frames()[-1] @ self.fMt

    def bias(self) -> FloatArray:
        """Gravity + Coriolis torques of the arm (and its tool), plus the declared payload's gravity."""
        b = self.data.qfrc_bias[self.dof_idx].copy()
        if self.payload_mass > 0.0:
            b += _payload_torque(self.frames(), self.payload_com_f, self.payload_mass)
        return b

    def apply(self, tau: FloatArray) -> FloatArray:
        """Clip ``tau`` to the torque limits, write it to the motors, update the limit monitor; returns it."""
        r = self.robot
        tau = _clip_and_count(np.asarray(tau, dtype=float), self.tau_max, self.data.qpos[self.qpos_idx],
                              self.data.qvel[self.dof_idx], r.q_min, r.q_max, r.qd_max, self._stats)
        self.data.ctrl[self.act_idx] = tau
        self.last_tau = tau
        return tau

    @property
    def monitor(self) -> LimitMonitor:
        """Limit counters since the last :meth:`reset_monitor`."""
        st = self._stats
        return LimitMonitor(torque_saturated=int(st[0]), joint_range=int(st[1]), joint_speed=int(st[2]),
                            steps=int(st[3]), max_speed_ratio=float(st[4]), max_torque_ratio=float(st[5]))

    def reset_monitor(self) -> None:
        self._stats[:] = 0.0

    # ------------------------------------------------------------------------------------------ fused steps
    def _contiguous(self) -> tuple[int, int, int]:
        if not all(isinstance(i, slice) for i in (self.qpos_idx, self.dof_idx, self.act_idx)):
            raise ValueError("the fused controllers need the arm's joints, dofs and motors to be contiguous")
        return self.qpos_idx.start, self.dof_idx.start, self.act_idx.start  # type: ignore[union-attr]

    def _limits(self, guard: "LimitGuard") -> FloatArray:
        """Per-joint limits and the guard's settings packed for the compiled steps (cached)."""
        key = (guard.band, guard.stiffness, guard.velocity_fraction, guard.velocity_damping)
        if getattr(self, "_limits_key", None) != key:
            r = self.robot
            L = np.zeros((6, self.n))
            L[0], L[1], L[2], L[3] = r.q_min, r.q_max, r.qd_max, self.tau_max
            L[4, :4] = key
            self._limits_arr, self._limits_key = L, key
        return self._limits_arr

    def step_joint(self, ctrl: "JointImpedance", q_ref: FloatArray, qd_ref: FloatArray | None = None) -> None:
        """Joint impedance + bias + guard, clipped and written to the motors in one compiled call (the same
        torque as ``apply(ctrl.torque(self, q_ref, qd_ref))``)."""
        qa, da, ca = self._contiguous()
        d = self.data
        self.last_tau = _joint_step(
            d.qpos, d.qvel, d.qfrc_bias, d.ctrl, qa, da, ca, np.asarray(q_ref, dtype=float),
            _ZERO_N[: self.n] if qd_ref is None else np.asarray(qd_ref, dtype=float), ctrl.stiffness, ctrl.damping,
            self._limits(ctrl.guard), *self._chain, self.payload_mass, self.payload_com_f, self._stats)

    def step_cartesian(self, ctrl: "CartesianImpedance", wMt_ref: FloatArray, twist_ref: FloatArray | None = None,
                       wrench_ff: FloatArray | None = None) -> None:
        """Cartesian impedance + bias + guard in one compiled call (as ``apply(ctrl.torque(...))``)."""
        qa, da, ca = self._contiguous()
        d = self.data
        K = np.asarray(ctrl.stiffness, dtype=float)
        q0 = self.robot.q_home if ctrl.q_posture is None else ctrl.q_posture
        gains = np.array([ctrl.damping_ratio, ctrl.max_wrench[0], ctrl.max_wrench[1], ctrl.posture_stiffness])
        self.last_tau = _cartesian_step(
            d.qpos, d.qvel, d.qfrc_bias, d.ctrl, qa, da, ca, *self._chain, self.fMt,
            np.ascontiguousarray(wMt_ref, dtype=float), _ZERO6 if twist_ref is None else np.asarray(twist_ref, float),
            _ZERO6 if wrench_ff is None else np.asarray(wrench_ff, float), K, gains, np.asarray(q0, dtype=float),
            self._limits(ctrl.guard), self.payload_mass, self.payload_com_f, self._stats)


def _as_index(idx: list[int]) -> slice | NDArray[np.int64]:
    """A slice when the indices are contiguous (cheaper NumPy indexing on the hot path)."""
    a = np.asarray(idx, dtype=np.int64)
    if a.size and np.all(np.diff(a) == 1):
        return slice(int(a[0]), int(a[-1]) + 1)
    return a


@dataclass
class LimitGuard:
    """Torques that keep a joint inside its range and below its speed limit (added by every controller)."""

    band: float = 0.08  # rad: the spring acts within this distance of a joint limit
    stiffness: float = 200.0  # N·m/rad of that spring (scaled per joint by tau_max / max(tau_max))
    velocity_fraction: float = 0.85  # damping starts above this fraction of qd_max
    velocity_damping: float = 40.0  # N·m·s/rad (scaled like stiffness)

    def torque(self, arm: MjArm, q: FloatArray, qd: FloatArray) -> FloatArray:
        r = arm.robot
        return _guard(q, qd, r.q_min, r.q_max, r.qd_max, arm.tau_max, self.band, self.stiffness,
                      self.velocity_fraction, self.velocity_damping)


@dataclass
class JointImpedance:
    """``τ = K (q_r − q) + D (q̇_r − q̇) + bias + guard`` (gains per joint, N·m/rad and N·m·s/rad)."""

    stiffness: FloatArray
    damping: FloatArray
    guard: LimitGuard = field(default_factory=LimitGuard)

    @staticmethod
    def for_robot(robot: SerialChain, scale: float = 1.0) -> "JointImpedance":
        """Gains growing with the joint torque limits: the strongest joint gets 600·scale N·m/rad, weaker wrist
        joints proportionally softer springs (∝ √tau_max), damping ``2√(K·0.5 kg·m²)``."""
        if robot.tau_max is None:
            raise ValueError(f"{robot.name} has no torque limits")
        k = 600.0 * scale * np.sqrt(robot.tau_max / robot.tau_max.max())
        return JointImpedance(k, 2.0 * np.sqrt(0.5 * k))

    def torque(self, arm: MjArm, q_ref: FloatArray, qd_ref: FloatArray | None = None) -> FloatArray:
        q, qd = arm.q, arm.qd
        qd_ref = np.zeros_like(q) if qd_ref is None else qd_ref
        tau = self.stiffness * (q_ref - q) + self.damping * (qd_ref - qd) + arm.bias()
        return tau + self.guard.torque(arm, q, qd)


@dataclass
class CartesianImpedance:
    """TCP impedance ``τ = Jᵀ(K e − D J q̇) + N τ0 + bias + guard`` (see the module docstring).

    ``stiffness``: 6 values, N/m for x, y, z (world axes) and N·m/rad for the rotations; ``damping_ratio`` ζ of
    ``D = 2ζ√K``; the null-space posture task pulls towards ``q_posture`` with ``posture_stiffness`` N·m/rad.
    ``max_wrench`` caps the spring part (N, N·m) so that a far reference cannot command a violent motion.
    """

    stiffness: FloatArray = field(default_factory=lambda: np.array([1500.0, 1500.0, 1500.0, 60.0, 60.0, 60.0]))
    damping_ratio: float = 1.0
    posture_stiffness: float = 10.0
    q_posture: FloatArray | None = None
    max_wrench: tuple[float, float] = (60.0, 10.0)
    guard: LimitGuard = field(default_factory=LimitGuard)

    def torque(self, arm: MjArm, wMt_ref: FloatArray, twist_ref: FloatArray | None = None,
               wrench_ff: FloatArray | None = None) -> FloatArray:
        """Torques that pull the TCP towards ``wMt_ref`` (moving at ``twist_ref`` (v, ω), world axes) and add a
        feed-forward wrench ``wrench_ff`` (the wrench the TCP applies to its environment, N and N·m, world
        axes)."""
        q, qd = arm.q, arm.qd
        r, g = arm.robot, self.guard
        K = np.asarray(self.stiffness, dtype=float)
        q0 = r.q_home if self.q_posture is None else self.q_posture
        tau = _cartesian(arm.frames(q), arm.fMt, qd, np.ascontiguousarray(wMt_ref, dtype=float),
                         _ZERO6 if twist_ref is None else np.asarray(twist_ref, dtype=float),
                         _ZERO6 if wrench_ff is None else np.asarray(wrench_ff, dtype=float), K,
                         2.0 * self.damping_ratio * np.sqrt(K), float(self.max_wrench[0]), float(self.max_wrench[1]),
                         np.asarray(q0, dtype=float), q, float(self.posture_stiffness))
        tau += _guard(q, qd, r.q_min, r.q_max, r.qd_max, arm.tau_max, g.band, g.stiffness, g.velocity_fraction,
                      g.velocity_damping)
        return tau + arm.bias()


_ZERO6 = np.zeros(6)
_ZERO6.setflags(write=False)
_ZERO_N = np.zeros(32)
_ZERO_N.setflags(write=False)


# ---------------------------------------------------------------------------------------------------------
# compiled kernels
# ---------------------------------------------------------------------------------------------------------
@jit
def _skew(v: FloatArray) -> FloatArray:
    S = np.zeros((3, 3))
    S[0, 1], S[0, 2], S[1, 0], S[1, 2], S[2, 0], S[2, 1] = -v[2], v[1], v[2], -v[0], -v[1], v[0]
    return S


@jit
def _tcp_state(X: FloatArray, fMt: FloatArray) -> tuple[FloatArray, FloatArray]:
    wMf = np.ascontiguousarray(X[-1])
    wMt = wMf @ fMt
    J = _world_jacobian_kernel(X)
    r = np.ascontiguousarray(wMt[:3, 3] - wMf[:3, 3])
    J[:3] -= _skew(r) @ np.ascontiguousarray(J[3:])  # v_tcp = v_f + ω × r
    return wMt, J


@jit
def _payload_torque(X: FloatArray, com_f: FloatArray, mass: float) -> FloatArray:
    """Joint torques that hold a point mass at ``com_f`` (flange frame) against gravity: ``J_cᵀ (m g ẑ)``."""
    wMf = X[-1]
    c = np.ascontiguousarray(wMf[:3, :3]) @ com_f + wMf[:3, 3]
    J = _world_jacobian_kernel(X)
    Jv = J[:3] - _skew(np.ascontiguousarray(c - wMf[:3, 3])) @ np.ascontiguousarray(J[3:])
    return Jv[2] * (mass * 9.81)


@jit
def _guard(q: FloatArray, qd: FloatArray, q_min: FloatArray, q_max: FloatArray, qd_max: FloatArray,
           tau_max: FloatArray, band: float, k: float, v_frac: float, v_damp: float) -> FloatArray:
    n = q.shape[0]
    tau = np.zeros(n)
    top = tau_max.max()
    for i in range(n):
        s = tau_max[i] / top
        lo, hi = q_min[i] + band, q_max[i] - band
        if q[i] < lo:
            tau[i] += k * s * (lo - q[i])
        elif q[i] > hi:
            tau[i] -= k * s * (q[i] - hi)
        over = abs(qd[i]) - v_frac * qd_max[i]
        if over > 0.0:
            tau[i] -= v_damp * s * over * (1.0 if qd[i] > 0 else -1.0)
    return tau


@jit
def _cartesian(X: FloatArray, fMt: FloatArray, qd: FloatArray, wMt_ref: FloatArray, v_ref: FloatArray,
               f_ff: FloatArray, K: FloatArray, D: FloatArray, f_max: float, m_max: float, q0: FloatArray,
               q: FloatArray, k_post: float) -> FloatArray:
    wMt, J = _tcp_state(X, fMt)
    e = np.empty(6)
    e[:3] = wMt_ref[:3, 3] - wMt[:3, 3]
    e[3:] = _thetau(np.ascontiguousarray(wMt_ref[:3, :3]) @ np.ascontiguousarray(wMt[:3, :3].T))
    spring = K * e
    nf = math.sqrt(spring[0] ** 2 + spring[1] ** 2 + spring[2] ** 2)
    nm = math.sqrt(spring[3] ** 2 + spring[4] ** 2 + spring[5] ** 2)
    if nf > f_max:
        spring[:3] *= f_max / nf
    if nm > m_max:
        spring[3:] *= m_max / nm
    v = J @ qd
    F = spring + D * (v_ref - v) + f_ff
    tau = J.T @ F
    tau0 = k_post * (q0 - q) - 2.0 * math.sqrt(k_post) * qd
    A = J @ J.T + 1e-4 * np.eye(6)  # N = I − Jᵀ(JJᵀ + λ²I)⁻¹J, damped near singularities
    tau += tau0 - J.T @ np.linalg.solve(A, J @ tau0)
    return tau


@jit
def _clip_and_count(tau: FloatArray, tau_max: FloatArray, q: FloatArray, qd: FloatArray, q_min: FloatArray,
                    q_max: FloatArray, qd_max: FloatArray, stats: FloatArray) -> FloatArray:
    n = tau.shape[0]
    out = np.empty(n)
    sat = rng = fast = False
    for i in range(n):
        r = abs(tau[i]) / tau_max[i]
        stats[5] = max(stats[5], r)
        if r > 1.0:
            sat = True
        out[i] = min(tau_max[i], max(-tau_max[i], tau[i]))
        sp = abs(qd[i]) / qd_max[i]
        stats[4] = max(stats[4], sp)
        if sp > 1.0:
            fast = True
        if q[i] < q_min[i] - 1e-3 or q[i] > q_max[i] + 1e-3:
            rng = True
    stats[0] += sat
    stats[1] += rng
    stats[2] += fast
    stats[3] += 1.0
    return out


@jit
def _joint_step(qpos: FloatArray, qvel: FloatArray, bias: FloatArray, ctrl: FloatArray, qa: int, da: int, ca: int,
                q_ref: FloatArray, qd_ref: FloatArray, K: FloatArray, D: FloatArray, L: FloatArray,
                trig_scale: FloatArray, trig_shift: FloatArray, basis: FloatArray, flange_eff: FloatArray,
                payload_mass: float, payload_com: FloatArray, stats: FloatArray) -> FloatArray:
    n = q_ref.shape[0]
    q = qpos[qa:qa + n].copy()
    qd = qvel[da:da + n].copy()
    tau = K * (q_ref - q) + D * (qd_ref - qd) + bias[da:da + n]
    tau += _guard(q, qd, L[0], L[1], L[2], L[3], L[4, 0], L[4, 1], L[4, 2], L[4, 3])
    if payload_mass > 0.0:
        tau += _payload_torque(_chain_frames(q, trig_scale, trig_shift, basis, flange_eff), payload_com, payload_mass)
    out = _clip_and_count(tau, L[3], q, qd, L[0], L[1], L[2], stats)
    ctrl[ca:ca + n] = out
    return out


@jit
def _cartesian_step(qpos: FloatArray, qvel: FloatArray, bias: FloatArray, ctrl: FloatArray, qa: int, da: int,
                    ca: int, trig_scale: FloatArray, trig_shift: FloatArray, basis: FloatArray, flange_eff: FloatArray,
                    fMt: FloatArray, wMt_ref: FloatArray, v_ref: FloatArray, f_ff: FloatArray, K: FloatArray,
                    gains: FloatArray, q0: FloatArray, L: FloatArray, payload_mass: float, payload_com: FloatArray,
                    stats: FloatArray) -> FloatArray:
    n = q0.shape[0]
    q = qpos[qa:qa + n].copy()
    qd = qvel[da:da + n].copy()
    X = _chain_frames(q, trig_scale, trig_shift, basis, flange_eff)
    D = 2.0 * gains[0] * np.sqrt(K)
    tau = _cartesian(X, fMt, qd, wMt_ref, v_ref, f_ff, K, D, gains[1], gains[2], q0, q, gains[3])
    tau += _guard(q, qd, L[0], L[1], L[2], L[3], L[4, 0], L[4, 1], L[4, 2], L[4, 3]) + bias[da:da + n]
    if payload_mass > 0.0:
        tau += _payload_torque(X, payload_com, payload_mass)
    out = _clip_and_count(tau, L[3], q, qd, L[0], L[1], L[2], stats)
    ctrl[ca:ca + n] = out
    return out
