r"""Kinematic collision check of an arm's joint path against the cell as it stands, and a small planner that
finds a clear joint path through a few candidate via configurations.

A joint move (:func:`~visuomotor.disassembly.motion.move_joints`) interpolates the joint angles; its TCP path is
a curve that may sweep the arm, its tool or the part it carries through another arm, the pack or a bin rim. The
dynamic simulation would catch that as a collision (the link-contact guard) or a wrist-force spike, and the skill
would fail. A real cell plans around it, so the skills do too:

* :class:`PathChecker` samples a joint path at most ``step_rad`` apart (the largest joint change between
  samples), places the arm there in a scratch copy of the simulation state (the other arms, the pack and the loose
  parts where they are now; a part welded to the arm's tool — a held fastener, a sucked part — or held between the
  gripper's fingers carried along at its current pose relative to the tool) and runs MuJoCo's collision detection, with the arm allowed to
  meet every geom that collides with anything (the dynamic model lets two arms' links pass through each other). A sample is blocked when
  a geom of the arm, its tool or its load comes closer than ``clearance_m`` to any other geom. Pairs already that
  close at the path's first sample (the socket on the nut it just released, a gripped part on its fixture) are
  ignored as long as they do not close in by more than ``tolerance_m``.
* :func:`plan_joint_path` tries, in order: the direct move; the move through the configurations above the start
  and the goal raised by ``lifts_m``; the move through the arm's home configuration (raised the same ways). The
  first candidate whose every segment is clear wins. None clear: the direct move is returned, flagged, and the
  dynamic guards decide (no worse than not planning).

The check is kinematic: it does not see the other arms move. In the planner's execution a task runs with the other
arms parked (at home), which is the state it checks against.
"""

from __future__ import annotations

from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any, Callable, Iterator

import numpy as np
from numpy.typing import NDArray

from visuomotor.spatial import inverse

FloatArray = NDArray[np.float64]


def _mj():  # type: ignore[no-untyped-def]
    import mujoco

    return mujoco


@dataclass
class Blocked:
    """Where a path is blocked: the sample's index and fraction of the path, and the closest pair (geom names)."""

    index: int
    fraction: float
    own: str
    other: str
    distance_m: float

    def __str__(self) -> str:
        return f"{self.own} within {1000 * self.distance_m:.0f} mm of {self.other} at {100 * self.fraction:.0f} %"


@dataclass
class PathPlan:
    """The joint waypoints to move through (the goal last) and how they were chosen."""

    waypoints: list[FloatArray]
    clear: bool
    candidate: str
    blocked: list[str] = field(default_factory=list)  # why the earlier candidates were rejected
    samples_checked: int = 0


