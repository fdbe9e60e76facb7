r"""Pieces several skills share: taking a part to a bin and checking that it arrived, and going home."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from visuomotor.disassembly.clearance import PathChecker, plan_joint_path
from visuomotor.disassembly.motion import MoveResult, ik_tcp, move_joints, move_linear, nearest_turn
from visuomotor.disassembly.skills.base import Context, SkillFailure, guard_failure
from visuomotor.kinematics.ik import solve_ik

#: TCP pointing straight down (tool z = −world z)
DOWN = np.diag([1.0, -1.0, -1.0])


def over_pose(p: np.ndarray, height: float, yaw: float = 0.0) -> np.ndarray:
    """TCP pose pointing down, ``height`` m above the point ``p`` of the cell, turned by ``yaw`` about z."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ DOWN
    T[:3, 3] = np.asarray(p, dtype=float) + np.array([0.0, 0.0, height])
    return T


def raised_q(arm: Any, q: np.ndarray, height_m: float, margin: float = 0.05) -> np.ndarray | None:
    """The configuration near ``q`` whose TCP is ``height_m`` straight above that of ``q`` (same orientation),
    within the joint limits less ``margin`` of each range; ``None`` if out of reach."""
    robot = arm.mj.robot
    wMf = robot.fk(q)
    wMf[2, 3] += height_m
    span = robot.q_max - robot.q_min
    res = solve_ik(robot, wMf, np.asarray(q, dtype=float), damping=0.02, max_iterations=300, tol_position=5e-4,
                   tol_orientation=5e-3, step=0.7, limit_margin=margin * span)
    lo, hi = robot.q_min + margin * span, robot.q_max - margin * span
    if not res.success or np.any(res.q < lo - 1e-9) or np.any(res.q > hi + 1e-9):
        return None
    return np.asarray(res.q, dtype=float)


def clear_path_move(cell: Any, arm: Any, q_goal: np.ndarray, guard: Any = None, speed: float = 0.35,
                    held: tuple[str, ...] = ()) -> tuple[MoveResult, Any]:
    """A joint move of ``arm`` to ``q_goal`` along the path the cell's kinematic collision check finds clear
    (:func:`~visuomotor.disassembly.clearance.plan_joint_path`: direct, raised, or via home; the direct path if
    none is); ``held`` are parts in the gripper's fingers that go with the arm. Returns the move's result and the
    :class:`~visuomotor.disassembly.clearance.PathPlan` it followed."""
    robot = arm.mj.robot
    plan = plan_joint_path(PathChecker(cell, arm.id, held=held), q_goal, lambda q, h: raised_q(arm, q, h),
                           q_home=nearest_turn(robot.q_home, arm.mj.q, robot.q_min, robot.q_max))
    r = MoveResult(True)
    for q in plan.waypoints:
        r = move_joints(cell, arm.id, q, speed=speed, guard=guard)
        if not r:
            break
    return r, plan


def clear_joint_move(ctx: Context, q_goal: np.ndarray, guard: Any = None, speed: float = 0.35) -> MoveResult:
    """:func:`clear_path_move` within a skill: the number of detours and of moves with no clear path are counted
    in the outcome's measurements (``transit_detours``, ``transit_unclear``)."""
    cell, arm = ctx.cell, ctx.arm
    # a part in the gripper's fingers (held by friction, no weld) goes with the arm too
    held = (ctx.target,) if (arm.tool_kind == "gripper" and arm.mj.payload_mass > 0
                             and ctx.target in cell.info.active_components) else ()
    r, plan = clear_path_move(cell, arm, q_goal, guard, speed, held)
    m = ctx.outcome.measurements
    if plan.clear and plan.candidate != "direct":
        m["transit_detours"] = int(m.get("transit_detours", 0)) + 1
        m.setdefault("transit_detour_kinds", []).append(plan.candidate)
    if not plan.clear:
        m["transit_unclear"] = int(m.get("transit_unclear", 0)) + 1
        m["transit_blocked"] = plan.blocked[0] if plan.blocked else ""
    return r


def transit(ctx: Context, wMt_goal: np.ndarray, guard: Any, clearance_m: float = 0.25, min_z: float | None = None,
            speed: float = 0.25) -> None:
    """Go to ``wMt_goal`` without sweeping through the pack or the fixtures: straight up to the set-up's carrying
    height (``safe_height_m``), a joint move to the pose above the goal at that height (the IK solution nearest to
    the current configuration, so the arm keeps its elbow), straight down to the goal. Raises ``unreachable`` /
    ``force_limit``."""
    cell, arm = ctx.cell, ctx.arm
    safe = cell.setup.safe_height_m if min_z is None else min_z
    if ik_tcp(arm, wMt_goal, ctx.rng) is None:
        raise SkillFailure("unreachable", "no IK solution within the joint limits for the pose at the target")
    via = None
    for z in (max(wMt_goal[2, 3] + clearance_m, safe), wMt_goal[2, 3] + clearance_m, wMt_goal[2, 3] + 0.6 * clearance_m,
              wMt_goal[2, 3] + 0.3 * clearance_m, wMt_goal[2, 3] + 0.04):
        cand = wMt_goal.copy()
        cand[2, 3] = z
        if ik_tcp(arm, cand, ctx.rng) is not None:
            via = cand
            break
    if via is None:
        raise SkillFailure("unreachable", "no IK solution within the joint limits for a via pose above the target")
    up = arm.mj.wMt()
    up[2, 3] = max(up[2, 3], via[2, 3])
    r = move_linear(cell, arm.id, up, speed=speed, ang_speed=0.8, guard=guard)
    if not r and r.reason == "guard":
        raise guard_failure(r.guard, f"{r.guard} while rising to the carrying height")
    # across at the carrying height in joint space (a straight TCP line may pass over the arm's own base, a
    # singularity); then straight down
    q = ik_tcp(arm, via, ctx.rng)
    if q is None:
        raise SkillFailure("unreachable", "no IK solution for the via pose from here")
    r = clear_joint_move(ctx, q, guard)
    if not r:
        raise guard_failure(r.guard, f"{r.guard} during the transit")
    r = move_linear(cell, arm.id, wMt_goal, speed=speed, ang_speed=0.8, guard=guard)
    if not r and r.reason == "guard":
        raise guard_failure(r.guard, f"{r.guard} while descending to the target")


