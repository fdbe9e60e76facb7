r"""The disassembly cell at run time: MuJoCo dynamics, the arms' controllers, the tools' mechanics and the sensors.

:class:`Cell` compiles the scene of :func:`~visuomotor.disassembly.scene.build_scene` and advances it in steps of
2 ms. In every step each arm's torque comes from its current controller (hold, joint impedance or Cartesian
impedance with gravity/Coriolis and payload compensation, :mod:`visuomotor.sim.mjarm`), each tool updates its
actuators, MuJoCo integrates, and the models that MuJoCo has no element for run on the new state:

* **threaded joints** (:class:`ThreadRuntime`) — the states of :class:`~visuomotor.disassembly.threads.ThreadedJoint`:
  a joint lock holds a *tight* fastener; the lock's constraint torque is the torque applied to the fastener, so
  once it exceeds the breakaway torque the lock is released and the hinge turns against ``frictionloss`` = the
  running torque; a loose fastener that stops sticks again (lock re-engaged) until the static torque
  ``stiction·T_r`` is exceeded; at ``travel ≥ L_e`` the thread and the carrier weld let go (*released*);
* **nutrunner** (:class:`NutrunnerRuntime`) — speed control of the spindle with the motor torque limit; in impact
  mode, while the spindle stalls, blows of ``impact_torque_nm`` at ``impact_rate_hz`` break the engaged fastener
  loose when they exceed its static torque (quasi-static blows; the hammer's reaction is internal to the tool, so
  the arm only feels the motor); the socket *drops onto* a head when the socket
  axis is within the capture radius and angle and the hexagon phase within tolerance while the mouth touches the
  head (the head then collides with the socket's seat instead of its mouth), and *engages* once seated (spindle
  and fastener hinge coupled, head pinned in the socket); a magnetic socket keeps a released fastener (a weld)
  until :meth:`drop`;
* **suction** (:class:`SuctionRuntime`) — switched on with cups sealed on a part, it holds the part (a weld) until
  the load exceeds the holding force of the sealed cups at the achieved vacuum; a leak lowers the achieved vacuum
  (optionally decaying over time), so the part falls when the load outgrows it;
* **gripper** (:class:`GripperRuntime`) — the finger motor pushes with the grasp force (a fault can lower it);
  opening width measured from the finger joints;
* **parts held in place** (:class:`HeldPart`) — a weld to the pack while the part is still fastened or glued; a
  glue/sealant weld breaks when its constraint force exceeds ``adhesion_n``;
* **cutter** (:class:`CutterRuntime`) — while its motor runs, the blade cuts wherever it presses on a part with at
  least the cutting force; the runtime logs those contacts (in the part's frame) for the referee.

Sensors: a wrist force/torque sensor per arm whose force is compensated for the weight *and the inertia* of the
tool and of the declared payload (:meth:`Cell.wrench_ext`: ``−F_s + Σ m (a − g)`` from the flange's measured
acceleration — an accelerometer-compensated F/T sensor; a fast free-space move is not a contact), with Gaussian
noise for what a skill sees; the arms' collision detection (:meth:`Cell.link_contact_n`: contact force on the
links, the stand-in for the joint-torque based detection of an iiwa, a Panda or a UR); a load cell under every bin,
fixture and the test bed. Monitors record the peak compensated wrist force (every step for a moving arm, every
fifth for one holding still), the peak link contact force (every fifth step) and the arms' limit counters, for the
benchmark.
"""

from __future__ import annotations

import math
import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Literal

import numpy as np
from numpy.typing import NDArray

os.environ.setdefault("MUJOCO_GL", "egl")

from visuomotor._jit import jit  # noqa: E402
from visuomotor.disassembly.pack import PackModel  # noqa: E402
from visuomotor.disassembly.scene import COLLIDE, SEAT, CellState, SceneInfo, build_scene  # noqa: E402
from visuomotor.disassembly.setups import SetupSpec  # noqa: E402
from visuomotor.disassembly.tools import CutterSpec, NutrunnerSpec, ParallelGripperSpec, SuctionSpec  # noqa: E402
from visuomotor.sim.mjarm import CartesianImpedance, JointImpedance, LimitGuard, MjArm  # noqa: E402

FloatArray = NDArray[np.float64]
#: the joint-limit barrier of the cell's arms: within 0.1 rad of a limit a spring of 2500 N·m/rad (scaled by the
#: joint's torque limit relative to the strongest joint) pushes back — strong enough that no Cartesian move of a
#: skill drives a joint past its range (the default guard of the servo backend is a gentle 200 N·m/rad)
CELL_LIMIT_GUARD = LimitGuard(band=0.1, stiffness=2500.0)
G_VEC = np.array([0.0, 0.0, -9.81])
PART_COLLIDE = COLLIDE["part"]
SEAT_DEPTH = 0.75  # fraction of the head height a socket slips over
NOSLIP_ITERATIONS = 3


def _mj():  # type: ignore[no-untyped-def]
    import mujoco

    return mujoco


def _id(model: Any, kind: str, name: str) -> int:
    mujoco = _mj()
    i = mujoco.mj_name2id(model, getattr(mujoco.mjtObj, f"mjOBJ_{kind.upper()}"), name)
    if i < 0:
        raise KeyError(f"no {kind} named {name!r} in the cell model")
    return int(i)


def set_weld_to_current(model: Any, data: Any, eq: int) -> None:
    """Make weld ``eq`` hold its two bodies at their current relative pose (``relpose`` = body1⁻¹·body2)."""
    mujoco = _mj()
    b1, b2 = model.eq_obj1id[eq], model.eq_obj2id[eq]
    R1 = data.xmat[b1].reshape(3, 3)
    rel_p = R1.T @ (data.xpos[b2] - data.xpos[b1])
    q1_inv = np.zeros(4)
    mujoco.mju_negQuat(q1_inv, data.xquat[b1])
    rel_q = np.zeros(4)
    mujoco.mju_mulQuat(rel_q, q1_inv, data.xquat[b2])
    model.eq_data[eq, 0:3] = 0.0  # anchor at body2's origin
    model.eq_data[eq, 3:6] = rel_p
    model.eq_data[eq, 6:10] = rel_q
    model.eq_data[eq, 10] = 1.0


