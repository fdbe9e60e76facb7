r"""``cut``: a cut along a straight path on a module cover lying on the cutting fixture, with the chapter-4
hybrid force/position path follower (thesis §5.4.3 and ch. 4; set-up 3's iiwa with the motorised cutter).

The path lies on the cover's top face along its long side, ``edge_inset_m`` in from one long edge and
``end_margin_m`` short of both ends (opening the module casing along its seam). Success (thesis §5.5): the cut is
complete and stays within ±``tolerance_m`` (2.5 mm) of the path.

Phases:

1. **check** — the target is a module cover whose module lies on a fixture (it moves with the module);
2. **locate** — the perception's coarse pose, then the local look: the wrist camera over the cover, its corners
   observed and its pose estimated (PnP), which absorbs a registration error of the overview perception;
3. **approach** — over the path start (blade vertical, tool x along the path), a guarded descent at
   ``approach_speed_m_s`` until the blade touches (``contact_force_n``);
4. **cut** — the cutter's motor on, a plunge at the path start until the pressing force reaches the band, then
   :class:`~visuomotor.contact.baselines.ForceBandController` — the very
   controller of the chapter-4 benchmark — run through :class:`CellPathEnv`, an adapter that shows it the cell's
   arm as its environment: every ``ts_s`` the controller reads the TCP position and the tool-frame wrench and
   returns a Cartesian increment; the increment is added to the *measured* TCP position and becomes the
   Cartesian impedance reference — stiff along the surface (``cut_stiffness_xy_n_m``, the position-servoed arm
   of ch. 4) and compliant along the normal (``cut_stiffness_z_n_m``) — so the z loop holds the pressing force
   in the 4–8 N band while the x–y loop follows a reference moving along the path at the cutter's speed; a wrist
   force beyond the guard stops the cut (``force_limit``);
5. **check the cut** — from the skill's own sensors: the fraction of the path (1 mm bins) along which the wrist
   force showed at least the cutting force (``cut_incomplete`` below ``min_coverage``) and the largest distance of
   the TCP from the believed path (``path_deviation``);
6. **retract** and home.

What a skill believes is not what happened: the referee judges the cut from the blade's logged contacts (ground
truth, in the cover's frame) against the true path.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray
from pydantic import Field

from visuomotor.contact.baselines import ForceBandController
from visuomotor.disassembly.motion import any_guard, force_guard, guarded_move, move_linear, set_cartesian
from visuomotor.disassembly.skills.base import (
    CONTACT_STOPS,
    Context,
    Skill,
    SkillConfig,
    SkillFailure,
    guard_failure,
    register,
)
from visuomotor.disassembly.skills.common import go_home, over_pose, transit
from visuomotor.disassembly.skills.looking import local_pose, look_height

FloatArray = NDArray[np.float64]

CUTTABLE = ("module_cover", "cover", "bus_bar_cover")


class CutConfig(SkillConfig):
    edge_inset_m: float = Field(0.015, gt=0.0, le=0.2)  # the path's distance from the cover's long edge
    end_margin_m: float = Field(0.02, ge=0.0, le=0.2)  # the path stops this short of both ends
    edge: Literal[-1, 1] = 1  # which long edge: +1 or -1 along the cover's width axis
    approach_height_m: float = Field(0.03, gt=0.005, le=0.3)
    approach_speed_m_s: float = Field(0.005, gt=0, le=0.05)
    contact_force_n: float = Field(1.5, gt=0, le=20)
    ts_s: float = Field(0.02, gt=0.002, le=0.1)  # control period of the path follower (the ch.-4 env's Ts)
    v_limit_m_s: float = Field(0.25, gt=0, le=0.5)  # TCP speed of a unit action
    # while cutting: stiff along the surface (the position-controlled directions, as the ch.-4 position-servoed arm),
    # compliant along the normal (the force-controlled direction: 6 N ↔ 2 mm of reference offset)
    cut_stiffness_xy_n_m: float = Field(20000.0, ge=500, le=1e5)
    cut_stiffness_z_n_m: float = Field(3000.0, ge=500, le=1e5)
    z_speed_m_s: float = Field(0.005, gt=0, le=0.05)  # the force band's z loop
    xy_gain: float = Field(2.0, ge=0, le=20)
    look_height_m: float = Field(0.25, gt=0.05, le=1.0)
    max_look_height_m: float = Field(0.75, gt=0.05, le=2.0)
    look_fill: float = Field(0.75, gt=0.1, le=1.0)
    local_look: bool = True
    min_coverage: float = Field(0.98, gt=0, le=1)
    bin_m: float = Field(0.001, gt=0, le=0.01)  # resolution of the coverage check


def cut_path(c: Any, cfg: CutConfig, wRo: FloatArray) -> FloatArray:
    """Start and end of the cut in the component's frame (2×3): on the face that is up with the component
    oriented ``wRo``, along that face's long side, ``edge_inset_m`` in from one long edge and ``end_margin_m``
    short of the ends."""
    b = c.boxes[0]  # the component frame is this box's frame
    up = wRo.T @ np.array([0.0, 0.0, 1.0])
    k = int(np.argmax(np.abs(up)))
    i, j = sorted((a for a in range(3) if a != k), key=lambda a: -b.size[a])  # i: length, j: width
    half_l = 0.5 * b.size[i] - cfg.end_margin_m
    off_w = cfg.edge * (0.5 * b.size[j] - cfg.edge_inset_m)
    if half_l <= 0 or 0.5 * b.size[j] - cfg.edge_inset_m <= 0:
        raise SkillFailure("tool_mismatch", f"{c.id} is too small for a cut {cfg.edge_inset_m * 1000:.0f} mm in "
                           f"and {cfg.end_margin_m * 1000:.0f} mm short of the ends")
    p = np.zeros((2, 3))
    for n, sgn_l in enumerate((-1.0, 1.0)):
        p[n, i] = sgn_l * half_l
        p[n, j] = off_w
        p[n, k] = np.sign(up[k]) * 0.5 * b.size[k]
    return p


def path_deviation(points: FloatArray, p0: FloatArray, p1: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Arc length along the segment ``p0 → p1`` (m, unclipped) and distance to the segment (m) of each point,
    measured in the plane perpendicular to the face normal ``(p1 − p0) × lateral`` — i.e. the horizontal
    distance for a level face; ``points`` (N, 3)."""
    d = p1 - p0
    L = float(np.linalg.norm(d))
    u = d / L
    rel = np.asarray(points, dtype=float) - p0
    s = rel @ u
    lat = rel - np.outer(s, u)
    # the component along the face normal (height above the face) is not a path deviation: drop it
    n = np.array([0.0, 0.0, 1.0]) - u[2] * u
    n = n / np.linalg.norm(n)
    lat = lat - np.outer(lat @ n, n)
    beyond = np.clip(s, 0.0, L) - s  # past an end: the distance along the path counts too
    dist = np.sqrt(np.sum(lat**2, axis=1) + beyond**2)
    return s, dist