class PathChecker:
    """Collision check of joint paths of one arm (see the module docstring).

    Args:
        cell: the running :class:`~visuomotor.disassembly.cell.Cell` (its state is read, never changed).
        arm_id: the arm whose paths are checked.
        clearance_m: the smallest allowed distance between the arm (with tool and load) and anything else, ≥ 0.
        step_rad: the largest joint change between two checked samples, > 0.
        tolerance_m: how much closer a pair that starts within the clearance may come before it counts.
        held: bodies the tool holds without a weld (a part between the gripper's fingers, held by friction),
            carried along at their current pose relative to the flange like the welded ones.
    """

    def __init__(self, cell: Any, arm_id: str, clearance_m: float = 0.01, step_rad: float = 0.03,
                 tolerance_m: float = 0.003, held: tuple[str, ...] = ()) -> None:
        if not clearance_m >= 0.0:
            raise ValueError(f"clearance_m must be ≥ 0, got {clearance_m}")
        if not step_rad > 0.0:
            raise ValueError(f"step_rad must be > 0, got {step_rad}")
        mujoco = _mj()
        self.cell, self.arm = cell, cell.arms[arm_id]
        self.clearance_m, self.step_rad, self.tolerance_m = clearance_m, step_rad, tolerance_m
        m = cell.model
        self.model = m
        self.data = mujoco.MjData(m)
        self.data.qpos[:] = cell.data.qpos
        self.data.eq_active[:] = cell.data.eq_active
        if m.nmocap:
            self.data.mocap_pos[:], self.data.mocap_quat[:] = cell.data.mocap_pos, cell.data.mocap_quat
        root = int(self.arm.root_body)
        in_arm = np.array([m.body_rootid[b] == root for b in range(m.nbody)])
        # parts welded to the arm (held fastener, gripped or sucked part): carried along at their pose to it
        self.carried: list[tuple[int, int, int, FloatArray]] = []  # (body, qpos address, arm body, armMbody)
        d = cell.data
        for e in range(m.neq):
            if not d.eq_active[e] or int(m.eq_type[e]) != int(mujoco.mjtEq.mjEQ_WELD):
                continue
            b1, b2 = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
            for a, b in ((b1, b2), (b2, b1)):
                adr = None if in_arm[b] or not in_arm[a] else self._free_qpos(b)
                if adr is not None:
                    self.carried.append((b, adr, a, inverse(_pose(d, a)) @ _pose(d, b)))
        for name in held:
            flange = int(self.arm.mj.flange_body)
            b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name)
            adr = self._free_qpos(b) if b >= 0 else None
            if adr is None:
                raise ValueError(f"held: {name!r} is not a free body of the cell's model")
            if all(b != c[0] for c in self.carried):
                self.carried.append((b, int(adr), flange, inverse(_pose(d, flange)) @ _pose(d, b)))
        own_bodies = in_arm.copy()
        for b, *_ in self.carried:
            own_bodies[b] = True
        self.own = own_bodies[m.geom_bodyid]
        self.margin = np.maximum(m.geom_margin, np.where(self.own, clearance_m, 0.0))
        # the dynamic model lets the arms' links pass through each other (their collision bits do not meet, which
        # keeps the contact solver cheap); real arms do not: the check lets the arm meet every colliding geom
        every = int(np.bitwise_or.reduce(m.geom_contype))
        self.own_affinity = np.where(self.own, m.geom_conaffinity | every, m.geom_conaffinity).astype(
            m.geom_conaffinity.dtype)
        # the broad phase filters on the bodies' collision bits (the OR of their geoms', computed at compile time)
        self.own_body_affinity = np.where(own_bodies, m.body_conaffinity | every, m.body_conaffinity).astype(
            m.body_conaffinity.dtype)
        self.qpos_idx = self.arm.mj.qpos_idx
        self.samples = 0

    def _free_qpos(self, b: int) -> int | None:
        m = self.model
        j = int(m.body_jntadr[b])
        if j < 0 or int(m.body_jntnum[b]) != 1 or int(m.jnt_type[j]) != 0:  # mjJNT_FREE
            return None
        return int(m.jnt_qposadr[j])

    @contextmanager
    def _widened(self) -> Iterator[None]:
        """The shared model with the check's margins and collision bits for the arm, restored afterwards (the
        running simulation does not step meanwhile)."""
        m = self.model
        saved = m.geom_margin.copy(), m.geom_conaffinity.copy(), m.body_conaffinity.copy()
        try:
            m.geom_margin[:] = self.margin
            m.geom_conaffinity[:] = self.own_affinity
            m.body_conaffinity[:] = self.own_body_affinity
            yield
        finally:
            m.geom_margin[:], m.geom_conaffinity[:], m.body_conaffinity[:] = saved

    def _pairs(self, q: FloatArray) -> dict[tuple[int, int], float]:
        """Distances of the (own, other) geom pairs within the clearance with the arm at ``q`` (inside
        :meth:`_widened`)."""
        mujoco = _mj()
        m, d = self.model, self.data
        d.qpos[self.qpos_idx] = q
        mujoco.mj_kinematics(m, d)
        if self.carried:
            for b, adr, a, aMb in self.carried:
                T = _pose(d, a) @ aMb
                d.qpos[adr:adr + 3] = T[:3, 3]
                quat = np.zeros(4)
                mujoco.mju_mat2Quat(quat, T[:3, :3].reshape(-1))
                d.qpos[adr + 3:adr + 7] = quat
            mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        self.samples += 1
        out: dict[tuple[int, int], float] = {}
        if d.ncon == 0:
            return out
        c = d.contact[: d.ncon]
        g1, g2, dist = np.asarray(c.geom1), np.asarray(c.geom2), np.asarray(c.dist)
        o1, o2 = self.own[g1], self.own[g2]
        for i in np.flatnonzero(o1 ^ o2):
            key = (int(g1[i]), int(g2[i])) if o1[i] else (int(g2[i]), int(g1[i]))
            if dist[i] < self.clearance_m:
                out[key] = min(out.get(key, np.inf), float(dist[i]))
        return out

    def check(self, waypoints: list[FloatArray], q_start: FloatArray | None = None) -> Blocked | None:
        """The first blocked sample of the joint path ``q_start → waypoints[0] → …`` (linear in joint space, as
        :func:`~visuomotor.disassembly.motion.move_joints` moves), or ``None`` if it is clear."""
        q0 = np.asarray(self.arm.mj.q if q_start is None else q_start, dtype=float)
        n_j = self.arm.mj.robot.n
        for i, w in enumerate([q0, *waypoints]):
            w = np.asarray(w, dtype=float)
            if w.shape != (n_j,) or not np.all(np.isfinite(w)):
                what = "q_start" if i == 0 else f"waypoints[{i - 1}]"
                raise ValueError(f"{what} must be {n_j} finite joint angles (rad) of {self.arm.id}, got {w.tolist()}")
        path = [q0]
        for w in waypoints:
            w = np.asarray(w, dtype=float)
            n = max(1, int(np.ceil(float(np.max(np.abs(w - path[-1]))) / self.step_rad)))
            path += [path[-1] + (w - path[-1]) * (k / n) for k in range(1, n + 1)]
        total = len(path) - 1
        with self._widened():
            base = self._pairs(q0)
            for i, q in enumerate(path[1:], start=1):
                for (g_own, g_other), dist in self._pairs(q).items():
                    d0 = base.get((g_own, g_other))
                    if d0 is not None and dist >= d0 - self.tolerance_m:
                        continue
                    return Blocked(i, i / total, self._name(g_own), self._name(g_other), dist)
        return None

    def _name(self, g: int) -> str:
        mujoco = _mj()
        m = self.model
        name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_GEOM, g)
        body = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g]))
        return str(name or f"{body}#geom{g}")


