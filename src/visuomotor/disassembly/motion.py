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


def ik_tcp(arm: Any, wMt: FloatArray, rng: np.random.Generator | None = None, seeds: int = 6,
           margin: float = 0.05) -> FloatArray | None:
    """Joint angles that put the TCP of ``arm`` (an :class:`~visuomotor.disassembly.cell.ArmRuntime`) at
    ``wMt``, within ``[q_min + m, q_max − m]`` (``m`` = ``margin`` of each range); ``None`` if no seed converges."""
    robot = arm.mj.robot
    wMf = wMt @ inverse(arm.mj.fMt)
    span = robot.q_max - robot.q_min
    lo, hi = robot.q_min + margin * span, robot.q_max - margin * span
    rng = rng or np.random.default_rng(0)
    q_now = arm.mj.q
    starts = [np.clip(q_now, lo, hi), np.clip(robot.q_home, lo, hi)]
    starts += [rng.uniform(lo, hi) for _ in range(seeds)]
    best, best_d = None, np.inf
    for q0 in starts:
        res = solve_ik(robot, wMf, q0, damping=0.02, max_iterations=400, tol_position=2e-4, tol_orientation=2e-3,
                       step=0.7)
        if res.success and np.all(res.q >= lo - 1e-9) and np.all(res.q <= hi + 1e-9):
            d = float(np.abs(res.q - q_now).max())
            if d < best_d:
                best, best_d = res.q, d
            if d < 0.5:
                break
    return best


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
        cell.step()
        if guard is not None and k % 5 == 0:
            why = guard(cell)
            if why:
                arm.hold()
                return MoveResult(False, "guard", why, cell.t - t0)
    arm.q_ref, arm.qd_ref = np.asarray(q_goal, dtype=float).copy(), None
    cell.settle(settle)
    return MoveResult(True, duration_s=cell.t - t0)


def set_cartesian(arm: Any, wMt: FloatArray, twist: FloatArray | None = None, wrench: FloatArray | None = None) -> None:
    arm.mode = "cartesian"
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
    """Trips with ``"force_limit"`` when the compensated wrist force exceeds ``limit_n``."""

    def g(cell: Any) -> str | None:
        f = float(np.linalg.norm(cell.wrench_ext(arm_id)[:3]))
        return "force_limit" if f > limit_n else None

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
