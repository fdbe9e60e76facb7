r"""``visuomotor/VisualServo-v0``: eye-in-hand Panda servoing a tag by joint velocities (thesis §3.2.1).

**Dynamics.** The Panda (:func:`visuomotor.robots.panda`) carries a camera at ``eMc``; the agent commands the 7
joint velocities ``q̇ = a ⊙ q̇_scale`` with ``a ∈ [−1, 1]⁷`` (``q̇_scale = min(max_joint_velocity, q̇_max)``, so no
command exceeds the Panda's limits) and ``q ← q + q̇·Ts`` with ``Ts = 0.025 s`` (Table 3.1). A step that would
cross a position limit is clamped to it (and terminates, below). The tag's corners are projected with the
*true* camera; the controller side (observation and experts) sees them with pixel noise and through a
*believed*, miscalibrated camera.

**Observation** (``Dict``):

* ``"observation"`` (71,) — what the policy sees, each block scaled to about [−1, 1] (clipped to ±10): measured corner pixels
  ``((u − u₀)/(W/2), (v − v₀)/(H/2))`` (8), their error to the teach image in the same units (8), the estimated
  tag pose ``ᶜMₒ`` from the measured corners (translation / 0.5 m, θu / π; 6), the flange Jacobian ``ᵉJₑ`` (42)
  and the joints mapped to [−1, 1] by their limits (7);
* ``"expert_actions"`` (3, 7) — the joint velocities that IBVS, PBVS and HDVS (the servo core, with the believed
  camera, DLS and the manipulability null-space task) would command here, in the normalized action frame
  (scaled uniformly into [−1, 1] when larger, so each keeps its direction). Policies must not read it
  (:class:`visuomotor.rl.policies.ObservationOnlyExtractor`); AORLD algorithms use it for the action bounds.

**Reward** (eqs. 3.5–3.8, deviation A10). The thesis prints ``r = −w_f r₁ − w_q r₂ − w_m r₃`` with ``r₁, r₂`` already
negative, which would reward image error and penalize manipulability. The intent is implemented:

.. math::
    r = w_f r_1 + w_q r_2 + w_m r_3,\quad r_1 = −\sum_i \lVert x_i − x_i^*\rVert,\quad
    r_2 = −\frac{1}{2n}\sum_j \Big(\frac{q_j − \bar q_j}{q_{jM} − q_{jm}}\Big)^2,\quad r_3 = \sqrt{\det J J^\top}

with ``w = (10, 2, 4)``. *Scaling:* ``x_i`` are the true corner positions in normalized image coordinates
(pixels divided by the focal length), not pixels: with pixels the per-step reward would be ~10³ and the
thesis' episode returns (−200 … −600 over ≤ 400 steps) could not arise; with normalized coordinates they do.
The reward uses the true state (the simulator's privilege); the policy sees only the noisy measurements.
``reward_sign="thesis_literal"`` gives the printed sign for reproduction.

**Termination** (§3.4): a joint within ``joint_limit_margin`` of a limit, a corner within ``border`` (10 %) of
the image edge, manipulability ``< 0.01``, or the tag behind/too close to the camera. Truncation at 400 steps
(``TimeLimit`` from the registration). Because the per-step reward is negative away from the goal, a
terminating failure would otherwise *end* the penalty and be preferable to servoing; with
``termination_penalty="hold"`` (default) the terminal step also pays its own reward for every remaining step of
the episode, as if the robot stayed there. ``"none"`` is the thesis as printed.

**Domain randomization** (all from ``self.np_random``): the start configuration (home ± ``start_joint_range``),
the tag pose relative to the start camera (so the tag's world pose changes), the believed intrinsics
(each of px, py, u₀, v₀ off by up to ``miscalibration`` with random sign) and the pixel-noise standard deviation
(uniform in [0, ``pixel_noise``]). The goal is the teach image of the true camera at ``ᶜ*Mₒ``. The pixel noise is
drawn from ``self.np_random`` in blocks of :attr:`VisualServoEnv.noise_block` steps (standard normals, scaled by
the episode's standard deviation), so an episode is deterministic given the seed.

**Implementation.** One compiled call per step (:func:`_step`) fuses the forward kinematics, the true and the
believed projection, the pose estimate, the three experts (their servo-core kernels, the adaptive gain and the
eye-in-hand DLS kernel), the observation, the reward terms and the termination checks; it composes the kernels of
the modules that define each part (one implementation each), so the library's public functions give the same
numbers (``tests/test_rl_env.py`` checks the step against them).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import ArrayLike, NDArray
from pydantic import BaseModel, ConfigDict, Field, field_validator

from visuomotor._jit import jit
from visuomotor.camera import PinholeCamera
from visuomotor.camera.pinhole import _project_pose, _to_normalized
from visuomotor.features.point import _point_interaction
from visuomotor.kinematics.dls import _MODE_CODES
from visuomotor.kinematics.eye_in_hand import EyeInHandController, _joint_commands
from visuomotor.robots import KinematicState, get_robot
from visuomotor.robots.serial import (
    _chain_frames,
    _manipulability,
    _to_flange_kernel,
    _world_jacobian_kernel,
    manipulability_from_jacobian,
)
from visuomotor.servo import AdaptiveGain
from visuomotor.servo.hdvs import _decoupled_direction
from visuomotor.servo.ibvs import _current_direction
from visuomotor.servo.pbvs import _pbvs_direction
from visuomotor.spatial import pose_from_vector
from visuomotor.spatial.transforms import _inverse, _thetau
from visuomotor.vision import estimate_pose
from visuomotor.vision.planar_pose import POSE_OK, _estimate_pose

FloatArray = NDArray[np.float64]

EXPERTS = ("ibvs", "pbvs", "hdvs")
OBS_DIM = 8 + 8 + 6 + 42 + 7
OBS_LIMIT = 10.0  # observation entries are clipped to ± this (nominal range ≈ ±1; terminal states may exceed it)
_MIN_DEPTH = 0.05
_POSE_ITERATIONS = 20  # Gauss–Newton iterations of the pose estimate (estimate_pose's default)

# ---------------------------------------------------------------------------------------------------------
# the compiled step
#
# The kernel's inputs are the joint vector, the action, the tracked pose and the noise block, plus the env's
# arrays, grouped by what they hold (built in VisualServoEnv._load_constants / _load_episode); the index
# names below say which row or entry is which.
# ---------------------------------------------------------------------------------------------------------
#: termination codes of :func:`_step` (index into REASONS)
_OK, _BEHIND, _BORDER, _LOW_W, _JOINT_LIMIT = 0, 1, 2, 3, 4
REASONS = ("", "behind_camera", "features_near_border", "low_manipulability", "joint_limit")
# rows of the joint table (8, n), rad and rad/s
_QMIN, _QMAX, _QDMAX, _QDSCALE, _QLO, _QHI, _QMID, _QHALF = range(8)
# poses (4, 4, 4): flange→camera, world→tag (episode), true goal ᶜ*Mₒ, its estimate from the teach image
_EMC, _WMO, _CDMO, _CDMO_EST = range(4)
# image arrays (3, 4, 2): teach-image pixels, their true normalized coordinates, the believed ones (s*)
_UV_STAR, _X_STAR, _S_STAR = range(3)
# the scalar parameter vector
(_DT, _U_LO, _V_LO, _U_HI, _V_HI, _MIN_W, _GAIN0, _GAIN_INF, _GAIN_SLOPE, _DAMPING, _DAMPING_MODE, _K0,
 _MARGIN, _WIDTH, _HEIGHT, _NOISE_STD, _N_PAR) = range(17)


@jit
def _expert_directions(s: FloatArray, s_star: FloatArray, Z: FloatArray, cdMc: FloatArray) -> FloatArray:
    """Directions ``d`` (v = −λd) of IBVS (current L), PBVS and HDVS for one measurement, rows in EXPERTS order."""
    e = (s - s_star).ravel()
    D = np.empty((3, 6))
    D[0] = _current_direction(s, Z, e, 1e-6)
    D[1] = _pbvs_direction(cdMc)
    D[2] = _decoupled_direction(_point_interaction(s, Z), cdMc, e)
    return D


@jit
def _all_inside(uv: FloatArray, u_lo: float, v_lo: float, u_hi: float, v_hi: float) -> bool:
    for i in range(uv.shape[0]):
        if not (u_lo <= uv[i, 0] <= u_hi and v_lo <= uv[i, 1] <= v_hi):
            return False
    return True


@jit
def _clip(x: float, lo: float, hi: float) -> float:
    """``np.clip`` of one value (NaN stays NaN)."""
    if x < lo:
        return lo
    if x > hi:
        return hi
    return x


@jit
def _sense(q: FloatArray, trig_scale: FloatArray, trig_shift: FloatArray, basis: FloatArray, flange_eff: FloatArray,
           eMc: FloatArray, wMo: FloatArray, points: FloatArray, cam: FloatArray
           ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float, float]:
    """The true state at ``q`` (rad): ``(J_world, J_flange, ᶜMₒ, corner pixels (4, 2), smallest depth (m), w)``.

    The chain kernels of :meth:`~visuomotor.robots.serial.SerialChain.kinematics` (flange Jacobians 6 × n in world
    and flange axes), ``ᶜMₒ = (ʷMf ᶠMc)⁻¹ ʷMₒ`` and the projection of the tag corners by the true,
    distortion-free camera ``cam = (px, py, u0, v0)`` (:meth:`~visuomotor.camera.PinholeCamera.project_from_pose`).
    """
    X = _chain_frames(q, trig_scale, trig_shift, basis, flange_eff)
    J_world = _world_jacobian_kernel(X)
    wMf = X[X.shape[0] - 1]
    J_flange = _to_flange_kernel(J_world, wMf)
    cMo = _inverse(wMf @ eMc) @ wMo
    uv, zmin = _project_pose(cMo, points, cam[0], cam[1], cam[2], cam[3], 0, np.zeros(7))
    return J_world, J_flange, cMo, uv, zmin, _manipulability(J_world)


@jit
def _expert_set(s: FloatArray, s_star: FloatArray, cMo_est: FloatArray, cdMo_est: FloatArray, points: FloatArray,
                J_flange: FloatArray, J_world: FloatArray, eVc: FloatArray, q: FloatArray, joints: FloatArray,
                par: FloatArray) -> FloatArray:
    """Expert joint velocities in the normalized action frame, shape (3, n), rows in :data:`EXPERTS` order.

    The compiled directions of :class:`~visuomotor.servo.IBVS` (current matrix), :class:`~visuomotor.servo.PBVS`
    and :class:`~visuomotor.servo.HDVS`, the adaptive gain on ``‖d‖∞`` like :class:`~visuomotor.servo.Servo`,
    and one DLS factorization for the three twists (the kernel of
    :meth:`~visuomotor.kinematics.eye_in_hand.EyeInHandController.command_many`); then ``q̇ / q̇_scale``, scaled
    uniformly into [−1, 1] when larger. A law whose direction is not finite, or a pose estimate with a
    corner behind the camera, gives zeros.
    """
    n = q.shape[0]
    out = np.zeros((3, n))
    Z = np.empty(points.shape[0])
    for i in range(points.shape[0]):
        Z[i] = points[i, 0] * cMo_est[2, 0] + points[i, 1] * cMo_est[2, 1] + points[i, 2] * cMo_est[2, 2] \
            + cMo_est[2, 3]
        if not Z[i] > 0.0:
            return out
    D = _expert_directions(s, s_star, Z, cdMo_est @ _inverse(cMo_est))
    g0, g_inf, slope = par[_GAIN0], par[_GAIN_INF], par[_GAIN_SLOPE]
    a_g = g0 - g_inf
    V = np.zeros((3, 6))
    ok = np.zeros(3, dtype=np.bool_)
    for k in range(3):
        ok[k] = np.all(np.isfinite(D[k]))
        if ok[k]:
            x = np.max(np.abs(D[k]))
            lam = a_g * math.exp(-(slope / a_g) * x) + g_inf if a_g >= 1e-12 else g_inf
            V[k] = -lam * D[k]
    k0 = par[_K0]
    QD = _joint_commands(J_flange, J_world, eVc, V, q, par[_DT], par[_DAMPING], int(par[_DAMPING_MODE]), k0,
                         np.zeros(n), k0 > 0.0, np.zeros((0, 0)), joints[_QMIN], joints[_QMAX], joints[_QDMAX],
                         par[_MARGIN])[0]
    for k in range(3):
        if ok[k]:
            a = QD[k] / joints[_QDSCALE]
            peak = np.max(np.abs(a))
            out[k] = a / peak if peak > 1.0 else a
    return out


@jit
def _observation(uv: FloatArray, uv_star: FloatArray, T: FloatArray, J_flange: FloatArray, q: FloatArray,
                 joints: FloatArray, width: float, height: float) -> NDArray[np.float32]:
    """The 71-vector (see the module docstring) from measured pixels ``uv`` (4, 2), the teach pixels, the tag pose
    estimate ``T`` (ᶜMₒ), ``J_flange`` (6 × n) and ``q``; clipped to ±:data:`OBS_LIMIT`, float32."""
    n = q.shape[0]
    obs = np.empty(OBS_DIM)
    half = (0.5 * width, 0.5 * height)
    m = uv.shape[0]
    for i in range(m):
        for j in range(2):
            c = half[j]
            obs[2 * i + j] = (uv[i, j] - c) / c
            obs[2 * m + 2 * i + j] = obs[2 * i + j] - (uv_star[i, j] - c) / c
    k = 4 * m
    w = _thetau(T[:3, :3].copy())
    for j in range(3):
        obs[k + j] = T[j, 3] / 0.5
        obs[k + 3 + j] = w[j] / np.pi
    k += 6
    for r in range(6):
        for j in range(n):
            obs[k + r * n + j] = J_flange[r, j]
    k += 6 * n
    for j in range(n):
        obs[k + j] = (q[j] - joints[_QMID, j]) / joints[_QHALF, j]
    out = np.empty(OBS_DIM, dtype=np.float32)
    for j in range(OBS_DIM):
        out[j] = _clip(obs[j], -OBS_LIMIT, OBS_LIMIT)
    return out


@jit
def _reward_terms(uv_true: FloatArray, q: FloatArray, w: float, cam: FloatArray, x_star: FloatArray,
                  joints: FloatArray) -> tuple[float, float, float]:
    """``(r₁, r₂, r₃)`` of eq. 3.8 (module docstring): image error of the true corners in normalized units (the
    true camera ``cam``), normalized joint-centring cost, manipulability ``w``."""
    x = _to_normalized(uv_true, cam[0], cam[1], cam[2], cam[3], 0, np.zeros(7))
    r1 = 0.0
    for i in range(x.shape[0]):
        dx, dy = x[i, 0] - x_star[i, 0], x[i, 1] - x_star[i, 1]
        r1 += math.sqrt(dx * dx + dy * dy)
    n = q.shape[0]
    r2 = 0.0
    for j in range(n):
        r2 += ((q[j] - joints[_QMID, j]) / (2 * joints[_QHALF, j])) ** 2
    return -r1, -r2 / (2 * n), w


@jit
def _errors(uv_true: FloatArray, uv_star: FloatArray, cMo: FloatArray, cdMo: FloatArray) -> tuple[float, float, float]:
    """Diagnostics: RMS pixel error of the true corners, camera position error (m) and rotation angle (rad,
    from the trace of ᶜ*Rₒ ᶜRₒᵀ) to the goal."""
    sq = 0.0
    for i in range(uv_true.shape[0]):
        for j in range(2):
            sq += (uv_true[i, j] - uv_star[i, j]) ** 2
    dp = 0.0
    tr = 0.0
    for i in range(3):
        dp += (cMo[i, 3] - cdMo[i, 3]) ** 2
        for j in range(3):
            tr += cdMo[i, j] * cMo[i, j]
    return math.sqrt(sq / (2 * uv_true.shape[0])), math.sqrt(dp), math.acos(_clip(0.5 * (tr - 1.0), -1.0, 1.0))


@jit
def _step(q: FloatArray, action: FloatArray, prev: FloatArray, has_prev: bool, noise: FloatArray, noise_i: int,
          trig_scale: FloatArray, trig_shift: FloatArray, basis: FloatArray, flange_eff: FloatArray,
          joints: FloatArray, poses: FloatArray, eVc: FloatArray, points: FloatArray, image: FloatArray,
          cams: FloatArray, par: FloatArray):  # noqa: ANN202 (a long tuple, documented below)
    """One environment step: ``q ← clip(q + clip(a, ±1) ⊙ q̇_scale · Ts)``, then the measurement at the new ``q``.

    Inputs: ``q`` (n,) rad; ``action`` (n,) normalized; ``prev`` the tracked pose estimate ᶜMₒ (used when
    ``has_prev``); ``noise`` (k, 4, 2) standard normals, row ``noise_i`` used; the chain parameters of
    :class:`~visuomotor.robots.serial.SerialChain`; ``joints`` (rows ``_QMIN`` …), ``poses`` (``_EMC`` …),
    ``eVc``, ``points`` (tag corners, m), ``image`` (``_UV_STAR`` …), ``cams`` (true / believed
    ``(px, py, u0, v0)``) and ``par`` (``_DT`` …).

    Returns ``(finite, status, q, obs (71,) float32, experts float32, experts (3, n), images, poses, noise_used,
    terms)``: ``finite`` False for a non-finite action (then nothing moved and the rest is meaningless);
    ``status`` a termination code (:data:`REASONS`); ``images`` (3, 4, 2) = true pixels, measured pixels (the
    clipped true ones at a failed state), believed normalized features ``s`` (valid when ``status == 0``);
    ``poses`` (2, 4, 4) = true ᶜMₒ and its estimate (valid when ``status == 0``); ``terms`` =
    ``(w, r₁, r₂, r₃, pixel RMS, position error, rotation error)``.
    """
    n = q.shape[0]
    finite = True
    for j in range(n):
        finite = finite and math.isfinite(action[j])
    q_new = np.empty(n)
    for j in range(n):
        a = _clip(action[j], -1.0, 1.0) if finite else 0.0
        q_new[j] = _clip(q[j] + a * joints[_QDSCALE, j] * par[_DT], joints[_QMIN, j], joints[_QMAX, j])
    J_world, J_flange, cMo, uv, zmin, w = _sense(q_new, trig_scale, trig_shift, basis, flange_eff, poses[_EMC],
                                                 poses[_WMO], points, cams[0])
    # termination checks, in order (the noise is drawn once the corners are in front of the camera)
    status = _OK
    noise_used = False
    uv_m = uv.copy()
    if zmin <= _MIN_DEPTH:
        status = _BEHIND
    else:
        std = par[_NOISE_STD]
        if std > 0.0:
            noise_used = True
            uv_m += std * noise[noise_i]
        if not _all_inside(uv, par[_U_LO], par[_V_LO], par[_U_HI], par[_V_HI]):
            status = _BORDER
        elif w < par[_MIN_W]:
            status = _LOW_W
        else:
            for j in range(n):
                if not (joints[_QLO, j] < q_new[j] < joints[_QHI, j]):
                    status = _JOINT_LIMIT
    s = np.zeros_like(uv)
    cMo_est = np.eye(4)
    if status == _OK:
        # the controller's view: believed camera, pose tracked from the previous estimate (or the teach pose)
        cb = cams[1]
        s = _to_normalized(uv_m, cb[0], cb[1], cb[2], cb[3], 0, np.zeros(7))
        found = False
        if np.all(np.isfinite(s)):
            cMo_est, pose_status = _estimate_pose(s, points, prev, has_prev, True, _POSE_ITERATIONS)
            found = pose_status == POSE_OK
        if not found:  # estimate_pose would raise: keep the last estimate (or the teach pose)
            cMo_est = prev.copy() if has_prev else poses[_CDMO_EST].copy()
        experts = _expert_set(s, image[_S_STAR], cMo_est, poses[_CDMO_EST], points, J_flange, J_world, eVc, q_new,
                              joints, par)
        T = cMo_est
    else:
        # a failed state: the features may be unusable; the true corners stand in, the last estimate is kept
        width = par[_WIDTH]
        for i in range(uv.shape[0]):
            for j in range(2):
                uv_m[i, j] = _clip(uv[i, j], -2 * width, 3 * width)
        experts = np.zeros((3, n))
        T = prev if has_prev else poses[_CDMO_EST]
    obs = _observation(uv_m, image[_UV_STAR], T, J_flange, q_new, joints, par[_WIDTH], par[_HEIGHT])
    r1, r2, r3 = _reward_terms(uv, q_new, w, cams[0], image[_X_STAR], joints)
    rms, pos_err, rot_err = _errors(uv, image[_UV_STAR], cMo, poses[_CDMO])
    images = np.empty((3, uv.shape[0], 2))
    images[0], images[1], images[2] = uv, uv_m, s
    out_poses = np.empty((2, 4, 4))
    out_poses[0], out_poses[1] = cMo, cMo_est
    return (finite, status, q_new, obs, experts.astype(np.float32), experts, images, out_poses, noise_used,
            (w, r1, r2, r3, rms, pos_err, rot_err))


class VisualServoConfig(BaseModel):
    """Parameters of :class:`VisualServoEnv` (validated; unknown keys are errors)."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    dt: float = Field(0.025, gt=0.0, le=0.2, description="control period Ts (s), Table 3.1")
    max_episode_steps: int = Field(400, ge=1, le=100_000, description="truncation (used by the 'hold' penalty)")
    max_joint_velocity: float = Field(0.6, gt=0.0, le=2.61, description="|a|=1 maps to this (rad/s), ≤ q̇_max")
    tag_size: float = Field(0.12, gt=0.01, le=1.0)
    desired_cMo: tuple[float, float, float, float, float, float] = (0.0, 0.0, 0.4, 0.0, 0.0, 0.0)
    eMc: tuple[float, float, float, float, float, float] = (0.05, -0.05, 0.04, 0.0, 0.0, -np.pi / 4)
    width: int = Field(640, ge=32, le=8192)
    height: int = Field(480, ge=32, le=8192)
    focal_px: float = Field(554.256, gt=10.0, le=1e5, description="60° horizontal FOV at 640 px")
    # reward (eqs. 3.5–3.8)
    w_f: float = Field(10.0, ge=0.0, le=1e4)
    w_q: float = Field(2.0, ge=0.0, le=1e4)
    w_m: float = Field(4.0, ge=0.0, le=1e4)
    reward_sign: Literal["intended", "thesis_literal"] = "intended"
    termination_penalty: Literal["hold", "none"] = "hold"
    # terminations
    border: float = Field(0.1, ge=0.0, lt=0.5, description="fraction of the image size")
    joint_limit_margin: float = Field(0.05, ge=0.0, le=0.5, description="rad")
    min_manipulability: float = Field(0.01, ge=0.0, le=1.0)
    # domain randomization
    start_joint_range: float = Field(0.25, ge=0.0, le=1.0, description="rad around the home pose")
    start_translation: tuple[float, float, float] = (0.10, 0.08, 0.12)  # ± x, ± y, ± z about the goal depth
    start_tilt: float = Field(0.35, ge=0.0, le=1.2, description="rad")
    start_roll: float = Field(np.pi / 2, ge=0.0, le=np.pi)
    miscalibration: float = Field(0.2, ge=0.0, lt=0.5, description="max relative error of each intrinsic")
    pixel_noise: float = Field(0.5, ge=0.0, le=10.0, description="max pixel-noise std (px)")
    # experts (the servo core's defaults)
    expert_gain: tuple[float, float, float] = (4.0, 0.4, 30.0)  # adaptive gain λ(0), λ(∞), λ'(0)
    dls_damping: float = Field(0.1, ge=0.0, le=10.0)
    null_space_gain: float = Field(10.0, ge=0.0, le=1e3)

    @field_validator("desired_cMo", "eMc")
    @classmethod
    def _finite(cls, v: tuple[float, ...]) -> tuple[float, ...]:
        if not np.all(np.isfinite(v)):
            raise ValueError("pose must be finite")
        return v


