r"""``visuomotor/ContactPath-v0`` and ``visuomotor/ContactPathHeightmap-v0``: a position-controlled KUKA iiwa
drags a cutter along a path on an elastically compliant workpiece of unknown stiffness and friction
(thesis ch. 4, §4.2–4.4).

**Robot and command** (eq. 4.10, deviation A15). The iiwa 14 R820 (:func:`visuomotor.robots.iiwa14_r820`, cutter
TCP at ``tool_length = 0.36017`` m along A7, the author's d7) points its tool straight down. The action
``a ∈ [−1, 1]³`` is the TCP's linear velocity ``v = a·v_limit`` (m/s, world axes; ``v_limit = 0.05`` m/s, so at
most 1 mm per 20 ms step) with zero angular velocity; ``Δq = Ts·J⁺(v, 0)`` (a slightly damped pseudo-inverse),
scaled into the joint-velocity limits, and ``q_cmd = clip(q_measured + Δq)`` inside the joint limits.
``command_base="measured"`` (default) adds the increment to the *measured* joints, as the author's code does:
the arm yields to the contact force (Cartesian servo stiffness ``servo_stiffness``) and that deflection is not
commanded back, so a pressing force must be re-commanded every step — the behaviour of a position-controlled
arm driven by increments. ``"commanded"`` integrates the commands instead (an ideal position loop).

**Contact** — the quasi-static series-spring model with stick–slip friction of
:mod:`visuomotor.contact.quasistatic`, exact at 50 Hz for 1e4–1e9 N/m. A **safety layer** retracts the commanded
TCP vertically before contact is evaluated whenever the predicted normal force would exceed
``force_limit/√(1+μ²)`` (so ``‖F‖ ≤ force_limit`` always; ``info["safety"]`` flags it). The wrench is measured by
a force–torque sensor ``sensor_offset`` behind the TCP on the tool axis and reported in the tool frame.

**Surface sensing** (§4.2). The path is the segment ``p_start → p_end`` (default (0.41, ∓0.12, 0.30) m) draped
over the surface. A simulated depth camera samples a ``depth_grid × depth_grid`` patch of the surface (spacing
``depth_spacing``, Gaussian noise ``depth_noise`` m) around the path point closest to the TCP; the surface point
``p_s`` is the Gaussian-weighted (σ = ``depth_sigma``) average of the samples. ``d = ‖p − p_s‖`` (eq. 4.3) and
``s = (p − p_end)·ĉ`` (eq. 4.2, ĉ from end to start, so ``s > 0`` before the end). ``info["tracking_error"]`` is
the distance to the *true* surface path point (what the benchmark's RMSE uses).

**Observation** (float32, clipped to ±10).

* ``obs="thesis"`` — the author's 11 values (deviation A16): ``d/0.25, Δs·K, Δp·K (3), wrench/140 (6)``, with
  ``K = 1/(Ts·v_limit) = 1000`` (``obs_scaling="intended"``) or the coded 2.5 (``"as_coded"``); the heightmap env adds
  sin/cos of the three ZYX Euler angles of the TCP (17).
* ``obs="extended"`` (default; ours) — the *signed* deviation ``p − p_s`` across the path and vertically (/1 cm),
  the remaining fraction ``s/‖c‖``, ``Δs·K``, ``Δp·K`` (3) and the wrench (forces /20 N, torques /5 N m) (13; 19 with
  the orientation). A scalar ``d`` says how far but not which way; the sign is what makes sub-millimetre
  tracking learnable.

**Reward** — :mod:`visuomotor.contact.rewards` (eq. 4.9 by default, eq. 4.14/Table 4.4 for the heightmap env).

**Termination**: a joint within ``joint_limit_margin`` of its limit, the TCP outside the author's box
(x ∈ [0.25, 0.75], |y| ≤ 0.25, z ∈ [0.20, 0.60] m) or farther than ``max_deviation`` from ``p_s`` (failures:
terminal penalty), or ``s ≤ success_tolerance`` (1 mm) — the end of the path reached (success,
``terminate_on_success``; the author's
code has no success termination, its episodes always last 10 s). Truncation after ``max_episode_steps`` (500:
Tf = 10 s, A17; the env truncates itself, the registration's ``TimeLimit`` is the same 500).

**Domain randomization** (Table 4.2, eqs. 4.11–4.13; :mod:`visuomotor.contact.domain`), from the env's seeded
RNG: stiffness log-uniform in 1e4–1e9 N/m and μ uniform in 0.1–1.2, either over the full range
(``dr="uniform"``) or in the curriculum window of the env's episode counter (``dr="curriculum"``; the counter is
``env.unwrapped.episode`` and can be set, e.g. on resume). ``reset(options={"stiffness": k, "friction": μ})``
fixes them (evaluation); the heightmap env draws a new random surface every episode
(``options={"surface_seed": n}`` fixes it).
"""