def set_geom_collision(model: Any, g: int, contype: int, conaffinity: int) -> None:
    """Change a geom's collision channels at run time. MuJoCo's broad phase filters *bodies* by the union of their
    geoms' channels computed at compile time, so the body's union is widened too (a superset only costs a few
    extra narrow-phase tests)."""
    model.geom_contype[g], model.geom_conaffinity[g] = contype, conaffinity
    b = model.geom_bodyid[g]
    model.body_contype[b] |= contype
    model.body_conaffinity[b] |= conaffinity


def set_connect_anchors(model: Any, eq: int, anchor1: FloatArray, anchor2: FloatArray) -> None:
    model.eq_data[eq, 0:3] = anchor1
    model.eq_data[eq, 3:6] = anchor2


class EqForces:
    """Constraint forces of equality constraints (the efc rows belonging to one equality id)."""

    def __init__(self, data: Any) -> None:
        self.data = data

    def of(self, eq: int) -> FloatArray:
        d = self.data
        n = d.nefc
        if n == 0:
            return np.zeros(0)
        mask = (d.efc_type[:n] == 0) & (d.efc_id[:n] == eq)  # mjCNSTR_EQUALITY == 0
        return d.efc_force[:n][mask]


# ==================================================================================================================
# tool and part runtimes
# ==================================================================================================================
@dataclass
class ThreadRuntime:
    """A threaded fastener in the MuJoCo cell (see the module docstring)."""

    fid: str
    pitch: float
    engaged_length: float
    breakaway_torque: float
    running_torque: float
    stiction_factor: float = 1.3
    state: Literal["tight", "loose", "unthreaded", "released"] = "tight"
    slide_q: int = 0
    slide_dof: int = 0
    turn_q: int = 0
    turn_dof: int = 0
    eq_thread: int = 0
    eq_lock: int = 0
    eq_park: int = 0
    body: int = 0  # the carrier (the fastener in its thread)
    free_body: int = 0  # the fastener once released
    head_geom: int = 0
    shank_geom: int = 0
    carrier_geoms: tuple[int, ...] = ()
    free_geoms: tuple[int, ...] = ()
    free_rgba: tuple[tuple[float, ...], ...] = ()
    free_collide: tuple[bool, ...] = ()
    locked: bool = True
    driven: bool = False  # a socket is engaged on it (only then can the lock's torque change)
    still_steps: int = 0
    peak_torque: float = 0.0  # the largest torque applied to it (N·m)
    released_at: float | None = None

    @property
    def static_torque(self) -> float:
        return self.breakaway_torque if self.state == "tight" else self.stiction_factor * self.running_torque

    def turn_angle(self, data: Any) -> float:
        return float(data.qpos[self.turn_q])

    def travel(self, data: Any) -> float:
        return float(data.qpos[self.slide_q])

    def unlock(self, cell: "Cell") -> None:
        self.locked = False
        cell.data.eq_active[self.eq_lock] = 0
        cell.model.dof_frictionloss[self.turn_dof] = self.running_torque
        if self.state == "tight":
            self.state = "loose"
        self.still_steps = 0

    def impact(self, cell: "Cell", torque: float) -> bool:
        """One blow of an impact tool (quasi-static: the blow is short against the joint's dynamics): a locked
        fastener breaks loose if ``torque`` exceeds its static torque. Returns whether it did."""
        self.peak_torque = max(self.peak_torque, torque)
        if self.locked and self.state != "released" and torque > self.static_torque:
            self.unlock(cell)
            return True
        return False

    def unthread(self, cell: "Cell", standing_m: float, hole_friction_n: float = 0.5) -> None:
        """Put the fastener in the state an unbolting leaves it in when the socket has no magnet (thesis §5.5.4:
        "removable without further unscrewing"): out of its thread, standing ``standing_m`` out of its hole
        (``0 < standing_m < L_e``), free to slide along the hole against ``hole_friction_n`` (a shank tilting in
        its clearance hole; it holds the fastener's own weight) and to turn. Pulled out by another ``L_e −
        standing_m`` it is released (the free body takes over)."""
        if not 0.0 < standing_m < self.engaged_length:
            raise ValueError(f"standing_m must be in (0, {self.engaged_length:g}) m (the engaged length), "
                             f"got {standing_m}")
        m, d = cell.model, cell.data
        self.state, self.locked = "unthreaded", False
        for eq in (self.eq_thread, self.eq_lock):
            d.eq_active[eq] = 0
        m.dof_frictionloss[self.turn_dof] = 0.0
        m.dof_frictionloss[self.slide_dof] = hole_friction_n
        d.qpos[self.slide_q] = standing_m
        mujoco = _mj()
        mujoco.mj_forward(m, d)
        fq = int(m.jnt_qposadr[m.body_jntadr[self.free_body]])  # the parked free body starts where the carrier is
        d.qpos[fq:fq + 3], d.qpos[fq + 3:fq + 7] = d.xpos[self.body], d.xquat[self.body]
        mujoco.mj_forward(m, d)

    def update(self, cell: "Cell") -> None:
        m, d = cell.model, cell.data
        if self.state == "released":
            return
        if self.state == "unthreaded":
            if self.travel(d) >= self.engaged_length:
                self.release(cell)
            return
        if self.locked:
            f = cell.eq_forces.of(self.eq_lock)
            applied = -float(f.sum()) if f.size else 0.0  # loosening positive
            self.peak_torque = max(self.peak_torque, applied)
            if applied > self.static_torque:
                self.unlock(cell)
        else:
            omega = float(d.qvel[self.turn_dof])
            self.still_steps = self.still_steps + 1 if abs(omega) < 0.3 else 0
            if self.still_steps > 25:  # stopped for 50 ms: static friction holds it again
                self.locked = True
                m.eq_data[self.eq_lock, 0] = d.qpos[self.turn_q]
                d.eq_active[self.eq_lock] = 1
        if self.travel(d) >= self.engaged_length:
            self.release(cell)

    def release(self, cell: "Cell") -> None:
        """Out of the thread: the free body takes over from the carrier (see :mod:`visuomotor.disassembly.scene`)."""
        m, d = cell.model, cell.data
        self.state = "released"
        self.released_at = cell.t
        for eq in (self.eq_thread, self.eq_lock):
            d.eq_active[eq] = 0
        for g in self.carrier_geoms:
            set_geom_collision(m, g, 0, 0)
            m.geom_rgba[g][3] = 0.0
        for g, rgba, collides in zip(self.free_geoms, self.free_rgba, self.free_collide):
            if collides:
                set_geom_collision(m, g, *PART_COLLIDE)
            m.geom_rgba[g] = rgba
        d.eq_active[self.eq_park] = 0
        m.dof_frictionloss[self.turn_dof] = 0.0
        m.dof_frictionloss[self.slide_dof] = 0.0
        d.eq_active[self.eq_lock] = 0


