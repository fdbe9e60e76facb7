r"""A simulated human operator: a documented model of a person driving a master device toward a task goal.

The model is built from textbook human-motor-control regularities, not fitted to the thesis' Table 5.4:

* **Perception.** The operator judges the tool's pose relative to the goal from the cell's two fixed camera
  views: each look returns the true error plus Gaussian noise (``visual_sigma_m``, ``visual_sigma_rad``); a new
  look takes ``reaction_s`` (visual reaction time, ≈ 0.2–0.3 s).
* **Aimed movements (speed–accuracy trade-off).** Each correction is one submovement of minimum-jerk profile
  whose duration follows Fitts' law, ``MT = a + b log₂(2D/W + 1)``, with ``D`` the perceived distance and ``W``
  twice the tolerance the phase needs; its endpoint scatters with a standard deviation proportional to the
  distance (``endpoint_cv · D``, Schmidt's law of aimed movements) around a point ``undershoot · D`` short of the
  goal: people's primary submovements fall short of a target rather than past it, since an overshoot costs a
  reversal (the undershoot bias of aiming studies, a few per cent of the amplitude). Coarse → fine emerges: large
  fast moves, then small slow ones until the perceived error is within tolerance.
* **Tremor.** Physiological tremor at the hand: a sinusoid of ``tremor_hz`` (8–12 Hz band) and amplitude
  ``tremor_m`` plus white jitter, scaled into the slave by the mapping's position scale.
* **Clutching.** A stroke that would leave the stylus' workspace is cut at its edge: the operator releases the
  clutch, re-centres the stylus (``recentre_s``) and continues.
* **Force.** Pressing, the operator regulates the force they *feel*: through the haptic device the feedback is
  scaled by ``G`` and clipped at the device's maximum, so they aim at ``G · F*``; the leader arm feels 1:1. Force
  perception follows Weber's law (``force_weber`` of the felt force, at least ``force_jnd_n``); the hand
  pushes at up to ``press_speed_m_s`` (slave side), proportionally to the relative felt-force error.
* **Hand on a leader arm.** A hand guiding the leader is a spring–damper on its flange (``hand_stiffness_n_m``,
  ``hand_rot_stiffness``; ``hand_damping``, ``hand_rot_damping`` — a human arm's stiffness is a few hundred N/m
  and its damping a few tens of N·s/m), pulling it toward where the hand means to be; the leader's damping and
  the feedback resist.

Stages (built by :mod:`visuomotor.teleop.tasks`): :class:`Reach` a pose within tolerances, :class:`Press` along
an axis with a target force until a condition holds (with the tool button held or not), :class:`Trace` (follow a
marked straight path pressing on the surface, a cutter running: the feed speed scatters per trial by
``endpoint_cv``, the sideways error is corrected at each look, the force regulated as in a press), :class:`Button`
(press or release a button, then wait), each labelled with its phase (coarse, fine, action, place).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field

from visuomotor.spatial import rotation_from_thetau, thetau_from_rotation
from visuomotor.teleop.devices import HapticDevice, LeaderArm
from visuomotor.teleop.mappings import CartesianDeltaMapper

FloatArray = NDArray[np.float64]
PHASE_ID = {"coarse": 0, "fine": 1, "action": 2, "place": 3}


class OperatorModel(BaseModel):
    """Parameters of the simulated person (see the module docstring for where each comes from)."""

    model_config = ConfigDict(extra="forbid")
    reaction_s: float = Field(0.25, ge=0, le=2)
    fitts_a_s: float = Field(0.15, ge=0, le=2)
    fitts_b_s: float = Field(0.12, ge=0.01, le=1)  # s per bit
    endpoint_cv: float = Field(0.06, ge=0, le=0.5)
    undershoot: float = Field(0.04, ge=0, le=0.3)  # mean shortfall of a submovement, fraction of its distance
    visual_sigma_m: float = Field(0.0008, ge=0, le=0.05)
    visual_sigma_rad: float = Field(0.012, ge=0, le=0.5)
    tremor_m: float = Field(0.0002, ge=0, le=0.005)
    tremor_hz: float = Field(9.0, gt=0, le=20)
    recentre_s: float = Field(0.6, ge=0, le=5)
    force_weber: float = Field(0.1, ge=0, le=1)
    force_jnd_n: float = Field(0.05, ge=0, le=2)
    press_speed_m_s: float = Field(0.004, gt=0, le=0.1)  # (slave) pressing speed at a 100 % felt-force error
    hand_stiffness_n_m: float = Field(400.0, gt=0, le=5000)
    hand_rot_stiffness: float = Field(6.0, gt=0, le=200)  # N·m/rad
    hand_damping: float = Field(20.0, ge=0, le=500)  # N·s/m: the arm holding the leader (ζ ≈ 0.3 with ~2 kg)
    hand_rot_damping: float = Field(0.3, ge=0, le=20)  # N·m·s/rad
    max_hand_force_n: float = Field(60.0, gt=0, le=300)
    max_hand_speed_m_s: float = Field(0.25, gt=0, le=3)  # peak hand speed guiding an arm (or the slave's, scaled)


@dataclass
class Reach:
    """Bring the TCP to ``goal`` (4×4, world) within ``tol_m`` / ``tol_rad`` (as the operator perceives it);
    ``goal`` may be a function of the TCP pose when the stage starts (a move relative to where the tool is)."""

    goal: FloatArray | Callable[[FloatArray], FloatArray]
    tol_m: float
    tol_rad: float
    phase: str = "coarse"
    tool: bool = False  # keep the tool button held meanwhile (a closed gripper, the vacuum on)
    max_s: float = 60.0


@dataclass
class Press:
    """Push along ``axis`` (world, unit) at ``force_n`` (slave side) until ``until()`` holds, with the tool
    button held while ``tool``; fails the stage after ``max_s``. ``follow``: keep pressing after ``until`` for
    ``follow_s`` s."""

    axis: FloatArray
    force_n: float
    until: Callable[[], bool]
    tool: bool = False
    phase: str = "action"
    max_s: float = 30.0
    tool_after_s: float = 0.0  # press the tool button only once the felt force is reached and held this long
    goal: FloatArray | None = None  # a pose whose position across the axis the operator keeps correcting toward
    retry_s: float = 0.0  # with the tool on this long and ``until`` still false: tool off, press again (0: never)
    max_force_n: float = 16.0  # the hardest a retry presses (slave side)


@dataclass
class Trace:
    """Follow the straight path ``start → end`` (world points on a surface) pressing along ``axis`` at ``force_n``
    (slave side) with the tool button held (a cutter running): first press at the start until the felt force is
    reached, then advance along the path at ``speed_m_s`` while regulating the felt force and correcting the
    sideways error seen at every look; done when the operator sees the tool at the path's end."""

    start: FloatArray
    end: FloatArray
    force_n: float
    speed_m_s: float
    axis: FloatArray = field(default_factory=lambda: np.array([0.0, 0.0, -1.0]))
    tool: bool = True
    phase: str = "action"
    max_s: float = 120.0
    plunge_max_s: float = 15.0
    stop_m: float = 0.001  # the operator stops once they see the tool this close to the end (or past it)