class VisualServoEnv(gym.Env[dict[str, FloatArray], FloatArray]):
    """Gymnasium environment of AORLD visual servoing (see the module docstring).

    State after each step (fresh arrays): ``q``, ``uv_true`` / ``uv_meas`` (true / measured corner pixels),
    ``s`` (believed normalized features), ``cMo`` (true tag pose), ``cMo_est`` (its estimate), ``w``
    (manipulability) and ``expert_actions`` (3, 7); ``ks`` recomputes the kinematics at ``q`` on access.
    """

    metadata = {"render_modes": [], "render_fps": 40}
    #: steps of pixel noise drawn from ``np_random`` at once (standard normals); 1 draws per step
    noise_block = 64

    def __init__(self, config: VisualServoConfig | dict[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__()
        if config is None:
            config = VisualServoConfig(**overrides)
        elif isinstance(config, dict):
            config = VisualServoConfig(**{**config, **overrides})
        elif overrides:
            config = config.model_copy(update=overrides)
            config = VisualServoConfig(**config.model_dump())
        self.cfg = cfg = config
        self.robot = get_robot("panda")
        self.n = self.robot.n
        self.qd_scale = np.minimum(cfg.max_joint_velocity, self.robot.qd_max)
        self.eMc = pose_from_vector(list(cfg.eMc))
        self.camera = PinholeCamera(px=cfg.focal_px, py=cfg.focal_px, u0=cfg.width / 2, v0=cfg.height / 2,
                                    width=cfg.width, height=cfg.height)
        h = cfg.tag_size / 2
        self.points = np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])
        if not self._set_goal(pose_from_vector(list(cfg.desired_cMo))):
            raise ValueError("desired_cMo must put the whole tag in front of the camera and inside the border")
        self._q_lo = self.robot.q_min + cfg.joint_limit_margin
        self._q_hi = self.robot.q_max - cfg.joint_limit_margin
        self._q_mid = 0.5 * (self.robot.q_min + self.robot.q_max)
        self._q_half = 0.5 * (self.robot.q_max - self.robot.q_min)
        self._half_wh = np.array([cfg.width / 2, cfg.height / 2])
        self._c_uv = np.array([cfg.width / 2, cfg.height / 2])
        AdaptiveGain(*cfg.expert_gain)  # validates the gain triple with the servo core's messages
        self._ctrl = EyeInHandController(self.robot, self.eMc, damping=cfg.dls_damping,
                                         null_space_gain=cfg.null_space_gain, joint_limit_margin=0.0)
        self.observation_space = spaces.Dict({
            "observation": spaces.Box(-OBS_LIMIT, OBS_LIMIT, (OBS_DIM,), np.float32),
            "expert_actions": spaces.Box(-1.0, 1.0, (len(EXPERTS), self.n), np.float32),
        })
        self.action_space = spaces.Box(-1.0, 1.0, (self.n,), np.float32)
        self._state_ready = False
        self._noise = np.zeros((0, *self.points[:, :2].shape))
        self._noise_i = 0
        self._load_constants()

    # ------------------------------------------------------------------------------------------ helpers
    def _set_goal(self, cdMo: FloatArray) -> bool:
        """Make ``cdMo`` the goal (teach image of the true camera); ``False`` if it is not a valid goal."""
        uv_star, Z = self.camera.project(self.points @ cdMo[:3, :3].T + cdMo[:3, 3])
        if np.any(Z <= _MIN_DEPTH) or not self._inside(uv_star):
            return False
        self.cdMo = cdMo
        self.desired_pixels = uv_star
        self.x_star_true = self.camera.pixel_to_normalized(uv_star)
        return True

    def _sample_goal(self) -> None:
        """Fixed goal ``desired_cMo`` (goal-conditioned subclasses draw one per episode)."""

    def _inside(self, uv: FloatArray) -> bool:
        """All corners at least ``border`` (fraction of the image size) away from the image edges."""
        return _all_inside(uv, *self._border_box())

    def _border_box(self) -> tuple[float, float, float, float]:
        c = self.cfg
        return c.border * c.width, c.border * c.height, c.width * (1 - c.border), c.height * (1 - c.border)

    def _sample_start(self) -> None:
        c, rng = self.cfg, self.np_random
        for _ in range(1000):
            q = self.robot.q_home + rng.uniform(-c.start_joint_range, c.start_joint_range, self.n)
            if np.any(q <= self.robot.q_min + 2 * c.joint_limit_margin) or np.any(q >= self.robot.q_max - 2 * c.joint_limit_margin):
                continue
            if manipulability_from_jacobian(self.robot.jacobian(q)) < 2 * c.min_manipulability:
                continue
            dx, dy, dz = c.start_translation
            t = [rng.uniform(-dx, dx), rng.uniform(-dy, dy), self.cdMo[2, 3] + rng.uniform(-dz, dz)]
            tilt = rng.uniform(-c.start_tilt, c.start_tilt, 2)
            roll = rng.uniform(-c.start_roll, c.start_roll)
            cMo = pose_from_vector([*t, float(tilt[0]), float(tilt[1]), float(roll)])
            uv, Z = self.camera.project(self.points @ cMo[:3, :3].T + cMo[:3, 3])
            if np.all(Z > _MIN_DEPTH) and self._inside(uv):
                self.q = q
                self.wMo = self.robot.fk(q) @ self.eMc @ cMo
                return
        raise RuntimeError("could not sample a start with the tag inside the image; relax the start ranges")

    def _sample_domain(self) -> None:
        c, rng = self.cfg, self.np_random
        signs = rng.choice([-1.0, 1.0], 4)
        f = rng.uniform(0.0, c.miscalibration, 4) * signs
        cam = self.camera
        self.believed = PinholeCamera(px=cam.px * (1 + f[0]), py=cam.py * (1 + f[1]), u0=cam.u0 * (1 + f[2]),
                                      v0=cam.v0 * (1 + f[3]), width=cam.width, height=cam.height)
        self.noise_std = float(rng.uniform(0.0, c.pixel_noise))
        # teach image: the true camera at c*Mo took it; the experts read it with the believed camera
        self.s_star = self.believed.pixel_to_normalized(self.desired_pixels)
        self.cdMo_est = estimate_pose(self.s_star, self.points)
        self.Z_star = self.points @ self.cdMo_est[2, :3] + self.cdMo_est[2, 3]

    def _load_constants(self) -> None:
        """The step kernel's arrays that hold for every episode (joint table, scalar parameters)."""
        c, r, ctrl = self.cfg, self.robot, self._ctrl
        if ctrl.joint_limit_gain > 0.0 or ctrl.projector != "exact":
            raise NotImplementedError("the step kernel runs the manipulability task with the exact projector")
        self._joints = np.stack([r.q_min, r.q_max, r.qd_max, self.qd_scale, self._q_lo, self._q_hi, self._q_mid,
                                 self._q_half])
        par = np.zeros(_N_PAR)
        par[_DT] = c.dt
        par[[_U_LO, _V_LO, _U_HI, _V_HI]] = self._border_box()
        par[_MIN_W] = c.min_manipulability
        par[[_GAIN0, _GAIN_INF, _GAIN_SLOPE]] = c.expert_gain
        par[_DAMPING], par[_DAMPING_MODE], par[_K0] = ctrl.damping, _MODE_CODES[ctrl.damping_mode], ctrl.null_space_gain
        par[_MARGIN] = ctrl.joint_limit_margin
        par[_WIDTH], par[_HEIGHT] = c.width, c.height
        self._par = par

    def _load_episode(self) -> None:
        """Pack the episode's goal, domain and start (drawn by reset) into the step kernel's arrays."""
        if self.camera.distortion.model != "none" or self.believed.distortion.model != "none":
            raise NotImplementedError("the step kernel models distortion-free cameras")
        r = self.robot
        poses = np.array((self.eMc, self.wMo, self.cdMo, self.cdMo_est), dtype=float)
        self._image = np.array((self.desired_pixels, self.x_star_true, self.s_star), dtype=float)
        self._cams = np.array([[cam.px, cam.py, cam.u0, cam.v0] for cam in (self.camera, self.believed)], dtype=float)
        self._par[_NOISE_STD] = self.noise_std
        self._kernel_args = (r._trig_scale, r._trig_shift, r._basis, r._flange_eff, self._joints, poses,
                             self._ctrl.eVc, np.ascontiguousarray(self.points, dtype=float), self._image, self._cams,
                             self._par)

    def _advance(self, a: FloatArray) -> tuple[int, dict[str, FloatArray], tuple[float, ...]]:
        """Run the step kernel with normalized action ``a`` (float64, (n,)) and take over its state.

        Returns ``(status, observation dict, terms)`` (see :func:`_step`); ``ValueError`` (nothing changed) for a
        non-finite action.
        """
        if self.noise_std > 0.0 and self._noise_i >= self._noise.shape[0]:
            self._noise = self.np_random.standard_normal((self.noise_block, *self.points[:, :2].shape))
            self._noise_i = 0
        prev = self._cMo_prev
        finite, status, q, obs, ex32, experts, images, poses, noise_used, terms = _step(
            self.q, a, self.cdMo_est if prev is None else prev, prev is not None, self._noise, self._noise_i,
            *self._kernel_args)
        if not finite:
            raise ValueError("action must be finite")
        self._noise_i += noise_used
        self.q = q
        self.uv_true, self.uv_meas, s = images
        self.cMo, cMo_est = poses
        self.w = terms[0]
        self.expert_actions = experts
        if status == _OK:
            self.s = s
            self.cMo_est = self._cMo_prev = cMo_est
        self._obs32 = obs
        return status, self._observation(obs, ex32), terms

    def _observation(self, obs: NDArray[np.float32], experts: NDArray[np.float32]) -> dict[str, NDArray[np.float32]]:
        """The observation dict from the kernel's 71-vector (clipped, float32) and expert set (float32)."""
        return {"observation": obs, "expert_actions": experts}

    def _image_term(self, r1: float, obs: NDArray[np.float32]) -> float:
        """``r₁`` of the reward given the kernel's value (true corners) and the observation vector."""
        return r1

    def _weigh(self, r1: float, r2: float, r3: float) -> float:
        """``w_f r₁ + w_q r₂ + w_m r₃`` with the configured sign (before the hold factor)."""
        c = self.cfg
        r = c.w_f * r1 + c.w_q * r2 + c.w_m * r3
        return -r if c.reward_sign == "thesis_literal" else r

    def _reward(self) -> tuple[float, dict[str, float]]:
        """Reward (eq. 3.8) of the current state from ``uv_true``, ``q`` and ``w`` (the step's own kernel)."""
        r1, r2, r3 = _reward_terms(np.ascontiguousarray(self.uv_true, dtype=float), self.q, float(self.w),
                                   self._cams[0], self._image[_X_STAR], self._joints)
        r1 = self._image_term(r1, self._obs32)
        return self._weigh(r1, r2, r3), {"r1": r1, "r2": r2, "r3": r3}

    @property
    def ks(self) -> KinematicState:
        """Flange pose and Jacobians at the current ``q`` (recomputed on access)."""
        return self.robot.kinematics(self.q)

    # ------------------------------------------------------------------------------------------ API
    def start_pose(self) -> dict[str, list[float] | list[list[float]]]:
        """The current episode's start as ``reset(options={"start": ...})`` takes it: joints ``q`` (rad) and the
        tag's world pose ``wMo`` (4 × 4, m)."""
        return {"q": self._q0.tolist(), "wMo": self.wMo.tolist()}

    def start_visible(self, q: ArrayLike, wMo: ArrayLike) -> bool:
        """``True`` when all four tag corners are in front of the camera at ``q`` and at least ``border`` inside
        the image of the true camera (the start condition of every episode)."""
        cMo = _inverse(self.robot.fk(np.asarray(q, dtype=float)) @ self.eMc) @ np.asarray(wMo, dtype=float)
        uv, Z = self.camera.project(self.points @ cMo[:3, :3].T + cMo[:3, 3])
        return bool(np.all(Z > _MIN_DEPTH) and self._inside(uv))

    def _set_start(self, start: dict[str, Any]) -> None:
        try:
            q = np.asarray(start["q"], dtype=float).reshape(self.n)
            wMo = np.asarray(start["wMo"], dtype=float).reshape(4, 4)
        except (KeyError, TypeError, ValueError) as exc:
            raise ValueError(f"options['start'] needs 'q' ({self.n} joint angles, rad) and 'wMo' (4 × 4 pose): {exc}") from exc
        if not (np.all(np.isfinite(q)) and np.all(np.isfinite(wMo))):
            raise ValueError("options['start'] must be finite")
        if np.any(q <= self._q_lo) or np.any(q >= self._q_hi):
            raise ValueError(f"options['start']['q'] must be within the joint limits less the margin: "
                             f"[{self._q_lo.round(3).tolist()}, {self._q_hi.round(3).tolist()}] rad")
        if not self.start_visible(q, wMo):
            raise ValueError("options['start']: the tag is not fully visible from q (every corner in front of the "
                             f"camera and {self.cfg.border:.0%} inside the image)")
        self.q, self.wMo = q.copy(), wMo.copy()

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict[str, FloatArray], dict[str, Any]]:
        """Draw an episode. ``options={"start": {"q": …, "wMo": …}}`` fixes the start (joints and tag pose, e.g.
        from :meth:`start_pose`) and draws only the domain (miscalibration, pixel noise) from ``seed``."""
        super().reset(seed=seed)
        self._sample_goal()
        self._sample_domain()
        if options and options.get("start") is not None:
            self._set_start(options["start"])
        else:
            self._sample_start()
        self._q0 = self.q.copy()
        self._cMo_prev = None
        self.steps = 0
        self._noise_i = self._noise.shape[0]  # noise is drawn anew from this episode's generator state
        self._load_episode()
        status, obs, terms = self._advance(np.zeros(self.n))  # the measurement at the start q
        if status != _OK:  # the start sampler guarantees visibility; this would be a bug
            raise RuntimeError(f"invalid start state: {REASONS[status]}")
        self._state_ready = True
        return obs, self._info(terms, "")

    @staticmethod
    def _info(terms: tuple[float, ...], why: str) -> dict[str, Any]:
        return {"pixel_error_rms": terms[4], "manipulability": terms[0], "camera_position_error": terms[5],
                "camera_rotation_error": terms[6], "termination": why}

    def step(self, action: FloatArray) -> tuple[dict[str, FloatArray], float, bool, bool, dict[str, Any]]:
        if not self._state_ready:
            raise RuntimeError("call reset() before step()")
        a = np.ascontiguousarray(action, dtype=np.float64).reshape(-1)
        if a.shape != (self.n,):
            raise ValueError(f"action must have shape ({self.n},), got {np.shape(action)}")
        status, obs, terms = self._advance(a)
        self.steps += 1
        w, r1, r2, r3, rms, pos_err, rot_err = terms
        r1 = self._image_term(r1, self._obs32)
        terminated = status != _OK
        hold = 1.0
        if terminated:
            self._state_ready = False
            if self.cfg.termination_penalty == "hold":
                hold += max(self.cfg.max_episode_steps - self.steps, 0)
        info = {"pixel_error_rms": rms, "manipulability": w, "camera_position_error": pos_err,
                "camera_rotation_error": rot_err, "termination": REASONS[status], "r1": r1, "r2": r2, "r3": r3,
                "hold_factor": hold}
        return obs, self._weigh(r1, r2, r3) * hold, terminated, False, info

    # ------------------------------------------------------------------------------------------ evaluation helpers
    def expert_action(self, name: str) -> FloatArray:
        """The current normalized action of expert ``name`` (one of :data:`EXPERTS`)."""
        if name not in EXPERTS:
            raise ValueError(f"expert must be one of {EXPERTS}, got {name!r}")
        return self.expert_actions[EXPERTS.index(name)].astype(np.float32)
