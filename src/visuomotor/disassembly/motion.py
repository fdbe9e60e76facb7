r"""Motion primitives of the cell's arms: inverse kinematics, joint moves, straight-line Cartesian moves, guarded
moves — all executed by the arm's torque controllers in the dynamic simulation.

* :func:`ik_tcp` — a joint configuration within limits (5 % margin) that puts the tool-centre point at a pose,
  by damped least squares from several seeds (current, home, then seeded random starts), the solution nearest to
  the current configuration winning;
* :func:`move_joints` — a quintic joint trajectory (zero velocity and acceleration at both ends) whose peak joint
  speed is ``speed · qd_max`` (the quintic's peak is 15/8 of its mean speed), tracked by joint impedance;
* :func:`move_linear` — the TCP along a straight line (rotation along the geodesic ``R₀ exp(s θu)``), with a
  minimum-jerk time law of peak speeds ``speed`` m/s and ``ang_speed`` rad/s, tracked by Cartesian impedance;
* :func:`guarded_move` — the TCP along a direction at constant low speed until a guard trips (contact);
* every primitive checks ``guard(cell) → reason | None`` every few steps and stops where it trips (a force
  threshold, a tool event), returning a :class:`MoveResult`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray

from visuomotor.kinematics.ik import solve_ik
from visuomotor.spatial import inverse, rotation_from_thetau, thetau_from_rotation

FloatArray = NDArray[np.float64]
Guard = Callable[[Any], str | None]


@dataclass
class MoveResult:
    ok: bool
    reason: str | None = None  # "guard" | "timeout" | "unreachable"
    guard: str | None = None  # what the guard reported
    duration_s: float = 0.0

    def __bool__(self) -> bool:
        return self.ok


def elbow_up(robot: Any, q: FloatArray, tol_m: float = 0.02) -> bool:
    """Whether the elbow of ``robot`` at ``q`` lies above the segment from its shoulder to its wrist (world z):
    shoulder = joint-2 origin, elbow = joint-``⌈n/2⌉`` origin, wrist = the next joint's origin. An elbow-down
    arm reaching into a bin sweeps its upper arm along the floor and the bins' rims."""
    X = robot.fk_all(q)
    e = (robot.n - 1) // 2
    p_s, p_e, p_w = X[1, :3, 3], X[e, :3, 3], X[e + 1, :3, 3]
    d = p_w - p_s
    n2 = float(d @ d)
    if n2 < 1e-9:
        return True
    t = float((p_e - p_s) @ d) / n2
    return bool(p_e[2] >= p_s[2] + t * d[2] - tol_m)


def folds(robot: Any, q_from: FloatArray, q_to: FloatArray) -> bool:
    """Whether a joint move from ``q_from`` to ``q_to`` takes the elbow through its folded position (the forearm
    through the upper arm): for an elbow joint whose range exceeds a turn (the UR's ±2π), the move must not cross
    an odd multiple of π. Arms whose elbow range is under a turn (iiwa, Panda) cannot fold."""
    e = (robot.n - 1) // 2
    if robot.q_max[e] - robot.q_min[e] <= 2 * math.pi:
        return False
    a, b = sorted((float(q_from[e]), float(q_to[e])))
    k = math.ceil((a - math.pi) / (2 * math.pi))  # the first odd multiple (2k+1)π at or above a
    return (2 * k + 1) * math.pi <= b


def stretches(robot: Any, q_from: FloatArray, q_to: FloatArray) -> bool:
    """Whether a joint move passes the elbow through the straight arm (elbow angle a multiple of 2π): the
    elbow singularity between the two elbow branches, where the arm reaches its full length — a transit through
    it lifts the tool to the arm's reach and loses a Cartesian direction."""
    e = (robot.n - 1) // 2
    a, b = sorted((float(q_from[e]), float(q_to[e])))
    k = math.ceil(a / (2 * math.pi))
    return 2 * k * math.pi <= b


