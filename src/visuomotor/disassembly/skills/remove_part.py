r"""``remove_part``: take a loose part (cover, bus bar, end plate, top case, a module from its stack) off the pack
and put it in its bin (thesis §5.4.1 steps 2–4 of Fig. 5.9, Table 5.1 steps 2, 21, 24).

Phases:

1. **check** — the part's grasp (suction on a flat face, gripper across a narrow part), the payload: the arm's
   rated payload, the suction sizing rule ``Δp·A·η ≥ SF·m·g`` or the grasp capacity ``µF ≥ SF·m·g``;
2. **locate** — the perception's coarse pose; then, with an eye-in-hand camera, a **look**: the camera over the
   part, the corners of its top face observed and its pose estimated locally (PnP), which absorbs the overview
   perception's registration error;
3. **approach** — over the grasp point (suction: the top-face centre; gripper: the part's centre, fingers across
   its narrow side), then a guarded descent (suction: until the cups touch; gripper: to the grasp height, a
   contact on the way meaning the fingers landed on the part);
4. **grasp** — suction on and the vacuum sensor must show the holding force the payload needs (``vacuum_low``
   otherwise); the gripper closes and its opening must match the part's width (``grasp_failed`` otherwise);
5. **lift** — along the part's removal axis at ``lift_speed_m_s`` under the force guard: a wrist force beyond the
   payload's weight means the part is held (``part_stuck``: release and back off);
6. **transport** — up and over the nearest bin of the part's category, watching the grasp (``grasp_lost``);
7. **place** — release, and the bin's load cell must register the part (``dropped_outside_bin``), then home.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from visuomotor.disassembly.motion import any_guard, force_guard, guarded_move, move_linear
from visuomotor.disassembly.skills.base import (
    CONTACT_STOPS,
    Context,
    Skill,
    SkillConfig,
    SkillFailure,
    guard_failure,
    register,
)
from visuomotor.disassembly.skills.common import go_home, place_in_bin, transit
from visuomotor.disassembly.skills.grasping import (
    check_payload,
    close,
    declare_payload,
    grasp_monitor,
    press_cups,
    release,
    suck,
)
from visuomotor.disassembly.skills.looking import local_pose, look_height, top_face_o

REMOVABLE = ("upper_case", "service_plug", "controller", "junction_box", "cover", "bus_bar", "bus_bar_cover",
             "terminal_cover", "end_plate", "module", "module_cover", "cell", "member", "bracket", "heater")


class RemovePartConfig(SkillConfig):
    look_height_m: float = Field(0.15, gt=0.05, le=1.0)  # lowest camera height for the local look
    max_look_height_m: float = Field(0.75, gt=0.05, le=2.0)
    pre_grasp_m: float = Field(0.08, gt=0.01, le=0.5)
    approach_speed_m_s: float = Field(0.01, gt=0, le=0.2)
    contact_force_n: float = Field(3.0, gt=0, le=50)
    lift_m: float = Field(0.06, gt=0, le=0.5)
    lift_speed_m_s: float = Field(0.02, gt=0, le=0.3)
    grasp_safety: float = Field(1.5, ge=1, le=10)  # gripper capacity over the part's weight
    width_tolerance_m: float = Field(0.004, gt=0, le=0.05)
    vacuum_wait_s: float = Field(0.4, gt=0, le=5)
    local_look: bool = True


@register
class RemovePart(Skill):
    name = "remove_part"
    tool_kind = ("suction", "gripper")
    Config = RemovePartConfig
    target_types = REMOVABLE

    def tool_for(self, cell: Any, target: str) -> str | tuple[str, ...]:
        g = cell.pack.components[target].grasp
        return g if g in ("suction", "gripper") else ("suction", "gripper")

    # --------------------------------------------------------------------------------------------------------
    def execute(self, ctx: Context) -> None:
        cfg: RemovePartConfig = self.config  # type: ignore[assignment]
        cell, arm, cid = ctx.cell, ctx.arm, ctx.target
        c = cell.pack.components[cid]
        if cid not in cell.info.active_components:
            raise SkillFailure("tool_mismatch", f"{cid} is not simulated as a moving part in this cell")
        with ctx.phase("check"):
            check_payload(ctx, c, cfg.grasp_safety)
        guard = force_guard(arm.id, cfg.guard_fraction * cfg.force_limit_n)
        with ctx.phase("locate"):
            est = ctx.perception.locate(cell, cid)
            if est is None:
                raise SkillFailure("target_not_found", f"{cid} not detected")
            wMo = est.wMo
            height = look_height(ctx, c, cfg.look_height_m, cfg.max_look_height_m, wRo=wMo[:3, :3])
            ctx.measure(local_look=bool(cfg.local_look and height is not None))
            if cfg.local_look and height is not None:
                wMo = local_pose(ctx, cid, wMo, guard, height, max_height_m=cfg.max_look_height_m)
        grasp = self._grasp_pose(ctx, c, wMo)
        with ctx.phase("approach"):
            pre = grasp.copy()
            pre[:3, 3] -= cfg.pre_grasp_m * grasp[:3, 2]
            transit(ctx, pre, guard)
            if arm.tool_kind == "suction":
                self._descend_suction(ctx, cfg, grasp, guard)
            else:
                self._descend_gripper(ctx, cfg, grasp, guard)
        with ctx.phase("grasp"):
            if arm.tool_kind == "suction":
                suck(ctx, c, cfg.vacuum_wait_s)
            else:
                close(ctx, c, cfg.width_tolerance_m)
            declare_payload(ctx, c)
        lost = grasp_monitor(ctx, c)
        with ctx.phase("lift"):
            up = arm.mj.wMt()
            up[:3, 3] += cfg.lift_m * c.removal_axis
            r = move_linear(cell, arm.id, up, speed=cfg.lift_speed_m_s, guard=any_guard(lost, guard))
            if not r and r.guard == "collision":
                raise guard_failure(r.guard, f"collision while lifting {cid}")
            if not r and r.guard == "force_limit":
                release(ctx)
                back = arm.mj.wMt()
                back[:3, 3] -= 0.03 * arm.mj.wMt()[:3, 2]
                move_linear(cell, arm.id, back, speed=0.05)
                raise SkillFailure("part_stuck", f"{cid} held back with more than "
                                   f"{cfg.guard_fraction * cfg.force_limit_n:.0f} N beyond its weight")
            if not r and r.guard == "grasp_lost":
                raise SkillFailure("grasp_lost", f"{cid} came off while lifting")
        with ctx.phase("place"):
            place_in_bin(ctx, c.bin, lambda: release(ctx), c.mass_kg, any_guard(lost, guard))
        go_home(ctx, guard)

    # --------------------------------------------------------------------------------------------------------
    def _grasp_pose(self, ctx: Context, c: Any, wMo: np.ndarray) -> np.ndarray:
        """TCP pose at grasp: pointing down onto the top face; suction at the face centre, the gripper's fingers
        across the part's narrow horizontal side at the part's centre height."""
        top_w = wMo[:3, :3] @ top_face_o(c, wMo[:3, :3])[0] + wMo[:3, 3]
        T = np.eye(4)
        R_part = wMo[:3, :3]
        b = c.boxes[0]
        # horizontal part axes: the box axes closest to horizontal
        axes = [R_part[:, i] for i in range(3)]
        vert = int(np.argmax([abs(a[2]) for a in axes]))
        horiz = [i for i in range(3) if i != vert]
        long_i = max(horiz, key=lambda i: b.size[i])
        x = axes[long_i].copy()
        x[2] = 0.0
        x /= np.linalg.norm(x)
        if ctx.arm.tool_kind == "gripper":  # fingers move along the tool x: close across the narrow side
            x = np.cross(np.array([0.0, 0.0, 1.0]), x)
        y = np.cross(np.array([0.0, 0.0, -1.0]), x)
        T[:3, :3] = np.column_stack([x, y, [0.0, 0.0, -1.0]])
        T[:3, 3] = top_w
        if ctx.arm.tool_kind == "gripper":
            # fingertips below the part's middle: past its bottom for a thin part, at most 2 cm down
            T[2, 3] -= min(b.size[vert] + 0.0015, 0.02)
        return T

    def _descend_suction(self, ctx: Context, cfg: RemovePartConfig, grasp: np.ndarray, guard: Any) -> None:
        cell, arm = ctx.cell, ctx.arm
        z = grasp[:3, 2]

        def touched(c: Any) -> str | None:
            return "contact" if c.force_along(arm.id, -z) > cfg.contact_force_n else None

        r = guarded_move(cell, arm.id, z, cfg.pre_grasp_m + 0.015, cfg.approach_speed_m_s, any_guard(touched, guard))
        if r.ok:
            raise SkillFailure("contact_not_found", "the cups reached no surface")
        if r.guard in CONTACT_STOPS:
            raise guard_failure(r.guard, f"{r.guard} during the descent")
        press_cups(ctx)

    def _descend_gripper(self, ctx: Context, cfg: RemovePartConfig, grasp: np.ndarray, guard: Any) -> None:
        cell, arm = ctx.cell, ctx.arm
        z = grasp[:3, 2]

        def touched(c: Any) -> str | None:
            return "contact" if c.force_along(arm.id, -z) > cfg.contact_force_n else None

        arm.tool.open()
        r = move_linear(cell, arm.id, grasp, speed=cfg.approach_speed_m_s * 3, guard=any_guard(touched, guard))
        if not r and r.guard == "contact":
            raise SkillFailure("grasp_failed", "the fingers landed on the part instead of straddling it")
        if not r and r.guard in CONTACT_STOPS:
            raise guard_failure(r.guard, f"{r.guard} during the descent")

    def after(self, ctx: Context) -> None:
        if ctx.arm is not None:
            ctx.arm.mj.payload_mass = 0.0
            if ctx.arm.tool_kind == "suction":
                ctx.arm.tool.switch(ctx.cell, False)

