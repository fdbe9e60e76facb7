r"""Master → slave mappings of thesis §5.5.3, with their force feedback and the slave's force guard.

**Cartesian delta mapping** (haptic master → slave arm, eq. 5.2). While the clutch is held, the master's pose
change since the clutch closed, ``p_Δ = p_m − p_{m0}``, ``R_Δ = R_m R_{m0}^⊤`` (master base axes), is expressed in
the slave's base axes by the rotation ``R_{sm}`` (master base in slave base) and scaled:

.. math::  p_r = p_{s0} + k_p\, R_{sm}\, p_Δ, \qquad R_r = \exp\!\big(k_r\,[R_{sm}\, θu(R_Δ)]_×\big)\, R_{s0}

where ``(p_{s0}, R_{s0})`` is the slave's reference when the clutch closed, so re-clutching never makes the slave
jump. Releasing the clutch freezes the reference (the operator re-centres the stylus). A rate device's twist
``(v, ω)`` is integrated instead: ``p_r += k_p R_{sm} v Δt``, ``R_r ← exp(k_r [R_{sm} ω]_× Δt) R_r``. The slave
tracks ``(p_r, R_r)`` with its task-space impedance, eq. 5.3 (the cell's
:class:`~visuomotor.sim.mjarm.CartesianImpedance`: ``τ = J^⊤(K e − D J q̇) + N τ_0 + C + g``, whose null-space
posture task and limit springs are the joint-limit regulation the thesis adds to eq. 5.3).

Force feedback (eq. 5.5): ``F_l = G R_{sm}^⊤ F_{ext}``, clipped to the device's maximum (3.3 N for the Phantom
Omni); ``G = 0.1`` (thesis preset) or ``5·10⁻⁴`` per component (the author's Simulink model, ``as_coded``).

**Joint mirroring** (identical arms, eqs. 5.6–5.8). The follower tracks the leader's joints with a joint PD,
``τ_f = K_p (q_l − q_f) + K_d (q̇_l − q̇_f) + C + g``; the leader feels the follower's external joint torque 1:1
and its own damping, ``τ_l = τ_{ext} − K_{d,l} q̇_l``. Defaults are franka_ros' teleop gains (follower
``p = [900×4, 375, 225, 100]``, ``d = [45×4, 15, 15, 10]``; follower speed limits blending from
``[2.0×4, 2.5×3]`` rad/s in free space to ``[0.8×4, 2.5×3]`` in contact; leader damping from
``[1×4, 0.33, 0.33, 0.17]`` to ``[35×4, 10, 10, 8]`` N·m·s/rad); other robots get the Panda gains scaled by their
torque limits.

**Force guard.** Both mappings cap the spring force the slave's controller may build against the environment at
``guard_fraction × force_limit_n`` (default 0.8 × 40 N): the Cartesian spring wrench is saturated, the joint
reference is pulled back, once the wrist feels contact (over ``contact_n``), towards the measured joints until the
static TCP force it implies is under the cap (in free space a heavy follower needs its full stiffness to keep up). A
session still fails a task whose measured force exceeds the limit (an impact can), thesis §5.5.4.

Deviations from the printed equations: eq. 5.2 multiplies the delta by the full homogeneous frame transform, which
would also offset it by the frames' translation — a pose *change* only changes axes, so it is rotated
(conjugated); eq. 5.5 applies the homogeneous transform to a force vector — only its rotation acts on a force;
eqs. 5.3, 5.6 and 5.8 print ``q`` and ``e_q`` where the damping terms need ``q̇`` and ``ė_q``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from visuomotor.spatial import rotation_from_thetau, thetau_from_rotation
from visuomotor.teleop.devices import DeviceError, DeviceState

FloatArray = NDArray[np.float64]

#: force-feedback presets: gain G of eq. 5.5
FORCE_PRESETS: dict[str, float] = {"thesis": 0.1, "as_coded": 5e-4}

#: franka_ros teleop defaults (TeleopJointPDExampleController)
FRANKA_FOLLOWER_P = np.array([900.0, 900.0, 900.0, 900.0, 375.0, 225.0, 100.0])
FRANKA_FOLLOWER_D = np.array([45.0, 45.0, 45.0, 45.0, 15.0, 15.0, 10.0])
FRANKA_DQ_MAX_CONTACT = np.array([0.8, 0.8, 0.8, 0.8, 2.5, 2.5, 2.5])
FRANKA_DQ_MAX_FREE = np.array([2.0, 2.0, 2.0, 2.0, 2.5, 2.5, 2.5])
FRANKA_LEADER_D_FREE = np.array([1.0, 1.0, 1.0, 1.0, 0.33, 0.33, 0.17])
FRANKA_LEADER_D_CONTACT = np.array([35.0, 35.0, 35.0, 35.0, 10.0, 10.0, 8.0])
FRANKA_CONTACT_N = (4.0, 5.0)  # leader, follower contact thresholds (N)


class MappingError(ValueError):
    """A mapping given a bad parameter or a device of the wrong kind."""


def _rotation(R: Any) -> FloatArray:
    R = np.asarray(R, dtype=float)
    if R.shape != (3, 3) or not np.allclose(R.T @ R, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise MappingError(f"R_sm must be a 3×3 rotation matrix, got {R.tolist()}")
    return R


@dataclass
class CartesianDeltaMapper:
    """Eq. 5.2 with scaling and a clutch, and the force feedback of eq. 5.5 (see the module docstring).

    Args:
        R_sm: rotation of the master's base in the slave's base (the thesis' ``^P_F T`` rotation).
        pos_scale: ``k_p`` (slave translation per master translation).
        rot_scale: ``k_r`` (slave rotation per master rotation).
        force_gain: ``G`` of eq. 5.5, or a preset name (``thesis`` 0.1, ``as_coded`` 5e-4).
        device_max_force_n: the feedback clip (the device's maximum force).
    """

    R_sm: FloatArray = field(default_factory=lambda: np.eye(3))
    pos_scale: float = 1.0
    rot_scale: float = 1.0
    force_gain: float | str = "thesis"
    device_max_force_n: float = 3.3
    engaged: bool = False
    anchor_master: FloatArray = field(default_factory=lambda: np.eye(4))
    anchor_slave: FloatArray = field(default_factory=lambda: np.eye(4))

    def __post_init__(self) -> None:
        self.R_sm = _rotation(self.R_sm)
        if isinstance(self.force_gain, str):
            if self.force_gain not in FORCE_PRESETS:
                raise MappingError(f"unknown force preset {self.force_gain!r}; presets: {', '.join(FORCE_PRESETS)}")
            self.force_gain = FORCE_PRESETS[self.force_gain]
        for name, lo, hi in (("pos_scale", 1e-3, 100.0), ("rot_scale", 0.0, 10.0), ("force_gain", 0.0, 10.0),
                             ("device_max_force_n", 0.0, 1000.0)):
            v = float(getattr(self, name))
            if not (lo <= v <= hi) or (name == "pos_scale" and v <= 0):
                raise MappingError(f"{name} must be within [{lo}, {hi}], got {v}")

    @property
    def kind(self) -> str:
        return "cartesian"

    def reference(self, state: DeviceState, wMt_ref: FloatArray, dt: float) -> FloatArray:
        """The slave's new TCP reference (world) from a device reading and the current reference."""
        if state.kind == "joint":
            raise MappingError("a Cartesian mapping needs a pose or twist device, got a joint device")
        held = state.pressed("clutch")
        if state.kind == "twist":
            if not held or state.twist is None:
                return wMt_ref
            v = np.asarray(state.twist, dtype=float)
            T = np.array(wMt_ref, dtype=float)
            T[:3, 3] += self.pos_scale * (self.R_sm @ v[:3]) * dt
            T[:3, :3] = rotation_from_thetau(self.rot_scale * (self.R_sm @ v[3:]) * dt) @ T[:3, :3]
            return T
        if state.pose is None:
            raise MappingError("a pose device reading without a pose")
        if held and not self.engaged:  # the clutch closes: anchor both sides, no jump
            self.engaged = True
            self.anchor_master = np.array(state.pose, dtype=float)
            self.anchor_slave = np.array(wMt_ref, dtype=float)
        elif not held:
            self.engaged = False
            return wMt_ref
        return self.map_delta(state.pose)

    def map_delta(self, bMd: FloatArray) -> FloatArray:
        """Eq. 5.2 (rotated): the slave pose for master pose ``bMd`` relative to the anchors."""
        A, S = self.anchor_master, self.anchor_slave
        dp = np.asarray(bMd[:3, 3]) - A[:3, 3]
        dR = np.asarray(bMd[:3, :3]) @ A[:3, :3].T
        T = np.array(S, dtype=float)
        T[:3, 3] = S[:3, 3] + self.pos_scale * (self.R_sm @ dp)
        T[:3, :3] = rotation_from_thetau(self.rot_scale * (self.R_sm @ thetau_from_rotation(dR))) @ S[:3, :3]
        return T

    def master_delta_for(self, slave_delta_m: FloatArray) -> FloatArray:
        """The master displacement (master axes) that moves the slave reference by ``slave_delta_m`` (slave axes)."""
        return self.R_sm.T @ np.asarray(slave_delta_m, dtype=float) / self.pos_scale

    def feedback(self, f_ext_w: FloatArray) -> FloatArray:
        """Eq. 5.5: the force for the master (master axes, N) from the slave's external force (world axes, N),
        clipped to the device's maximum."""
        f = float(self.force_gain) * (self.R_sm.T @ np.asarray(f_ext_w, dtype=float)[:3])
        n = float(np.linalg.norm(f))
        return f if n <= self.device_max_force_n or n == 0 else f * (self.device_max_force_n / n)


@dataclass
class JointMirrorMapper:
    """Joint mirroring of an identical leader (eqs. 5.6–5.8), franka_ros gains by default (module docstring).

    ``n`` joints; gains for a robot other than the Panda are scaled with :meth:`for_robot`.
    """

    p_gains: FloatArray = field(default_factory=lambda: FRANKA_FOLLOWER_P.copy())
    d_gains: FloatArray = field(default_factory=lambda: FRANKA_FOLLOWER_D.copy())
    dq_max_free: FloatArray = field(default_factory=lambda: FRANKA_DQ_MAX_FREE.copy())
    dq_max_contact: FloatArray = field(default_factory=lambda: FRANKA_DQ_MAX_CONTACT.copy())
    leader_d_free: FloatArray = field(default_factory=lambda: FRANKA_LEADER_D_FREE.copy())
    leader_d_contact: FloatArray = field(default_factory=lambda: FRANKA_LEADER_D_CONTACT.copy())
    contact_n: float = FRANKA_CONTACT_N[1]
    force_scale: float = 1.0  # 1:1 feedback
    feedback_cutoff_hz: float = 5.0  # first-order low-pass of the fed-back torque (0: none)
    critical_damping: bool = True  # a session replaces d_gains by 2√(K M_ii) of the simulated follower
    contact_hold_s: float = 0.5  # decay time of the leader's contact damping after the contact ends
    _contact_w: float = 0.0
    q_ref: FloatArray | None = None
    _tau_fb: FloatArray | None = None

    def __post_init__(self) -> None:
        arrays = ("p_gains", "d_gains", "dq_max_free", "dq_max_contact", "leader_d_free", "leader_d_contact")
        n = np.asarray(self.p_gains).size
        for name in arrays:
            a = np.asarray(getattr(self, name), dtype=float).reshape(-1)
            if a.size != n or np.any(a <= 0) or not np.all(np.isfinite(a)):
                raise MappingError(f"{name} needs {n} positive finite values, got {a.tolist()}")
            setattr(self, name, a)
        if not (0 < self.contact_n <= 100) or not (0 <= self.force_scale <= 10):
            raise MappingError(f"contact_n must be in (0, 100] N and force_scale in [0, 10], got {self.contact_n}, "
                               f"{self.force_scale}")

    @property
    def kind(self) -> str:
        return "joint_mirror"

    @staticmethod
    def for_robot(robot: Any) -> "JointMirrorMapper":
        """Franka gains for a Panda; for another arm, the Panda gains scaled by its torque limits (per joint, by
        rank from the base) and its own speed limits."""
        if robot.name.lower().startswith("panda") or robot.n == 7 and robot.tau_max is not None and \
                np.allclose(robot.tau_max, [87, 87, 87, 87, 12, 12, 12]):
            return JointMirrorMapper()
        n = robot.n
        panda_tau = np.array([87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0])
        idx = np.round(np.linspace(0, 6, n)).astype(int)
        s = np.asarray(robot.tau_max, dtype=float) / panda_tau[idx]
        qd = np.asarray(robot.qd_max, dtype=float)
        return JointMirrorMapper(
            p_gains=FRANKA_FOLLOWER_P[idx] * s, d_gains=FRANKA_FOLLOWER_D[idx] * np.sqrt(s),
            dq_max_free=np.minimum(FRANKA_DQ_MAX_FREE[idx], 0.9 * qd),
            dq_max_contact=np.minimum(FRANKA_DQ_MAX_CONTACT[idx], 0.9 * qd),
            leader_d_free=FRANKA_LEADER_D_FREE[idx] * np.sqrt(s), leader_d_contact=FRANKA_LEADER_D_CONTACT[idx] * np.sqrt(s))

    def blend(self, force_n: float) -> float:
        """Contact weight in [0, 1]: 0 in free space, 1 from twice the contact threshold on."""
        return float(np.clip(force_n / self.contact_n - 1.0, 0.0, 1.0))

    def reference(self, state: DeviceState, q_f: FloatArray, dt: float, force_n: float = 0.0
                  ) -> tuple[FloatArray, FloatArray]:
        """The follower's joint reference and its velocity: the leader's joints, rate-limited to the blended
        speed limits (so a fast leader does not whip the follower); while the clutch (dead-man) is released the
        reference stays."""
        if state.kind != "joint" or state.q is None:
            raise MappingError("joint mirroring needs a joint device (a leader arm)")
        q_l = np.asarray(state.q, dtype=float)
        if q_l.size != self.p_gains.size:
            raise DeviceError(f"the leader has {q_l.size} joints, the follower {self.p_gains.size}")
        if self.q_ref is None:
            self.q_ref = np.asarray(q_f, dtype=float).copy()
        if not state.pressed("clutch"):
            return self.q_ref.copy(), np.zeros_like(q_l)
        w = self.blend(force_n)
        dq_max = (1 - w) * self.dq_max_free + w * self.dq_max_contact
        step = np.clip(q_l - self.q_ref, -dq_max * dt, dq_max * dt)
        self.q_ref = self.q_ref + step
        return self.q_ref.copy(), step / dt

    def leader_damping(self, force_n: float, dt: float = 0.0) -> FloatArray:
        """The leader's damping, blended from free space to contact by the contact weight; with ``dt`` > 0 the
        weight rises at once but decays with ``contact_hold_s`` (a bounce off the contact does not drop the leader
        to its free-space damping, which would let the hand slam it back)."""
        w = self.blend(force_n)
        if dt > 0.0:
            w = max(w, self._contact_w * float(np.exp(-dt / self.contact_hold_s)))
            self._contact_w = w
        return (1 - w) * self.leader_d_free + w * self.leader_d_contact

    def feedback(self, tau_ext_f: FloatArray, dt: float = 0.0) -> FloatArray:
        """Eq. 5.8's feedback part: the follower's external joint torque, 1:1 (the leader adds its damping),
        low-passed at ``feedback_cutoff_hz`` when ``dt`` > 0 — a measured external torque is a filtered signal, and
        unfiltered 1:1 feedback through a stiff contact (a seated socket) makes the sampled bilateral loop
        oscillate."""
        tau = self.force_scale * np.asarray(tau_ext_f, dtype=float)
        if dt <= 0.0 or self.feedback_cutoff_hz <= 0.0 or self._tau_fb is None:
            self._tau_fb = tau
            return tau
        a = dt / (dt + 1.0 / (2.0 * np.pi * self.feedback_cutoff_hz))
        self._tau_fb = self._tau_fb + a * (tau - self._tau_fb)
        return self._tau_fb.copy()


def cap_spring_force(J: FloatArray, K_q: FloatArray, q: FloatArray, q_ref: FloatArray, cap_n: float) -> FloatArray:
    """``q_ref`` pulled back towards ``q`` until the static TCP force of the joint spring, ``(J^⊤)^+ K_q (q_r − q)``,
    is at most ``cap_n`` (N): the joint-space force guard."""
    tau = K_q * (q_ref - q)
    f = np.linalg.lstsq(J[:3].T, tau, rcond=None)[0]
    n = float(np.linalg.norm(f))
    if n <= cap_n or n == 0.0:
        return q_ref
    return q + (q_ref - q) * (cap_n / n)


MAPPINGS: dict[str, type] = {"cartesian": CartesianDeltaMapper, "joint_mirror": JointMirrorMapper}
Mapping = CartesianDeltaMapper | JointMirrorMapper
MappingKind = Literal["cartesian", "joint_mirror"]


def make_mapping(name: str, **kwargs: Any) -> Mapping:
    if name not in MAPPINGS:
        raise MappingError(f"unknown mapping {name!r}; mappings: {', '.join(MAPPINGS)}")
    return MAPPINGS[name](**kwargs)  # type: ignore[no-any-return]