@dataclass
class HeldPart:
    """A part welded to the pack while fastened or glued; the glue lets go above ``adhesion_n``."""

    cid: str
    eq: int
    fasteners_left: int
    adhesion_n: float
    broke_at: float | None = None

    def update(self, cell: "Cell") -> None:
        d = cell.data
        if not d.eq_active[self.eq] or self.fasteners_left > 0:
            return
        f = cell.eq_forces.of(self.eq)
        if f.size and float(np.linalg.norm(f[:3])) > self.adhesion_n:
            d.eq_active[self.eq] = 0
            self.broke_at = cell.t


@dataclass
class GripperRuntime:
    spec: ParallelGripperSpec
    act: int
    q_l: int
    q_r: int
    command: Literal["open", "close"] = "open"
    force_scale: float = 1.0
    fault_fraction: float = 1.0  # grasp-loss fault: the force drops to this fraction ``fault_delay_s`` after closing
    fault_delay_s: float = 1.5
    closed_at: float | None = None

    def close(self, cell: "Cell") -> None:
        self.command, self.closed_at = "close", cell.t
        # MuJoCo's soft friction lets a light part creep out of a squeezing grasp; the noslip solver (run only
        # while a gripper is closed: it costs a third of a step) removes that creep
        cell.model.opt.noslip_iterations = NOSLIP_ITERATIONS
        self._cell = cell

    def open(self) -> None:
        self.command, self.closed_at, self.force_scale = "open", None, 1.0
        cell = getattr(self, "_cell", None)
        if cell is not None:
            cell.model.opt.noslip_iterations = 0

    def pre_step(self, cell: "Cell") -> None:
        if self.command == "close" and self.closed_at is not None and cell.t - self.closed_at > self.fault_delay_s:
            self.force_scale = self.fault_fraction
        f = self.spec.grasp_force_n * self.force_scale if self.command == "close" else -0.5 * self.spec.grasp_force_n
        cell.data.ctrl[self.act] = f

    def grip_force_n(self, data: Any) -> float:
        """The grasp force the gripper reports (its drive current or pressure sensor; N), 0 when open."""
        return max(0.0, float(data.actuator_force[self.act])) if self.command == "close" else 0.0

    def opening(self, data: Any) -> float:
        """Distance between the finger pads (m)."""
        return float(self.spec.max_opening_m - data.qpos[self.q_l] - data.qpos[self.q_r])


@dataclass
class SuctionRuntime:
    """Vacuum cups: a part the cups are sealed on is held (a weld) while the load stays below the holding force
    ``η Δp A`` of the sealed cups; above it the seal breaks and the part falls."""

    spec: SuctionSpec
    arm: str
    cup_geoms: list[int]
    on: bool = False
    vacuum_fraction: float = 1.0  # achieved / nominal vacuum on a sealed cup (a leak fault lowers it)
    leak_rate: float = 0.0  # 1/s: exponential decay of the achieved vacuum while holding (progressive leak)
    sealed: list[bool] = field(default_factory=list)
    seal_body: list[int] = field(default_factory=list)
    on_since: float = 0.0
    held: str | None = None  # the part held
    held_cups: int = 0
    broke_at: float | None = None
    peak_load_n: float = 0.0

    def achieved(self, t: float) -> float:
        return self.vacuum_fraction * math.exp(-self.leak_rate * max(0.0, t - self.on_since))

    def update_seals(self, cell: "Cell") -> None:
        d, m = cell.data, cell.model
        n = len(self.cup_geoms)
        sealed, body = [False] * n, [-1] * n
        idx = {g: i for i, g in enumerate(self.cup_geoms)}
        for k in range(d.ncon):
            c = d.contact[k]
            for g, other in ((c.geom1, c.geom2), (c.geom2, c.geom1)):
                i = idx.get(int(g))
                if i is not None and c.dist < 0.0005:
                    sealed[i] = True
                    body[i] = int(m.geom_bodyid[other])
        stroke = self.spec.bellows_stroke_m
        if stroke > 0 and any(sealed) and not all(sealed):
            # the bellows of a cup near the part the others are pressed on stretch to its surface
            for b in {x for x in body if x >= 0}:
                geoms = range(int(m.body_geomadr[b]), int(m.body_geomadr[b] + m.body_geomnum[b]))
                for i, g_cup in enumerate(self.cup_geoms):
                    if not sealed[i] and any(_mj().mj_geomDistance(m, d, g_cup, g, stroke, None) < stroke
                                             for g in geoms):
                        sealed[i], body[i] = True, b
        self.sealed, self.seal_body = sealed, body

    def pre_step(self, cell: "Cell") -> None:
        pass

    def switch(self, cell: "Cell", on: bool) -> None:
        """Vacuum on (the cups sealed on a held-able part grip it) or off (whatever is held is let go)."""
        self.on, self.on_since = on, cell.t
        if not on:
            self.let_go(cell)
            return
        self.update_seals(cell)
        bodies = [b for b, s in zip(self.seal_body, self.sealed) if s]
        if not bodies:
            return
        name = cell.model.body(max(set(bodies), key=bodies.count)).name
        eq = cell.eq.get(f"{name}:vacuum:{self.arm}")
        if eq is None:
            return  # sealed on something fixed: the vacuum builds but holds nothing that can move
        set_weld_to_current(cell.model, cell.data, eq)
        cell.data.eq_active[eq] = 1
        self.held, self.held_cups = name, sum(1 for b in bodies if cell.model.body(b).name == name)

    def let_go(self, cell: "Cell") -> None:
        if self.held is not None:
            cell.data.eq_active[cell.eq[f"{self.held}:vacuum:{self.arm}"]] = 0
        self.held, self.held_cups = None, 0

    def post_step(self, cell: "Cell") -> None:
        if self.held is None:
            return
        f = cell.eq_forces.of(cell.eq[f"{self.held}:vacuum:{self.arm}"])
        load = float(np.linalg.norm(f[:3])) if f.size else 0.0
        self.peak_load_n = max(self.peak_load_n, load)
        if load > self.holding_force_n(cell.t):
            self.let_go(cell)
            self.broke_at = cell.t
            self.sealed = [False] * len(self.cup_geoms)  # the part came off: the cups are open to the air

    def vacuum_kpa(self, t: float) -> float:
        """The vacuum sensor: achieved vacuum averaged over the cups (an unsealed cup reads none)."""
        if not self.on or not self.sealed:
            return 0.0
        cups = self.held_cups if self.held is not None else sum(self.sealed)
        return self.spec.vacuum_kpa * self.achieved(t) * cups / len(self.cup_geoms)

    def holding_force_n(self, t: float) -> float:
        """Holding force (N) of the sealed cups at the achieved vacuum."""
        if not self.on:
            return 0.0
        cups = self.held_cups if self.held is not None else sum(self.sealed)
        return self.spec.holding_force_n() / len(self.cup_geoms) * self.achieved(t) * cups


