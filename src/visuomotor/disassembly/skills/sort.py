r"""``sort``: the thesis' sorting case (§2.5.4, Fig. 2.20; Table 5.1 step 25) — servo over a module (or a cell),
descend until the wrist force finds its surface, pick it by suction, put it on the test bed, measure it and put it
in the bin its measurement decides.

Phases:

1. **check** — suction payload and cup pattern (:func:`~visuomotor.disassembly.skills.grasping.check_payload`);
2. **locate** and **pre-approach** — the perception's coarse pose; the TCP coaxial with the top face,
   ``servo_standoff_m`` above it;
3. **align** — eye-in-hand HDVS on the four corners of the top face (the thesis tracked a tag on the module; the
   corners of the face play that role here) until the camera sees the face where it must be for the cups to be
   centred on it;
4. **descend** — a guarded move along the tool axis until the contact force exceeds ``contact_force_n`` (the
   thesis detected the surface "by the force feedback", Fig. 2.20b);
5. **pick** — vacuum on, the sensor must show ``SF · m g`` of holding force (``vacuum_low``);
6. **test** — carried to the test bed at the carrying height, lowered onto it, released; the bed's load cell must
   carry the module (``measurement_failed``); the bed measures OCV, internal resistance and state of health for
   its test time; :class:`~visuomotor.disassembly.electrical.SortingPolicy` decides the bin;
7. **re-pick** — down onto the module where it was put, vacuum on and checked again;
8. **place** — to the nearest bin of the decided category; its load cell must register the module.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from pydantic import Field

from visuomotor.disassembly.motion import any_guard, force_guard, guarded_move, move_linear, tool_pose_facing
from visuomotor.disassembly.perception import keypoints
from visuomotor.disassembly.skills.base import (
    CONTACT_STOPS,
    Context,
    Skill,
    SkillConfig,
    SkillFailure,
    guard_failure,
    register,
)
from visuomotor.disassembly.skills.common import go_home, over_pose, place_in_bin, transit
from visuomotor.disassembly.skills.grasping import (
    check_payload,
    declare_payload,
    grasp_monitor,
    press_cups,
    release,
    suck,
)
from visuomotor.disassembly.skills.looking import local_pose
from visuomotor.disassembly.skills.servoing import visual_align


class SortConfig(SkillConfig):
    time_budget_s: float = Field(150.0, gt=0, le=3600)  # two picks, the test-bed measurement, two transports
    servo_standoff_m: float = Field(0.3, gt=0.05, le=1.0)  # TCP above the top face during visual alignment
    look_up_factor: float = Field(1.6, ge=1.0, le=4.0)  # camera height of the recovery look, × the standoff
    servo_tolerance: float = Field(4e-5, gt=0, le=1e-2)
    latency_frames: int = Field(1, ge=0, le=10)
    approach_speed_m_s: float = Field(0.01, gt=0, le=0.2)
    contact_force_n: float = Field(4.0, gt=0, le=50)
    vacuum_wait_s: float = Field(0.4, gt=0, le=5)
    bed_clearance_m: float = Field(0.004, ge=0, le=0.05)  # release height of the module's underside over the bed
    visual_servoing: bool = True


@register
class Sort(Skill):
    name = "sort"
    tool_kind = "suction"
    Config = SortConfig
    target_types = ("module", "cell")

    def execute(self, ctx: Context) -> None:
        cfg: SortConfig = self.config  # type: ignore[assignment]
        cell, arm, cid = ctx.cell, ctx.arm, ctx.target
        c = cell.pack.components[cid]
        if cid not in cell.info.active_components:
            raise SkillFailure("tool_mismatch", f"{cid} is not simulated as a moving part in this cell")
        if cell.setup.test_bed is None:
            raise SkillFailure("no_tool", f"set-up {cell.setup.name} has no test bed")
        guard = force_guard(arm.id, cfg.guard_fraction * cfg.force_limit_n)
        with ctx.phase("check"):
            check_payload(ctx, c)
        with ctx.phase("locate"):
            est = ctx.perception.locate(cell, cid)
            if est is None:
                raise SkillFailure("target_not_found", f"{cid} not detected")
        P, oMk = keypoints(cell, cid, est.wMo)
        tMc = cell.setup.arm(arm.id).camera.tMc()
        oMt_goal = self._servo_goal(ctx, P, oMk, tMc, cfg.servo_standoff_m)  # TCP over the top face, in the part
        wMo = est.wMo
        with ctx.phase("pre_approach"):
            transit(ctx, wMo @ oMt_goal, guard)
            cell.settle(0.2)
            if ctx.perception.observe(cell, cid, arm.camera) is None:
                # the module's corners are not all in view (the overview estimate is off): look from higher up,
                # estimate its pose from that view and come down over it again
                h = cfg.servo_standoff_m * cfg.look_up_factor
                wMo = local_pose(ctx, cid, wMo, guard, h, max_height_m=h)
                ctx.recovered("look_from_higher")
                P, oMk = keypoints(cell, cid, wMo)
                oMt_goal = self._servo_goal(ctx, P, oMk, tMc, cfg.servo_standoff_m)
                transit(ctx, wMo @ oMt_goal, guard)
        with ctx.phase("align"):
            if cfg.visual_servoing:
                sr = visual_align(ctx, cid, oMt_goal, tMc, tol=cfg.servo_tolerance, latency_frames=cfg.latency_frames,
                                  max_time=10.0, wMo_hint=wMo)
                ctx.measure(servo_iterations=sr.iterations, servo_error=sr.final_error, servo_time_s=sr.duration_s)
                if not sr.converged:
                    reason = "target_not_found" if sr.iterations == 0 else "servo_not_converged"
                    raise SkillFailure(reason, f"visual alignment ended at Σe² = {sr.final_error:.2e}")
        self._pick(ctx, cfg, c, cfg.servo_standoff_m + 0.03, guard, "descend", fast_m=cfg.servo_standoff_m - 0.04)
        lost = grasp_monitor(ctx, c)
        with ctx.phase("test"):
            bed = cell.setup.test_bed
            top = bed.pose.matrix()[:3, 3]
            thick = float(np.min(c.boxes[0].size))
            yaw = float(np.arctan2(arm.mj.wMt()[1, 0], arm.mj.wMt()[0, 0]))
            T_put = over_pose(top, thick + cfg.bed_clearance_m, yaw)
            for goal in (self._up(ctx), over_pose(top, cell.setup.safe_height_m - top[2], yaw), T_put):
                r = move_linear(cell, arm.id, goal, speed=0.25, ang_speed=0.8, guard=any_guard(lost, guard))
                if not r and r.reason == "guard":
                    raise guard_failure(r.guard, f"{r.guard} on the way to the test bed")
            release(ctx)
            cell.settle(0.5)
            m = cell.measure_on_test_bed(cid)
            if m is None:
                raise SkillFailure("measurement_failed", "the test bed's load cell does not carry the module")
            cell.settle(m.duration_s)
            mt = cell.pack.module_types.get(c.module_type or "", None)
            series = mt.series if mt is not None else 1
            r_new = mt.internal_resistance_ohm if mt is not None else m.resistance_ohm
            decision = cell.setup.sorting.decide(m, series, r_new)
            ctx.measure(measurement=m.as_dict(), decision=decision)
        self._pick(ctx, cfg, c, 0.05, guard, "re_pick")
        lost = grasp_monitor(ctx, c)
        with ctx.phase("place"):
            place_in_bin(ctx, decision, lambda: release(ctx), c.mass_kg, any_guard(lost, guard))
        go_home(ctx, guard)

    # --------------------------------------------------------------------------------------------------------
    @staticmethod
    def _servo_goal(ctx: Context, P: np.ndarray, oMk: np.ndarray, tMc: np.ndarray, standoff: float) -> np.ndarray:
        """TCP pose over the top face (in the part frame), turned about the face normal so that the face's corners
        sit furthest inside the believed camera image."""
        from visuomotor.disassembly.perception import camera_model
        from visuomotor.spatial import inverse

        cam = camera_model(ctx.cell, ctx.arm.camera)
        best, best_margin = None, -np.inf
        for yaw in (0.0, 0.5 * np.pi):
            T = oMk @ tool_pose_facing(np.eye(4), standoff, yaw)
            cMk = inverse(np.linalg.solve(oMk, T) @ tMc)
            uv, _ = cam.project(cMk, P)
            margin = float(min(uv[:, 0].min(), cam.width - uv[:, 0].max(), uv[:, 1].min(), cam.height - uv[:, 1].max()))
            if margin > best_margin:
                best, best_margin = T, margin
        assert best is not None
        return best

    def _pick(self, ctx: Context, cfg: SortConfig, c: Any, reach_m: float, guard: Any, phase: str,
              fast_m: float = 0.0) -> None:
        """Guarded descent along the tool axis (the first ``fast_m`` at three times the approach speed), cups
        pressed, vacuum checked, lifted 5 cm."""
        cell, arm = ctx.cell, ctx.arm
        with ctx.phase(phase):
            z = arm.mj.wMt()[:3, 2]

            def touched(cc: Any) -> str | None:
                return "contact" if cc.force_along(arm.id, -z) > cfg.contact_force_n else None

            # fast while the surface is still far (the servo left the camera at a known standoff), the rest at
            # the approach speed: the contact force of a stiff approach grows with the speed
            fast = min(fast_m, reach_m)
            r = guarded_move(cell, arm.id, z, fast, 3 * cfg.approach_speed_m_s, any_guard(touched, guard)) \
                if fast > 0 else None
            if r is None or r.ok:
                r = guarded_move(cell, arm.id, z, reach_m - fast, cfg.approach_speed_m_s, any_guard(touched, guard))
            if r.ok:
                raise SkillFailure("contact_not_found", f"no surface within {1000 * reach_m:.0f} mm")
            if r.guard in CONTACT_STOPS:
                raise guard_failure(r.guard, f"{r.guard} during the descent")
            press_cups(ctx)
            suck(ctx, c, cfg.vacuum_wait_s)
            declare_payload(ctx, c)
            lost = grasp_monitor(ctx, c)
            r = move_linear(cell, arm.id, self._up(ctx, 0.05), speed=0.03, guard=any_guard(lost, guard))
            if not r and r.reason == "guard":
                raise guard_failure(r.guard, f"{r.guard} while lifting {c.id}")

    @staticmethod
    def _up(ctx: Context, by: float | None = None) -> np.ndarray:
        """The TCP raised by ``by`` m, or to the set-up's carrying height."""
        T = ctx.arm.mj.wMt()
        T[2, 3] = T[2, 3] + by if by is not None else max(T[2, 3], ctx.cell.setup.safe_height_m)
        return T

    def after(self, ctx: Context) -> None:
        if ctx.arm is not None:
            ctx.arm.mj.payload_mass = 0.0
            ctx.arm.tool.switch(ctx.cell, False)