def place_in_bin(ctx: Context, category: str, release: Callable[[], Any], mass_kg: float, guard: Any,
                 hold_clearance_m: float = 0.12) -> str:
    """Carry the part to the nearest reachable bin of ``category`` — straight up to the set-up's carrying height,
    across at that height (joint move), down to ``hold_clearance_m`` over the rim — call ``release()``, let it
    settle and check that the bin's load cell gained at least 60 % of ``mass_kg``; returns the bin id. Raises
    :class:`SkillFailure` (``unreachable``, ``grasp_lost`` or ``force_limit`` on the way, ``dropped_outside_bin``)."""
    cell, arm = ctx.cell, ctx.arm
    bins = cell.setup.bins_of(category)
    if not bins:
        raise SkillFailure("unreachable", f"set-up {cell.setup.name} has no {category} bin")
    base = arm.mj.robot.base[:3, 3]
    bins = sorted(bins, key=lambda b: float(np.linalg.norm(np.array(b.pose.pos_m[:2]) - base[:2])))
    safe = cell.setup.safe_height_m
    here = arm.mj.wMt()
    yaw = float(np.arctan2(here[1, 0], here[0, 0]))
    for b in bins:
        T = b.pose.matrix()
        for a in (yaw, yaw + np.pi, yaw + 0.5 * np.pi, yaw - 0.5 * np.pi):  # the part may land turned in the bin
            drop = over_pose(T[:3, 3], b.size_m[2] + hold_clearance_m, a)
            high = over_pose(T[:3, 3], max(safe - T[2, 3], b.size_m[2] + hold_clearance_m), a)
            if ik_tcp(arm, drop, ctx.rng) is not None and ik_tcp(arm, high, ctx.rng) is not None:
                break
        else:
            continue
        m0 = cell.scale(b.id)
        lift = arm.mj.wMt()
        if lift[2, 3] < safe:
            lift[2, 3] = safe
            r = move_linear(cell, arm.id, lift, speed=0.15, guard=guard)
            if not r and r.reason == "guard":
                raise _transport_failure(r, b.id)
        q_high = ik_tcp(arm, high, ctx.rng)
        if q_high is None:
            continue
        r = clear_joint_move(ctx, q_high, guard)
        if not r:
            raise _transport_failure(r, b.id)
        r = move_linear(cell, arm.id, drop, speed=0.25, ang_speed=0.8, guard=guard)
        if not r and r.reason == "guard":
            raise _transport_failure(r, b.id)
        release()
        cell.settle(1.2)
        gained = cell.scale(b.id) - m0
        ctx.measure(bin=b.id, bin_category=category, bin_mass_gain_kg=gained)
        if gained < 0.6 * mass_kg:
            raise SkillFailure("dropped_outside_bin", f"the {b.id} bin's load cell registered {1000 * gained:.1f} g, "
                               f"the part weighs {1000 * mass_kg:.1f} g")
        return b.id
    raise SkillFailure("unreachable", f"no {category} bin within reach of {arm.id}")


def _transport_failure(r: Any, bin_id: str) -> SkillFailure:
    return guard_failure(r.guard, f"{r.guard} on the way to the {bin_id} bin")


def go_home(ctx: Context, guard: Any = None) -> None:
    """Back to the home configuration: up to the carrying height, across to the home TCP pose, then a short joint
    move onto the home joint angles."""
    cell, arm = ctx.cell, ctx.arm
    with ctx.phase("home"):
        robot = arm.mj.robot
        home = robot.fk(robot.q_home) @ arm.mj.fMt
        up = arm.mj.wMt()
        up[2, 3] = max(up[2, 3], min(cell.setup.safe_height_m, home[2, 3]))
        # straight up first where the arm reaches that pose inside its joint margins (a Cartesian line does not
        # look at the joint limits on its way); otherwise the joint move alone
        if float(np.linalg.norm(up[:3, 3] - arm.mj.wMt()[:3, 3])) > 0.01 and ik_tcp(arm, up, ctx.rng) is not None:
            move_linear(cell, arm.id, up, speed=0.25, ang_speed=0.8, guard=guard)
        # the home angles a whole turn nearer where the range allows (a UR joint spans ±2π): never the long way
        span = robot.q_max - robot.q_min
        q_home = nearest_turn(robot.q_home, arm.mj.q, robot.q_min + 0.02 * span, robot.q_max - 0.02 * span)
        clear_joint_move(ctx, q_home, guard)