@dataclass
class NutrunnerRuntime:
    spec: NutrunnerSpec
    arm: str
    act: int
    q: int
    dof: int
    face_geom: int
    seat_geom: int
    socket_site: int
    mode: Literal["idle", "search", "run", "reverse"] = "idle"
    target: str | None = None  # fastener the socket has dropped onto
    seated: bool = False
    engaged: bool = False
    carrying: str | None = None
    last_impact: float = -1.0
    impacts: int = 0
    speed_rpm: float | None = None
    turns_at_engage: float = 0.0
    contype_backup: dict[int, tuple[int, int]] = field(default_factory=dict)
    spindle_body: int = 0

    def omega_set(self) -> float:
        if self.mode == "search":
            return 1.5  # rad/s: slow rotation so the hexagon phases line up
        if self.mode == "run":
            return (self.speed_rpm or self.spec.speed_rpm) * 2 * math.pi / 60.0
        if self.mode == "reverse":
            return -3.0
        return 0.0

    def pre_step(self, cell: "Cell") -> None:
        d = cell.data
        w = float(d.qvel[self.dof])
        w_set = self.omega_set()
        tau = 0.0 if self.mode == "idle" else float(np.clip(0.5 * (w_set - w), -self.spec.motor_torque_nm,
                                                                self.spec.motor_torque_nm))
        d.ctrl[self.act] = tau
        if (self.spec.mode == "impact" and self.mode == "run" and self.engaged and abs(w) < 0.5 * w_set
                and cell.t - self.last_impact >= 1.0 / self.spec.impact_rate_hz):
            # one blow: the hammer strikes the anvil and the socket passes it to the fastener; the reaction stays
            # inside the tool (the hammer), so the arm feels only the motor. A blow lasts about a millisecond, far
            # shorter than anything else here, so it is applied quasi-statically: it breaks a locked fastener loose
            # when its peak torque exceeds the fastener's static torque, and does nothing otherwise
            cell.threads[self.target].impact(cell, self.spec.impact_torque_nm)  # type: ignore[index]
            self.last_impact = cell.t
            self.impacts += 1

    def spindle_turns(self, data: Any) -> float:
        return float(data.qpos[self.q]) / (2 * math.pi)

    def socket_pose(self, data: Any) -> FloatArray:
        T = np.eye(4)
        T[:3, :3] = data.site_xmat[self.socket_site].reshape(3, 3)
        T[:3, 3] = data.site_xpos[self.socket_site]
        return T

    def alignment(self, cell: "Cell", fid: str) -> tuple[float, float, float, float]:
        """(lateral offset m, axis angle rad, axial gap m, hexagon phase error rad) of the socket mouth to a head."""
        d = cell.data
        th = cell.threads[fid]
        wMs = self.socket_pose(d)
        p_h = d.xpos[th.body]
        R_h = d.xmat[th.body].reshape(3, 3)
        z_h = R_h[:, 2]
        z_s = wMs[:3, 2]
        r = wMs[:3, 3] - p_h
        axial = float(r @ z_h)  # > 0: the mouth is above the head top
        lateral = float(np.linalg.norm(r - axial * z_h))
        angle = float(math.acos(max(-1.0, min(1.0, -float(z_s @ z_h)))))
        # phase: the socket's x axis seen in the head frame (the socket faces the head, so flip its y)
        xs = R_h.T @ wMs[:3, 0]
        phase = math.atan2(xs[1], xs[0])
        err = (phase + math.pi / 6) % (math.pi / 3) - math.pi / 6
        return lateral, angle, axial, abs(err)

    def post_step(self, cell: "Cell") -> None:
        spec = self.spec
        if self.carrying is not None or self.mode == "idle" and self.target is None:
            return
        if self.target is None and self.mode == "search":
            for fid, th in cell.threads.items():
                if th.state == "released":
                    continue
                lat, ang, axial, phase = self.alignment(cell, fid)
                fits = spec.fits(cell.pack.fasteners[fid].across_flats_m)
                if (fits and lat <= spec.capture_radius_m and ang <= math.radians(spec.capture_angle_deg)
                        and -0.001 <= axial <= 0.0015 and phase <= math.radians(spec.phase_tolerance_deg)):
                    self.drop_on(cell, fid)
                    break
        if self.target is not None and not self.engaged:
            th = cell.threads[self.target]
            lat, ang, axial, _ = self.alignment(cell, self.target)
            depth = SEAT_DEPTH * cell.pack.fasteners[self.target].head_height_m
            if axial <= -0.9 * depth:  # seated over the head
                self.seated = True
                self.engage(cell)
            elif lat > 2.5 * spec.capture_radius_m or axial > 0.004:  # slid off before seating
                self.release_head(cell)
        if self.engaged and self.target is not None:
            th = cell.threads[self.target]
            if th.state == "released" and spec.magnetic:
                self.hold_released(cell)

    def drop_on(self, cell: "Cell", fid: str) -> None:
        """The socket slips over the head: the head now meets the seat inside the socket, not the mouth."""
        m = cell.model
        th = cell.threads[fid]
        g = th.head_geom
        self.contype_backup[g] = (int(m.geom_contype[g]), int(m.geom_conaffinity[g]))
        set_geom_collision(m, g, SEAT, SEAT)
        depth = SEAT_DEPTH * cell.pack.fasteners[fid].head_height_m
        # the seat sits 75 % of a head height inside the mouth: the socket bottoms out on the head top with its
        # mouth about a millimetre above the clamped part, as a real socket does
        m.geom_pos[self.seat_geom][2] = 0.03 - depth - 0.001
        m.geom_size[self.seat_geom][:2] = 0.45 * cell.pack.fasteners[fid].across_flats_m  # the seat covers the head top
        self.target = fid

    def release_head(self, cell: "Cell") -> None:
        m = cell.model
        if self.target is not None:
            th = cell.threads[self.target]
            g = th.head_geom
            if g in self.contype_backup:
                set_geom_collision(m, g, *self.contype_backup.pop(g))
            for name in ("spin", "seat", "seat2"):
                cell.data.eq_active[cell.eq[f"{self.target}:{name}:{self.arm}"]] = 0
            th.driven = False
        self.target, self.seated, self.engaged = None, False, False

    def engage(self, cell: "Cell") -> None:
        """Seated: couple the spindle to the fastener's hinge and pin the head in the socket (no jump: both at
        their current relative state)."""
        m, d = cell.model, cell.data
        fid = self.target
        assert fid is not None
        th = cell.threads[fid]
        spin = cell.eq[f"{fid}:spin:{self.arm}"]
        m.eq_data[spin, 0] = d.qpos[th.turn_q] - d.qpos[self.q]  # turn = c0 + spindle
        m.eq_data[spin, 1] = 1.0
        d.eq_active[spin] = 1
        h = cell.pack.fasteners[fid].head_height_m
        for name, p_f in (("seat", np.zeros(3)), ("seat2", np.array([0.0, 0.0, -h]))):
            eq = cell.eq[f"{fid}:{name}:{self.arm}"]
            fl = int(m.eq_obj1id[eq])  # the (non-rotating) housing: the head stays where it sits in it
            R_f = d.xmat[th.body].reshape(3, 3)
            p_w = d.xpos[th.body] + R_f @ p_f
            anchor = d.xmat[fl].reshape(3, 3).T @ (p_w - d.xpos[fl])
            set_connect_anchors(m, eq, anchor, p_f)
            d.eq_active[eq] = 1
        self.engaged = True
        th.driven = True
        self.turns_at_engage = self.spindle_turns(d)

    def hold_released(self, cell: "Cell") -> None:
        """The thread let go: a magnetic socket takes the fastener on its magnet (a weld)."""
        m, d = cell.model, cell.data
        fid = self.target
        assert fid is not None
        for name in ("spin", "seat", "seat2"):
            d.eq_active[cell.eq[f"{fid}:{name}:{self.arm}"]] = 0
        mag = cell.eq[f"{fid}:magnet:{self.arm}"]
        set_weld_to_current(m, d, mag)
        d.eq_active[mag] = 1
        cell.threads[fid].driven = False
        self.carrying = fid  # the fastener now spins freely with the socket: the skill sees the torque drop

    def drop(self, cell: "Cell") -> str | None:
        """Switch the socket's magnet off: the carried fastener falls."""
        fid = self.carrying
        if fid is None:
            return None
        cell.data.eq_active[cell.eq[f"{fid}:magnet:{self.arm}"]] = 0
        self.contype_backup.pop(cell.threads[fid].head_geom, None)
        self.carrying, self.target, self.engaged, self.seated = None, None, False, False
        return fid