def plan_joint_path(checker: PathChecker, q_goal: FloatArray,
                    raised: Callable[[FloatArray, float], FloatArray | None],
                    q_home: FloatArray | None = None, lifts_m: tuple[float, ...] = (0.15, 0.3, 0.45)) -> PathPlan:
    """A clear joint path from the arm's current configuration to ``q_goal`` (see the module docstring).

    ``raised(q, h)`` gives the configuration whose TCP is ``h`` m straight above that of ``q`` (same orientation;
    ``None`` if out of reach); ``q_home`` is the arm's home configuration."""
    q_goal = np.asarray(q_goal, dtype=float)
    q_now = np.asarray(checker.arm.mj.q, dtype=float)
    candidates: list[tuple[str, Callable[[], list[FloatArray] | None]]] = [("direct", lambda: [q_goal])]

    def lifted(h: float) -> list[FloatArray] | None:
        a, b = raised(q_now, h), raised(q_goal, h)
        return None if a is None or b is None else [a, b, q_goal]

    for h in lifts_m:
        candidates.append((f"raised {h:.2f} m", lambda h=h: lifted(h)))
    if q_home is not None:
        home = np.asarray(q_home, dtype=float)
        candidates.append(("via home", lambda: [home, q_goal]))
        for h in lifts_m:
            def via_home_raised(h: float = h) -> list[FloatArray] | None:
                up = raised(home, h)
                return None if up is None else [up, q_goal]
            candidates.append((f"via home raised {h:.2f} m", via_home_raised))
    rejected: list[str] = []
    for name, make in candidates:
        wps = make()
        if wps is None:
            rejected.append(f"{name}: out of reach")
            continue
        why = checker.check(wps, q_now)
        if why is None:
            return PathPlan(wps, True, name, rejected, checker.samples)
        rejected.append(f"{name}: {why}")
    return PathPlan([q_goal], False, "direct (no clear path found)", rejected, checker.samples)


def _pose(d: Any, b: int) -> FloatArray:
    T = np.eye(4)
    T[:3, :3] = np.asarray(d.xmat[b]).reshape(3, 3)
    T[:3, 3] = d.xpos[b]
    return T

