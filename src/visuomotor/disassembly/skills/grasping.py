r"""Grasping checks and actions shared by ``remove_part`` and ``sort``.

* :func:`check_payload` — what the arm and the tool may lift: the arm's rated payload (part + tool), the suction
  sizing rule ``η Δp A ≥ SF · m g`` and a cup pattern that fits the part's face, or the friction grasp
  ``µ F ≥ SF · m g`` and an opening wide enough;
* :func:`suck` / :func:`close` — grip and check with the tool's own sensor (vacuum level, finger opening);
* :func:`grasp_monitor` — a guard that trips with ``grasp_lost`` when that sensor says the part is gone;
* :func:`release` — let go and forget the declared payload.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from visuomotor.disassembly.skills.base import Context, SkillFailure

#: rated payloads (kg) of the arms
PAYLOAD_KG = {"panda": 3.0, "iiwa": 14.0, "ur10e": 12.5}


def grasp_width(b: Any) -> float:
    """Width the fingers close to: the box's narrowest horizontal extent."""
    axes = [b.R[:, i] for i in range(3)]
    vert = int(np.argmax([abs(a[2]) for a in axes]))
    return float(min(b.size[i] for i in range(3) if i != vert))


def check_payload(ctx: Context, c: Any, grasp_safety: float = 1.5) -> None:
    arm = ctx.arm
    spec = arm.tool.spec
    robot = ctx.cell.setup.arm(arm.id).robot
    if c.mass_kg + spec.mass_kg > PAYLOAD_KG[robot]:
        raise SkillFailure("payload_exceeded", f"{c.mass_kg:.1f} kg part + {spec.mass_kg:.1f} kg tool exceed the "
                           f"{robot}'s {PAYLOAD_KG[robot]:.1f} kg payload")
    if arm.tool_kind == "suction":
        if c.mass_kg > spec.max_payload_kg():
            raise SkillFailure("payload_exceeded", f"{c.mass_kg:.2f} kg exceeds the cups' {spec.max_payload_kg():.2f}"
                               f" kg at {spec.vacuum_kpa:.0f} kPa (safety factor {spec.safety_factor:g})")
        face = sorted(c.boxes[0].size)[1:]
        span = (int(np.ceil(np.sqrt(spec.n_cups))) - 1) * spec.cup_spacing_m + spec.cup_diameter_m
        if min(face) < span:
            raise SkillFailure("tool_mismatch", f"the {1000 * min(face):.0f} mm face is narrower than the cup "
                               f"pattern ({1000 * span:.0f} mm)")
    else:
        need = grasp_safety * c.mass_kg * 9.81
        if spec.capacity_n() < need:
            raise SkillFailure("payload_exceeded", f"grasp capacity {spec.capacity_n():.0f} N (µF) below "
                               f"{need:.0f} N for {c.mass_kg:.2f} kg")
        if grasp_width(c.boxes[0]) > spec.max_opening_m - 0.005:
            raise SkillFailure("tool_mismatch", f"{c.id} is wider than the gripper opens")


def press_cups(ctx: Context, depth_m: float = 0.003, duration_s: float = 0.4) -> None:
    """After the first touch, push the cups ``depth_m`` further with a soft wrist orientation, so that every cup
    seats flat on the surface (the first contact is usually one cup's rim)."""
    from visuomotor.disassembly.motion import set_cartesian

    cell, arm = ctx.cell, ctx.arm
    stiff = arm.cart.stiffness.copy()
    arm.cart.stiffness = np.array([stiff[0], stiff[1], stiff[2], 3.0, 3.0, stiff[5]])
    T = arm.mj.wMt()
    T[:3, 3] += depth_m * T[:3, 2]
    set_cartesian(arm, T)
    cell.settle(duration_s)
    arm.cart.stiffness = stiff
    set_cartesian(arm, arm.mj.wMt())


def suck(ctx: Context, c: Any, wait_s: float) -> None:
    """Vacuum on; the holding force the vacuum sensor implies must reach ``SF · m g`` (else ``vacuum_low``)."""
    cell, tool = ctx.cell, ctx.arm.tool
    tool.switch(cell, True)
    cell.settle(wait_s)
    need = tool.spec.safety_factor * c.mass_kg * 9.81
    have = tool.holding_force_n(cell.t)
    ctx.measure(vacuum_kpa=tool.vacuum_kpa(cell.t), holding_force_n=have, holding_force_needed_n=need,
                cups_sealed=int(sum(tool.sealed)))
    if have < need:
        msg = (f"{tool.vacuum_kpa(cell.t):.0f} kPa on {sum(tool.sealed)}/{len(tool.sealed)} cups holds {have:.0f} N, "
               f"{need:.0f} N needed")
        tool.switch(cell, False)
        raise SkillFailure("vacuum_low", msg)


def close(ctx: Context, c: Any, width_tolerance_m: float) -> None:
    """Close the gripper; its opening must match the part's width (else ``grasp_failed``)."""
    cell, tool = ctx.cell, ctx.arm.tool
    tool.close(cell)
    last = tool.opening(cell.data)
    for _ in range(30):  # until the fingers have stopped (on the part, or fully closed), at most 3 s
        cell.settle(0.1)
        width = tool.opening(cell.data)
        if abs(width - last) < 1e-4:
            break
        last = width
    cell.settle(0.1)
    width = tool.opening(cell.data)
    expected = grasp_width(c.boxes[0])
    ctx.measure(grasp_width_m=width, expected_width_m=expected)
    if abs(width - expected) > width_tolerance_m:
        tool.open()
        cell.settle(0.3)
        raise SkillFailure("grasp_failed", f"the fingers closed to {1000 * width:.1f} mm, the part is "
                           f"{1000 * expected:.1f} mm wide")


def grasp_monitor(ctx: Context, c: Any) -> Any:
    """A guard that trips with ``grasp_lost`` when the vacuum, the finger opening or the gripper's own force
    sensing says the part is gone."""
    arm = ctx.arm
    if arm.tool_kind == "suction":
        need = c.mass_kg * 9.81

        def lost(cc: Any) -> str | None:
            return "grasp_lost" if arm.tool.holding_force_n(cc.t) < need else None
    else:
        expected = grasp_width(c.boxes[0])
        low = [0]

        def lost(cc: Any) -> str | None:
            # fingers closed well past the part for 30 ms (it slipped out), or the gripper reporting less than
            # half its grasp force (pressure or drive lost: the part is no longer held)
            gone = arm.tool.opening(cc.data) < expected - max(0.006, 0.4 * expected)
            weak = arm.tool.grip_force_n(cc.data) < 0.5 * arm.tool.spec.grasp_force_n
            low[0] = low[0] + 1 if (gone or weak) else 0
            return "grasp_lost" if low[0] >= 3 else None
    return lost


def declare_payload(ctx: Context, c: Any) -> None:
    """Tell the arm's controller what it now carries (mass, CoM from the part's pose in the flange frame)."""
    arm, cell = ctx.arm, ctx.cell
    from visuomotor.spatial import inverse

    com_t = inverse(arm.mj.wMt()) @ np.append(cell.body_pose(c.id)[:3, 3], 1.0)
    arm.mj.payload_mass = c.mass_kg
    arm.mj.payload_com_f = (arm.mj.fMt @ com_t)[:3]


def release(ctx: Context) -> None:
    arm = ctx.arm
    if arm.tool_kind == "suction":
        arm.tool.switch(ctx.cell, False)
    else:
        arm.tool.open()
    arm.mj.payload_mass = 0.0