from __future__ import annotations

import math
from typing import Any, Literal

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from numpy.typing import NDArray
from pydantic import BaseModel, ConfigDict, Field, model_validator

from visuomotor._jit import jit
from visuomotor.contact.domain import FRICTION, STIFFNESS, LinearCurriculum, ParameterRange
from visuomotor.contact.quasistatic import ContactParams, contact_step
from visuomotor.contact.rewards import RewardWeights, reward_weights
from visuomotor.contact.surface import HeightmapSurface, PlanarSurface, bilinear_point, random_heightmap
from visuomotor.kinematics.ik import solve_ik
from visuomotor.robots.models import iiwa14_r820
from visuomotor.robots.serial import _chain_frames, _world_jacobian_kernel

FloatArray = NDArray[np.float64]

TCP_BOX = ((0.25, 0.75), (-0.25, 0.25), (0.20, 0.60))  # the author's termination box (m)


class ContactPathConfig(BaseModel):
    """Configuration of the contact path-following environments (SI units)."""

    model_config = ConfigDict(extra="forbid")

    surface: Literal["planar", "heightmap"] = "planar"
    surface_z: float = Field(0.30, ge=0.0, le=1.0, description="planar top / heightmap base height (m)")
    heightmap_amplitude: float = Field(0.02, ge=0.0, le=0.1, description="bump height bound (m)")
    heightmap_bumps: int = Field(6, ge=0, le=50)
    heightmap_resolution: float = Field(0.004, ge=0.0005, le=0.05)
    path_start: tuple[float, float, float] = (0.41, -0.12, 0.30)
    path_end: tuple[float, float, float] = (0.41, 0.12, 0.30)
    path_offset: float = Field(0.0, ge=-0.01, le=0.01, description="reference path height above the surface (m); "
                                                                   "< 0 = below (a planning error)")
    start_height: float = Field(0.005, ge=0.0, le=0.05, description="TCP start height above p_start's surface (m)")
    ts: float = Field(0.02, gt=0.0, le=0.1, description="control period (s)")
    v_limit: float = Field(0.05, gt=0.0, le=0.5, description="TCP speed of a unit action (m/s)")
    max_episode_steps: int = Field(500, ge=1, le=100_000)
    tool_length: float = Field(0.36017, ge=0.1, le=0.8)
    sensor_offset: float = Field(0.23417, ge=0.0, le=0.8, description="F/T sensor behind the TCP along the tool (m)")
    servo_stiffness: float = Field(5e4, ge=1e3, le=1e7, description="Cartesian stiffness of the position servo (N/m)")
    command_base: Literal["measured", "commanded"] = "measured"
    force_limit: float = Field(200.0, gt=0.0, le=1e4, description="safety limit on ‖F‖ (N)")
    dr: Literal["none", "uniform", "curriculum"] = "curriculum"
    stiffness_range: tuple[float, float] = (1e4, 1e9)
    friction_range: tuple[float, float] = (0.1, 1.2)
    nominal_stiffness: float = Field(1e6, ge=1e3, le=1e10, description="used when dr='none'")
    nominal_friction: float = Field(0.5, ge=0.0, le=3.0, description="used when dr='none'")
    curriculum_f0: float = Field(0.05, ge=0.0, le=1.0)
    curriculum_n_max: int = Field(2500, ge=1, le=10**9)
    depth_grid: int = Field(7, ge=1, le=31)
    depth_spacing: float = Field(0.003, gt=0.0, le=0.05)
    depth_sigma: float = Field(0.004, gt=0.0, le=0.1)
    depth_noise: float = Field(0.0002, ge=0.0, le=0.01, description="depth sample noise σ (m)")
    obs: Literal["extended", "thesis"] = "extended"
    obs_scaling: Literal["intended", "as_coded"] = "intended"
    orientation_obs: bool | None = Field(None, description="add sin/cos of ZYX Euler angles (default: heightmap)")
    reward: str = Field("eq4_9", description="preset of visuomotor.contact.rewards")
    reward_overrides: dict[str, Any] = Field(default_factory=dict)
    max_deviation: float = Field(0.03, gt=0.0, le=1.0, description="terminate when d exceeds this (m)")
    joint_limit_margin: float = Field(math.radians(2.0), ge=0.0, le=0.5)
    terminate_on_success: bool = True
    success_tolerance: float = Field(0.001, ge=0.0, le=0.05, description="the end counts as reached at s ≤ this (m)")

    @model_validator(mode="after")
    def _check(self) -> "ContactPathConfig":
        for name in ("path_start", "path_end"):
            v = getattr(self, name)
            if not all(math.isfinite(x) for x in v):
                raise ValueError(f"{name} must be finite, got {v}")
        a, b = np.array(self.path_start), np.array(self.path_end)
        if not 0.01 <= float(np.linalg.norm((b - a)[:2])) <= 1.0:
            raise ValueError("the path's horizontal length must be within [0.01, 1] m")
        lo, hi = self.stiffness_range
        if not (1e3 <= lo <= hi <= 1e10):
            raise ValueError(f"stiffness_range must satisfy 1e3 ≤ low ≤ high ≤ 1e10 N/m, got {self.stiffness_range}")
        lo, hi = self.friction_range
        if not (0.0 <= lo <= hi <= 3.0):
            raise ValueError(f"friction_range must satisfy 0 ≤ low ≤ high ≤ 3, got {self.friction_range}")
        if self.sensor_offset >= self.tool_length:
            raise ValueError("sensor_offset must be shorter than tool_length")
        reward_weights(self.reward, **self.reward_overrides)  # validate now, with its own message
        return self


