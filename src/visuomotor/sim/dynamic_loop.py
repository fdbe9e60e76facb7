r"""Closed-loop visual servoing with the camera arm in MuJoCo dynamics (``visuomotor servo --backend mujoco``).

The kinematic loop (:mod:`visuomotor.sim.loop`) integrates the commanded joint velocities perfectly. Here the
camera arm is a torque-driven MuJoCo model (link inertias of :func:`~visuomotor.robots.dynamics.link_inertias`,
rotor armature and viscous friction of :mod:`visuomotor.sim.mjarm`, one motor per joint limited to ``τ_max``)
and the same visual controller drives it through a joint-impedance controller. Control period ``k`` (time
``t_k = k·dt``), with ``n = ⌈dt / physics_dt⌉`` physics steps of ``h = dt / n`` (implicitfast) per period:

1. **true state** — joints ``q(t_k)`` of the simulated arm, ``wMc = fk(q)·eMc``, target ``wMo(t_k)``,
   ``cMo = (wMc)⁻¹·wMo``; crash (a point closer than 1 cm) and divergence end the run as in the kinematic loop;
2. **measurement** — the tag corners detected (AprilTag 36h11) in the rendered 640×480 eye-in-hand frame
   (``dynamics.detection = rendered``, the scene of :func:`~visuomotor.sim.mujoco_scene.build_two_arm_scene` posed
   at the simulated ``q``) or the true corners projected by the true camera (``projected``), plus the scenario's
   Gaussian pixel noise;
3. **latency** — the controller acts on the measurement of period ``k − L`` (``L = dynamics.latency_frames``; 0 =
   the current frame). For ``k < L`` nothing has arrived yet: the twist is zero and the arm holds its reference
   (``q̇_c = 0``). The stop rule ``Σ(s − s*)² < threshold`` is checked on that (delayed) measurement, as the
   controller knows nothing newer; the recorded error ``rec_e[k]`` is the one of the current frame;
4. **law** — :meth:`Simulation._law_twist`: the kinematic loop's pose estimation, goal guard, gain, continuous
   start (time counted from the first command) and saturation give the camera twist ``v``;
   :class:`~visuomotor.kinematics.eye_in_hand.EyeInHandController` maps it to ``q̇_c`` at the simulated ``q(t_k)``
   (DLS, manipulability null space, velocity and position limits);
5. **tracking** — during the period, at every physics step ``j``:

   .. math::
       q_r ← \operatorname{clip}(q_r + \dot q_c\,h,\; q_{min} + m,\; q_{max} - m),\qquad
       τ = K (q_r - q) + D (\dot q_c - \dot q) + b(q, \dot q) + τ_{guard},

   :class:`~visuomotor.sim.mjarm.JointImpedance` (``K`` scaled by ``dynamics.joint_stiffness_scale``) with the
   gravity/Coriolis bias ``b`` of the current state (``mj_step1`` → torque → ``mj_step2``), clipped to ``±τ_max``
   by :meth:`~visuomotor.sim.mjarm.MjArm.apply`, whose limit monitor counts torque saturation, joint-range and
   joint-speed violations (physics steps).

The reference starts at ``q0`` and integrates only the commands (it is not reset to the measured ``q``), so a
steady tracking lag is corrected by the visual loop rather than hidden. The marker arm of the rendered scene is
posed kinematically (its dynamics do not matter). Results are a :class:`DynamicRunResult` (a
:class:`~visuomotor.sim.result.RunResult`, same ``run.json`` schema) whose summary adds ``backend``,
``latency_frames``, ``physics_dt`` (the step used), ``detection``, the limit-monitor counts and the real-time
factor ``sim time / wall time`` of the whole run (rendering and detection included).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from visuomotor.robots.serial import SerialChain, manipulability_from_jacobian
from visuomotor.sim.faults import LOST_STATUS
from visuomotor.sim.loop import _ZERO_TWIST, MIN_DEPTH, Simulation, _overlay, _write_gif
from visuomotor.sim.metrics import summarize
from visuomotor.sim.result import RunResult
from visuomotor.sim.scenario import DynamicsConfig, Scenario, ScenarioError
from visuomotor.spatial import inverse

FloatArray = NDArray[np.float64]


def physics_substeps(dt: float, physics_dt: float) -> tuple[int, float]:
    """``(n, h)``: ``n = ⌈dt / physics_dt⌉`` physics steps of ``h = dt / n ≤ physics_dt`` per control period."""
    n = max(1, math.ceil(dt / physics_dt - 1e-9))
    return n, dt / n


def arm_model_xml(robot: SerialChain, name: str, timestep: float, prefix: str = "cam_") -> str:
    """MJCF of ``robot`` alone in dynamics: link inertias, armature, joint damping, torque motors (contacts off)."""
    from visuomotor.robots.dynamics import link_inertias
    from visuomotor.sim.mjarm import ARMATURE, JOINT_DAMPING, actuators_mjcf
    from visuomotor.sim.mujoco_scene import chain_mjcf

    body = chain_mjcf(robot, prefix, robot.base, "", inertias=link_inertias(name, robot),
                      armature=ARMATURE[name], damping=JOINT_DAMPING[name])
    return (f'<mujoco model="visuomotor_dynamic_{name}"><compiler angle="radian"/>'
            f'<option timestep="{timestep:.12g}" integrator="implicitfast"><flag contact="disable"/></option>'
            f"<worldbody>{body}</worldbody><actuator>{actuators_mjcf(robot, prefix)}</actuator></mujoco>")


@dataclass
class DynamicRunResult(RunResult):
    """A :class:`RunResult` with the dynamics records (``to_dict`` keeps the ``run.json`` schema)."""

    q_ref: FloatArray | None = None  # (T, n) joint reference at t_k
    qd_measured: FloatArray | None = None  # (T, n) simulated joint velocities at t_k
    tau: FloatArray | None = None  # (T, n) torque applied in the last physics step of period k (after clipping)


class DynamicSimulation(Simulation):
    """One scenario with the camera arm in MuJoCo dynamics; :meth:`run` is deterministic per seed.

    ``latency_frames`` overrides ``scenario.dynamics.latency_frames`` (same range, 0–10). Raises
    :class:`ScenarioError` when the scenario cannot run on this backend (no robot; rendered detection without an
    AprilTag target, with a trajectory target or with lens distortion).
    """

    def __init__(self, scenario: Scenario, latency_frames: int | None = None) -> None:
        dyn = scenario.dynamics if scenario.dynamics is not None else DynamicsConfig()
        if latency_frames is not None:
            if isinstance(latency_frames, bool) or not isinstance(latency_frames, (int, np.integer)) \
                    or not 0 <= int(latency_frames) <= 10:
                raise ScenarioError(
                    f"dynamics.latency_frames must be an integer within [0, 10], got {latency_frames!r}")
            dyn = dyn.model_copy(update={"latency_frames": int(latency_frames)})
        _check_backend(scenario, dyn)
        self.dyn = dyn
        super().__init__(scenario)
        assert self.robot is not None and scenario.robot is not None
        self.scene = None
        if dyn.detection == "rendered":
            Simulation._build_scene(self)
        self.substeps, self.physics_dt = physics_substeps(scenario.dt, dyn.physics_dt)
        self._build_physics(scenario.robot.name)

    def _build_scene(self) -> None:
        """The kinematic loop's ``render.enabled`` scene is not built: ``dynamics.detection`` decides here."""

    def _build_physics(self, name: str) -> None:
        import mujoco

        from visuomotor.sim.mjarm import JointImpedance, MjArm

        robot = self.robot
        assert robot is not None
        self.model = mujoco.MjModel.from_xml_string(arm_model_xml(robot, name, self.physics_dt))
        self.data = mujoco.MjData(self.model)
        self.arm = MjArm(self.model, self.data, robot, "cam_")
        self.impedance = JointImpedance.for_robot(robot, self.dyn.joint_stiffness_scale)

    def _reset_physics(self) -> None:
        import mujoco

        mujoco.mj_resetData(self.model, self.data)
        self.arm.set_q(self.q0)
        self.arm.reset_monitor()
        mujoco.mj_forward(self.model, self.data)

    def _track(self, q_ref: FloatArray, qd_c: FloatArray, lo: FloatArray, hi: FloatArray) -> FloatArray:
        """One control period of physics: integrate the reference and track it (module docstring, step 5)."""
        import mujoco

        m, d, arm, imp, h = self.model, self.data, self.arm, self.impedance, self.physics_dt
        step = qd_c * h
        for _ in range(self.substeps):
            q_ref = np.minimum(np.maximum(q_ref + step, lo), hi)
            mujoco.mj_step1(m, d)  # positions, velocities and the bias b(q, q̇) of the current state
            arm.apply(imp.torque(arm, q_ref, qd_c))
            mujoco.mj_step2(m, d)
        return q_ref

    # ------------------------------------------------------------------------------------------ run
    def run(self) -> DynamicRunResult:
        sc, robot, arm = self.sc, self.robot, self.arm
        assert robot is not None and self.controller is not None and sc.robot is not None
        wall0 = time.perf_counter()
        self._reset_physics()
        rng = np.random.default_rng(sc.seed)
        n_pts, n = self.points.shape[0], robot.n
        T = sc.max_iterations + 1
        L = self.dyn.latency_frames
        rec_e = np.full((T, 2 * n_pts), np.nan)
        rec_esq = np.full(T, np.nan)
        rec_v = np.zeros((T, 6))
        rec_wMc = np.zeros((T, 4, 4))
        rec_cMo = np.zeros((T, 4, 4))
        rec_px = np.full((T, n_pts, 2), np.nan)
        rec_px_true = np.full((T, n_pts, 2), np.nan)
        rec_vis = np.zeros(T, dtype=bool)
        rec_time = np.full(T, np.nan)
        rec_render = np.full(T, np.nan)
        rec_detect = np.full(T, np.nan)
        rec_q, rec_qd, rec_qref = np.zeros((T, n)), np.zeros((T, n)), np.zeros((T, n))
        rec_qd_meas, rec_tau = np.zeros((T, n)), np.zeros((T, n))
        rec_w, rec_leak = np.zeros(T), np.zeros(T)
        seen: list[FloatArray | None] = []  # believed normalized features of each period's frame (None: not visible)
        video: list[Any] | None = [] if (self.scene is not None and sc.render.video) else None
        margin = sc.robot.joint_limit_margin
        lo, hi = robot.q_min + margin, robot.q_max - margin
        q_ref = self.q0.copy()
        qd_hold = np.zeros(n)
        st = self._law_state()
        faults = self.fault_injector(T)
        screen = self.measurement_screen()
        unreachable = sc.stop.check_reachable and not self.goal_reachable()
        whys: list[str | None] = []  # the screen's reason per period's frame
        lost_run = lost_total = jl_violations = clamped_steps = vel_scaled_steps = 0
        status = "max_iterations"
        thr, noise, max_d2 = sc.stop.error_sq_below, sc.noise.pixel_std, sc.max_distance**2
        k = 0
        ks = robot.kinematics(self.q0)
        for k in range(T):
            t = k * sc.dt
            # ---- true state and measurement ------------------------------------------------------------
            q = arm.q
            ks = robot.kinematics(q)
            wMc = ks.wMf @ self.eMc
            rec_q[k], rec_qref[k], rec_qd_meas[k], rec_tau[k] = q, q_ref, arm.qd, arm.last_tau
            cMo = inverse(wMc) @ self.target.wMo(t)
            rec_wMc[k], rec_cMo[k] = wMc, cMo
            uv, zmin = self.camera.project_from_pose(cMo, self.points)
            if zmin <= MIN_DEPTH:
                status = "crashed"
                break
            if cMo[0, 3] ** 2 + cMo[1, 3] ** 2 + cMo[2, 3] ** 2 > max_d2:
                status = "diverged"
                break
            rec_px_true[k] = uv
            if self.scene is not None:
                uv, frame, rec_render[k], rec_detect[k] = self._rendered_corners(q, t)
                if video is not None and k % sc.render.video_every == 0:
                    video.append(_overlay(frame, uv, st.desired_pixels, rec_px[:k]))
            if noise > 0.0:
                uv = uv + rng.normal(0.0, noise, uv.shape)
            uv, visible, why = self._receive(k, uv, faults, screen, rec_px)
            rec_vis[k] = visible
            s_now = self.believed.pixel_to_normalized(uv) if visible else None
            seen.append(s_now)
            whys.append(why)
            if s_now is not None:
                e = (s_now - st.s_star).ravel()
                rec_e[k], rec_esq[k] = e, float(e @ e)
            # ---- what the controller has: the frame of period k − L ---------------------------------------
            arrived = k >= L
            s = seen[k - L] if arrived else None
            if s is not None:
                e_d = (s - st.s_star).ravel()
                if float(e_d @ e_d) < thr and not self.target.moving:
                    status = "converged"
                    break
            if k == sc.max_iterations:
                break  # the state after max_iterations control updates is recorded; no further command
            if unreachable:
                status = "unreachable_goal"
                break
            # ---- controller ------------------------------------------------------------------------------
            t0 = time.perf_counter()
            v = _ZERO_TWIST
            if arrived:
                measured = False
                why = whys[k - L]
                if s is not None:
                    v, measured, flipped = self._law_twist(st, s, rec_cMo[k - L], t - L * sc.dt)
                    if flipped and s_now is not None:
                        e = (s_now - st.s_star).ravel()
                        rec_e[k], rec_esq[k] = e, float(e @ e)
                    if measured and not np.isfinite(v).all():  # a numerical failure, not a loss of view
                        v, measured, why = _ZERO_TWIST, False, "non_finite_twist"
                        screen.count(why)
                if measured:
                    lost_run = 0
                else:
                    lost_run += 1
                    lost_total += 1
                    if lost_run >= sc.max_lost_steps:
                        status = LOST_STATUS.get(why or "features_lost", "features_lost")
                        break
                cmd = self.controller.command(q, v, sc.dt, kinematics=ks)
                qd_c = cmd.qd if np.isfinite(cmd.qd).all() else np.zeros(n)
                rec_w[k], rec_leak[k] = cmd.manipulability, cmd.leakage
                clamped_steps += int(cmd.clamped.any())
                vel_scaled_steps += int(cmd.velocity_scale > 1.0)
            else:  # no measurement has arrived yet: hold the start
                qd_c = qd_hold
                rec_w[k] = manipulability_from_jacobian(ks.J_world)
            rec_time[k] = (time.perf_counter() - t0) * 1e6
            rec_v[k], rec_qd[k] = v, qd_c
            mon = arm.monitor
            before = mon.joint_range + mon.joint_speed
            q_ref = self._track(q_ref, qd_c, lo, hi)
            mon = arm.monitor
            jl_violations += int(mon.joint_range + mon.joint_speed > before)
        wall = time.perf_counter() - wall0
        if self.target.moving and status == "max_iterations":
            status = "tracked"
        last = k
        sl = slice(0, last + 1)
        evaluated = np.ones(last + 1, dtype=bool)
        if status in ("crashed", "diverged"):
            evaluated[last] = False  # the run ended before this record was measured
        rec_w[last] = manipulability_from_jacobian(ks.J_world)  # no command at the last record
        result = DynamicRunResult(
            scenario=sc, summary={},
            error=rec_e[sl], error_sq=rec_esq[sl], twist=rec_v[sl], wMc=rec_wMc[sl], cMo=rec_cMo[sl],
            pixels=rec_px[sl], desired_pixels=st.desired_pixels, visible=rec_vis[sl], step_time_us=rec_time[sl],
            q=rec_q[sl], qd=rec_qd[sl], manipulability=rec_w[sl], leakage=rec_leak[sl],
            true_pixels=rec_px_true[sl], goal_cdMo=st.cdMo_goal, evaluated=evaluated,
            q_ref=rec_qref[sl], qd_measured=rec_qd_meas[sl], tau=rec_tau[sl],
        )
        result.summary = summarize(
            result, self, status=status, iterations=last, lost_steps=lost_total,
            joint_limit_violations=jl_violations, clamped_steps=clamped_steps,
            velocity_scaled_steps=vel_scaled_steps, guard_flipped=st.guard_flipped,
        )
        result.summary.update(self._dynamics_summary(last, wall))
        if sc.faults is not None:
            result.summary["faults"] = {"injected": faults.seen() if faults is not None else {},
                                        "reactions": dict(screen.reactions)}
        if self.scene is not None:
            result.summary.update({
                "render_ms": float(np.nanmean(rec_render[sl])), "detect_ms": float(np.nanmean(rec_detect[sl])),
                "detection_rate": float(np.mean(np.isfinite(rec_px[sl]).all(axis=(1, 2)))),
            })
            if video:
                _write_gif(sc.render.video, video)  # type: ignore[arg-type]
        return result

    def _dynamics_summary(self, last: int, wall: float) -> dict[str, Any]:
        """Backend, timing and limit-monitor entries of the summary."""
        mon = self.arm.monitor
        sim_time = last * self.sc.dt
        return {
            "backend": "mujoco",
            "latency_frames": self.dyn.latency_frames,
            "physics_dt": self.physics_dt,
            "physics_substeps": self.substeps,
            "detection": self.dyn.detection,
            "joint_stiffness_scale": self.dyn.joint_stiffness_scale,
            "torque_saturation_steps": mon.torque_saturated,
            "joint_range_violation_steps": mon.joint_range,
            "joint_speed_violation_steps": mon.joint_speed,
            "peak_torque_ratio": mon.max_torque_ratio,
            "peak_speed_ratio": mon.max_speed_ratio,
            "limit_monitor": mon.as_dict(),
            "wall_time_s": wall,
            "real_time_factor": sim_time / wall if wall > 0 else None,
        }


