r"""A teleoperation session: a master device drives one arm of the simulated disassembly cell through a mapping.

Every control tick (``control_hz``, default 100 Hz; the cell integrates at 500 Hz):

1. read the device;
2. map it to the slave's reference — a TCP pose for the Cartesian mapping (tracked by the arm's task-space
   impedance, eq. 5.3), a joint reference for joint mirroring (tracked by the joint PD, eq. 5.6) — under the
   force guard (the spring force the controller may build is capped at ``guard_fraction × force_limit_n``);
3. the ``tool`` button drives the arm's tool (held: gripper closed / vacuum on / spindle or cutter running; a
   socket carrying a released fastener drops it on the next press);
4. step the cell;
5. feed the measured external force back to the device (eq. 5.5, or eq. 5.8's torque for a leader arm);
6. check the task's failure criteria (thesis §5.5.4): a wrist force over ``force_limit_n`` (the simulator's
   truth), a grasp lost outside the bin; and record the step.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from visuomotor._jit import jit
from visuomotor.sim.mjarm import JointImpedance
from visuomotor.spatial import thetau_from_rotation
from visuomotor.teleop.devices import Device, LeaderArm
from visuomotor.teleop.mappings import CartesianDeltaMapper, JointMirrorMapper, Mapping, cap_spring_force

FloatArray = NDArray[np.float64]


class SessionConfig(BaseModel):
    model_config = ConfigDict(extra="forbid")
    control_hz: float = Field(100.0, ge=10, le=500)
    force_limit_n: float = Field(40.0, gt=0, le=500)  # the thesis' task force limit
    guard_fraction: float = Field(0.8, gt=0.1, le=1.0)
    damping_ratio: float = Field(3.0, gt=0, le=20)  # the slave's Cartesian damping (over-damped: stable contact)
    record: bool = True


@jit
def _pose7(T: FloatArray) -> FloatArray:
    R = T[:3, :3]
    out = np.empty(7)
    out[:3] = T[:3, 3]
    w = math.sqrt(max(0.0, 1.0 + R[0, 0] + R[1, 1] + R[2, 2])) / 2.0
    x = math.sqrt(max(0.0, 1.0 + R[0, 0] - R[1, 1] - R[2, 2])) / 2.0
    y = math.sqrt(max(0.0, 1.0 - R[0, 0] + R[1, 1] - R[2, 2])) / 2.0
    z = math.sqrt(max(0.0, 1.0 - R[0, 0] - R[1, 1] + R[2, 2])) / 2.0
    out[3] = w
    out[4] = math.copysign(x, R[2, 1] - R[1, 2])
    out[5] = math.copysign(y, R[0, 2] - R[2, 0])
    out[6] = math.copysign(z, R[1, 0] - R[0, 1])
    return out


def pose7(T: FloatArray) -> FloatArray:
    """Position (m) + unit quaternion (w, x, y, z) of a 4×4 pose."""
    return _pose7(np.ascontiguousarray(T, dtype=float))


@dataclass
class TeleopSession:
    """One arm of ``cell`` driven by ``device`` through ``mapping`` (see the module docstring)."""

    cell: Any
    arm_id: str
    device: Device
    mapping: Mapping
    config: SessionConfig = field(default_factory=SessionConfig)
    phase: int = -1  # what the operator is doing (recording label): 0 coarse, 1 fine, 2 action, 3 place
    failure: str | None = None
    failure_message: str = ""
    ticks: int = 0
    peak_force_n: float = 0.0
    felt_n: FloatArray = field(default_factory=lambda: np.zeros(3))
    recorder: Any = None
    part: str | None = None  # the component or fastener the task handles (load compensation of a gripper grasp)
    tick_wall_s: float = 0.0  # wall time spent in ticks (control, physics, feedback, recording)
    record_wall_s: float = 0.0  # of which recording
    _tool_was: bool = False
    _payload_of: str | None = None
    _carry_armed: bool = False

    def __post_init__(self) -> None:
        if self.arm_id not in self.cell.arms:
            raise ValueError(f"set-up has no arm {self.arm_id!r}; arms: {', '.join(self.cell.arms)}")
        self.arm = self.cell.arms[self.arm_id]
        self.steps_per_tick = max(1, int(round(1.0 / (self.config.control_hz * self.cell.dt))))
        self.dt = self.steps_per_tick * self.cell.dt
        self.cap_n = self.config.guard_fraction * self.config.force_limit_n
        a = self.arm
        if isinstance(self.mapping, CartesianDeltaMapper):
            if self.device.kind == "joint":
                raise ValueError("a Cartesian mapping needs a pose or twist device, not a leader arm")
            a.mode = "cartesian"
            a.wMt_ref = a.mj.wMt()
            a.twist_ref, a.wrench_ff = None, None
            a.cart.max_wrench = (self.cap_n, a.cart.max_wrench[1])
            a.cart.damping_ratio = self.config.damping_ratio
        elif isinstance(self.mapping, JointMirrorMapper):
            if not isinstance(self.device, LeaderArm):
                raise ValueError("joint mirroring needs a leader arm as the master device")
            if self.mapping.critical_damping:
                # franka_ros' damping gains are tuned to the real Panda's inertia: for the simulated arm the follower
                # is made critically damped per joint at its current configuration, d_i = 2 √(K_i M_ii)
                self.mapping.d_gains = 2.0 * np.sqrt(np.asarray(self.mapping.p_gains) * self._joint_inertia())
            a.joint = JointImpedance(np.asarray(self.mapping.p_gains), np.asarray(self.mapping.d_gains),
                                     a.joint.guard)
            a.mode = "joint"
            a.q_ref, a.qd_ref = a.mj.q, np.zeros(a.mj.n)
            self.device.q = a.mj.q.copy()
            self.device.fMt = a.mj.fMt.copy()
            self.mapping.q_ref = a.mj.q.copy()
        else:
            raise ValueError(f"unknown mapping {type(self.mapping).__name__}")
        if self.config.record:
            from visuomotor.teleop.recording import Recorder

            n = a.mj.n
            pose7(np.eye(4))  # compile before the first tick
            adim = 7 if isinstance(self.mapping, CartesianDeltaMapper) else n
            ddim = self.device.read(self.cell.t).vector().size
            # the TCP pose is derived from q when the episode is closed (forward kinematics, outside the loop)
            self.recorder = Recorder({"time_s": (), "q": (n,), "qd": (n,), "action": (adim,),
                                      "wrench": (6,), "device": (ddim,), "buttons": (4,), "phase": ()},
                                     dtypes={"buttons": np.bool_, "phase": np.int8})

    # ------------------------------------------------------------------------------------------------ tick
    def tick(self) -> None:
        t_start = time.perf_counter()
        cell, a = self.cell, self.arm
        st = self.device.read(cell.t)
        self._tool(st.pressed("tool"))
        self._declare_payload()
        if isinstance(self.mapping, CartesianDeltaMapper):
            a.wMt_ref = self.mapping.reference(st, a.wMt_ref, self.dt)
            action = pose7(a.wMt_ref)
            cell.step(self.steps_per_tick)
            w = cell.wrench_ext(self.arm_id)
            self.felt_n = self.device.render_force(self.mapping.feedback(w[:3]))
        else:
            # the bilateral loop runs at the physics rate (franka_ros' teleoperation runs at 1 kHz): a sampled
            # loop at the operator's 100 Hz oscillates through a stiff contact
            leader: LeaderArm = self.device  # type: ignore[assignment]
            for _ in range(self.steps_per_tick):
                w = cell.wrench_ext(self.arm_id)
                fn = float(np.linalg.norm(w[:3]))
                _, J = a.mj.tcp_state()
                leader.damping = self.mapping.leader_damping(fn, cell.dt)
                leader.render_torque(self.mapping.feedback(J[:3].T @ w[:3], cell.dt))
                leader.hand_step(cell.dt)
                q_ref, qd_ref = self.mapping.reference(leader.read(cell.t), a.mj.q, cell.dt, fn)
                # in contact (over the mapping's contact threshold) the joint spring may not push harder than the
                # cap; in free space the follower tracks at full stiffness (a heavy arm needs it to keep up)
                q_capped = cap_spring_force(J, a.joint.stiffness, a.mj.q, q_ref, self.cap_n) \
                    if fn > self.mapping.contact_n else q_ref
                a.q_ref, a.qd_ref = q_capped, qd_ref if q_capped is q_ref else np.zeros_like(qd_ref)
                cell.step(1)
            action = a.q_ref.copy()
            w = cell.wrench_ext(self.arm_id)
            _, Jl = leader.tcp()
            self.felt_n = np.linalg.lstsq(Jl[:3].T, leader.tau_fb, rcond=None)[0]
        self.ticks += 1
        if self._payload_of is not None and self._lost_grip():
            self.fail("grasp_lost", f"{self._payload_of} came off the tool outside the bin")
        truth = cell.monitor.peak_force_n.get(self.arm_id, 0.0)
        self.peak_force_n = max(self.peak_force_n, truth)
        if self.failure is None and truth > self.config.force_limit_n:
            self.fail("force_limit", f"wrist force {truth:.1f} N over the {self.config.force_limit_n:.0f} N limit")
        if self.recorder is not None:
            t_rec = time.perf_counter()
            self.recorder.record(time_s=cell.t, q=a.mj.q, qd=a.mj.qd, action=action,
                                 wrench=w, device=st.vector(), buttons=st.button_vector(), phase=self.phase)
            self.record_wall_s += time.perf_counter() - t_rec
        self.tick_wall_s += time.perf_counter() - t_start

    def _joint_inertia(self) -> FloatArray:
        """Diagonal of the arm's joint-space inertia (with rotor armature and the tool), kg·m²."""
        import mujoco

        m, d = self.cell.model, self.cell.data
        M = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M)
        idx = self.arm.mj.dof_idx
        return np.diag(M)[idx].copy()

    def _lost_grip(self) -> bool:
        """The held part fell although the operator still holds the tool button (the seal broke, the fingers
        slipped)."""
        tool, kind = self.arm.tool, self.arm.tool_kind
        if not self._tool_was:
            return False
        if kind == "suction":
            return tool.held is None
        if kind == "gripper":
            return tool.grip_force_n(self.cell.data) <= 0.0 or tool.opening(self.cell.data) < 0.002
        return False

    def _declare_payload(self) -> None:
        """The slave's load compensation (as Franka's "set load"): the mass of a part the tool holds — a part
        sealed on the cups, or the task's part between closed fingers."""
        cell = self.cell
        tool, kind, pack = self.arm.tool, self.arm.tool_kind, cell.pack
        held = None
        if kind == "suction" and tool.held is not None:
            held = tool.held
        elif kind == "gripper" and tool.command == "close" and tool.grip_force_n(cell.data) > 0.0:
            held = self.part
        mj = self.arm.mj
        if held not in pack.components and held not in pack.fasteners:
            mj.payload_mass = 0.0
            self._payload_of = None
            return
        if self._payload_of != held:  # declared once, at the grasp: mass and centre of mass in the flange frame
            from visuomotor.spatial import inverse

            body = held if held in pack.components else cell.fastener_body(held)
            com_t = inverse(mj.wMt()) @ np.append(cell.body_pose(body)[:3, 3], 1.0)
            mj.payload_com_f = (mj.fMt @ com_t)[:3]
            mj.payload_mass = (pack.components[held] if held in pack.components else pack.fasteners[held]).mass_kg
            self._payload_of = held

    def fail(self, reason: str, message: str = "") -> None:
        if self.failure is None:
            self.failure, self.failure_message = reason, message

    def _tool(self, on: bool) -> None:
        """The ``tool`` button (held = on) applied to the arm's tool."""
        tool, kind, cell = self.arm.tool, self.arm.tool_kind, self.cell
        if tool is None:
            return
        rising = on and not self._tool_was
        self._tool_was = on
        if kind == "gripper":
            if on and tool.command != "close":
                tool.close(cell)
            elif not on and tool.command == "close":
                tool.open()
        elif kind == "suction":
            if on != tool.on or (on and tool.held is None and self.ticks % 10 == 0):
                tool.switch(cell, on)  # (re-)evaluates the seals: pressing harder may seal a cup that was open
        elif kind == "nutrunner":
            if tool.carrying is not None:
                tool.mode = "idle"
                if rising and self._carry_armed:
                    tool.drop(cell)
                    self._carry_armed = False
                if not on:
                    self._carry_armed = True  # the button was let go after the fastener came out: next press drops
            elif on:
                tool.mode = "run" if tool.engaged else "search"
            else:
                tool.mode = "idle"
        elif kind == "cutter":
            if on != tool.on:
                tool.switch(on)

    # --------------------------------------------------------------------------------------------- queries
    def tcp(self) -> FloatArray:
        return self.arm.mj.wMt()

    def pose_error(self, goal: FloatArray) -> tuple[float, float]:
        T = self.tcp()
        return (float(np.linalg.norm(goal[:3, 3] - T[:3, 3])),
                float(np.linalg.norm(thetau_from_rotation(goal[:3, :3] @ T[:3, :3].T))))

    def episode(self, **meta: Any) -> Any:
        """The recorded episode (:class:`~visuomotor.teleop.recording.TeleopEpisode`), with ``tcp_pose`` computed
        from the recorded joints."""
        if self.recorder is None:
            return None
        from visuomotor.teleop.recording import TeleopEpisode

        arrays = self.recorder.arrays()
        mj = self.arm.mj
        tcp = np.array([pose7(mj.frames(q)[-1] @ mj.fMt) for q in arrays["q"]]).reshape(-1, 7)
        return TeleopEpisode({**arrays, "tcp_pose": tcp}, **meta)