# ----------------------------------------------------------------------------------------- compiled step
@jit
def _pinv_twist(J: FloatArray, v: FloatArray, damping: float) -> FloatArray:
    """``Jᵀ(JJᵀ + λ²I)⁻¹ (v, 0)`` — the (slightly damped) pseudo-inverse applied to a pure linear velocity."""
    A = J @ J.T
    for i in range(6):
        A[i, i] += damping * damping
    rhs = np.zeros(6)
    rhs[0], rhs[1], rhs[2] = v[0], v[1], v[2]
    return J.T @ np.linalg.solve(A, rhs)


@jit
def _tcp_over_surface(q: FloatArray, trig_scale: FloatArray, trig_shift: FloatArray, basis: FloatArray,
                      flange_eff: FloatArray, packed: FloatArray, gx0: float, gy0: float, gres: float
                      ) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray, float]:
    """Frames, TCP position and orientation for ``q``, the surface normal below the TCP and its signed distance."""
    X = _chain_frames(q, trig_scale, trig_shift, basis, flange_eff)
    n_link = X.shape[0] - 1
    p = X[n_link, :3, 3].copy()
    R = X[n_link, :3, :3].copy()
    h, gx, gy = bilinear_point(packed, gx0, gy0, gres, p[0], p[1])
    inv = 1.0 / math.sqrt(gx * gx + gy * gy + 1.0)
    n = np.array([-gx * inv, -gy * inv, inv])
    return X, p, R, n, (p[2] - h) * n[2]