def _check_backend(sc: Scenario, dyn: DynamicsConfig) -> None:
    """The scenario needs a robot; rendered detection needs an undistorted camera looking at a fixed or
    arm-held AprilTag."""
    if sc.robot is None:
        raise ScenarioError("the mujoco backend needs robot: panda | iiwa | ur10e (the camera arm simulated in "
                            "dynamics); this scenario has a free-flying camera (robot: null)")
    if sc.faults is not None and any(e.kind == "joint_stuck" for e in sc.faults.events):
        raise ScenarioError("faults.events: joint_stuck runs on the kinematic backend only (the mujoco backend's "
                            "joints are driven by torque; a failing drive is not modelled there)")
    if dyn.detection != "rendered":
        return
    hint = " (or set dynamics.detection: projected)"
    if sc.target.tag_size is None or sc.target.points is not None:
        raise ScenarioError("dynamics.detection 'rendered' needs target.tag_size (an AprilTag), not target.points"
                            + hint)
    if sc.target.motion.type == "trajectory":
        raise ScenarioError("dynamics.detection 'rendered' supports fixed targets and second_arm motion, not "
                            "trajectory" + hint)
    if sc.camera.distortion.model != "none":
        raise ScenarioError("dynamics.detection 'rendered' renders an ideal pinhole camera: camera.distortion must "
                            "be 'none'" + hint)


def simulate_dynamic(scenario: Scenario, latency_frames: int | None = None) -> DynamicRunResult:
    """Build and run a scenario on the MuJoCo backend."""
    return DynamicSimulation(scenario, latency_frames).run()
