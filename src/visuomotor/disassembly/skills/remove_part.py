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
from visuomotor.disassembly.outcome import SkillError
from visuomotor.disassembly.perception import camera_model, keypoints
from visuomotor.disassembly.skills.base import Context, Skill, SkillConfig, SkillFailure, register
from visuomotor.disassembly.skills.common import DOWN, go_home, place_in_bin, transit
from visuomotor.spatial import inverse
from visuomotor.vision import PoseEstimationError, estimate_pose

#: rated payloads (kg) of the arms
PAYLOAD_KG = {"panda": 3.0, "iiwa": 14.0, "ur10e": 12.5}
REMOVABLE = ("upper_case", "service_plug", "controller", "junction_box", "cover", "bus_bar", "bus_bar_cover",
             "terminal_cover", "end_plate", "module", "module_cover", "cell", "member", "bracket", "heater")


class RemovePartConfig(SkillConfig):
    look_height_m: float = Field(0.15, gt=0.05, le=1.0)  # lowest camera height for the local look
    max_look_height_m: float = Field(0.35, gt=0.05, le=2.0)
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

    def check_target(self, cell: Any, target: str) -> None:
        comps = cell.pack.components
        if target not in comps or comps[target].type not in REMOVABLE:
            kinds = ", ".join(REMOVABLE)
            raise SkillError(f"remove_part needs a removable component ({kinds}); {target!r} is not one")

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
            self._check_payload(ctx, c)
        guard = force_guard(arm.id, cfg.guard_fraction * cfg.force_limit_n)
        with ctx.phase("locate"):
            est = ctx.perception.locate(cell, cid)
            if est is None:
                raise SkillFailure("target_not_found", f"{cid} not detected")
            wMo = est.wMo
            height = self._look_height(ctx, c)
            ctx.measure(local_look=bool(cfg.local_look and height is not None))
            if cfg.local_look and height is not None:
                wMo = self._look(ctx, cfg, cid, wMo, guard, height)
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
                self._suck(ctx, cfg, c)
            else:
                self._close(ctx, cfg, c)
            com_t = inverse(arm.mj.wMt()) @ np.append(cell.body_pose(cid)[:3, 3], 1.0)
            arm.mj.payload_mass = c.mass_kg
            arm.mj.payload_com_f = (arm.mj.fMt @ com_t)[:3]
        lost = self._grasp_monitor(ctx, c)
        with ctx.phase("lift"):
            up = arm.mj.wMt()
            up[:3, 3] += cfg.lift_m * c.removal_axis
            r = move_linear(cell, arm.id, up, speed=cfg.lift_speed_m_s, guard=any_guard(lost, guard))
            if not r and r.guard == "force_limit":
                self._release(ctx)
                back = arm.mj.wMt()
                back[:3, 3] -= 0.03 * arm.mj.wMt()[:3, 2]
                move_linear(cell, arm.id, back, speed=0.05)
                raise SkillFailure("part_stuck", f"{cid} held back with more than "
                                   f"{cfg.guard_fraction * cfg.force_limit_n:.0f} N beyond its weight")
            if not r and r.guard == "grasp_lost":
                raise SkillFailure("grasp_lost", f"{cid} came off while lifting")
        with ctx.phase("place"):
            place_in_bin(ctx, c.bin, lambda: self._release(ctx), c.mass_kg, any_guard(lost, guard))
        go_home(ctx, guard)

    # --------------------------------------------------------------------------------------------------------
    def _check_payload(self, ctx: Context, c: Any) -> None:
        cfg: RemovePartConfig = self.config  # type: ignore[assignment]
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
            need = cfg.grasp_safety * c.mass_kg * 9.81
            if spec.capacity_n() < need:
                raise SkillFailure("payload_exceeded", f"grasp capacity {spec.capacity_n():.0f} N (µF) below "
                                   f"{need:.0f} N for {c.mass_kg:.2f} kg")
            if sorted(c.boxes[0].size)[1] > spec.max_opening_m - 0.005:
                raise SkillFailure("tool_mismatch", f"{c.id} is wider than the gripper opens")

    def _look_height(self, ctx: Context, c: Any) -> float | None:
        """Camera height over the part at which its whole top face fills at most 70 % of the image, or ``None``
        if that is higher than ``max_look_height_m`` (a large cover: the overview estimate has to do)."""
        arm = ctx.arm
        if arm.camera is None:
            return None
        cam = ctx.cell.setup.arm(arm.id).camera
        corners = c.top_face_corners()
        half = 0.5 * float(np.max(np.ptp(corners[:, :2], axis=0)))
        h = half / (0.35 * min(cam.width / cam.px, cam.height / cam.py))
        h = max(h, self.config.look_height_m)  # type: ignore[attr-defined]
        return h if h <= self.config.max_look_height_m else None  # type: ignore[attr-defined]

    def _look(self, ctx: Context, cfg: RemovePartConfig, cid: str, wMo: np.ndarray, guard: Any,
              height: float) -> np.ndarray:
        """Camera over the part: its top-face corners observed, the part's pose estimated locally (PnP)."""
        cell, arm = ctx.cell, ctx.arm
        tMc = cell.setup.arm(arm.id).camera.tMc()
        top = cell.pack.components[cid].top_face_corners().mean(axis=0)  # pack frame
        oMp = inverse(cell.pack.components[cid].pMo())
        top_o = oMp[:3, :3] @ top + oMp[:3, 3]
        p_top = wMo[:3, :3] @ top_o + wMo[:3, 3]
        # put the camera (not the tool) over the part
        T = np.eye(4)
        T[:3, :3] = DOWN @ _yaw(wMo)
        cam_off = T[:3, :3] @ tMc[:3, 3]
        T[:3, 3] = p_top + np.array([0.0, 0.0, height]) - np.array([cam_off[0], cam_off[1], 0.0])
        transit(ctx, T, guard)
        cell.settle(0.3)
        obs = ctx.perception.observe(cell, cid, arm.camera)
        if obs is None:
            raise SkillFailure("target_not_found", f"{cid} is not in the eye-in-hand view where it was expected")
        model = camera_model(cell, arm.camera)
        try:
            cMo = estimate_pose(model.to_normalized(obs.pixels), keypoints(cell, cid))
        except (PoseEstimationError, np.linalg.LinAlgError) as exc:
            raise SkillFailure("target_not_found", f"no pose from the view of {cid}: {exc}") from None
        wMo_local = arm.mj.wMt() @ tMc @ cMo  # the believed camera pose: kinematics + hand-eye calibration
        ctx.measure(look_correction_m=float(np.linalg.norm(wMo_local[:3, 3] - wMo[:3, 3])))
        return wMo_local

    def _grasp_pose(self, ctx: Context, c: Any, wMo: np.ndarray) -> np.ndarray:
        """TCP pose at grasp: pointing down onto the top face; suction at the face centre, the gripper's fingers
        across the part's narrow horizontal side at the part's centre height."""
        oMp = inverse(c.pMo())
        top = c.top_face_corners().mean(axis=0)
        top_w = wMo[:3, :3] @ (oMp[:3, :3] @ top + oMp[:3, 3]) + wMo[:3, 3]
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
            T[2, 3] -= min(0.5 * b.size[vert] + 0.001, 0.02)  # fingertips down to the part's middle
        return T

    def _descend_suction(self, ctx: Context, cfg: RemovePartConfig, grasp: np.ndarray, guard: Any) -> None:
        cell, arm = ctx.cell, ctx.arm
        z = grasp[:3, 2]

        def touched(c: Any) -> str | None:
            return "contact" if c.force_along(arm.id, -z) > cfg.contact_force_n else None

        r = guarded_move(cell, arm.id, z, cfg.pre_grasp_m + 0.015, cfg.approach_speed_m_s, any_guard(touched, guard))
        if r.ok:
            raise SkillFailure("contact_not_found", "the cups reached no surface")
        if r.guard == "force_limit":
            raise SkillFailure("force_limit", "wrist force during the descent")
        T = arm.wMt_ref.copy()
        T[:3, 3] += 0.002 * z  # press the cups on
        move_linear(cell, arm.id, T, speed=0.01, settle=0.2)

    def _descend_gripper(self, ctx: Context, cfg: RemovePartConfig, grasp: np.ndarray, guard: Any) -> None:
        cell, arm = ctx.cell, ctx.arm
        z = grasp[:3, 2]

        def touched(c: Any) -> str | None:
            return "contact" if c.force_along(arm.id, -z) > cfg.contact_force_n else None

        arm.tool.open()
        r = move_linear(cell, arm.id, grasp, speed=cfg.approach_speed_m_s * 3, guard=any_guard(touched, guard))
        if not r and r.guard == "contact":
            raise SkillFailure("grasp_failed", "the fingers landed on the part instead of straddling it")
        if not r and r.guard == "force_limit":
            raise SkillFailure("force_limit", "wrist force during the descent")

    def _suck(self, ctx: Context, cfg: RemovePartConfig, c: Any) -> None:
        cell, arm = ctx.cell, ctx.arm
        tool = arm.tool
        tool.on, tool.on_since = True, cell.t
        cell.settle(cfg.vacuum_wait_s)
        need = tool.spec.safety_factor * c.mass_kg * 9.81
        have = tool.holding_force_n(cell.t)
        ctx.measure(vacuum_kpa=tool.vacuum_kpa(cell.t), holding_force_n=have, holding_force_needed_n=need,
                    cups_sealed=int(sum(tool.sealed)))
        if have < need:
            tool.on = False
            raise SkillFailure("vacuum_low", f"{tool.vacuum_kpa(cell.t):.0f} kPa on {sum(tool.sealed)}/"
                               f"{len(tool.sealed)} cups holds {have:.0f} N, {need:.0f} N needed")

    def _close(self, ctx: Context, cfg: RemovePartConfig, c: Any) -> None:
        cell, arm = ctx.cell, ctx.arm
        tool = arm.tool
        tool.close(cell)
        cell.settle(0.5)
        width = tool.opening(cell.data)
        b = c.boxes[0]
        expected = _grasp_width(b)
        ctx.measure(grasp_width_m=width, expected_width_m=expected)
        if abs(width - expected) > cfg.width_tolerance_m:
            tool.open()
            cell.settle(0.3)
            raise SkillFailure("grasp_failed", f"the fingers closed to {1000 * width:.1f} mm, the part is "
                               f"{1000 * expected:.1f} mm wide")

    def _grasp_monitor(self, ctx: Context, c: Any) -> Any:
        """A guard that trips with ``grasp_lost`` when the vacuum or the finger opening says the part is gone."""
        arm = ctx.arm
        if arm.tool_kind == "suction":
            need = c.mass_kg * 9.81

            def lost(cc: Any) -> str | None:
                return "grasp_lost" if arm.tool.holding_force_n(cc.t) < need else None
        else:
            expected = _grasp_width(c.boxes[0])

            def lost(cc: Any) -> str | None:
                return "grasp_lost" if arm.tool.opening(cc.data) < expected - 0.006 else None
        return lost

    def _release(self, ctx: Context) -> None:
        arm = ctx.arm
        if arm.tool_kind == "suction":
            arm.tool.on = False
        else:
            arm.tool.open()
        arm.mj.payload_mass = 0.0

    def after(self, ctx: Context) -> None:
        if ctx.arm is not None:
            ctx.arm.mj.payload_mass = 0.0
            if ctx.arm.tool_kind == "suction":
                ctx.arm.tool.on = False


def _yaw(wMo: np.ndarray) -> np.ndarray:
    a = np.arctan2(wMo[1, 0], wMo[0, 0])
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _grasp_width(b: Any) -> float:
    """Width the fingers close to: the box's narrowest horizontal extent."""
    axes = [b.R[:, i] for i in range(3)]
    vert = int(np.argmax([abs(a[2]) for a in axes]))
    return float(min(b.size[i] for i in range(3) if i != vert))