def coverage(s: FloatArray, L: float, bin_m: float) -> float:
    """Fraction of the ``bin_m`` bins of ``[0, L]`` that hold at least one of the arc positions ``s``."""
    n = max(1, int(np.ceil(L / bin_m)))
    s = np.asarray(s, dtype=float)
    s = s[(s >= 0.0) & (s <= L)]
    if s.size == 0:
        return 0.0
    idx = np.minimum((s / bin_m).astype(int), n - 1)
    return float(np.unique(idx).size) / n


class CellPathEnv:
    """The cell's arm through the interface the chapter-4 controllers use (``p``, ``R``, ``p_start``, ``p_end``,
    ``cfg.ts``, ``cfg.v_limit``, ``_t``, ``_wrench_tool()``, ``sense_path_point(arc)``): the path is the believed
    one, the wrench the wrist sensor's (noisy, gravity-compensated), the position the arm's kinematics."""

    def __init__(self, cell: Any, arm: Any, p_start: FloatArray, p_end: FloatArray, ts: float, v_limit: float):
        self.cell, self.arm = cell, arm
        self.p_start, self.p_end = np.asarray(p_start, float), np.asarray(p_end, float)
        self.cfg = SimpleNamespace(ts=ts, v_limit=v_limit)
        self._t = 0
        self._hlen = float(np.linalg.norm((self.p_end - self.p_start)[:2]))
        self._fwd = (self.p_end - self.p_start)[:2] / self._hlen
        self.update()

    def update(self) -> None:
        wMt = self.arm.mj.wMt()
        self.p, self.R = wMt[:3, 3].copy(), wMt[:3, :3].copy()
        w = self.cell.wrench_ext(self.arm.id)
        self._w_tool = np.concatenate([self.R.T @ w[:3], self.R.T @ w[3:]])

    def _wrench_tool(self) -> FloatArray:
        return self._w_tool

    def sense_path_point(self, arc: float) -> FloatArray:
        s = min(max(float(arc), 0.0), self._hlen)
        xy = self.p_start[:2] + s * self._fwd
        z = self.p_start[2] + (self.p_end[2] - self.p_start[2]) * s / self._hlen
        return np.array([xy[0], xy[1], z])