@jit
def _robot_contact_step(q: FloatArray, dq_in: FloatArray, direct: bool, trig_scale: FloatArray, trig_shift: FloatArray,
                        basis: FloatArray, flange_eff: FloatArray, q_min: FloatArray, q_max: FloatArray,
                        dq_max: FloatArray, packed: FloatArray, gx0: float, gy0: float, gres: float,
                        k_e: float, k_eff: float, k_teff: float, k_r: float, mu: float, anchor: FloatArray,
                        has_anchor: bool, force_limit: float, measured: bool):  # type: ignore[no-untyped-def]
    """One control step of arm + contact. ``dq_in`` is the TCP displacement (m, world) for ``direct=False`` or the
    joint target for ``direct=True``. Returns ``(q_next, q_cmd, p_tcp, R, F, F_n, in_contact, slipping, safety,
    anchor, has_anchor)``."""
    X = _chain_frames(q, trig_scale, trig_shift, basis, flange_eff)
    if direct:
        dq = dq_in - q
    else:
        dq = _pinv_twist(_world_jacobian_kernel(X), dq_in, 1e-4)
    scale = 1.0
    for i in range(dq.shape[0]):
        if abs(dq[i]) * scale > dq_max[i]:
            scale = dq_max[i] / abs(dq[i])
    q_cmd = np.minimum(np.maximum(q + scale * dq, q_min), q_max)
    X, p_cmd, R, n, phi = _tcp_over_surface(q_cmd, trig_scale, trig_shift, basis, flange_eff, packed, gx0, gy0, gres)
    n_link = X.shape[0] - 1
    safety = False
    fn_max = 0.999 * force_limit / math.sqrt(1.0 + mu * mu)
    if phi < 0.0 and -phi * k_eff > fn_max:  # safety layer: retract vertically to the force limit
        safety = True
        dz = (-phi - fn_max / k_eff) / n[2]
        Jn = _world_jacobian_kernel(X)
        up = np.array([0.0, 0.0, dz])
        q_cmd = np.minimum(np.maximum(q_cmd + _pinv_twist(Jn, up, 1e-4), q_min), q_max)
        X, p_cmd, R, n, phi = _tcp_over_surface(q_cmd, trig_scale, trig_shift, basis, flange_eff, packed, gx0, gy0,
                                                gres)
        if phi < 0.0 and -phi * k_eff > fn_max:  # second-order remainder: drop the rest exactly in Cartesian space
            p_cmd[2] += (-phi - fn_max / k_eff) / n[2]
            phi = -fn_max / k_eff
    p, F, Fn, Ft, delta, contact, slipping, diss, anchor_out, has_out = contact_step(
        p_cmd, phi, n, anchor, has_anchor, k_e, k_eff, k_teff, k_r, mu)
    q_next = q_cmd.copy()
    if measured and contact:  # the joints show the arm's deflection (first order, sub-millimetre)
        q_next = q_cmd + _pinv_twist(_world_jacobian_kernel(X), p - X[n_link, :3, 3], 1e-4)
    return q_next, q_cmd, p, R, F, Fn, contact, slipping, safety, anchor_out, has_out


@jit
def _sense(p: FloatArray, p_start: FloatArray, fwd: FloatArray, length: float, packed: FloatArray, gx0: float,
           gy0: float, gres: float, offsets: FloatArray, weights: FloatArray, noise: FloatArray
           ) -> tuple[FloatArray, float]:
    """``p_s`` from the simulated depth patch around the path point closest to ``p`` and the true surface height
    there. ``fwd`` is the unit horizontal path direction, ``offsets`` (G, 2) the patch, ``weights`` (G,) summing
    to 1, ``noise`` (G,) in metres."""
    t = (p[0] - p_start[0]) * fwd[0] + (p[1] - p_start[1]) * fwd[1]
    t = min(max(t, 0.0), length)
    cx, cy = p_start[0] + t * fwd[0], p_start[1] + t * fwd[1]
    z = 0.0
    for k in range(offsets.shape[0]):
        hk, _, _ = bilinear_point(packed, gx0, gy0, gres, cx + offsets[k, 0], cy + offsets[k, 1])
        z += weights[k] * (hk + noise[k])
    h_true, _, _ = bilinear_point(packed, gx0, gy0, gres, cx, cy)
    return np.array([cx, cy, z]), h_true