@dataclass
class Button:
    """Set the ``tool`` button to ``on``, then wait ``wait_s`` (or until ``until()``)."""

    on: bool
    wait_s: float = 0.5
    phase: str = "action"
    until: Callable[[], bool] | None = None


Stage = Reach | Press | Trace | Button


class StageFailed(Exception):
    def __init__(self, reason: str, message: str) -> None:
        super().__init__(f"{reason}: {message}")
        self.reason, self.message = reason, message


def min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


@dataclass
class SimulatedOperator:
    """The person of the module docstring, driving ``session``'s device (haptic stylus or leader arm)."""

    model: OperatorModel = field(default_factory=OperatorModel)
    seed: int = 0
    phase_time_s: dict[str, float] = field(default_factory=lambda: {k: 0.0 for k in PHASE_ID})
    clutches: int = 0
    submovements: int = 0

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self._tremor_phase = self.rng.uniform(0, 2 * math.pi, 3)
        self._tool = False
        self._hand: FloatArray | None = None  # where the hand means to be (device frame for a stylus, world for a
        # leader's flange)

    # -------------------------------------------------------------------------------------------- running
    def run(self, session: Any, stages: list[Stage], deadline_s: float) -> None:
        """Execute the stages in order; raises :class:`StageFailed` (the session's failure, a timeout, a stage
        that did not reach its goal)."""
        self.session = session
        self.deadline = session.cell.t + deadline_s
        dev = session.device
        if isinstance(dev, HapticDevice):
            dev.hand_pose = np.eye(4)
            dev.hand_pose[:3, 3] = dev.centre_m
            self._hand = dev.hand_pose.copy()
            dev.buttons = {"clutch": False, "tool": False}
        elif isinstance(dev, LeaderArm):
            self._hand = dev.tcp()[0]
        else:
            raise StageFailed("device", f"the simulated operator drives a haptic stylus or a leader arm, not a "
                              f"{dev.name}")
        for st in stages:
            session.phase = PHASE_ID.get(st.phase, -1)
            t0 = session.cell.t
            if isinstance(st, Reach):
                self._reach(st)
            elif isinstance(st, Press):
                self._press(st)
            elif isinstance(st, Trace):
                self._trace(st)
            else:
                self._button(st)
            self.phase_time_s[st.phase] = self.phase_time_s.get(st.phase, 0.0) + session.cell.t - t0

    # ---------------------------------------------------------------------------------------------- ticks
    def _tick(self) -> None:
        """One control tick: the hand (plus tremor) moves the device."""
        s = self.session
        dev = s.device
        tr = self._tremor()
        if isinstance(dev, HapticDevice):
            T = np.array(self._hand, dtype=float)
            T[:3, 3] = T[:3, 3] + tr
            dev.hand_pose = T
        else:
            self._guide_leader(dev, tr)
        dev.buttons["tool"] = self._tool
        s.tick()
        if s.failure is not None:
            raise StageFailed(s.failure, s.failure_message)
        if s.cell.t > self.deadline:
            raise StageFailed("timeout", "the operator ran out of time")

    def _wait(self, seconds: float) -> None:
        n = max(1, int(round(seconds / self.session.dt)))
        for _ in range(n):
            self._tick()

    def _tremor(self) -> FloatArray:
        m = self.model
        t = self.session.cell.t
        return (m.tremor_m * np.sin(2 * math.pi * m.tremor_hz * t + self._tremor_phase)
                + self.rng.normal(0.0, 0.3 * m.tremor_m, 3))

    def _guide_leader(self, dev: LeaderArm, tremor: FloatArray) -> None:
        """Hold the leader's flange where the hand means to be (the session integrates the hand's spring–damper
        at the physics rate)."""
        m = self.model
        H = np.array(self._hand, dtype=float)
        H[:3, 3] = H[:3, 3] + tremor
        dev.hand_pose = H
        dev.hand_gains = (m.hand_stiffness_n_m, m.hand_rot_stiffness, m.hand_damping, m.hand_rot_damping,
                          m.max_hand_force_n)

    # --------------------------------------------------------------------------------------------- stages
    def _perceived_error(self, goal: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(position error m, rotation error θu rad) goal ⊖ TCP, as the operator sees them (world axes)."""
        m = self.model
        T = self.session.tcp()
        dp = goal[:3, 3] - T[:3, 3] + self.rng.normal(0.0, m.visual_sigma_m, 3)
        dr = thetau_from_rotation(goal[:3, :3] @ T[:3, :3].T) + self.rng.normal(0.0, m.visual_sigma_rad, 3)
        return dp, dr

    def _reach(self, st: Reach) -> None:
        m = self.model
        self._tool = st.tool
        if callable(st.goal):
            st = Reach(st.goal(self.session.tcp()), st.tol_m, st.tol_rad, st.phase, st.tool, st.max_s)
        t_end = self.session.cell.t + st.max_s
        while True:
            dp, dr = self._perceived_error(st.goal)
            if np.linalg.norm(dp) <= st.tol_m and np.linalg.norm(dr) <= st.tol_rad:
                return
            if self.session.cell.t > t_end:
                raise StageFailed("misaligned", f"{st.phase} reach not within {1000 * st.tol_m:.1f} mm / "
                                  f"{math.degrees(st.tol_rad):.1f}° after {st.max_s:.0f} s")
            D = float(np.linalg.norm(dp))
            A = float(np.linalg.norm(dr))
            bits = max(math.log2(2 * D / (2 * st.tol_m) + 1), math.log2(2 * A / (2 * st.tol_rad) + 1))
            mt = max(m.fitts_a_s + m.fitts_b_s * bits, 1.875 * D / m.max_hand_speed_m_s)  # min-jerk peak = 1.875 D/MT
            aim_p = (1.0 - m.undershoot) * dp + self.rng.normal(0.0, m.endpoint_cv * D / math.sqrt(3), 3)
            aim_r = (1.0 - m.undershoot) * dr + self.rng.normal(0.0, m.endpoint_cv * A / math.sqrt(3), 3)
            self.submovements += 1
            self._move(aim_p, aim_r, mt)
            self._wait(m.reaction_s)

    def _move(self, dp_w: FloatArray, dr_w: FloatArray, duration: float) -> None:
        """One minimum-jerk submovement that displaces the slave by ``dp_w`` / rotates it by ``dr_w`` (world)."""
        s = self.session
        dev = s.device
        if isinstance(dev, LeaderArm):
            # identical arms in the same base: the hand aims at where the slave should be (the slave's pose plus the
            # seen error), not at the leader's pose plus it — the follower lags a moving leader
            H0 = s.tcp()
            n = max(1, int(round(duration / s.dt)))
            for k in range(1, n + 1):
                a = min_jerk(k / n)
                H = H0.copy()
                H[:3, 3] = H0[:3, 3] + a * dp_w
                H[:3, :3] = rotation_from_thetau(a * dr_w) @ H0[:3, :3]
                self._hand = H
                self._tick()
            return
        mp: CartesianDeltaMapper = s.mapping
        remaining_p, remaining_r = np.array(dp_w, dtype=float), np.array(dr_w, dtype=float)
        for _ in range(20):
            if not dev.buttons.get("clutch"):
                dev.buttons["clutch"] = True
                self._tick()
            H0 = np.array(self._hand, dtype=float)
            d_dev = mp.master_delta_for(remaining_p)
            r_dev = mp.R_sm.T @ remaining_r / max(mp.rot_scale, 1e-9)
            # how much of the stroke fits in the workspace (a margin of 5 mm from the walls)
            frac = 1.0
            end = H0[:3, 3] + d_dev
            if not dev.inside(end, 0.005):
                c, h = np.asarray(dev.centre_m), 0.5 * np.asarray(dev.workspace_m) - 0.005
                for i in range(3):
                    if abs(d_dev[i]) > 1e-12:
                        lim = (c[i] + math.copysign(h[i], d_dev[i]) - H0[i, 3]) / d_dev[i]
                        frac = min(frac, max(lim, 0.0))
            n = max(1, int(round(duration * max(frac, 0.2) / s.dt)))
            for k in range(1, n + 1):
                a = min_jerk(k / n) * frac
                H = H0.copy()
                H[:3, 3] = H0[:3, 3] + a * d_dev
                H[:3, :3] = rotation_from_thetau(a * r_dev) @ H0[:3, :3]
                self._hand = H
                self._tick()
            remaining_p, remaining_r = remaining_p * (1 - frac), remaining_r * (1 - frac)
            if frac >= 1.0 - 1e-9:
                return
            self._clutch_recentre()

    def _clutch_recentre(self) -> None:
        """Release the clutch, bring the stylus back to the workspace centre, close the clutch."""
        s = self.session
        dev: HapticDevice = s.device
        self.clutches += 1
        dev.buttons["clutch"] = False
        self._tick()
        H0 = np.array(self._hand, dtype=float)
        c = np.asarray(dev.centre_m)
        n = max(1, int(round(self.model.recentre_s / s.dt)))
        for k in range(1, n + 1):
            H = H0.copy()
            H[:3, 3] = H0[:3, 3] + min_jerk(k / n) * (c - H0[:3, 3])
            self._hand = H
            self._tick()
        dev.buttons["clutch"] = True
        self._tick()

    def _felt(self, axis_w: FloatArray) -> float:
        """The force the operator feels pushing back along ``-axis`` (slave units for a leader; device units for a
        stylus), with Weber's-law noise."""
        s = self.session
        m = self.model
        if isinstance(s.device, HapticDevice):
            f = float(-(s.mapping.R_sm @ s.felt_n) @ axis_w)
        else:
            f = float(-np.asarray(s.felt_n) @ axis_w)
        sigma = max(m.force_weber * abs(f), m.force_jnd_n)
        return f + float(self.rng.normal(0.0, sigma))

    def _press(self, st: Press) -> None:
        s = self.session
        m = self.model
        axis = np.asarray(st.axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
        haptic = isinstance(s.device, HapticDevice)
        target = self._felt_target(st.force_n)
        if haptic and not s.device.buttons.get("clutch"):
            s.device.buttons["clutch"] = True
        t0 = s.cell.t
        reached_at: float | None = None
        felt_f = 0.0
        P = np.outer(axis, axis)
        lat_rate = np.zeros(3)  # the hand's sideways correction speed (slave axes, m/s) from the last look
        next_look = t0
        self._tool = st.tool and st.tool_after_s <= 0
        tool_on_at = t0
        while not st.until():
            if s.cell.t - t0 > st.max_s:
                raise StageFailed("misaligned" if st.tool else "contact_not_found",
                                  f"{st.phase}: the press did not succeed within {st.max_s:.0f} s")
            if st.goal is not None and s.cell.t >= next_look:
                dp, _ = self._perceived_error(st.goal)
                lat = (np.eye(3) - P) @ dp
                lat_rate = lat / max(2 * m.reaction_s, 0.2)  # corrected over the next two reaction times
                next_look = s.cell.t + m.reaction_s
            felt_f = 0.8 * felt_f + 0.2 * self._felt(axis)
            err = target - felt_f
            if reached_at is None and abs(err) < 0.15 * target:
                reached_at = s.cell.t
            if st.tool and reached_at is not None and s.cell.t - reached_at >= st.tool_after_s:
                if not self._tool:
                    tool_on_at = s.cell.t
                self._tool = True
                if st.retry_s > 0 and s.cell.t - tool_on_at > st.retry_s:
                    # it did not take: ease off and let go, square the tool up again (as seen), press harder (up to
                    # the cap)
                    self._relax()
                    self._tool, reached_at = False, None
                    target = min(1.4 * target, st.max_force_n * (float(s.mapping.force_gain) if haptic else 1.0))
                    if st.goal is not None:
                        self._square_up(st.goal)
            # the hand advances along the axis at a speed set by the felt-force error (a person presses slowly and
            # harder while the push feels too light) and keeps correcting the sideways position it sees
            v = float(np.clip(m.press_speed_m_s * err / max(target, 1e-6), -m.press_speed_m_s, m.press_speed_m_s))
            self._advance(axis * v + lat_rate)
        self._tool = st.tool
        self._relax()

    def _advance(self, v_w: FloatArray) -> None:
        """One tick of the hand moving the slave at ``v_w`` (m/s, world): a stylus stroke (re-centred by a clutch
        at the workspace's edge), or the hand spring pulling the leader."""
        s = self.session
        H = np.array(self._hand, dtype=float)
        if isinstance(s.device, HapticDevice):
            dev: HapticDevice = s.device
            H[:3, 3] = dev.clip(H[:3, 3] + s.mapping.master_delta_for(v_w * s.dt))
            self._hand = H
            if not dev.inside(H[:3, 3], 0.002):
                self._clutch_recentre()
        else:
            H[:3, 3] = H[:3, 3] + v_w * s.dt
            self._hand = H
        self._tick()

    def _felt_target(self, force_n: float) -> float:
        """The felt force that stands for ``force_n`` on the slave: through a stylus ``G · F`` (clipped below the
        device's maximum), through a leader arm ``F``."""
        s = self.session
        if isinstance(s.device, HapticDevice):
            return min(force_n * float(s.mapping.force_gain), 0.9 * s.device.max_force_n)
        return force_n

    def _trace(self, st: Trace) -> None:
        s = self.session
        m = self.model
        axis = np.asarray(st.axis, dtype=float)
        axis = axis / np.linalg.norm(axis)
        p0, p1 = np.asarray(st.start, dtype=float), np.asarray(st.end, dtype=float)
        L = float(np.linalg.norm(p1 - p0))
        u = (p1 - p0) / L
        target = self._felt_target(st.force_n)
        if isinstance(s.device, HapticDevice) and not s.device.buttons.get("clutch"):
            s.device.buttons["clutch"] = True
        self._tool = st.tool
        t0 = s.cell.t
        felt_f, reached, along = 0.0, False, 0.0
        P_ax = np.outer(axis, axis)
        lat_rate = np.zeros(3)
        next_look = t0
        feed = st.speed_m_s * float(np.clip(1.0 + self.rng.normal(0.0, m.endpoint_cv), 0.5, 1.5))
        while True:
            if s.cell.t - t0 > st.max_s:
                raise StageFailed("timeout", f"{st.phase}: the path was not followed to its end in {st.max_s:.0f} s")
            felt_f = 0.8 * felt_f + 0.2 * self._felt(axis)
            err = target - felt_f
            if not reached:
                if abs(err) < 0.15 * target:
                    reached = True
                elif s.cell.t - t0 > st.plunge_max_s:
                    raise StageFailed("contact_not_found", f"{st.phase}: the pressing force was not reached at the "
                                      "path's start")
            if s.cell.t >= next_look:  # a look: where the tool is against the marked line
                p = s.tcp()[:3, 3] + self.rng.normal(0.0, m.visual_sigma_m, 3)
                arc = float((p - p0) @ u)
                remaining = L - arc
                if reached and remaining <= st.stop_m:
                    break
                near = p0 + min(max(arc, 0.0), L) * u
                lat = (np.eye(3) - P_ax - np.outer(u, u)) @ (near - p)
                lat_rate = lat / max(2 * m.reaction_s, 0.2)
                # nearing the mark the feed slows so as to arrive over the next two looks (no overshoot)
                along = min(feed, max(remaining, 0.0) / max(2 * m.reaction_s, 0.2))
                next_look = s.cell.t + m.reaction_s
            v = float(np.clip(m.press_speed_m_s * err / max(target, 1e-6), -m.press_speed_m_s, m.press_speed_m_s))
            self._advance(axis * v + u * (along if reached else 0.0) + lat_rate)
        self._relax()

    def _square_up(self, goal: FloatArray) -> None:
        """Turn the hand by the orientation error the operator sees (the tool's tilt against the face)."""
        s = self.session
        _, dr = self._perceived_error(goal)
        H = np.array(self._hand, dtype=float)
        if isinstance(s.device, HapticDevice):
            r_dev = s.mapping.R_sm.T @ dr / max(s.mapping.rot_scale, 1e-9)
            H[:3, :3] = rotation_from_thetau(r_dev) @ H[:3, :3]
        else:
            H[:3, :3] = rotation_from_thetau(dr) @ H[:3, :3]
        self._hand = H

    def _relax(self) -> None:
        """Stop pushing: the hand comes back to where the tool is (a person eases off the moment a bolt comes free
        or a grasp takes; a hand left pressing would drive the tool on into the part)."""
        s = self.session
        H = np.array(self._hand, dtype=float)
        if isinstance(s.device, HapticDevice):
            H[:3, 3] = s.device.clip(H[:3, 3] + s.mapping.master_delta_for(s.tcp()[:3, 3] - s.arm.wMt_ref[:3, 3]))
        else:
            H[:3, 3] = s.device.tcp()[0][:3, 3]
        self._hand = H
        self._tick()

    def _button(self, st: Button) -> None:
        self._tool = st.on
        n = max(1, int(round(st.wait_s / self.session.dt)))
        for _ in range(n):
            self._tick()
            if st.until is not None and st.until():
                return
        if st.until is not None and not st.until():
            raise StageFailed("action_failed", f"{st.phase}: the tool did not do what was expected")