@register
class Cut(Skill):
    name = "cut"
    tool_kind = "cutter"
    Config = CutConfig
    target_types = CUTTABLE

    def execute(self, ctx: Context) -> None:
        cfg: CutConfig = self.config  # type: ignore[assignment]
        cell, arm, cid = ctx.cell, ctx.arm, ctx.target
        c = cell.pack.components[cid]
        spec = arm.tool.spec
        with ctx.phase("check"):
            moving = set(cell.info.active_components)
            if cid not in moving and c.parent not in moving:
                raise SkillFailure("tool_mismatch", f"{cid} is not on a fixture of this cell (cut a part lying "
                                   "on the cutting fixture)")
        guard = force_guard(arm.id, cfg.guard_fraction * cfg.force_limit_n)
        with ctx.phase("locate"):
            est = ctx.perception.locate(cell, cid)
            if est is None:
                raise SkillFailure("target_not_found", f"{cid} not detected")
            wMo = est.wMo
            height = look_height(ctx, c, cfg.look_height_m, cfg.max_look_height_m, cfg.look_fill, wMo[:3, :3])
            ctx.measure(local_look=bool(cfg.local_look and height is not None))
            if cfg.local_look and height is not None:
                wMo = local_pose(ctx, cid, wMo, guard, height, max_height_m=cfg.max_look_height_m)
            path_o = cut_path(c, cfg, wMo[:3, :3])
            ctx.measure(cut_path_o=path_o.tolist(), tolerance_m=spec.tolerance_m)
        p0, p1 = (wMo[:3, :3] @ path_o.T).T + wMo[:3, 3]
        ctx.measure(cut_start_w=p0.tolist(), cut_end_w=p1.tolist())
        yaw = float(np.arctan2(p1[1] - p0[1], p1[0] - p0[0]))
        with ctx.phase("approach"):
            start = over_pose(p0, cfg.approach_height_m, yaw)
            transit(ctx, start, guard)

            def touched(cc: Any) -> str | None:
                return "contact" if cc.force_along(arm.id, np.array([0.0, 0.0, 1.0])) > cfg.contact_force_n else None

            r = guarded_move(cell, arm.id, np.array([0.0, 0.0, -1.0]), cfg.approach_height_m + 0.015,
                             cfg.approach_speed_m_s, any_guard(touched, guard))
            if r.ok:
                raise SkillFailure("contact_not_found", "the blade reached no surface at the path start")
            if r.guard in CONTACT_STOPS:
                raise guard_failure(r.guard, f"{r.guard} during the descent")
        with ctx.phase("cut"):
            s_meas, d_meas, f_meas = self._follow(ctx, cfg, p0, p1, guard)
        with ctx.phase("retract"):
            up = arm.mj.wMt()
            up[2, 3] += 0.06
            move_linear(cell, arm.id, up, speed=0.05, guard=guard)
        L = float(np.linalg.norm(p1 - p0))
        cutting = f_meas >= spec.cutting_force_n
        cov = coverage(s_meas[cutting], L, cfg.bin_m)
        dev = float(d_meas[cutting].max()) if cutting.any() else float("inf")
        ctx.measure(coverage=cov, max_deviation_m=dev, mean_force_n=float(f_meas[cutting].mean()) if cutting.any()
                    else 0.0, band_fraction=float(np.mean((f_meas >= spec.force_band_n[0])
                                                          & (f_meas <= spec.force_band_n[1]))))
        ctx.outcome.final_position_error_m = dev
        if cov < cfg.min_coverage:
            raise SkillFailure("cut_incomplete", f"the force showed a cut along {100 * cov:.1f} % of the path")
        if dev > spec.tolerance_m:
            raise SkillFailure("path_deviation", f"the blade left the path by {1000 * dev:.2f} mm "
                               f"(±{1000 * spec.tolerance_m:.1f} mm allowed)")
        go_home(ctx, guard)

    def _follow(self, ctx: Context, cfg: CutConfig, p0: FloatArray, p1: FloatArray,
                guard: Any) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Run the chapter-4 force-band controller along ``p0 → p1``; returns the measured arc positions, distances
        from the believed path and pressing forces, one per control period."""
        cell, arm = ctx.cell, ctx.arm
        spec = arm.tool.spec
        lo, hi = spec.force_band_n
        ctrl = ForceBandController(f_low=lo, f_high=hi, z_speed=cfg.z_speed_m_s, speed=spec.speed_m_s,
                                   xy_gain=cfg.xy_gain)
        env = CellPathEnv(cell, arm, p0, p1, cfg.ts_s, cfg.v_limit_m_s)
        stiff = arm.cart.stiffness.copy()
        R = arm.mj.wMt()[:3, :3]
        arm.cart.stiffness = np.array([cfg.cut_stiffness_xy_n_m, cfg.cut_stiffness_xy_n_m, cfg.cut_stiffness_z_n_m]
                                      + list(stiff[3:]))
        T = np.eye(4)
        T[:3, :3] = R
        T[:3, 3] = np.array([p0[0], p0[1], arm.mj.wMt()[2, 3]])
        set_cartesian(arm, T)
        cell.settle(0.2)
        env.update()
        n_sub = max(1, int(round(cfg.ts_s / cell.dt)))
        L = float(np.linalg.norm(p1 - p0))
        max_periods = int((L / spec.speed_m_s + 5.0) / cfg.ts_s)
        arm.tool.switch(True)
        pos, force = [], []
        try:
            # plunge: the motor running, press down at the path start until the force is inside the band
            for _ in range(int(2.0 / cfg.ts_s)):
                f = -float(env._wrench_tool()[2])
                if f >= lo:
                    break
                T[2, 3] -= cfg.z_speed_m_s * cfg.ts_s
                set_cartesian(arm, T)
                cell.step(n_sub)
                env.update()
                why = guard(cell)
                if why:
                    raise guard_failure(why, f"{why} while plunging")
            else:
                raise SkillFailure("contact_not_found", f"the blade did not reach {lo:.0f} N at the path start")
            ctrl.reset(env)
            for _ in range(max_periods):
                a = ctrl.act(env)
                T = np.eye(4)
                T[:3, :3] = R
                T[:3, 3] = env.p + np.asarray(a) * cfg.v_limit_m_s * cfg.ts_s
                set_cartesian(arm, T)
                cell.step(n_sub)
                env._t += 1
                env.update()
                why = guard(cell)
                if why:
                    raise guard_failure(why, f"{why} while cutting")
                pos.append(env.p.copy())
                force.append(-float(env._wrench_tool()[2]))
                ctx.check_time()
                done = ctrl.ref.arc(env) >= env._hlen and float(np.linalg.norm((env.p - p1)[:2])) < 0.0005
                if done:
                    break
        finally:
            arm.tool.switch(False)
            arm.cart.stiffness = stiff
            set_cartesian(arm, arm.mj.wMt())
        P = np.array(pos)
        s, d = path_deviation(P, p0, p1)
        return s, d, np.array(force)
