r"""Pieces several skills share: taking a part to a bin and checking that it arrived, and going home."""

from __future__ import annotations

from typing import Any, Callable

import numpy as np

from visuomotor.disassembly.motion import ik_tcp, move_joints, move_linear
from visuomotor.disassembly.skills.base import Context, SkillFailure

#: TCP pointing straight down (tool z = −world z)
DOWN = np.diag([1.0, -1.0, -1.0])


def over_pose(p: np.ndarray, height: float, yaw: float = 0.0) -> np.ndarray:
    """TCP pose pointing down, ``height`` m above the point ``p`` of the cell, turned by ``yaw`` about z."""
    c, s = np.cos(yaw), np.sin(yaw)
    T = np.eye(4)
    T[:3, :3] = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]) @ DOWN
    T[:3, 3] = np.asarray(p, dtype=float) + np.array([0.0, 0.0, height])
    return T


def transit(ctx: Context, wMt_goal: np.ndarray, guard: Any, clearance_m: float = 0.25, min_z: float = 0.7) -> None:
    """Go to ``wMt_goal`` without sweeping through the pack: a joint move to a via pose straight above the goal
    (at least ``clearance_m`` higher and ``min_z`` m above the floor, same orientation), then a straight line
    down. Raises ``unreachable`` / ``force_limit``."""
    cell, arm = ctx.cell, ctx.arm
    q = None
    for z in (max(wMt_goal[2, 3] + clearance_m, min_z), wMt_goal[2, 3] + clearance_m,
              wMt_goal[2, 3] + 0.6 * clearance_m, wMt_goal[2, 3] + 0.3 * clearance_m):
        via = wMt_goal.copy()
        via[2, 3] = z
        q = ik_tcp(arm, via, ctx.rng)
        if q is not None:
            break
    if q is None:
        raise SkillFailure("unreachable", "no IK solution within the joint limits for a via pose above the target")
    q_goal = ik_tcp(arm, wMt_goal, ctx.rng)
    if q_goal is None:
        raise SkillFailure("unreachable", "no IK solution within the joint limits for the pose at the target")
    r = move_joints(cell, arm.id, q, guard=guard)
    if not r:
        raise SkillFailure("force_limit", f"{r.guard} during the transit")
    r = move_linear(cell, arm.id, wMt_goal, speed=0.12, guard=guard)
    if not r and r.reason == "guard":
        raise SkillFailure("force_limit", f"{r.guard} while descending to the target")


def place_in_bin(ctx: Context, category: str, release: Callable[[], Any], mass_kg: float, guard: Any,
                 hold_clearance_m: float = 0.12) -> str:
    """Move over the nearest reachable bin of ``category``, call ``release()``, let the part settle and check
    that the bin's load cell gained at least 60 % of ``mass_kg``; returns the bin id. Raises
    :class:`SkillFailure` (``unreachable``, ``grasp_lost`` on the way, ``dropped_outside_bin``)."""
    cell, arm = ctx.cell, ctx.arm
    bins = cell.setup.bins_of(category)
    if not bins:
        raise SkillFailure("unreachable", f"set-up {cell.setup.name} has no {category} bin")
    base = arm.mj.robot.base[:3, 3]
    bins = sorted(bins, key=lambda b: float(np.linalg.norm(np.array(b.pose.pos_m[:2]) - base[:2])))
    for b in bins:
        T = b.pose.matrix()
        q = ik_tcp(arm, over_pose(T[:3, 3], b.size_m[2] + hold_clearance_m), ctx.rng)
        if q is None:
            continue
        m0 = cell.scale(b.id)
        lift = arm.mj.wMt()
        if lift[2, 3] < 0.75:  # straight up out of the pack first
            lift[2, 3] = 0.75
            move_linear(cell, arm.id, lift, speed=0.12, guard=guard)
        r = move_joints(cell, arm.id, q, guard=guard)
        if not r:
            raise SkillFailure("grasp_lost" if r.guard == "grasp_lost" else "force_limit",
                               f"{r.guard} on the way to the {b.id} bin")
        release()
        cell.settle(1.2)
        gained = cell.scale(b.id) - m0
        ctx.measure(bin=b.id, bin_category=category, bin_mass_gain_kg=gained)
        if gained < 0.6 * mass_kg:
            raise SkillFailure("dropped_outside_bin", f"the {b.id} bin's load cell registered {1000 * gained:.1f} g, "
                               f"the part weighs {1000 * mass_kg:.1f} g")
        return b.id
    raise SkillFailure("unreachable", f"no {category} bin within reach of {arm.id}")


def go_home(ctx: Context, guard: Any = None) -> None:
    with ctx.phase("home"):
        move_joints(ctx.cell, ctx.arm.id, ctx.arm.mj.robot.q_home, guard=guard)