class ContactPathEnv(gym.Env[NDArray[np.float32], NDArray[np.float32]]):
    """See the module docstring. ``ContactPathEnv(config)`` or ``gym.make("visuomotor/ContactPath-v0", config=...)``."""

    metadata = {"render_modes": []}
    _defaults: dict[str, Any] = {}

    def __init__(self, config: ContactPathConfig | dict[str, Any] | None = None, **overrides: Any) -> None:
        super().__init__()
        if isinstance(config, ContactPathConfig):
            cfg = config.model_copy(update=overrides)
            ContactPathConfig(**cfg.model_dump())
        else:
            cfg = ContactPathConfig(**{**self._defaults, **(config or {}), **overrides})
        self.cfg = cfg
        self.weights: RewardWeights = reward_weights(cfg.reward, **cfg.reward_overrides)
        self.robot = iiwa14_r820(tool_length=cfg.tool_length)
        r = self.robot
        self._chain = (r._trig_scale, r._trig_shift, r._basis, r._flange_eff)
        self._qlo, self._qhi = r.q_min.copy(), r.q_max.copy()
        self._dq_max = r.qd_max * cfg.ts
        self._margin_lo, self._margin_hi = r.q_min + cfg.joint_limit_margin, r.q_max - cfg.joint_limit_margin
        self.p_start, self.p_end = np.array(cfg.path_start, float), np.array(cfg.path_end, float)
        c = self.p_start - self.p_end
        self.path_length = float(np.linalg.norm(c))
        self.c_hat = c / self.path_length  # eq. 4.1 (points from the end to the start)
        f = (self.p_end - self.p_start)[:2]
        self._hlen = float(np.linalg.norm(f))  # horizontal length of the path (m)
        self._fwd = np.array([f[0], f[1]]) / self._hlen
        self._lat = np.array([-self._fwd[1], self._fwd[0], 0.0])  # horizontal, left of the path
        g = cfg.depth_grid
        ax = (np.arange(g) - (g - 1) / 2) * cfg.depth_spacing
        ox, oy = np.meshgrid(ax, ax)
        self._offsets = np.ascontiguousarray(np.stack([ox.ravel(), oy.ravel()], axis=1))
        w = np.exp(-(self._offsets ** 2).sum(1) / (2 * cfg.depth_sigma ** 2))
        self._weights = w / w.sum()
        self._K = 1.0 / (cfg.ts * cfg.v_limit) if cfg.obs_scaling == "intended" else 2.5
        self.orientation_obs = cfg.surface == "heightmap" if cfg.orientation_obs is None else cfg.orientation_obs
        n_obs = (11 if cfg.obs == "thesis" else 13) + (6 if self.orientation_obs else 0)
        self.observation_space = spaces.Box(-10.0, 10.0, (n_obs,), np.float32)
        self.action_space = spaces.Box(-1.0, 1.0, (3,), np.float32)
        self._stiff = ParameterRange(low=cfg.stiffness_range[0], high=cfg.stiffness_range[1], space=STIFFNESS.space)
        self._fric = ParameterRange(low=cfg.friction_range[0], high=cfg.friction_range[1], space=FRICTION.space)
        self.curriculum = LinearCurriculum(f0=cfg.curriculum_f0, n_max=cfg.curriculum_n_max)
        self.episode = 0  # episodes started (drives the curriculum)
        self._planar = PlanarSurface(cfg.surface_z).as_heightmap(centre=(float(self.p_start[0]), 0.0))
        self.surface: HeightmapSurface = self._planar
        self._q_nominal: FloatArray | None = None
        self._R_tool = np.column_stack([np.r_[self._fwd, 0.0], np.cross([0.0, 0.0, -1.0], np.r_[self._fwd, 0.0]),
                                        [0.0, 0.0, -1.0]])
        self.params = ContactParams(cfg.nominal_stiffness, cfg.nominal_friction, cfg.servo_stiffness)
        self.q = r.q_home.copy()
        self._t = 0
        p_nom = self.p_start.copy()
        p_nom[2] = cfg.surface_z + cfg.start_height
        self._q_nominal = self._start_q(p_nom)  # the fixed IK seed of every reset

    # ------------------------------------------------------------------------------------------ helpers
    def _start_q(self, p0: FloatArray) -> FloatArray:
        target = np.eye(4)
        target[:3, :3], target[:3, 3] = self._R_tool, p0
        # always from the same seed configuration, so an episode depends only on its own seed, not on history
        seeds = [(self.robot.q_home, 1000)] if self._q_nominal is None else [(self._q_nominal, 300), (self.robot.q_home, 1000)]
        for q0, iterations in seeds:
            res = solve_ik(self.robot, target, q0, max_iterations=iterations, limit_margin=0.1, tol_position=1e-7,
                           tol_orientation=1e-6)
            if res.success:
                return res.q
        raise RuntimeError(f"no IK solution for the start TCP {p0} (m); move the path or the surface")

    def _sample_params(self, options: dict[str, Any]) -> None:
        cfg = self.cfg
        frac = self.curriculum.fraction(self.episode) if cfg.dr == "curriculum" else 1.0
        if cfg.dr == "none":
            k, mu = cfg.nominal_stiffness, cfg.nominal_friction
        else:
            k, mu = self._stiff.sample(self.np_random, frac), self._fric.sample(self.np_random, frac)
        k = float(options.get("stiffness", k))
        mu = float(options.get("friction", mu))
        self.params = ContactParams(k, mu, cfg.servo_stiffness)
        self.dr_fraction = frac

    def _sample_surface(self, options: dict[str, Any]) -> None:
        cfg = self.cfg
        if cfg.surface == "planar":
            self.surface = self._planar
            return
        seed = options.get("surface_seed")
        rng = np.random.default_rng(int(seed)) if seed is not None else self.np_random
        self.surface = random_heightmap(rng, centre=(float(self.p_start[0]), 0.0), size=0.4, base=cfg.surface_z,
                                        amplitude=cfg.heightmap_amplitude, bumps=cfg.heightmap_bumps,
                                        resolution=cfg.heightmap_resolution)

    def _surface_args(self) -> tuple[FloatArray, float, float, float]:
        s = self.surface
        return s.packed, float(s.origin[0]), float(s.origin[1]), float(s.resolution)

    def _measure(self) -> None:
        """Surface point, deviation, progress — from the current TCP and the next block of depth noise."""
        noise = self._noise[min(self._t, self._noise.shape[0] - 1)]
        self.p_s, h_true = _sense(self.p, self.p_start, self._fwd, self._hlen,
                                  *self._surface_args(), self._offsets, self._weights, noise)
        self.p_s[2] += self.cfg.path_offset
        self.e = self.p - self.p_s
        self.d = float(np.sqrt(self.e @ self.e))
        self.s = float((self.p - self.p_end) @ self.c_hat)
        true = np.array([self.p_s[0], self.p_s[1], h_true + self.cfg.path_offset])
        self.tracking_error = float(np.linalg.norm(self.p - true))

    def sense_path_point(self, arc: float) -> FloatArray:
        """The depth-estimated reference point (m, world) at horizontal arc length ``arc`` (m) from the path start —
        what a controller that follows a moving reference uses (same sensor and noise as ``p_s``)."""
        xy = self.p_start[:2] + min(max(float(arc), 0.0), self._hlen) * self._fwd
        noise = self._noise[min(self._t, self._noise.shape[0] - 1)]
        p_s, _ = _sense(np.array([xy[0], xy[1], 0.0]), self.p_start, self._fwd, self._hlen, *self._surface_args(),
                        self._offsets, self._weights, noise)
        p_s[2] += self.cfg.path_offset
        return p_s

    def _wrench_tool(self) -> FloatArray:
        F_t = self.R.T @ self.F
        L = self.cfg.sensor_offset  # sensor at −L along the tool z axis from the TCP: M = (0, 0, L) × F
        return np.array([F_t[0], F_t[1], F_t[2], -L * F_t[1], L * F_t[0], 0.0])

    def _obs(self) -> NDArray[np.float32]:
        K, cfg = self._K, self.cfg
        w = self._wrench_tool()
        dp = (self.p - self.p_prev) * K
        ds = float((self.p - self.p_prev) @ self.c_hat) * K
        if cfg.obs == "thesis":
            parts = [[self.d / 0.25, ds], dp, w / 140.0]
        else:
            parts = [[float(self.e @ self._lat) * 100.0, float(self.e[2]) * 100.0, self.s / self.path_length, ds], dp,
                     w[:3] / 20.0, w[3:] / 5.0]
        if self.orientation_obs:
            R = self.R
            eul = np.array([math.atan2(R[1, 0], R[0, 0]), math.asin(max(-1.0, min(1.0, -R[2, 0]))),
                            math.atan2(R[2, 1], R[2, 2])])
            parts += [np.sin(eul), np.cos(eul)]
        return np.clip(np.concatenate(parts), -10.0, 10.0).astype(np.float32)

    def _reward(self, a: FloatArray) -> tuple[float, dict[str, float]]:
        w = self.weights
        fz = -float(self._wrench_tool()[2])  # pressing force (the tool's z axis points into the surface)
        fmag = abs(fz) if w.force_on_fz else float(np.linalg.norm(self.F))
        parts = {
            "deviation": -w.w_d * self.d * self.d,
            "slicing": -w.w_s * abs(self.s) / self.path_length,
            "effort": -w.w_u * float(a @ a),
            "contact": w.w_c * float(fz > w.f_min),
            "force": -w.w_f * (max(w.f_max, fmag) - w.f_max),
            "progress": w.w_progress * float((self.p - self.p_prev) @ -self.c_hat),
        }
        return float(sum(parts.values())), parts

    # ------------------------------------------------------------------------------------------ API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[NDArray[np.float32], dict[str, Any]]:
        super().reset(seed=seed)
        options = dict(options or {})
        if "episode" in options:
            self.episode = int(options["episode"])
        self._sample_params(options)
        self._sample_surface(options)
        self.episode += 1
        cfg = self.cfg
        p0 = self.p_start.copy()
        p0[2] = float(self.surface.height(p0[:2])) + cfg.start_height
        self.q = self._start_q(p0)
        X = self.robot.fk(self.q)
        self.p, self.R = X[:3, 3].copy(), X[:3, :3].copy()
        self.p_prev = self.p.copy()
        self.F = np.zeros(3)
        self.Fn = 0.0
        self._anchor, self._has_anchor = np.zeros(3), False
        self._t = 0
        g = self._offsets.shape[0]
        self._noise = self.np_random.normal(0.0, 1.0, (cfg.max_episode_steps + 2, g)) * cfg.depth_noise
        self._measure()
        return self._obs(), {"stiffness": self.params.stiffness, "friction": self.params.friction,
                             "dr_fraction": self.dr_fraction, "tracking_error": self.tracking_error}

    def step(self, action: NDArray[np.float32]) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape != (3,) or not np.all(np.isfinite(a)):
            raise ValueError(f"action must be 3 finite values in [-1, 1], got {action}")
        a = np.clip(a, -1.0, 1.0)
        return self._advance(a * (self.cfg.v_limit * self.cfg.ts), False, a)

    def step_joints(self, q_target: FloatArray) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        """Step with a joint-position target (rad) instead of a Cartesian action — for joint-space baselines such as
        FDM. The same limits, safety layer and contact apply; the effort term uses the equivalent action."""
        qt = np.asarray(q_target, dtype=float)
        if qt.shape != (7,) or not np.all(np.isfinite(qt)):
            raise ValueError(f"q_target must be 7 finite joint angles (rad), got {q_target}")
        return self._advance(qt, True, None)

    def _advance(self, cmd: FloatArray, direct: bool, a: FloatArray | None
                 ) -> tuple[NDArray[np.float32], float, bool, bool, dict[str, Any]]:
        cfg, prm = self.cfg, self.params
        p_prev = self.p
        (q_next, q_cmd, p, R, F, Fn, contact, slipping, safety, self._anchor, self._has_anchor) = _robot_contact_step(
            self.q, cmd, direct, *self._chain, self._qlo, self._qhi, self._dq_max, *self._surface_args(),
            prm.stiffness, prm.k_normal_effective, prm.k_tangential_effective, prm.servo_stiffness, prm.friction,
            self._anchor, self._has_anchor, cfg.force_limit, cfg.command_base == "measured")
        self.q, self.q_cmd = q_next, q_cmd
        self.p_prev, self.p, self.R, self.F, self.Fn = p_prev, p, R, F, float(Fn)
        self._t += 1
        self._measure()
        if a is None:  # joint-space command: the equivalent normalized Cartesian action
            a = np.clip((p - p_prev) / (cfg.v_limit * cfg.ts), -1.0, 1.0)
        r, parts = self._reward(a)
        why = ""
        if np.any(self.q < self._margin_lo) or np.any(self.q > self._margin_hi):
            why = "joint_limit"
        elif not all(lo <= v <= hi for v, (lo, hi) in zip(p, TCP_BOX)):
            why = "workspace"
        elif self.d > cfg.max_deviation:
            why = "deviation"
        success = cfg.terminate_on_success and self.s <= cfg.success_tolerance
        terminated = bool(why) or success
        if why:
            w = self.weights
            if w.termination == "constant":
                r -= w.r_term
            elif w.termination == "hold":
                r += r * max(0, cfg.max_episode_steps - self._t)
        truncated = not terminated and self._t >= cfg.max_episode_steps
        info = {"tracking_error": self.tracking_error, "deviation": self.d, "s": self.s, "force": float(np.linalg.norm(F)),
                "normal_force": self.Fn, "in_contact": bool(contact), "slipping": bool(slipping), "safety": bool(safety),
                "failure": why, "success": bool(success), "reward_terms": parts, "tcp": p.copy()}
        return self._obs(), r, terminated, truncated, info


class ContactPathHeightmapEnv(ContactPathEnv):
    """``visuomotor/ContactPathHeightmap-v0``: random height-field workpieces (unknown geometry), TCP orientation
    in the observation and the eq. 4.14 reward of Table 4.4 (contact bonus, force ramp, terminal penalty 400)."""

    _defaults = {"surface": "heightmap", "reward": "table4_4"}
