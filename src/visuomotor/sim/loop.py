r"""Closed-loop kinematic visual-servoing simulator (deterministic, seedable, no rendering).

Each iteration ``k`` (time ``t = k·dt``):

1. the true camera pose ``wMc`` (free-flying camera state, or ``fk(q)·eMc`` on a robot) and target ``wMo(t)``
   give the true ``cMo``; the target points are projected with the **true** camera (with distortion) and
   Gaussian pixel noise is added;
2. injected faults (a ``faults:`` block, :mod:`visuomotor.sim.faults`) corrupt what the controller receives, and
   its screen rejects, holds or reorders a bad measurement; if a point is behind the camera or outside the
   image, or the measurement was rejected, the features are *lost*: the twist is zero that step
   (``max_lost_steps`` consecutive losses end the run);
3. the controller converts pixels with its **believed** camera, estimates ``cMo`` from the (believed) tag
   model by homography + Gauss–Newton (so calibration and tag-size errors become pose errors), and checks the
   stop rule ``Σ(s − s*)² < threshold`` on what it sees; the iteration count is the number of control updates
   applied before the rule first holds;
4. the law gives a camera twist (gain, continuous start, saturation); a free camera integrates it by the
   exponential map, ``wMc ← wMc·exp(v·dt)`` (ViSP ``vpSimulatorCamera``); a robot turns it into joint
   velocities (DLS, null space, velocity and position limits) and integrates ``q ← q + q̇·dt``.

The goal comes from a *teach image* (``desired.mode = "teach"``, default: the true camera at ``c*Mo`` takes the
desired image; every law derives ``s*`` and the desired pose from it with the believed calibration) or from
the *model* (``"model"``: ``s*`` is the believed model projected at ``c*Mo``, the desired pose is ``c*Mo``).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from visuomotor.camera import Distortion, PinholeCamera
from visuomotor.camera.pinhole import project_points
from visuomotor.kinematics.eye_in_hand import EyeInHandController
from visuomotor.servo import AdaptiveGain, ConstantGain, FeaturesUnavailable, Measurement, Servo, make_law
from visuomotor.robots.serial import manipulability_from_jacobian
from visuomotor.servo.guard import RZ_PI, choose_goal
from visuomotor.sim.faults import LOST_STATUS, FaultInjector, MeasurementScreen, joint_tracking_fault
from visuomotor.sim.metrics import summarize
from visuomotor.sim.result import RunResult
from visuomotor.sim.scenario import CameraConfig, Scenario
from visuomotor.sim.stall import stall_status
from visuomotor.sim.target import SecondArmTarget, TargetMotion, TrajectoryTarget
from visuomotor.spatial import exp_map, inverse, pose_from_vector
from visuomotor.vision import PoseEstimationError, estimate_pose

FloatArray = NDArray[np.float64]

#: minimum depth (m) of any target point before the run counts as a crash into the target
MIN_DEPTH = 0.01
_ZERO_TWIST = np.zeros(6)
_ZERO_TWIST.setflags(write=False)


def camera_from_config(c: CameraConfig) -> PinholeCamera:
    d = c.distortion
    return PinholeCamera(
        px=c.px, py=c.py, u0=c.u0, v0=c.v0, width=c.width, height=c.height,
        distortion=Distortion(model=d.model, kud=d.kud, kdu=d.kdu, k1=d.k1, k2=d.k2, p1=d.p1, p2=d.p2, k3=d.k3),
    )


@dataclass
class LawState:
    """What the controller carries from one control update to the next.

    The goal — believed desired features ``s*`` (N, 2), desired depths ``Z*``, estimated ``c*Mo``, the teach
    pixels and the true goal ``c*Mo`` — may be swapped once for its π twin by the symmetric-goal guard;
    ``cMo_prev`` is the last pose estimate (warm start of the next one).
    """

    s_star: FloatArray
    Z_star: FloatArray
    cdMo_est: FloatArray
    desired_pixels: FloatArray
    cdMo_goal: FloatArray
    guard_done: bool
    guard_flipped: bool = False
    cMo_prev: FloatArray | None = None


class Simulation:
    """One scenario, ready to run. Building it validates everything; :meth:`run` is deterministic per seed."""

    def __init__(self, scenario: Scenario) -> None:
        self.sc = sc = scenario
        self.camera = camera_from_config(sc.camera)
        if sc.believed_camera is not None:
            self.believed = camera_from_config(sc.believed_camera)
        elif sc.miscalibration is not None:
            self.believed = self.camera.miscalibrated(sc.miscalibration.fraction, sc.miscalibration.signs)
        else:
            self.believed = self.camera
        self.points = sc.target.model_points()
        self.points_believed = self.points * sc.depth_scale
        if sc.method == "hdvs":
            law_options: dict[str, Any] = {"interaction": sc.interaction, "solve": sc.hdvs_solve}
        elif sc.method == "hdvs_nn":
            assert sc.hdvs_nn is not None
            law_options = {"model": sc.hdvs_nn.model, "goal_tolerance": sc.hdvs_nn.goal_tolerance,
                           "zero_at_goal": sc.hdvs_nn.zero_at_goal}
        else:
            law_options = {"interaction": sc.interaction}
        law = make_law(sc.method, **law_options)
        if isinstance(sc.gain, float):
            gain: ConstantGain | AdaptiveGain = ConstantGain(sc.gain)
        else:
            gain = AdaptiveGain(sc.gain.at_zero, sc.gain.at_infinity, sc.gain.slope_at_zero)
        sat = sc.saturation
        self.servo = Servo(
            law, gain, sc.gain_norm, sc.continuous_start,
            max_linear=None if sat is None else sat.linear, max_angular=None if sat is None else sat.angular,
        )
        self.cMo0 = pose_from_vector(sc.initial.cMo)
        if sc.desired.cdMo is not None:
            self.cdMo = pose_from_vector(sc.desired.cdMo)
        else:  # teach-image pixels given: the true desired pose is what the true camera saw
            uv = np.asarray(sc.desired.features, dtype=float)
            if not self.camera.all_in_image(uv):
                raise ValueError("desired.features must lie inside the image of the true camera")
            try:
                self.cdMo = estimate_pose(self.camera.pixel_to_normalized(uv), self.points)
            except (PoseEstimationError, np.linalg.LinAlgError) as exc:
                raise ValueError(f"desired.features do not define a pose of the target: {exc}") from None
            reproj, _ = self.camera.project_from_pose(self.cdMo, self.points)
            rms = float(np.sqrt(np.mean((reproj - uv) ** 2)))
            if rms > 1.0:
                raise ValueError(
                    f"desired.features are not an image of the target model (reprojection RMS {rms:.2f} px > 1 px)"
                )
            if np.linalg.norm(self.cdMo[:3, 3]) > sc.max_distance:
                raise ValueError(
                    f"desired.features put the target {np.linalg.norm(self.cdMo[:3, 3]):.3g} m away, beyond "
                    f"max_distance = {sc.max_distance} m"
                )
        self.robot = None
        self.controller = None
        if sc.robot is not None:
            from visuomotor.robots import get_robot

            self.robot = get_robot(sc.robot.name)
            self.q0 = self.robot.validate_q(sc.robot.q0 if sc.robot.q0 is not None else self.robot.q_home, "robot.q0")
            self.robot.check_within_limits(self.q0)
            self.eMc = pose_from_vector(sc.robot.eMc)
            self.controller = EyeInHandController(
                self.robot, self.eMc, damping=sc.robot.dls.damping, damping_mode=sc.robot.dls.mode,
                null_space_gain=sc.robot.null_space.gain if sc.robot.null_space.enabled else 0.0,
                projector=sc.robot.null_space.projector, joint_limit_margin=sc.robot.joint_limit_margin,
                joint_limit_gain=sc.robot.null_space.joint_limit_gain if sc.robot.null_space.enabled else 0.0,
                joint_limit_band=sc.robot.null_space.joint_limit_band,
            )
            wMc0 = self.robot.fk(self.q0) @ self.eMc
        else:
            wMc0 = np.eye(4)
        self.wMc0 = wMc0
        uv0, zmin0 = self.camera.project_from_pose(self.cMo0, self.points)
        if zmin0 <= MIN_DEPTH:
            raise ValueError("initial.cMo puts target points behind the camera (Z ≤ 0.01 m)")
        if not self.camera.all_in_image(uv0):
            raise ValueError("initial.cMo puts target points outside the image of the true camera")
        if np.linalg.norm(self.cMo0[:3, 3]) > sc.max_distance:
            raise ValueError(f"initial.cMo is farther than max_distance = {sc.max_distance} m")
        self.target = self._make_target(wMc0 @ self.cMo0)
        self._goal()
        if hasattr(law, "check_goal"):  # learned laws: is this the goal they were trained for? (true features)
            law.check_goal(self.camera.pixel_to_normalized(self.desired_pixels))
        self.scene = None
        if sc.render.enabled:
            self._build_scene()

    def _build_scene(self) -> None:
        """MuJoCo scene of the camera arm and a marker arm holding the tag where the target is."""
        from visuomotor.robots import get_robot
        from visuomotor.sim.mujoco_scene import build_two_arm_scene, make_renderer
        from visuomotor.sim.target import TAG_ON_FLANGE

        if isinstance(self.target, SecondArmTarget):
            marker, base = self.target.robot, self.target.wMb
            self._marker_q = self.target.q
        else:
            marker = get_robot("panda")
            q_m = marker.q_home
            base = self.target.wMo(0.0) @ inverse(marker.fk(q_m) @ TAG_ON_FLANGE)
            self._marker_q = lambda t: q_m
        dr = self.sc.render.randomize
        randomization = None
        if dr is not None:
            from visuomotor.sim.mujoco_scene import SceneRandomization

            randomization = SceneRandomization(seed=self.sc.seed, lights=dr.lights, distractors=dr.distractors)
        tracked = self.sc.render.perception == "tracker"
        self.scene = build_two_arm_scene(
            self.robot, marker, self.camera, self.eMc, base, tag_size=float(self.sc.target.tag_size or 0.12),
            tag_id=self.sc.render.tag_id, pretty=self.sc.render.pretty, randomization=randomization,
            object_size=tuple(self.sc.render.object_size_m) if tracked else None,  # type: ignore[arg-type]
        )
        self.renderer = make_renderer(self.scene)
        self._tracker = None
        if tracked:
            from visuomotor.vision.model_tracker import BoxModel, EdgeTracker, TrackerConfig

            L, W, D = self.sc.render.object_size_m
            model = BoxModel(np.array([[0.0, 0.0, D / 2]]), np.eye(3)[None], np.array([[L, W, D]]))
            # the robot's camera model (believed intrinsics) is what the tracker projects with
            self._tracker = EdgeTracker(model, self.believed.K, TrackerConfig(mode=self.sc.render.tracker_mode))
            self._track_rng = np.random.default_rng([self.sc.seed, 4242])

    def _rendered_corners(self, q: FloatArray, t: float) -> tuple[FloatArray, Any, float, float]:
        """Detected tag corners (NaN when the tag is not found), the frame, render and detection times (ms)."""
        from visuomotor.sim.mujoco_scene import render
        from visuomotor.vision.apriltag import detect_tags

        t0 = time.perf_counter()
        self.scene.set_joints(q, self._marker_q(t))  # type: ignore[union-attr]
        img = render(self.scene, self.renderer)  # type: ignore[arg-type]
        t1 = time.perf_counter()
        if self._tracker is not None:
            uv = self._tracked_corners(img)
        else:
            found = [d for d in detect_tags(img) if d.tag_id == self.sc.render.tag_id]
            uv = found[0].corners if found else np.full((4, 2), np.nan)
        t2 = time.perf_counter()
        return uv, img, (t1 - t0) * 1e3, (t2 - t1) * 1e3

    def _tracked_corners(self, img: Any) -> FloatArray:
        """The box's front-face corners (pixels, believed camera) projected from the tracker's pose; NaN when the
        track is lost. (Re-)initialisation without clicks: a detection box — the face's true projected box with
        2 px of corner noise, a stand-in for a detector — and an orientation prior off by ``init_rotation_deg``,
        then the tracker's coarse-to-fine refinement."""
        from visuomotor.vision.model_tracker import init_from_box

        tr, rng = self._tracker, self._track_rng
        assert tr is not None
        ok = False
        if tr.cMo is not None and getattr(self, "_tracking", False):
            ok = tr.track(img).ok
        if not ok:
            cMo = self._cMo_true
            uv_true, _ = self.camera.project_from_pose(cMo, self.points)
            if self.camera.all_in_image(uv_true):
                box = np.r_[uv_true.min(axis=0), uv_true.max(axis=0)] + rng.normal(0.0, 2.0, 4)
                ok = init_from_box(tr, img, box, cMo[:3, :3], np.radians(self.sc.render.init_rotation_deg), rng).ok
        self._tracking = ok
        if not ok:
            return np.full((len(self.points), 2), np.nan)
        P = self.points @ tr.cMo[:3, :3].T + tr.cMo[:3, 3]
        return self.believed.normalized_to_pixel(P[:, :2] / P[:, 2:3])

    def _make_target(self, wMo0: FloatArray) -> TargetMotion:
        m = self.sc.target.motion
        if m.type == "trajectory":
            return TrajectoryTarget(wMo0, np.asarray(m.amplitude), m.frequency, np.asarray(m.phase))
        if m.type == "second_arm":
            from visuomotor.robots import get_robot

            arm = get_robot(m.robot)
            q0 = arm.validate_q(m.q0 if m.q0 is not None else arm.q_home, "target.motion.q0")
            amp = arm.validate_q(m.amplitude if m.amplitude is not None else np.full(arm.n, 0.2), "target.motion.amplitude")
            return SecondArmTarget(wMo0, arm, q0, amp, m.frequency)
        return TargetMotion(wMo0)

    def _goal(self) -> None:
        """Desired features ``s*`` (believed normalized), desired pose and depths, teach pixels."""
        uv_star, Z_true = self.camera.project(self.points @ self.cdMo[:3, :3].T + self.cdMo[:3, 3])
        if np.any(Z_true <= MIN_DEPTH):
            raise ValueError("desired.cdMo puts target points behind the camera (Z ≤ 0.01 m)")
        if not np.all(self.camera.in_image(uv_star)):
            raise ValueError("desired.cdMo puts target points outside the image of the true camera")
        self.desired_pixels = uv_star
        if self.sc.desired.mode == "teach":
            s_star = self.believed.pixel_to_normalized(uv_star)
            cdMo_est = estimate_pose(s_star, self.points_believed)
        else:
            cdMo_est = self.cdMo
            s_star, _ = project_points(cdMo_est, self.points_believed)
        self.s_star = s_star
        self.cdMo_est = cdMo_est
        self.Z_star = (self.points_believed @ cdMo_est[:3, :3].T + cdMo_est[:3, 3])[:, 2]

    # ------------------------------------------------------------------------------------------ control law
    def _law_state(self) -> LawState:
        """A fresh controller state (the goal of :meth:`_goal`, guard not yet applied); resets the servo."""
        self.servo.reset()
        return LawState(self.s_star, self.Z_star, self.cdMo_est, self.desired_pixels, self.cdMo,
                        guard_done=not self.sc.symmetric_goal_guard)

    def _law_twist(self, st: LawState, s: FloatArray, cMo: FloatArray, t: float) -> tuple[FloatArray, bool, bool]:
        """Camera twist ``v = (v, ω)`` (m/s, rad/s, camera frame) of the scenario's law from the believed normalized
        features ``s`` (N, 2): pose ``ĉMo`` by PnP on the believed model (warm-started), or the true ``cMo`` with
        its translation scaled by ``depth_scale``; depths ``Z = (ĉMo·P)_z``; the symmetric-goal guard on the first
        estimate; then the servo (gain, continuous start at time ``t``, saturation).

        Returns ``(v, measured, flipped)``: ``measured`` is False (and ``v = 0``) when pose estimation or the law
        failed; ``flipped`` is True on the update where the guard swapped the goal for its π twin (``st`` is
        updated in place).
        """
        sc = self.sc
        flipped = False
        try:
            if sc.pose_estimation == "pnp":
                cMo_est = estimate_pose(s, self.points_believed, previous=st.cMo_prev)
            else:
                cMo_est = cMo.copy()
                cMo_est[:3, 3] *= sc.depth_scale
            st.cMo_prev = cMo_est
            Z = self.points_believed @ cMo_est[2, :3] + cMo_est[2, 3]
            if not st.guard_done:
                st.cdMo_est, perm, st.guard_flipped = choose_goal(cMo_est, st.cdMo_est, self.points_believed)
                if st.guard_flipped:
                    st.s_star, st.Z_star, st.desired_pixels = st.s_star[perm], st.Z_star[perm], st.desired_pixels[perm]
                    st.cdMo_goal = st.cdMo_goal @ RZ_PI
                    flipped = True
                st.guard_done = True
            m = Measurement(s, st.s_star, Z, st.Z_star, cMo_est, st.cdMo_est, self.points_believed)
            return self.servo.compute(m, t).twist, True, flipped
        except (FeaturesUnavailable, PoseEstimationError, np.linalg.LinAlgError):
            return _ZERO_TWIST, False, flipped

    # ------------------------------------------------------------------------------------------ run
    def run(self) -> RunResult:
        sc = self.sc
        rng = np.random.default_rng(sc.seed)
        n_pts = self.points.shape[0]
        T = sc.max_iterations + 1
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
        video: list[Any] | None = [] if (self.scene is not None and sc.render.video) else None
        faults = self.fault_injector(T)
        screen = self.measurement_screen()
        stuck_run = nonfinite_commands = 0
        lost_why = "features_lost"
        robot = self.robot
        W = sc.stop.stall_window if robot is not None and not self.target.moving else 0
        unreachable = sc.stop.check_reachable and robot is not None and not self.goal_reachable()
        if robot is not None:
            rec_clamp = np.zeros(T, dtype=bool)
            rec_q = np.zeros((T, robot.n))
            rec_qd = np.zeros((T, robot.n))
            rec_w = np.zeros(T)
            rec_leak = np.zeros(T)
            q = self.q0.copy()
            qd_lim, q_lo, q_hi = robot.qd_max * (1 + 1e-9), robot.q_min - 1e-9, robot.q_max + 1e-9
        wMc = self.wMc0.copy()
        st = self._law_state()  # the guard may swap the goal for its twin
        lost_run = lost_total = jl_violations = clamped_steps = vel_scaled_steps = 0
        status = "max_iterations"
        k = 0
        thr = sc.stop.error_sq_below
        noise = sc.noise.pixel_std
        max_d2 = sc.max_distance**2
        for k in range(T):
            t = k * sc.dt
            # ---- true state and measurement ------------------------------------------------------------
            if robot is not None:
                ks = robot.kinematics(q)
                wMc = ks.wMf @ self.eMc
                rec_q[k] = q
            wMo = self.target.wMo(t)
            cMo = inverse(wMc) @ wMo
            rec_wMc[k] = wMc
            rec_cMo[k] = cMo
            uv, zmin = self.camera.project_from_pose(cMo, self.points)
            if zmin <= MIN_DEPTH:
                status = "crashed"
                break
            if cMo[0, 3] ** 2 + cMo[1, 3] ** 2 + cMo[2, 3] ** 2 > max_d2:
                status = "diverged"
                break
            rec_px_true[k] = uv
            if self.scene is not None:
                self._cMo_true = cMo
                uv, frame, rec_render[k], rec_detect[k] = self._rendered_corners(q, t)
                if video is not None and k % sc.render.video_every == 0:
                    video.append(_overlay(frame, uv, st.desired_pixels, rec_px[:k]))
            if noise > 0.0:
                uv = uv + rng.normal(0.0, noise, uv.shape)
            uv, visible, why = self._receive(k, uv, faults, screen, rec_px)
            rec_vis[k] = visible
            s = None
            if visible:
                s = self.believed.pixel_to_normalized(uv)
                e = (s - st.s_star).ravel()
                rec_e[k] = e
                rec_esq[k] = float(e @ e)
                if rec_esq[k] < thr and not self.target.moving:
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
            measured = False
            if s is not None:
                v, measured, flipped = self._law_twist(st, s, cMo, t)
                if flipped:
                    e = (s - st.s_star).ravel()
                    rec_e[k], rec_esq[k] = e, float(e @ e)
                if measured and not np.isfinite(v).all():  # a numerical failure, not a loss of view
                    v, measured, why = _ZERO_TWIST, False, "non_finite_twist"
                    screen.count(why)
            if measured:
                lost_run = 0
            else:
                lost_run += 1
                lost_total += 1
                lost_why = why or "features_lost"
                if lost_run >= sc.max_lost_steps:
                    status = LOST_STATUS.get(lost_why, "features_lost")
                    break
            if robot is not None:
                cmd = self.controller.command(q, v, sc.dt, kinematics=ks)  # type: ignore[union-attr]
                qd = cmd.qd
                if not np.isfinite(qd).all():
                    qd, nonfinite_commands = np.zeros(robot.n), nonfinite_commands + 1
                rec_qd[k] = qd
                rec_w[k] = cmd.manipulability
                rec_leak[k] = cmd.leakage
                rec_clamp[k] = cmd.clamped.any()
                clamped_steps += int(rec_clamp[k])
                vel_scaled_steps += int(cmd.velocity_scale > 1.0)
                q_cmd = q + qd * sc.dt
                if faults is not None:  # the encoders against the commanded step (joints only fail when injected)
                    q_new = faults.move_joints(k, q, q_cmd)
                    stuck_run = stuck_run + 1 if joint_tracking_fault(q_new, q_cmd, q).any() else 0
                    q_cmd = q_new
                q = q_cmd
                if (np.abs(qd) > qd_lim).any() or (q < q_lo).any() or (q > q_hi).any():
                    jl_violations += 1
                if faults is not None and stuck_run >= faults.cfg.joint_fault_steps:
                    screen.count("joint_fault")
                    status = "joint_fault"
                    rec_time[k] = (time.perf_counter() - t0) * 1e6
                    rec_v[k] = v
                    break
            else:
                wMc = wMc @ exp_map(v, sc.dt)
            rec_time[k] = (time.perf_counter() - t0) * 1e6
            rec_v[k] = v
            if W and k >= W and k % 10 == 0:
                stalled = stall_status(rec_esq[k - W:k + 1], rec_clamp[k - W + 1:k + 1], rec_w[k - W + 1:k + 1],
                                       sc.stop.singular_below, thr)
                if stalled:
                    status = stalled
                    break
        if self.target.moving and status == "max_iterations":
            status = "tracked"
        last = k
        sl = slice(0, last + 1)
        evaluated = np.ones(last + 1, dtype=bool)
        if status in ("crashed", "diverged"):
            evaluated[last] = False  # the run ended before this record was measured
        result = RunResult(
            scenario=sc, summary={},
            error=rec_e[sl], error_sq=rec_esq[sl], twist=rec_v[sl], wMc=rec_wMc[sl], cMo=rec_cMo[sl],
            pixels=rec_px[sl], desired_pixels=st.desired_pixels, visible=rec_vis[sl], step_time_us=rec_time[sl],
            true_pixels=rec_px_true[sl], goal_cdMo=st.cdMo_goal, evaluated=evaluated,
        )
        if robot is not None:
            rec_w[last] = manipulability_from_jacobian(ks.J_world)  # no command at the last record
            result.q, result.qd, result.manipulability, result.leakage = rec_q[sl], rec_qd[sl], rec_w[sl], rec_leak[sl]
        render_stats: dict[str, float] = {}
        if self.scene is not None:
            render_stats = {
                "render_ms": float(np.nanmean(rec_render[sl])), "detect_ms": float(np.nanmean(rec_detect[sl])),
                "detection_rate": float(np.mean(np.isfinite(rec_px[sl]).all(axis=(1, 2)))),
            }
            if video:
                _write_gif(sc.render.video, video)  # type: ignore[arg-type]
        result.summary = summarize(
            result, self, status=status, iterations=last, lost_steps=lost_total,
            joint_limit_violations=jl_violations, clamped_steps=clamped_steps,
            velocity_scaled_steps=vel_scaled_steps, guard_flipped=st.guard_flipped,
        )
        result.summary.update(render_stats)
        if sc.faults is not None:
            result.summary["faults"] = {"injected": faults.seen() if faults is not None else {},
                                        "reactions": dict(screen.reactions), "nonfinite_commands": nonfinite_commands}
        return result

    def _receive(self, k: int, uv: FloatArray, faults: FaultInjector | None, screen: MeasurementScreen,
                 rec_px: FloatArray) -> tuple[FloatArray, bool, str | None]:
        """What the controller gets at step ``k`` from the camera's corners ``uv``: the corners (recorded in
        ``rec_px``), whether all of them are in the image, and the screen's reason when it rejected them."""
        if faults is None:  # nothing corrupts the stream: the screen's checks would only cost time
            rec_px[k] = uv
            return uv, self.camera.all_in_image(uv), None
        got, why = screen.accept(*faults.measure(k, uv), k)
        if got is None:
            return uv, False, why
        rec_px[k] = got
        return got, self.camera.all_in_image(got), why

    def goal_reachable(self, limit_margin: float = 0.05) -> bool:
        """Whether the desired camera pose has an IK solution ``limit_margin`` rad inside the joint limits (from
        the start configuration; a free camera always reaches its goal)."""
        from visuomotor.kinematics.ik import solve_ik

        if self.robot is None:
            return True
        wMf_goal = self.target.wMo(0.0) @ inverse(self.cdMo) @ inverse(self.eMc)
        return solve_ik(self.robot, wMf_goal, self.q0, limit_margin=limit_margin).success

    def fault_injector(self, n_steps: int) -> FaultInjector | None:
        """The scenario's injected faults over ``n_steps`` steps (``None`` without a ``faults:`` block)."""
        sc = self.sc
        if sc.faults is None or not sc.faults.events:
            return None
        if self.robot is not None:
            for e in sc.faults.events:
                if e.kind == "joint_stuck" and e.joint >= self.robot.n:
                    raise ValueError(f"faults.events: joint_stuck joint must be within 0..{self.robot.n - 1} for "
                                     f"the {self.robot.name}, got {e.joint}")
        return FaultInjector(sc.faults, n_steps, sc.seed)

    def measurement_screen(self) -> MeasurementScreen:
        """The controller's measurement check (:class:`~visuomotor.sim.faults.MeasurementScreen`)."""
        cfg = self.sc.faults
        return MeasurementScreen(self.points.shape[0], **({"max_age_steps": cfg.max_age_steps} if cfg else {}))