@dataclass
class CutterRuntime:
    """The motorised cutter: while its motor runs, the blade cuts wherever it presses on a part with at least
    ``spec.cutting_force_n``. The runtime logs (ground truth, for the referee) every ``every`` steps the blade's
    contacts with moving parts: time, part body, the contact point in that body's frame and the normal force."""

    spec: CutterSpec
    arm: str
    blade_geom: int
    on: bool = False
    every: int = 5
    log: list[tuple[float, int, tuple[float, float, float], float]] = field(default_factory=list)

    def switch(self, on: bool) -> None:
        self.on = on

    def pre_step(self, cell: "Cell") -> None:
        pass

    def post_step(self, cell: "Cell") -> None:
        if not self.on or cell.steps % self.every:
            return
        mujoco = _mj()
        m, d = cell.model, cell.data
        out = np.zeros(6)
        by_body: dict[int, tuple[float, FloatArray]] = {}
        for i in range(d.ncon):
            c = d.contact[i]
            if c.geom1 == self.blade_geom:
                other = c.geom2
            elif c.geom2 == self.blade_geom:
                other = c.geom1
            else:
                continue
            b = int(m.geom_bodyid[other])
            if int(m.body_weldid[b]) == 0:
                continue  # the world / static scenery: nothing to cut
            mujoco.mj_contactForce(m, d, i, out)
            fn = float(out[0])
            f0, p0 = by_body.get(b, (0.0, np.zeros(3)))
            by_body[b] = (f0 + fn, p0 + fn * np.asarray(c.pos))  # force-weighted contact point
        for b, (fn, fp) in by_body.items():
            if fn <= 0.0:
                continue
            p = fp / fn
            R = d.xmat[b].reshape(3, 3)
            q = R.T @ (p - d.xpos[b])
            self.log.append((cell.t, b, (float(q[0]), float(q[1]), float(q[2])), fn))


# ==================================================================================================================
# arms
# ==================================================================================================================
@dataclass
class ArmRuntime:
    """One arm: its MuJoCo binding, controllers, the current reference and its tool."""

    id: str
    mj: MjArm
    tool: Any
    tool_kind: str
    joint: JointImpedance
    cart: CartesianImpedance
    mode: Literal["joint", "cartesian"] = "joint"
    q_ref: FloatArray = field(default_factory=lambda: np.zeros(0))
    qd_ref: FloatArray | None = None
    wMt_ref: FloatArray = field(default_factory=lambda: np.eye(4))
    twist_ref: FloatArray | None = None
    wrench_ff: FloatArray | None = None
    ft_force: int = 0  # sensor addresses
    ft_torque: int = 0
    ft_site: int = 0
    flange_body: int = 0
    tool_subtree_mass: float = 0.0
    tool_com_f: FloatArray = field(default_factory=lambda: np.zeros(3))
    root_body: int = 0  # the arm's root body (cvel/cacc are expressed about its subtree's centre of mass)
    link_geoms: Any = None  # bool mask over the model's geoms: this arm's links (without the tool)
    camera: str | None = None
    q_work: FloatArray | None = None  # the working posture (set-up's ``q_work``, default home): see ArmSpec

    def hold(self) -> None:
        """Hold the current configuration (joint impedance)."""
        self.mode = "joint"
        self.q_ref = self.mj.q
        self.qd_ref = None
        self.idle_since = 0

    idle_since: int = 0  # control steps since the reference last changed (an idle arm is re-controlled at 125 Hz)

    def control(self) -> None:
        """Compute this step's torques and write them to the motors (one compiled call)."""
        if self.mode == "joint":
            self.mj.step_joint(self.joint, self.q_ref, self.qd_ref)
        else:
            self.mj.step_cartesian(self.cart, self.wMt_ref, self.twist_ref, self.wrench_ff)