def flips_wrist(robot: Any, q_from: FloatArray, q_to: FloatArray) -> bool:
    """Whether a joint move turns the wrist through its singularity (the second-to-last joint crossing a
    multiple of π, where the last two axes align): between the two wrist branches the tool swings through the
    horizontal, and a carried part through the arm's own wrist."""
    w = robot.n - 2
    a, b = sorted((float(q_from[w]), float(q_to[w])))
    k = math.ceil(a / math.pi)
    return k * math.pi <= b


def ik_tcp(arm: Any, wMt: FloatArray, rng: np.random.Generator | None = None, seeds: int = 12,
           margin: float = 0.05, prefer_elbow_up: bool = True) -> FloatArray | None:
    """Joint angles that put the TCP of ``arm`` (an :class:`~visuomotor.disassembly.cell.ArmRuntime`) at
    ``wMt``, within ``[q_min + m, q_max − m]`` (``m`` = ``margin`` of each range); ``None`` if no seed converges.
    Solutions reached by folding the elbow (:func:`folds`) are discarded; of the others, one that keeps the elbow
    and wrist branches (no :func:`stretches`, no :func:`flips_wrist`) wins, then an elbow-up one
    (:func:`elbow_up`), then the one nearest to the current configuration."""
    robot = arm.mj.robot
    wMf = wMt @ inverse(arm.mj.fMt)
    span = robot.q_max - robot.q_min
    lo, hi = robot.q_min + margin * span, robot.q_max - margin * span
    rng = rng or np.random.default_rng(0)
    q_now = arm.mj.q
    refs = [q_now, robot.q_home]
    q_work = getattr(arm, "q_work", None)
    if q_work is not None and not np.allclose(q_work, robot.q_home):
        refs.append(np.asarray(q_work, dtype=float))  # an arm parked away from the pack works in another posture
    starts = [np.clip(q, lo, hi) for q in refs]
    # the current, home (and working) configurations with the base joint turned towards the goal (joint 1 turns
    # about the base's vertical): DLS from there keeps the elbow and wrist the way they are
    b = robot.base
    for q_ref in refs:
        here = (inverse(b) @ robot.fk(q_ref))[:2, 3]
        goal = (inverse(b) @ wMf)[:2, 3]
        if np.linalg.norm(here) > 0.05 and np.linalg.norm(goal) > 0.05:
            q0 = np.array(q_ref, dtype=float)
            q0[0] += math.atan2(goal[1], goal[0]) - math.atan2(here[1], here[0])
            starts.append(np.clip(nearest_turn(q0, q_now, lo, hi), lo, hi))
    # and the current configuration with the last joint turned by the tool's yaw to the goal (about the tool axis)
    R_rel = robot.fk(q_now)[:3, :3].T @ wMf[:3, :3]
    if R_rel[2, 2] > 0.7:
        q0 = np.array(q_now, dtype=float)
        q0[-1] += math.atan2(R_rel[1, 0], R_rel[0, 0])
        starts.insert(1, np.clip(nearest_turn(q0, q_now, lo, hi), lo, hi))
    starts += [rng.uniform(lo, hi) for _ in range(seeds)]
    best, best_d = None, (True, True, np.inf)
    for q0 in starts:
        res = solve_ik(robot, wMf, q0, damping=0.02, max_iterations=400, tol_position=2e-4, tol_orientation=2e-3,
                       step=0.7, limit_margin=margin * span)  # type: ignore[arg-type]
        q = nearest_turn(res.q, q_now, lo, hi)
        if res.success and np.all(q >= lo - 1e-9) and np.all(q <= hi + 1e-9) and not folds(robot, q_now, q):
            down = prefer_elbow_up and not elbow_up(robot, q)
            switch = stretches(robot, q_now, q) or flips_wrist(robot, q_now, q)
            d = (switch, down, float(np.abs(q - q_now).max()))
            if d < best_d:
                best, best_d = q, d
            if d[2] < 0.5 and not down and not switch:
                break
    return best