def _overlay(frame: Any, uv: FloatArray, desired: FloatArray, history: FloatArray) -> Any:
    """The frame with the desired corners (red +), the detected ones (green o) and their image trajectories."""
    import cv2

    img = np.ascontiguousarray(frame[..., :3]).copy()
    for i in range(desired.shape[0]):
        pts = history[:, i][np.isfinite(history[:, i]).all(axis=1)].astype(np.int32)
        if len(pts) > 1:
            cv2.polylines(img, [pts.reshape(-1, 1, 2)], False, (40, 200, 40), 1)
        u, v = desired[i]
        cv2.drawMarker(img, (int(u), int(v)), (230, 30, 30), cv2.MARKER_CROSS, 12, 2)
        if np.all(np.isfinite(uv[i])):
            cv2.circle(img, (int(uv[i, 0]), int(uv[i, 1])), 5, (40, 220, 40), 2)
    return img


def _write_gif(path: str, frames: list[Any], fps: float = 10.0) -> None:
    from PIL import Image

    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    images = [Image.fromarray(f) for f in frames]
    tmp = p.with_name(p.name + ".tmp.gif")
    images[0].save(tmp, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
    tmp.replace(p)


def simulate(scenario: Scenario) -> RunResult:
    """Build and run a scenario."""
    return Simulation(scenario).run()