@dataclass
class Monitor:
    """What the benchmark checks after a run: peaks and limit counts."""

    peak_force_n: dict[str, float] = field(default_factory=dict)  # per arm, compensated wrist force (truth)
    peak_link_contact_n: dict[str, float] = field(default_factory=dict)  # per arm, contacts on its links (truth)
    force_limit_n: float = 40.0
    force_violations: int = 0


# ==================================================================================================================
# the cell
# ==================================================================================================================
class Cell:
    """A compiled, running disassembly cell (see the module docstring).

    Args:
        pack: the pack model.
        setup: the cell set-up.
        state: removed / relocated parts at the start.
        active: pack items simulated as dynamic bodies.
        seed: seeds the sensor noise.
        force_limit_n: the task force limit (N) the monitor counts violations of.
        ft_noise_n: standard deviation of the wrist force sensor noise (N) in what skills read.
    """

    def __init__(self, pack: PackModel, setup: SetupSpec, state: CellState | None = None,
                 active: list[str] | tuple[str, ...] = (), seed: int = 0, force_limit_n: float = 40.0,
                 ft_noise_n: float = 0.2, video_size: tuple[int, int] = (480, 360)) -> None:
        mujoco = _mj()
        self.pack, self.setup = pack, setup
        self.state = (state or CellState()).copy()
        self.info: SceneInfo = build_scene(pack, setup, self.state, active, video_size=video_size)
        self.model = mujoco.MjModel.from_xml_string(self.info.xml)
        self.data = mujoco.MjData(self.model)
        self.rng = np.random.default_rng(seed)
        self.ft_noise_n = ft_noise_n
        self.t = 0.0
        self.dt = float(self.model.opt.timestep)
        self.eq_forces = EqForces(self.data)
        self.eq = {self.model.equality(i).name: i for i in range(self.model.neq)}
        self.monitor = Monitor(force_limit_n=force_limit_n)
        self.step_hooks: list[Callable[["Cell"], None]] = []
        self.frame_hooks: list[Callable[["Cell"], None]] = []
        self.wall_time = 0.0
        self.steps = 0
        self._build_arms()
        self._build_threads()
        self._build_held_parts()
        self.bins = {b: _id(self.model, "sensor", f"bin:{b}:scale") for b in self.info.bins}
        fixtures = list(setup.fixtures) + (["test_bed"] if setup.test_bed is not None else [])
        self.bins.update({f: _id(self.model, "sensor", f"fixture:{f}:scale") for f in fixtures})
        self.module_states: dict[str, Any] = {}  # true electrical states (set by the trial), read by the test bed
        mujoco.mj_forward(self.model, self.data)
        for a in self.arms.values():
            a.hold()
        self.settle(0.2)
        self.bin_tare = {b: self.scale(b) for b in self.bins}
        # the real-time factor counts from here: the first steps compile the numba kernels (once per machine)
        self.wall_time, self.t_timed = 0.0, self.t

    # ---------------------------------------------------------------------------------------------- building
    def _build_arms(self) -> None:
        m, d = self.model, self.data
        self.arms: dict[str, ArmRuntime] = {}
        for arm_id, spec in self.info.arms.items():
            robot = self.info.robots[arm_id]
            mj = MjArm(m, d, robot, f"{arm_id}/", fMt=self.info.fMt[arm_id])
            q_work = robot.q_home.copy() if spec.q_work is None else np.asarray(spec.q_work, dtype=float)
            for name, q in (("q_home", robot.q_home), ("q_work", q_work)):
                if np.any(q < robot.q_min) or np.any(q > robot.q_max):
                    raise ValueError(f"arm {arm_id}: {name} {np.round(q, 3).tolist()} is outside the {robot.name}'s "
                                     f"joint limits [{np.round(robot.q_min, 3).tolist()}, "
                                     f"{np.round(robot.q_max, 3).tolist()}] rad")
            mj.set_q(robot.q_home)
            tool_spec = spec.tool_spec()
            tool: Any = None
            if isinstance(tool_spec, ParallelGripperSpec):
                tool = GripperRuntime(tool_spec, _id(m, "actuator", f"{arm_id}/grip"),
                                      m.jnt_qposadr[_id(m, "joint", f"{arm_id}/finger_l")],
                                      m.jnt_qposadr[_id(m, "joint", f"{arm_id}/finger_r")])
            elif isinstance(tool_spec, SuctionSpec):
                geoms = [_id(m, "geom", f"{arm_id}/cup{i}") for i in range(tool_spec.n_cups)]
                tool = SuctionRuntime(tool_spec, arm_id, geoms)
            elif isinstance(tool_spec, NutrunnerSpec):
                j = _id(m, "joint", f"{arm_id}/spindle")
                tool = NutrunnerRuntime(tool_spec, arm_id, _id(m, "actuator", f"{arm_id}/spindle_motor"),
                                        int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j]),
                                        _id(m, "geom", f"{arm_id}/socket_face"), _id(m, "geom", f"{arm_id}/socket_seat"),
                                        _id(m, "site", f"{arm_id}/socket"), spindle_body=_id(m, "body", f"{arm_id}/spindle"))
            elif isinstance(tool_spec, CutterSpec):
                tool = CutterRuntime(tool_spec, arm_id, _id(m, "geom", f"{arm_id}/blade"))
            flange = _id(m, "body", f"{arm_id}/flange")
            joint = JointImpedance.for_robot(robot)
            joint.guard = CELL_LIMIT_GUARD
            rt = ArmRuntime(
                id=arm_id, mj=mj, tool=tool, tool_kind=tool_spec.kind, joint=joint,
                cart=CartesianImpedance(q_posture=q_work.copy(), guard=CELL_LIMIT_GUARD), q_work=q_work,
                ft_force=int(m.sensor_adr[_id(m, "sensor", f"{arm_id}/force")]),
                ft_torque=int(m.sensor_adr[_id(m, "sensor", f"{arm_id}/torque")]),
                ft_site=_id(m, "site", f"{arm_id}/ft"), flange_body=flange, root_body=int(m.body_rootid[flange]),
                tool_subtree_mass=float(m.body_subtreemass[flange]),
                camera=f"{arm_id}/eye" if spec.camera is not None else None)
            self.arms[arm_id] = rt
            self.monitor.peak_force_n[arm_id] = 0.0
            self.monitor.peak_link_contact_n[arm_id] = 0.0
            # the arm's link geoms (not the tool, which the wrist sensor sees): joint-torque collision detection
            links = set()
            for b in range(m.nbody):
                name = m.body(b).name
                if name.startswith(f"{arm_id}/") and not _in_subtree(m, b, flange):
                    links.add(b)
            rt.link_geoms = np.isin(m.geom_bodyid, sorted(links))

    def _build_threads(self) -> None:
        m = self.model
        self.threads: dict[str, ThreadRuntime] = {}
        for fid in self.info.active_fasteners:
            f = self.pack.fasteners[fid]
            slide, turn = _id(m, "joint", f"{fid}:slide"), _id(m, "joint", f"{fid}:turn")
            parts = ("head", "hex", "shank")
            free = tuple(_id(m, "geom", f"{fid}:free_{p}") for p in parts)
            rgba = tuple(tuple(float(x) for x in m.geom_rgba[_id(m, "geom", f"{fid}:{p}")]) for p in parts)
            th = ThreadRuntime(
                fid=fid, pitch=f.pitch_m, engaged_length=f.engaged_length_m, breakaway_torque=f.breakaway_torque_nm,
                running_torque=f.running_torque_nm, slide_q=int(m.jnt_qposadr[slide]), turn_q=int(m.jnt_qposadr[turn]),
                turn_dof=int(m.jnt_dofadr[turn]), slide_dof=int(m.jnt_dofadr[slide]), eq_thread=self.eq[f"{fid}:thread"], eq_lock=self.eq[f"{fid}:lock"],
                eq_park=self.eq[f"{fid}:park"], body=_id(m, "body", f"{fid}:carrier"), free_body=_id(m, "body", fid),
                head_geom=_id(m, "geom", f"{fid}:head"), shank_geom=_id(m, "geom", f"{fid}:shank"), free_geoms=free,
                free_rgba=rgba, free_collide=(True, False, True),
                carrier_geoms=tuple(_id(m, "geom", f"{fid}:{p}") for p in parts))
            self.threads[fid] = th

    def _build_held_parts(self) -> None:
        self.held: dict[str, HeldPart] = {}
        for cid in self.info.active_components:
            if cid in self.state.relocated:
                continue
            c = self.pack.components[cid]
            left = [f for f in c.fasteners if f not in self.state.removed]
            eq = self.eq[f"{cid}:held"]
            self.held[cid] = HeldPart(cid, eq, len(left), c.adhesion_n)
            self.data.eq_active[eq] = 1 if (left or c.adhesion_n > 0) else 0

    # ---------------------------------------------------------------------------------------------- stepping
    def step(self, n: int = 1) -> None:
        mujoco = _mj()
        m, d = self.model, self.data
        t0 = time.perf_counter()
        for _ in range(n):
            for a in self.arms.values():
                # an arm holding still (a constant joint reference) needs no 500 Hz update: its gravity torque
                # barely changes, so it is recomputed every fourth step
                if a.mode != "joint" or a.qd_ref is not None or a.idle_since < 50 or self.steps % 4 == 0:
                    a.control()
                a.idle_since += 1
                if a.tool is not None:
                    a.tool.pre_step(self)
            mujoco.mj_step(m, d)
            self.t += self.dt
            self.steps += 1
            for th in self.threads.values():
                if th.driven or not th.locked:
                    th.update(self)
            for hp in self.held.values():
                hp.update(self)
            for a in self.arms.values():
                tool = a.tool
                if isinstance(tool, (NutrunnerRuntime, SuctionRuntime, CutterRuntime)):
                    tool.post_step(self)
            self._monitor()
            if self.step_hooks:
                th = time.perf_counter()
                for hook in self.step_hooks:
                    hook(self)
                t0 += time.perf_counter() - th  # hooks (video, tracing) are not physics time
        self.wall_time += time.perf_counter() - t0

    def settle(self, duration: float) -> None:
        """Advance ``duration`` seconds with every arm holding its configuration."""
        self.step(max(1, int(round(duration / self.dt))))

    def run_for(self, duration: float, until: Callable[[], bool] | None = None, every: int = 5) -> bool:
        """Step for ``duration`` s or until ``until()`` holds (checked every ``every`` steps); True if it held."""
        n = max(1, int(round(duration / self.dt)))
        k = 0
        while k < n:
            self.step(min(every, n - k))
            k += every
            if until is not None and until():
                return True
        return False

    # ---------------------------------------------------------------------------------------------- sensing
    def wrench_ext(self, arm_id: str, noisy: bool = True, payload_kg: float | None = None,
                   payload_com_f: FloatArray | None = None) -> FloatArray:
        """External wrench on the tool (force N, moment N·m about the flange), world axes: the wrist F/T reading
        with the weight and the inertia of the tool and of the payload (default: the payload the arm declared)
        removed — the force uses the flange's measured acceleration (the rigid tool's ``m (a_com − g)``, as an
        accelerometer-compensated F/T sensor does; a fast free-space move is not a contact), the moment the
        static compensation."""
        a = self.arms[arm_id]
        d = self.data
        s_t = d.sensordata[a.ft_torque:a.ft_torque + 3]
        R = d.site_xmat[a.ft_site].reshape(3, 3)
        m_pay = a.mj.payload_mass if payload_kg is None else payload_kg
        com_pay = a.mj.payload_com_f if payload_com_f is None else payload_com_f
        mg = a.tool_subtree_mass * 9.81
        f = self._ext_force(a, m_pay, com_pay)
        c = self.data.subtree_com[a.flange_body] - d.site_xpos[a.ft_site]
        tq = -(R @ s_t) + mg * np.array([c[1], -c[0], 0.0])  # − c × (m g), g = (0, 0, −9.81)
        if m_pay > 0:
            cp = R @ com_pay
            tq += m_pay * 9.81 * np.array([cp[1], -cp[0], 0.0])
        if noisy and self.ft_noise_n > 0:
            f = f + self.rng.normal(0.0, self.ft_noise_n, 3)
            tq = tq + self.rng.normal(0.0, 0.02 * self.ft_noise_n, 3)
        return np.concatenate([f, tq])

    def _ext_force(self, a: "ArmRuntime", m_pay: float, com_pay_f: FloatArray) -> FloatArray:
        """External force on the tool and payload (world, N): ``−F_sensor + Σ m (a_com − g)`` over the tool
        subtree and the payload, the accelerations those of the flange body's rigid motion at each centre of mass
        (from MuJoCo's ``cvel``/``cacc`` of the step, which the force sensor's evaluation computed; ``cacc``
        includes ``−g``)."""
        d = self.data
        b = a.flange_body
        return _ext_force_kernel(d.sensordata[a.ft_force:a.ft_force + 3], d.site_xmat[a.ft_site], d.cvel[b], d.cacc[b],
                                 d.subtree_com[a.root_body], d.subtree_com[b], a.tool_subtree_mass, d.xpos[b],
                                 d.xmat[b], np.asarray(com_pay_f, dtype=float), float(m_pay))

    def link_contact_n(self, arm_id: str) -> float:
        """Sum of the normal contact forces on the arm's links (N) — what the joint-torque collision detection of
        an iiwa, a Panda or a UR (motor-current based) responds to; the tool's contacts are the wrist sensor's."""
        d = self.data
        if d.ncon == 0:
            return 0.0
        mask = self.arms[arm_id].link_geoms
        c = d.contact
        hit = mask[c.geom1] | mask[c.geom2]
        if not hit.any():
            return 0.0
        adr = c.efc_address[hit]
        adr = adr[adr >= 0]
        return float(np.sum(d.efc_force[adr])) if adr.size else 0.0

    def force_along(self, arm_id: str, direction: FloatArray, noisy: bool = True) -> float:
        """Force the environment pushes the tool with along ``direction`` (world, N)."""
        return float(self.wrench_ext(arm_id, noisy)[:3] @ direction)

    def measure_on_test_bed(self, cid: str) -> Any:
        """The test bed's measurement of the module lying on it (its instruments read the module's true state with
        their noise), or ``None`` if its load cell does not carry the module's mass."""
        from visuomotor.disassembly.electrical import TestBed

        c = self.pack.components[cid]
        if self.setup.test_bed is None or cid not in self.module_states:
            return None
        if self.scale("test_bed") < 0.6 * c.mass_kg:
            return None
        bed: TestBed = self.setup.test
        return bed.measure(self.module_states[cid], self.rng)

    def scale(self, name: str) -> float:
        """Load-cell reading of a bin or fixture (kg, minus the tare once taken)."""
        adr = int(self.model.sensor_adr[self.bins[name]])
        kg = float(self.data.sensordata[adr + 2]) / 9.81
        return kg - getattr(self, "bin_tare", {}).get(name, 0.0)

    def body_pose(self, name: str) -> FloatArray:
        b = _id(self.model, "body", name)
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[b].reshape(3, 3)
        T[:3, 3] = self.data.xpos[b]
        return T

    def wMp(self) -> FloatArray:
        return self.info.wMp

    def fastener_body(self, fid: str) -> str:
        """Name of the body that is the fastener now: its carrier while threaded, the free body once released."""
        th = self.threads.get(fid)
        return fid if th is None or th.state == "released" else f"{fid}:carrier"

    def camera_pose(self, name: str) -> FloatArray:
        """Pose of a camera's optical frame in the cell (z forward, y down, OpenCV convention)."""
        from visuomotor.sim.mujoco_scene import MJ_FROM_CV

        c = _id(self.model, "camera", name)
        T = np.eye(4)
        T[:3, :3] = self.data.cam_xmat[c].reshape(3, 3) @ MJ_FROM_CV
        T[:3, 3] = self.data.cam_xpos[c]
        return T

    def _monitor(self) -> None:
        sub = self.steps % 5
        for a in self.arms.values():
            if sub and a.mode == "joint" and a.qd_ref is None and a.idle_since >= 50:
                continue  # an arm holding still is sampled every fifth step (10 ms), a working one every step
            fv = self._ext_force(a, a.mj.payload_mass, a.mj.payload_com_f)
            f = math.sqrt(float(fv @ fv))
            if f > self.monitor.peak_force_n[a.id]:
                self.monitor.peak_force_n[a.id] = f
            if f > self.monitor.force_limit_n:
                self.monitor.force_violations += 1
        if self.steps % 5 == 0 and self.data.ncon:
            for a in self.arms.values():
                fl = self.link_contact_n(a.id)
                if fl > self.monitor.peak_link_contact_n[a.id]:
                    self.monitor.peak_link_contact_n[a.id] = fl

    def real_time_factor(self) -> float:
        """Simulated time per second of physics wall time (the steps without their hooks), since construction."""
        return (self.t - self.t_timed) / self.wall_time if self.wall_time > 0 else float("nan")

    def limit_counts(self) -> dict[str, Any]:
        return {a.id: a.mj.monitor.as_dict() for a in self.arms.values()}