def nearest_turn(q: FloatArray, q_ref: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
    """``q`` with each joint moved by whole turns (±2π) towards ``q_ref`` where its range allows (UR joints span
    ±2π: the same pose has several joint values)."""
    q = np.array(q, dtype=float)
    for i in range(q.shape[0]):
        for k in (-2, -1, 1, 2):
            c = q[i] + 2 * math.pi * k
            if lo[i] <= c <= hi[i] and abs(c - q_ref[i]) < abs(q[i] - q_ref[i]):
                q[i] = c
    return q


def _quintic(s: float) -> tuple[float, float]:
    """Position and velocity factors of the quintic ``10s³ − 15s⁴ + 6s⁵`` (velocity per unit of 1/T)."""
    s = min(max(s, 0.0), 1.0)
    return 10 * s**3 - 15 * s**4 + 6 * s**5, 30 * s**2 - 60 * s**3 + 30 * s**4


def move_joints(cell: Any, arm_id: str, q_goal: FloatArray, speed: float = 0.35, guard: Guard | None = None,
                settle: float = 0.25) -> MoveResult:
    """Quintic joint move to ``q_goal`` (see the module docstring); ``speed`` ∈ (0, 1] of ``qd_max``."""
    if not 0.0 < speed <= 1.0:
        raise ValueError(f"speed must be within (0, 1] of the joint speed limits, got {speed}")
    arm = cell.arms[arm_id]
    robot = arm.mj.robot
    q0 = arm.mj.q
    dq = np.asarray(q_goal, dtype=float) - q0
    T = max(0.3, float(np.max(np.abs(dq) / (speed * robot.qd_max))) * 15.0 / 8.0)
    arm.mode = "joint"
    t0 = cell.t
    n = int(math.ceil(T / cell.dt))
    for k in range(1, n + 1):
        p, v = _quintic(k * cell.dt / T)
        arm.q_ref = q0 + p * dq
        arm.qd_ref = v / T * dq
        arm.idle_since = 0
        cell.step()
        if guard is not None and k % 5 == 0:
            why = guard(cell)
            if why:
                arm.hold()
                return MoveResult(False, "guard", why, cell.t - t0)
    arm.q_ref, arm.qd_ref = np.asarray(q_goal, dtype=float).copy(), None
    arm.idle_since = 0
    cell.settle(settle)
    return MoveResult(True, duration_s=cell.t - t0)


def set_cartesian(arm: Any, wMt: FloatArray, twist: FloatArray | None = None, wrench: FloatArray | None = None) -> None:
    arm.mode = "cartesian"
    arm.idle_since = 0
    arm.wMt_ref = np.array(wMt, dtype=float)
    arm.twist_ref = twist
    arm.wrench_ff = wrench


def move_linear(cell: Any, arm_id: str, wMt_goal: FloatArray, speed: float = 0.08, ang_speed: float = 0.6,
                guard: Guard | None = None, settle: float = 0.3, tol_m: float = 1.5e-3,
                stiffness: FloatArray | None = None) -> MoveResult:
    """Straight-line TCP move to ``wMt_goal`` (see the module docstring)."""
    arm = cell.arms[arm_id]
    if stiffness is not None:
        arm.cart.stiffness = np.asarray(stiffness, dtype=float)
    wMt0 = arm.mj.wMt()
    if arm.mode == "cartesian":
        wMt0 = arm.wMt_ref.copy()  # continue from the reference (no jump when a contact holds the tool back)
    dp = wMt_goal[:3, 3] - wMt0[:3, 3]
    tu = thetau_from_rotation(wMt0[:3, :3].T @ wMt_goal[:3, :3])
    T = max(0.2, 1.875 * max(float(np.linalg.norm(dp)) / speed, float(np.linalg.norm(tu)) / ang_speed))
    t0 = cell.t
    n = int(math.ceil(T / cell.dt))
    for k in range(1, n + 1):
        p, v = _quintic(k * cell.dt / T)
        wMt = np.eye(4)
        wMt[:3, 3] = wMt0[:3, 3] + p * dp
        wMt[:3, :3] = wMt0[:3, :3] @ rotation_from_thetau(p * tu)
        twist = np.concatenate([v / T * dp, wMt0[:3, :3] @ (v / T * tu)])
        set_cartesian(arm, wMt, twist)
        cell.step()
        if guard is not None and k % 5 == 0:
            why = guard(cell)
            if why:
                return MoveResult(False, "guard", why, cell.t - t0)
    set_cartesian(arm, wMt_goal)
    ok = cell.run_for(settle, until=lambda: float(np.linalg.norm(arm.mj.wMt()[:3, 3] - wMt_goal[:3, 3])) < tol_m)
    if guard is not None:
        why = guard(cell)
        if why:
            return MoveResult(False, "guard", why, cell.t - t0)
    if not ok:
        err = float(np.linalg.norm(arm.mj.wMt()[:3, 3] - wMt_goal[:3, 3]))
        if err > 10 * tol_m:
            return MoveResult(False, "timeout", f"TCP {1000 * err:.1f} mm from the goal", cell.t - t0)
    return MoveResult(True, duration_s=cell.t - t0)


def guarded_move(cell: Any, arm_id: str, direction: FloatArray, distance: float, speed: float, guard: Guard,
                 accel: float = 0.2) -> MoveResult:
    """Move the TCP reference along ``direction`` (world, unit) at a constant ``speed`` (m/s, trapezoidal start
    with ``accel`` m/s²) for up to ``distance`` m, checking ``guard`` every step; stops (holding the reference
    where it is) when the guard trips. A constant, low speed at contact keeps the impact force small: the
    contact force of a stiff approach grows like ``v √(k m)``."""
    arm = cell.arms[arm_id]
    u = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    ref = arm.wMt_ref.copy() if arm.mode == "cartesian" else arm.mj.wMt()
    t0, s, v = cell.t, 0.0, 0.0
    while s < distance:
        v = min(speed, v + accel * cell.dt)
        s += v * cell.dt
        T = ref.copy()
        T[:3, 3] = ref[:3, 3] + s * u
        set_cartesian(arm, T, np.concatenate([v * u, np.zeros(3)]))
        cell.step()
        why = guard(cell)
        if why:
            set_cartesian(arm, T)
            return MoveResult(False, "guard", why, cell.t - t0)
    set_cartesian(arm, T)
    return MoveResult(True, duration_s=cell.t - t0)


def force_guard(arm_id: str, limit_n: float, exclude_payload: bool = True) -> Guard:
    """Trips with ``"force_limit"`` when the compensated wrist force exceeds ``limit_n``, or with ``"collision"``
    when the arm's collision detection (contact force on its links) does."""

    def g(cell: Any) -> str | None:
        f = float(np.linalg.norm(cell.wrench_ext(arm_id)[:3]))
        if f > limit_n:
            return "force_limit"
        return "collision" if cell.link_contact_n(arm_id) > limit_n else None

    return g


def any_guard(*guards: Guard | None) -> Guard:
    gs = [g for g in guards if g is not None]

    def g(cell: Any) -> str | None:
        for h in gs:
            why = h(cell)
            if why:
                return why
        return None

    return g


def tool_pose_facing(wMo: FloatArray, standoff: float, yaw: float = 0.0) -> FloatArray:
    """TCP pose coaxial with an item's z axis, ``standoff`` m out along it, the tool z pointing at the item
    (``R_x(π)`` flip), rotated by ``yaw`` about the axis."""
    c, s = math.cos(yaw), math.sin(yaw)
    oMt = np.array([[c, s, 0.0, 0.0], [s, -c, 0.0, 0.0], [0.0, 0.0, -1.0, standoff], [0.0, 0.0, 0.0, 1.0]])
    return wMo @ oMt
