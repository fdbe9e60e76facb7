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

**Reward** (eqs. 3.5–3.8, errata A10). The thesis prints ``r = −w_f r₁ − w_q r₂ − w_m r₃`` with ``r₁, r₂`` already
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
(uniform in [0, ``pixel_noise``]). The goal is the teach image of the true camera at ``ᶜ*Mₒ``.
"""

from __future__ import annotations

from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, field_validator

from visuomotor._jit import jit
from visuomotor.camera import PinholeCamera
from visuomotor.features.point import _point_interaction
from visuomotor.kinematics.eye_in_hand import EyeInHandController
from visuomotor.robots import get_robot
from visuomotor.robots.serial import manipulability_from_jacobian
from visuomotor.servo.hdvs import _decoupled_direction
from visuomotor.servo.ibvs import _current_direction
from visuomotor.servo.pbvs import _pbvs_direction
from visuomotor.servo import AdaptiveGain
from visuomotor.spatial import inverse, pose_from_vector, thetau_from_rotation
from visuomotor.vision import PoseEstimationError, estimate_pose

FloatArray = NDArray[np.float64]

EXPERTS = ("ibvs", "pbvs", "hdvs")
OBS_DIM = 8 + 8 + 6 + 42 + 7
OBS_LIMIT = 10.0  # observation entries are clipped to ± this (nominal range ≈ ±1; terminal states may exceed it)
_MIN_DEPTH = 0.05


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


def _angle(Ra: FloatArray, Rb: FloatArray) -> float:
    """Rotation angle ‖θu‖ of ``Ra Rbᵀ`` (rad), from the trace."""
    c = 0.5 * (float(np.einsum("ij,ij->", Ra, Rb)) - 1.0)
    return float(np.arccos(min(1.0, max(-1.0, c))))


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
    """Gymnasium environment of AORLD visual servoing (see the module docstring)."""

    metadata = {"render_modes": [], "render_fps": 40}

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
        c = self.cfg
        return _all_inside(uv, c.border * c.width, c.border * c.height, c.width * (1 - c.border), c.height * (1 - c.border))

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

    def _measure(self) -> tuple[bool, str]:
        """Update the true and measured state at ``self.q``; returns (ok, failure reason)."""
        ks = self.robot.kinematics(self.q)
        self.ks = ks
        wMc = ks.wMf @ self.eMc
        self.cMo = inverse(wMc) @ self.wMo
        uv, zmin = self.camera.project_from_pose(self.cMo, self.points)
        self.uv_true = uv
        self.w = manipulability_from_jacobian(ks.J_world)
        if zmin <= _MIN_DEPTH:
            return False, "behind_camera"
        uv_m = uv + self.np_random.normal(0.0, self.noise_std, uv.shape) if self.noise_std > 0 else uv
        self.uv_meas = uv_m
        if not self._inside(uv):
            return False, "features_near_border"
        if self.w < self.cfg.min_manipulability:
            return False, "low_manipulability"
        if not (np.all(self.q > self._q_lo) and np.all(self.q < self._q_hi)):
            return False, "joint_limit"
        s = self.believed.pixel_to_normalized(uv_m)
        try:
            self.cMo_est = estimate_pose(s, self.points, previous=self._cMo_prev)
        except (PoseEstimationError, np.linalg.LinAlgError):
            self.cMo_est = self._cMo_prev if self._cMo_prev is not None else self.cdMo_est
        self._cMo_prev = self.cMo_est
        self.s = s
        return True, ""

    def _experts(self) -> FloatArray:
        """Expert joint velocities at the current state, normalized to the action frame, shape (3, 7).

        The same compiled directions as :class:`~visuomotor.servo.IBVS` (current matrix),
        :class:`~visuomotor.servo.PBVS` and :class:`~visuomotor.servo.HDVS` in one call, the adaptive gain on
        ``‖d‖∞`` like :class:`~visuomotor.servo.Servo`, and one DLS factorization for the three twists
        (:meth:`~visuomotor.kinematics.eye_in_hand.EyeInHandController.command_many`); a test checks this
        against the per-law ``Servo`` path.
        """
        Z = self.points @ self.cMo_est[2, :3] + self.cMo_est[2, 3]
        out = np.zeros((len(EXPERTS), self.n))
        if not np.all(Z > 0.0):
            return out
        cdMc = self.cdMo_est @ inverse(self.cMo_est)
        D = _expert_directions(np.ascontiguousarray(self.s), np.ascontiguousarray(self.s_star), Z,
                               np.ascontiguousarray(cdMc))
        ok = np.isfinite(D).all(axis=1)
        D[~ok] = 0.0
        g0, ginf, slope = self.cfg.expert_gain
        a_g = g0 - ginf
        x = np.abs(D).max(axis=1)
        lam = a_g * np.exp(-(slope / a_g) * x) + ginf if a_g >= 1e-12 else np.full(3, ginf)
        V = -lam[:, None] * D
        for i, cmd in enumerate(self._ctrl.command_many(self.q, V, self.cfg.dt, kinematics=self.ks)):
            if not ok[i]:
                continue
            a = cmd.qd / self.qd_scale
            peak = float(np.abs(a).max())
            out[i] = a / peak if peak > 1.0 else a
        return out

    def _obs(self, terminal: bool = False) -> dict[str, FloatArray]:
        """The observation dict; at a failed state (features may be unusable) the last estimates are used, the
        true corners stand in for the measurement and the expert set is all zero."""
        if terminal:
            self.uv_meas = np.clip(self.uv_true, -2 * self.cfg.width, 3 * self.cfg.width)
            T = self._cMo_prev if self._cMo_prev is not None else self.cdMo_est
            self.expert_actions = np.zeros((len(EXPERTS), self.n))
        else:
            T = self.cMo_est
            self.expert_actions = self._experts()
        uvn = ((self.uv_meas - self._c_uv) / self._half_wh).ravel()
        pose = np.concatenate([T[:3, 3] / 0.5, thetau_from_rotation(T[:3, :3]) / np.pi])
        qn = (self.q - self._q_mid) / self._q_half
        return self._pack(uvn, pose, qn)

    def _pack(self, uvn: FloatArray, pose: FloatArray, qn: FloatArray) -> dict[str, FloatArray]:
        err = uvn - ((self.desired_pixels - self._c_uv) / self._half_wh).ravel()
        obs = np.clip(np.concatenate([uvn, err, pose, self.ks.J_flange.ravel(), qn]), -OBS_LIMIT, OBS_LIMIT)
        return {"observation": obs.astype(np.float32), "expert_actions": self.expert_actions.astype(np.float32)}

    def _reward(self) -> tuple[float, dict[str, float]]:
        c = self.cfg
        x = self.camera.pixel_to_normalized(self.uv_true)
        r1 = -float(np.sum(np.linalg.norm(x - self.x_star_true, axis=1)))
        r2 = -float(np.sum(((self.q - self._q_mid) / (2 * self._q_half)) ** 2)) / (2 * self.n)
        r3 = float(self.w)
        r = c.w_f * r1 + c.w_q * r2 + c.w_m * r3
        if c.reward_sign == "thesis_literal":
            r = -r
        return r, {"r1": r1, "r2": r2, "r3": r3}

    # ------------------------------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[dict[str, FloatArray], dict[str, Any]]:
        super().reset(seed=seed)
        self._sample_goal()
        self._sample_domain()
        self._sample_start()
        self._cMo_prev = None
        self.steps = 0
        ok, why = self._measure()
        if not ok:  # the start sampler guarantees visibility; this would be a bug
            raise RuntimeError(f"invalid start state: {why}")
        self._state_ready = True
        obs = self._obs()
        return obs, self._info(0.0, {}, "")

    def _info(self, r: float, parts: dict[str, float], why: str) -> dict[str, Any]:
        e_px = self.uv_true - self.desired_pixels
        return {
            "pixel_error_rms": float(np.sqrt(np.mean(e_px**2))),
            "manipulability": float(self.w),
            "camera_position_error": float(np.linalg.norm(self.cMo[:3, 3] - self.cdMo[:3, 3])),
            "camera_rotation_error": _angle(self.cdMo[:3, :3], self.cMo[:3, :3]),
            "termination": why,
            **{k: float(v) for k, v in parts.items()},
        }

    def step(self, action: FloatArray) -> tuple[dict[str, FloatArray], float, bool, bool, dict[str, Any]]:
        if not self._state_ready:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (self.n,):
            raise ValueError(f"action must have shape ({self.n},), got {np.shape(action)}")
        if not np.all(np.isfinite(a)):
            raise ValueError("action must be finite")
        a = np.clip(a, -1.0, 1.0)
        q_new = np.clip(self.q + a * self.qd_scale * self.cfg.dt, self.robot.q_min, self.robot.q_max)
        self.q = q_new
        self.steps += 1
        ok, why = self._measure()
        r, parts = self._reward()
        terminated = not ok
        hold = 1.0
        if terminated:
            self._state_ready = False
            if self.cfg.termination_penalty == "hold":
                hold += max(self.cfg.max_episode_steps - self.steps, 0)
            obs = self._obs(terminal=True)
        else:
            obs = self._obs()
        r *= hold
        info = self._info(r, parts, why)
        info["hold_factor"] = hold
        return obs, float(r), terminated, False, info

    # ------------------------------------------------------------------------------------------ evaluation helpers
    def expert_action(self, name: str) -> FloatArray:
        """The current normalized action of expert ``name`` (one of :data:`EXPERTS`)."""
        if name not in EXPERTS:
            raise ValueError(f"expert must be one of {EXPERTS}, got {name!r}")
        return self.expert_actions[EXPERTS.index(name)].astype(np.float32)