@jit
def _ext_force_kernel(s_f: FloatArray, site_xmat: FloatArray, cvel: FloatArray, cacc: FloatArray, c: FloatArray,
                      com_tool: FloatArray, m_tool: float, x_flange: FloatArray, xmat_flange: FloatArray,
                      com_pay_f: FloatArray, m_pay: float) -> FloatArray:
    """``−R_s s_f + m_tool a(com_tool) + m_pay a(com_pay)`` with ``a(p) = a_c + α × r + ω × (v_c + ω × r)``,
    ``r = p − c`` (see :meth:`Cell._ext_force`)."""
    R_s = site_xmat.reshape(3, 3)
    f = -(R_s @ s_f)
    w, v_c, alpha, a_c = cvel[:3], cvel[3:], cacc[:3], cacc[3:]
    r = com_tool - c
    f += m_tool * (a_c + np.cross(alpha, r) + np.cross(w, v_c + np.cross(w, r)))
    if m_pay > 0.0:
        rp = x_flange + xmat_flange.reshape(3, 3) @ com_pay_f - c
        f += m_pay * (a_c + np.cross(alpha, rp) + np.cross(w, v_c + np.cross(w, rp)))
    return f


def _in_subtree(m: Any, b: int, root: int) -> bool:
    """Whether body ``b`` is ``root`` or one of its descendants."""
    while b > 0:
        if b == root:
            return True
        b = int(m.body_parentid[b])
    return False
