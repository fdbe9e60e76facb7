r"""``unbolt``: remove a threaded fastener with the socket tool and drop it in its bin (thesis §5.4.1, Table 5.1
steps 2, 19, 22, 23).

Phases:

1. **locate** — the perception's coarse pose of the fastener;
2. **pre-approach** — a joint move (IK) to the TCP coaxial with the believed axis, ``standoff_m`` out;
3. **align** — eye-in-hand HDVS on the six corners of the head top until the camera sees the head where it must
   be for the socket to be coaxial (:func:`~visuomotor.disassembly.skills.servoing.visual_align`); this absorbs
   the perception's pose error;
4. **engage** — a guarded approach along the axis with the socket turning slowly (phase search); on contact,
   press with ``press_n`` and wait for the socket to drop over the head; if it does not (the socket sits on the
   head: a residual lateral misalignment), an Archimedean **spiral search** of pitch ``search_pitch_m`` out to
   ``search_radius_m`` while pressing; then push until seated;
5. **unscrew** — the tool loosens at its speed; the axial reference follows the fastener out (constant press
   force); a spindle that makes no progress for ``stall_time_s`` means a **seized** fastener; the fastener is
   released once the spindle has made ``L_e/p`` turns and spins free (motor torque near zero);
6. **retract** — along the axis with the fastener held in the magnetic socket;
7. **place** — a joint move over the nearest bin of the fastener's category, magnet off, and the bin's load cell
   must register the fastener's mass (otherwise ``dropped_outside_bin``), then back home.

Every motion runs under a wrist-force guard at ``guard_fraction × force_limit_n``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from pydantic import Field

from visuomotor.disassembly.motion import (
    any_guard,
    force_guard,
    guarded_move,
    move_linear,
    set_cartesian,
    tool_pose_facing,
)
from visuomotor.disassembly.cell import SEAT_DEPTH
from visuomotor.disassembly.outcome import SkillError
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
from visuomotor.disassembly.skills.servoing import visual_align


class UnboltConfig(SkillConfig):
    standoff_m: float = Field(0.04, gt=0.005, le=0.3)  # TCP to head top during visual alignment
    pre_approach_m: float = Field(0.10, gt=0.02, le=0.5)
    approach_speed_m_s: float = Field(0.005, gt=0, le=0.2)  # the last millimetres before contact
    contact_force_n: float = Field(2.5, gt=0, le=50)
    press_n: float = Field(8.0, gt=0, le=50)
    drop_wait_s: float = Field(1.2, gt=0, le=10)
    search_pitch_m: float = Field(0.0008, gt=0, le=0.01)
    search_radius_m: float = Field(0.006, gt=0, le=0.03)
    search_speed_m_s: float = Field(0.008, gt=0, le=0.05)
    stall_time_s: float = Field(3.0, gt=0, le=60)
    release_margin_turns: float = Field(0.5, ge=0, le=10)
    follow_gain: float = Field(0.002, gt=0, le=0.1)  # m/(N·s): admittance of the axial press while unscrewing
    contact_damping_ratio: float = Field(3.0, gt=0, le=20)  # Cartesian damping ratio while in contact
    search_follow_gain: float = Field(0.0003, gt=0, le=0.1)  # m/(N·s): press regulation during the search
    servo_tolerance: float = Field(2e-5, gt=0, le=1e-2)
    latency_frames: int = Field(1, ge=0, le=10)
    visual_servoing: bool = True  # False: trust the located pose (look-then-move)


@register
class Unbolt(Skill):
    name = "unbolt"
    tool_kind = "nutrunner"
    Config = UnboltConfig

    def check_target(self, cell: Any, target: str) -> None:
        if target not in cell.pack.fasteners or not cell.pack.fasteners[target].threaded:
            threaded = [f.id for f in cell.pack.fasteners.values() if f.threaded]
            raise SkillError(f"unbolt needs a threaded fastener (bolt, nut, screw); {target!r} is not one "
                             f"({len(threaded)} in the pack, e.g. {', '.join(threaded[:3])})")

    def execute(self, ctx: Context) -> None:
        cfg: UnboltConfig = self.config  # type: ignore[assignment]
        cell, arm, fid = ctx.cell, ctx.arm, ctx.target
        f = cell.pack.fasteners[fid]
        tool = arm.tool
        if not tool.spec.fits(f.across_flats_m):
            raise SkillFailure("tool_mismatch", f"{1000 * f.across_flats_m:.0f} mm head outside the socket range "
                               f"{[round(1000 * x) for x in tool.spec.socket_range_m]} mm")
        if fid not in cell.threads:
            raise SkillFailure("tool_mismatch", f"{fid} is not simulated as a threaded joint in this cell")
        guard = force_guard(arm.id, cfg.guard_fraction * cfg.force_limit_n)
        tMc = cell.setup.arm(arm.id).camera.tMc()  # the calibrated (believed) camera-to-TCP transform
        with ctx.phase("locate"):
            est = ctx.perception.locate(cell, fid)
            if est is None:
                raise SkillFailure("target_not_found", f"{fid} not detected")
        with ctx.phase("pre_approach"):
            transit(ctx, tool_pose_facing(est.wMo, cfg.pre_approach_m), guard)
            r = move_linear(cell, arm.id, tool_pose_facing(est.wMo, cfg.standoff_m), guard=guard)
            if not r and r.reason == "guard":
                raise guard_failure(r.guard, f"{r.guard} while approaching")
        with ctx.phase("align"):
            if cfg.visual_servoing:
                oMt_goal = tool_pose_facing(np.eye(4), cfg.standoff_m)
                sr = visual_align(ctx, fid, oMt_goal, tMc, tol=cfg.servo_tolerance,
                                  latency_frames=cfg.latency_frames)
                ctx.measure(servo_iterations=sr.iterations, servo_error=sr.final_error,
                            servo_time_s=sr.duration_s, servo_lost_frames=sr.lost_frames)
                if not sr.converged:
                    reason = "target_not_found" if sr.iterations == 0 else "servo_not_converged"
                    raise SkillFailure(reason, f"visual alignment ended at Σe² = {sr.final_error:.2e}")
        self._engage(ctx, cfg, guard)
        self._unscrew(ctx, cfg)
        with ctx.phase("retract"):
            arm.cart.damping_ratio = 1.0
            wMt = arm.mj.wMt()
            back = wMt.copy()
            back[:3, 3] -= 0.08 * wMt[:3, 2]
            tool.mode = "idle"
            move_linear(cell, arm.id, back, speed=0.05, guard=guard)
        self._place(ctx, cfg, guard)

    # ------------------------------------------------------------------------------------------ engage
    def _engage(self, ctx: Context, cfg: UnboltConfig, guard: Any) -> None:
        cell, arm, fid = ctx.cell, ctx.arm, ctx.target
        tool = arm.tool
        with ctx.phase("engage"):
            tool.mode = "search"
            arm.cart.damping_ratio = cfg.contact_damping_ratio  # a well-damped arm does not bounce on the head
            wMt0 = arm.wMt_ref.copy() if arm.mode == "cartesian" else arm.mj.wMt()
            z = wMt0[:3, 2]  # tool axis, pointing at the fastener

            def touched(c: Any) -> str | None:
                if tool.target is not None:
                    return "dropped"
                return "contact" if c.force_along(arm.id, -z) > cfg.contact_force_n else None

            near = wMt0.copy()  # quickly to 6 mm above the head, then slowly into contact
            near[:3, 3] += max(cfg.standoff_m - 0.006, 0.0) * z
            r = move_linear(cell, arm.id, near, speed=4 * cfg.approach_speed_m_s, guard=any_guard(touched, guard))
            if r.ok:
                r = guarded_move(cell, arm.id, z, 0.012, cfg.approach_speed_m_s, any_guard(touched, guard))
            if r.guard in CONTACT_STOPS:
                raise guard_failure(r.guard, f"{r.guard} during the approach")
            if r.ok and tool.target is None:
                raise SkillFailure("contact_not_found", f"no contact within {1000 * cfg.standoff_m + 6:.0f} mm")
            contact = arm.mj.wMt()
            press = cfg.press_n / float(arm.cart.stiffness[2])

            def pressed_at(T: Any) -> Any:
                P = T.copy()
                P[:3, 3] += press * z
                return P

            set_cartesian(arm, pressed_at(contact))
            cell.run_for(cfg.drop_wait_s, until=lambda: tool.target is not None)
            if tool.target is None:  # sitting on the head: search sideways
                x, y = contact[:3, 0], contact[:3, 1]
                b = cfg.search_pitch_m / (2 * math.pi)
                theta, t_start = 0.0, cell.t
                depth = press  # the press, regulated to press_n by a slow admittance along the axis
                f_axial = cfg.press_n
                while tool.target is None:
                    r_s = b * theta
                    if r_s > cfg.search_radius_m:
                        raise SkillFailure("engagement_failed", f"spiral search to {1000 * cfg.search_radius_m:.1f} "
                                           "mm found no seat")
                    T = contact.copy()
                    T[:3, 3] += r_s * (math.cos(theta) * x + math.sin(theta) * y) + depth * z
                    set_cartesian(arm, T)
                    cell.step(5)
                    f_axial = 0.9 * f_axial + 0.1 * cell.force_along(arm.id, -z)  # low-passed at ~10 Hz
                    depth = float(np.clip(depth + cfg.search_follow_gain * (cfg.press_n - f_axial) * 5 * cell.dt,
                                          0.0, 3 * press))
                    why = guard(cell)
                    if why:
                        raise guard_failure(why, f"{why} during the search")
                    theta += cfg.search_speed_m_s * 5 * cell.dt / max(r_s, 0.5 * cfg.search_pitch_m)
                ctx.recovered("spiral_search")
                ctx.measure(search_time_s=cell.t - t_start, search_radius_m=b * theta)
            if tool.target != fid:
                raise SkillFailure("engagement_failed", f"the socket dropped onto {tool.target}, not {fid}")
            # push the socket down over the head (the seat is SEAT_DEPTH of a head height inside the mouth)
            seat = arm.mj.wMt()
            seat[:3, 3] += SEAT_DEPTH * cell.pack.fasteners[fid].head_height_m * z
            move_linear(cell, arm.id, pressed_at(seat), speed=0.008, settle=0.0,
                        guard=lambda c: "engaged" if tool.engaged else None)
            if not cell.run_for(1.5, until=lambda: tool.engaged):
                raise SkillFailure("engagement_failed", "the socket did not seat over the head")
            lat, ang, _, _ = tool.alignment(cell, fid)
            ctx.measure(engage_lateral_error_m=lat, engage_angle_deg=math.degrees(ang))

    # ------------------------------------------------------------------------------------------ unscrew
    def _unscrew(self, ctx: Context, cfg: UnboltConfig) -> None:
        cell, arm, fid = ctx.cell, ctx.arm, ctx.target
        tool = arm.tool
        f = cell.pack.fasteners[fid]
        expected = f.turns_to_release
        with ctx.phase("unscrew"):
            tool.mode = "run"
            z = arm.mj.wMt()[:3, 2]
            f_press = 0.5 * cfg.press_n
            ref = arm.mj.wMt()
            ref[:3, 3] += f_press / float(arm.cart.stiffness[2]) * z
            turns0 = tool.spindle_turns(cell.data)
            p0 = arm.mj.wMt()[:3, 3].copy()
            last_progress, last_turns = cell.t, turns0
            free_since: float | None = None
            travel = 0.0
            while True:
                # follow the fastener out at a constant press force (admittance along the tool axis)
                f_axial = cell.force_along(arm.id, -z)
                ref[:3, 3] += cfg.follow_gain * (f_press - f_axial) * 5 * cell.dt * z
                set_cartesian(arm, ref)
                cell.step(5)
                turns = tool.spindle_turns(cell.data) - turns0
                if turns - (last_turns - turns0) > 0.05:
                    last_progress, last_turns = cell.t, turns + turns0
                if cell.t - last_progress > cfg.stall_time_s:
                    ctx.measure(turns=turns, impacts=tool.impacts)
                    raise SkillFailure("bolt_seized", f"no rotation for {cfg.stall_time_s:.1f} s at "
                                       f"{tool.spec.max_torque_nm():.0f} N·m ({tool.impacts} impacts)")
                motor = abs(float(cell.data.ctrl[tool.act]))
                spinning_free = turns >= expected + cfg.release_margin_turns and motor < 0.3 * tool.spec.motor_torque_nm
                free_since = (free_since or cell.t) if spinning_free else None
                if free_since is not None and cell.t - free_since > 0.2:
                    travel = float((arm.mj.wMt()[:3, 3] - p0) @ -z)
                    break
                if turns > 1.6 * expected + 2:
                    raise SkillFailure("not_released", f"{turns:.1f} turns, {expected:.1f} expected")
                ctx.check_time()
            tool.mode = "idle"
            arm.hold()
            cell.settle(0.2)
            ctx.measure(turns=turns, expected_turns=expected, impacts=tool.impacts, axial_travel_m=travel)

    # ------------------------------------------------------------------------------------------ place
    def _place(self, ctx: Context, cfg: UnboltConfig, guard: Any) -> None:
        cell, arm, fid = ctx.cell, ctx.arm, ctx.target
        f = cell.pack.fasteners[fid]
        with ctx.phase("place"):
            place_in_bin(ctx, f.bin, lambda: arm.tool.drop(cell), f.mass_kg, guard)
        go_home(ctx, guard)

    def after(self, ctx: Context) -> None:
        cell, fid = ctx.cell, ctx.target
        th = cell.threads.get(fid)
        if th is not None:
            ctx.measure(thread_state=th.state, peak_thread_torque_nm=th.peak_torque,
                        breakaway_torque_nm=th.breakaway_torque)
            tool = ctx.arm.tool if ctx.arm is not None else None
            if tool is not None and "engage_lateral_error_m" in ctx.outcome.measurements:
                ctx.outcome.final_position_error_m = ctx.outcome.measurements["engage_lateral_error_m"]
                ctx.outcome.final_orientation_error_deg = ctx.outcome.measurements.get("engage_angle_deg")
