r"""Validated scenario files for :mod:`visuomotor.sim` (YAML or JSON → :class:`Scenario`).

Poses are ViSP 6-vectors ``(tx, ty, tz, θux, θuy, θuz)`` in metres/radians (θu rotation vector). Unknown keys
and out-of-range values raise :class:`ScenarioError` naming the field and the accepted range.

Presets (see the deviations page of the documentation) fill defaults *under* the keys a file gives:

* ``thesis`` — gains (4, 0.4, 30) on ``‖e‖₂``, DLS λ = 0.1 (absolute, squared), manipulability null-space task
  with the exact projector, 25 ms loop, no continuous start;
* ``as_coded`` — the author's published code: gains (1.5, 0.4, 30) on ``‖L⁺e‖∞``, continuous start μ = 4,
  no damping (λ truncated to 0), no null-space task, π guard on, component-selection HDVS;
* ``visp_parity`` — ``vpSimulatorCamera`` defaults: 40 ms, saturation 1 m/s and 90°/s, ‖L⁺e‖∞.

Without a preset the defaults are the thesis values where the physics allows (k0 = 4, k∞ = 0.4, k'0 = 30,
λ_DLS = 0.1, 25 ms) with the gain evaluated on ``‖L⁺e‖∞`` like ViSP.
"""

from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any, Literal, Union

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from visuomotor.servo import METHODS
from visuomotor.sim.faults import FaultsConfig


class ScenarioError(ValueError):
    """A scenario file or dictionary is invalid; the message names the field and the accepted range."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=False)


def _pose6(v: list[float], name: str) -> list[float]:
    if len(v) != 6 or not all(np.isfinite(v)):
        raise ValueError(f"{name} must be 6 finite numbers (tx, ty, tz, θux, θuy, θuz), got {v}")
    if np.linalg.norm(v[3:]) > 2 * np.pi:
        raise ValueError(f"{name} rotation ‖θu‖ must be ≤ 2π rad, got {np.linalg.norm(v[3:]):.3f}")
    return [float(x) for x in v]


class DistortionConfig(_Strict):
    model: Literal["none", "visp", "opencv"] = "none"
    kud: float = Field(0.0, ge=-10, le=10)
    kdu: float = Field(0.0, ge=-10, le=10)
    k1: float = Field(0.0, ge=-10, le=10)
    k2: float = Field(0.0, ge=-10, le=10)
    p1: float = Field(0.0, ge=-10, le=10)
    p2: float = Field(0.0, ge=-10, le=10)
    k3: float = Field(0.0, ge=-10, le=10)


class CameraConfig(_Strict):
    px: float = Field(800.0, ge=1, le=1e5)
    py: float = Field(800.0, ge=1, le=1e5)
    u0: float = Field(320.0, ge=-1e5, le=1e5)
    v0: float = Field(240.0, ge=-1e5, le=1e5)
    width: int = Field(640, ge=1, le=100_000)
    height: int = Field(480, ge=1, le=100_000)
    distortion: DistortionConfig = Field(default_factory=DistortionConfig)

    @model_validator(mode="after")
    def _principal_point(self) -> "CameraConfig":
        if not -self.width <= self.u0 <= 2 * self.width:
            raise ValueError(f"u0 must be within [-width, 2·width] = [{-self.width}, {2 * self.width}] px, got {self.u0}")
        if not -self.height <= self.v0 <= 2 * self.height:
            raise ValueError(f"v0 must be within [-height, 2·height] = [{-self.height}, {2 * self.height}] px, got {self.v0}")
        return self


class MiscalibrationConfig(_Strict):
    """Believed camera = true camera with px, py, u0, v0 each scaled by ``1 + signs_i·fraction``."""

    fraction: float = Field(0.0, ge=0.0, le=0.9)
    signs: list[float] = Field(default_factory=lambda: [-1.0, -1.0, 1.0, 1.0], min_length=4, max_length=4)

    @field_validator("signs")
    @classmethod
    def _signs(cls, v: list[float]) -> list[float]:
        if not all(np.isfinite(x) and -1.0 <= x <= 1.0 for x in v):
            raise ValueError(f"miscalibration.signs must be 4 finite values in [-1, 1], got {v}")
        return v


class TrajectoryMotion(_Strict):
    """Target moves as ``wMo(t) = wMo(0)·pose(amplitude ⊙ sin(2π·frequency·t + phase))``."""

    type: Literal["trajectory"] = "trajectory"
    amplitude: list[float] = Field(min_length=6, max_length=6)
    frequency: float = Field(0.1, gt=0.0, le=10.0)
    phase: list[float] = Field(default_factory=lambda: [0.0] * 6, min_length=6, max_length=6)

    @field_validator("amplitude")
    @classmethod
    def _amp(cls, v: list[float]) -> list[float]:
        a = np.asarray(v, dtype=float)
        if not np.all(np.isfinite(a)) or np.abs(a[:3]).max() > 10.0 or np.abs(a[3:]).max() > np.pi:
            raise ValueError(f"target.motion.amplitude must be finite, |translation| ≤ 10 m, |θu| ≤ π rad, got {v}")
        return v

    @field_validator("phase")
    @classmethod
    def _phase(cls, v: list[float]) -> list[float]:
        if not np.all(np.isfinite(v)) or np.abs(v).max() > 2 * np.pi:
            raise ValueError(f"target.motion.phase must be finite and within ±2π rad, got {v}")
        return v


class SecondArmMotion(_Strict):
    """Target on the flange of a second arm whose joints follow ``q(t) = q0 + amplitude ⊙ sin(2π f t)``."""

    type: Literal["second_arm"] = "second_arm"
    robot: Literal["panda", "iiwa", "ur10e"] = "panda"
    q0: list[float] | None = None
    amplitude: list[float] | None = None
    frequency: float = Field(0.05, gt=0.0, le=10.0)


class FixedMotion(_Strict):
    type: Literal["fixed"] = "fixed"


class TargetConfig(_Strict):
    points: list[list[float]] | None = None
    tag_size: float | None = Field(None, gt=0.0, le=10.0)
    motion: Union[FixedMotion, TrajectoryMotion, SecondArmMotion] = Field(
        default_factory=FixedMotion, discriminator="type"
    )

    @model_validator(mode="after")
    def _points(self) -> "TargetConfig":
        if self.points is None and self.tag_size is None:
            self.tag_size = 0.12
        if self.points is not None:
            P = np.asarray(self.points, dtype=float)
            if P.ndim != 2 or P.shape[1] != 3 or P.shape[0] < 3:
                raise ValueError(f"target.points must be a list of ≥ 3 [x, y, z] points, got shape {P.shape}")
            if not np.all(np.isfinite(P)) or np.abs(P).max() > 100.0:
                raise ValueError("target.points must be finite and within ±100 m")
            if P.shape[0] < 4:
                raise ValueError(f"target.points needs at least 4 points (pose estimation), got {P.shape[0]}")
            if np.abs(P[:, 2]).max() > 1e-9 * max(1.0, float(np.abs(P).max())):
                raise ValueError("target.points must lie in the target's z = 0 plane (a planar target)")
            d = P[:, :2] - P[:, :2].mean(axis=0)
            sv = np.linalg.svd(d, compute_uv=False)
            if sv[-1] < 1e-6 * max(sv[0], 1e-12) or sv[0] < 1e-4:
                raise ValueError("target.points are degenerate (collinear, coincident or smaller than 0.1 mm)")
        return self

    def model_points(self) -> np.ndarray:
        """Object-frame points ``(N, 3)``; a tag gives its 4 corners counter-clockwise seen from +z… (ViSP order)."""
        if self.points is not None:
            return np.asarray(self.points, dtype=float)
        h = 0.5 * float(self.tag_size)  # type: ignore[arg-type]
        return np.array([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]])


class DLSConfig(_Strict):
    mode: Literal["absolute_squared", "relative_to_sigma_max", "variable", "none"] = "absolute_squared"
    damping: float = Field(0.1, ge=0.0, le=10.0)


class NullSpaceConfig(_Strict):
    """Manipulability secondary task ``q̇0 = gain·∂w/∂q`` (eq. 2.25); the thesis gives no value for k0. With
    ``‖∂w/∂q‖ ≈ 0.05`` on the Panda, 10 asks for ~0.5 rad/s before projection (the velocity limits still apply)."""

    enabled: bool = True
    gain: float = Field(10.0, ge=0.0, le=1e3)
    projector: Literal["exact", "dls"] = "exact"
    joint_limit_gain: float = Field(0.0, ge=0.0, le=1e3)  # joint-limit avoidance in the same null space (off)
    joint_limit_band: float = Field(0.1, gt=0.0, lt=0.5)


class RobotConfig(_Strict):
    name: Literal["panda", "iiwa", "ur10e"] = "panda"
    q0: list[float] | None = None
    eMc: list[float] = Field(default_factory=lambda: [0.05, -0.05, 0.04, 0.0, 0.0, -np.pi / 4])
    dls: DLSConfig = Field(default_factory=DLSConfig)
    null_space: NullSpaceConfig = Field(default_factory=NullSpaceConfig)
    joint_limit_margin: float = Field(0.01, ge=0.0, le=0.5)

    @field_validator("eMc")
    @classmethod
    def _emc(cls, v: list[float]) -> list[float]:
        return _pose6(v, "robot.eMc")


class InitialConfig(_Strict):
    cMo: list[float]

    @field_validator("cMo")
    @classmethod
    def _c(cls, v: list[float]) -> list[float]:
        return _pose6(v, "initial.cMo")


class DesiredConfig(_Strict):
    """The goal: a desired pose ``cdMo`` or desired ``features`` (pixels of the target points in a teach image
    taken by the true camera, same order as the target points). ``mode`` applies to ``cdMo``: ``teach`` (the
    true camera at ``cdMo`` takes the teach image) or ``model`` (goal computed from the believed model)."""

    cdMo: list[float] | None = None
    features: list[list[float]] | None = None
    mode: Literal["teach", "model"] = "teach"

    @field_validator("cdMo")
    @classmethod
    def _c(cls, v: list[float] | None) -> list[float] | None:
        return None if v is None else _pose6(v, "desired.cdMo")

    @model_validator(mode="after")
    def _one_goal(self) -> "DesiredConfig":
        if (self.cdMo is None) == (self.features is None):
            raise ValueError("desired needs exactly one of cdMo (a pose) or features (teach-image pixels)")
        if self.features is not None:
            F = np.asarray(self.features, dtype=float)
            if F.ndim != 2 or F.shape[1] != 2 or not np.all(np.isfinite(F)):
                raise ValueError(f"desired.features must be a list of finite [u, v] pixels, got shape {F.shape}")
            if self.mode == "model":
                raise ValueError("desired.mode 'model' needs desired.cdMo, not desired.features")
        return self


class AdaptiveGainConfig(_Strict):
    at_zero: float = Field(4.0, gt=0.0, le=1e3)
    at_infinity: float = Field(0.4, gt=0.0, le=1e3)
    slope_at_zero: float = Field(30.0, ge=0.0, le=1e5)


class SaturationConfig(_Strict):
    linear: float = Field(1.0, gt=0.0, le=100.0)
    angular: float = Field(np.pi / 2, gt=0.0, le=100.0)


class StopConfig(_Strict):
    """When a run ends early: converged (``error_sq_below``), or, for a robot servoing a fixed target, stalled —
    its error ``Σe²``, still above 100 × ``error_sq_below``, fell by less than 1 % over ``stall_window``
    iterations while the position limits clamped a
    joint in at least 90 % of them (``joint_limit_stall``) or the manipulability stayed below ``singular_below``
    (``singular``); ``stall_window: 0`` never ends a run as stalled (the kinematic backend; the mujoco backend
    does not end runs as stalled yet). ``check_reachable`` solves the IK of the
    desired camera pose (0.05 rad inside the joint limits) before the run and ends it at once as
    ``unreachable_goal`` when there is none."""

    error_sq_below: float = Field(1e-4, gt=0.0, le=1.0)
    stall_window: int = Field(100, ge=0, le=1_000_000)
    singular_below: float = Field(1e-3, ge=0.0, le=1.0)
    check_reachable: bool = False


class NoiseConfig(_Strict):
    pixel_std: float = Field(0.0, ge=0.0, le=50.0)


class RenderRandomizationConfig(_Strict):
    lights: int = Field(2, ge=0, le=8)
    distractors: int = Field(6, ge=0, le=100)


class RenderConfig(_Strict):
    """Rendered perception (robot scenarios only): the features come from MuJoCo images of the target, either an
    AprilTag's detected corners (``perception: apriltag``) or the corners of a box's front face projected from the
    pose of a model-based tracker (``perception: tracker``: a box of ``object_size_m`` — a Leaf module by default —
    whose front face lies in the target's z = 0 plane; no tag)."""

    enabled: bool = False
    perception: Literal["apriltag", "tracker"] = "apriltag"
    object_size_m: tuple[float, float, float] = (0.303, 0.223, 0.035)  # tracker: length, width, depth (behind z=0)
    tracker_mode: Literal["edge", "klt", "hybrid"] = "edge"
    init_rotation_deg: float = Field(5.0, ge=0.0, le=45.0)  # tracker: error of the orientation prior at (re)init
    tag_id: int = Field(0, ge=0, le=586)
    pretty: bool = False  # MuJoCo's default quality (shadows, multisampling) instead of the fast settings
    video: str | None = None  # write an animated GIF with overlays here
    video_every: int = Field(4, ge=1, le=1000)
    randomize: RenderRandomizationConfig | None = None  # rendering domain randomization, drawn from the scenario seed


class HDVSNNConfig(_Strict):
    """The learned HDVS law: a LoLiMoT model file (``visuomotor lolimot fit``) and the goal tolerance."""

    model: str
    goal_tolerance: float = Field(2e-3, gt=0.0, le=1.0)
    zero_at_goal: bool = False  # subtract the network's output at e = 0 (beyond the thesis)


class DynamicsConfig(_Strict):
    """The MuJoCo-dynamics backend (``visuomotor servo --backend mujoco``, :mod:`visuomotor.sim.dynamic_loop`);
    the kinematic loop ignores this block.

    * ``latency_frames`` — the controller acts on the detection of ``latency_frames`` control periods earlier
      (0 = the frame of the current period);
    * ``physics_dt`` — the largest physics step (s); the step used is ``dt / ceil(dt / physics_dt)`` so that a
      control period is a whole number of physics steps;
    * ``detection`` — ``rendered`` (AprilTag detection in a rendered 640×480 eye-in-hand frame) or ``projected``
      (the true corners projected by the true camera plus the scenario's pixel noise; no rendering);
    * ``joint_stiffness_scale`` — scales the joint-impedance stiffness of
      :meth:`~visuomotor.sim.mjarm.JointImpedance.for_robot` (damping follows as ``2√(0.5·K)``). The impedance
      torque is explicit in time: a stiff scale (≈ 10) with a coarse ``physics_dt`` (≈ 10 ms) rings, which the
      limit monitor of the run's summary shows as torque saturation and joint-speed violations.
    """

    latency_frames: int = 1
    physics_dt: float = 0.002
    detection: Literal["rendered", "projected"] = "rendered"
    joint_stiffness_scale: float = 1.0

    @field_validator("latency_frames")
    @classmethod
    def _latency(cls, v: int) -> int:
        if not 0 <= v <= 10:
            raise ValueError(f"dynamics.latency_frames must be within [0, 10] control periods, got {v}")
        return v

    @field_validator("physics_dt")
    @classmethod
    def _physics_dt(cls, v: float) -> float:
        if not (np.isfinite(v) and 0.0005 <= v <= 0.01):
            raise ValueError(f"dynamics.physics_dt must be within [0.0005, 0.01] s, got {v}")
        return v

    @field_validator("joint_stiffness_scale")
    @classmethod
    def _stiffness(cls, v: float) -> float:
        if not (np.isfinite(v) and 0.1 <= v <= 10.0):
            raise ValueError(f"dynamics.joint_stiffness_scale must be within [0.1, 10], got {v}")
        return v


class Scenario(_Strict):
    """One closed-loop visual-servoing run (see the module docstring and README for every key)."""

    name: str = "scenario"
    preset: Literal["thesis", "as_coded", "visp_parity"] | None = None
    camera: CameraConfig = Field(default_factory=CameraConfig)
    believed_camera: CameraConfig | None = None
    miscalibration: MiscalibrationConfig | None = None
    target: TargetConfig = Field(default_factory=TargetConfig)
    robot: RobotConfig | None = None
    initial: InitialConfig
    desired: DesiredConfig
    method: str = "hdvs"
    interaction: Literal["current", "desired", "mean"] = "current"
    hdvs_solve: Literal["joint", "alternate"] = "joint"
    hdvs_nn: HDVSNNConfig | None = None
    render: RenderConfig = Field(default_factory=RenderConfig)
    dynamics: DynamicsConfig | None = None  # the MuJoCo backend's settings (defaults when absent)
    gain: Union[float, AdaptiveGainConfig] = Field(default_factory=AdaptiveGainConfig)
    gain_norm: Literal["inf_of_Lpinv_e", "l2_e", "inf_e"] = "inf_of_Lpinv_e"
    continuous_start: float | None = Field(None, gt=0.0, le=1e3)
    dt: float = Field(0.025, gt=0.0, le=1.0)
    saturation: SaturationConfig | None = Field(default_factory=SaturationConfig)
    stop: StopConfig = Field(default_factory=StopConfig)
    max_iterations: int = Field(2000, ge=1, le=1_000_000)
    noise: NoiseConfig = Field(default_factory=NoiseConfig)
    depth_scale: float = Field(1.0, gt=0.05, le=20.0)
    pose_estimation: Literal["pnp", "true"] = "pnp"
    symmetric_goal_guard: bool = False
    max_lost_steps: int = Field(10, ge=1, le=100_000)
    max_distance: float = Field(10.0, gt=0.0, le=1e4)
    seed: int = Field(0, ge=0, le=2**32 - 1)
    faults: FaultsConfig | None = None  # injected faults and the reaction thresholds (visuomotor.sim.faults)

    @field_validator("method")
    @classmethod
    def _method(cls, v: str) -> str:
        if v not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {v!r}")
        return v

    @field_validator("gain")
    @classmethod
    def _gain(cls, v: Any) -> Any:
        if isinstance(v, float) and not 0.0 < v <= 1e3:
            raise ValueError(f"gain must be within (0, 1000], got {v}")
        return v

    @model_validator(mode="after")
    def _faults(self) -> "Scenario":
        if self.faults is not None and self.robot is None and any(e.kind == "joint_stuck" for e in self.faults.events):
            raise ValueError("faults.events: joint_stuck needs a robot (the free camera has no joints)")
        return self

    @model_validator(mode="after")
    def _calibration(self) -> "Scenario":
        if self.believed_camera is not None and self.miscalibration is not None:
            raise ValueError("give either believed_camera or miscalibration, not both")
        if self.render.enabled:
            if self.robot is None:
                raise ValueError("render.enabled needs a robot (the camera is rendered from the eye-in-hand arm)")
            if self.render.perception == "tracker":
                if self.target.points is not None:
                    raise ValueError("render.perception 'tracker' takes its target points from render.object_size_m "
                                     "(the box's front-face corners); do not give target.points")
                L, W, D = self.render.object_size_m
                if min(L, W, D) <= 0 or max(L, W, D) > 2.0:
                    raise ValueError(f"render.object_size_m must be three sizes in (0, 2] m, got "
                                     f"{list(self.render.object_size_m)}")
                self.target.points = [[-L / 2, -W / 2, 0.0], [L / 2, -W / 2, 0.0], [L / 2, W / 2, 0.0],
                                      [-L / 2, W / 2, 0.0]]
            elif self.target.tag_size is None or self.target.points is not None:
                raise ValueError("render.enabled needs target.tag_size (an AprilTag), not target.points")
            if self.target.motion.type == "trajectory":
                raise ValueError("render.enabled supports fixed targets and second_arm motion, not trajectory")
            if self.camera.distortion.model != "none":
                raise ValueError("render.enabled renders an ideal pinhole camera: camera.distortion must be 'none'")
        if self.method == "hdvs_nn" and self.hdvs_nn is None:
            raise ValueError("method hdvs_nn needs hdvs_nn: {model: PATH} (a model from `visuomotor lolimot fit`)")
        if self.desired.features is not None:
            n_pts = self.target.model_points().shape[0]
            if len(self.desired.features) != n_pts:
                raise ValueError(
                    f"desired.features must give one [u, v] per target point ({n_pts}), got {len(self.desired.features)}"
                )
        return self


PRESETS: dict[str, dict[str, Any]] = {
    "thesis": {
        "gain": {"at_zero": 4.0, "at_infinity": 0.4, "slope_at_zero": 30.0},
        "gain_norm": "l2_e",
        "dt": 0.025,
        "continuous_start": None,
        "robot": {"dls": {"mode": "absolute_squared", "damping": 0.1}, "null_space": {"enabled": True}},
    },
    "as_coded": {
        "gain": {"at_zero": 1.5, "at_infinity": 0.4, "slope_at_zero": 30.0},
        "gain_norm": "inf_of_Lpinv_e",
        "dt": 0.025,
        "continuous_start": 4.0,
        "symmetric_goal_guard": True,
        "robot": {"dls": {"mode": "none", "damping": 0.0}, "null_space": {"enabled": False}},
        "_method_map": {"hdvs": "hdvs_as_coded"},
    },
    "visp_parity": {
        "dt": 0.04,
        "gain_norm": "inf_of_Lpinv_e",
        "saturation": {"linear": 1.0, "angular": float(np.pi / 2)},
    },
}


def _merge(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
    out = copy.deepcopy(base)
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict):
            out[k] = _merge(out[k], v)
        else:
            out[k] = copy.deepcopy(v)
    return out


def scenario_from_dict(data: dict[str, Any]) -> Scenario:
    """Validate a scenario dictionary (applying its preset) → :class:`Scenario`, or raise :class:`ScenarioError`."""
    if not isinstance(data, dict):
        raise ScenarioError(f"a scenario must be a mapping of keys to values, got {type(data).__name__}")
    data = dict(data)
    if isinstance(data.get("robot"), str):
        data["robot"] = {"name": data["robot"]}
    preset = data.get("preset")
    if preset is not None:
        if preset not in PRESETS:
            raise ScenarioError(f"preset must be one of {tuple(PRESETS)}, got {preset!r}")
        defaults = copy.deepcopy(PRESETS[preset])
        method_map = defaults.pop("_method_map", {})
        if data.get("robot") is None:
            defaults.pop("robot", None)
        data = _merge(defaults, data)
        method = data.get("method", "hdvs")
        if method in method_map:
            data["method"] = method_map[method]
    try:
        return Scenario.model_validate(data)
    except ValidationError as exc:
        msgs = []
        for err in exc.errors():
            loc = ".".join(str(p) for p in err["loc"])
            msgs.append(f"{loc or '(scenario)'}: {err['msg']}")
        raise ScenarioError("invalid scenario: " + "; ".join(msgs)) from None


def load_scenario(path: str | Path) -> Scenario:
    """Read a YAML/JSON scenario file."""
    p = Path(path)
    if not p.is_file():
        raise ScenarioError(f"scenario file not found: {p}")
    text = p.read_text()
    try:
        data = json.loads(text) if p.suffix == ".json" else yaml.safe_load(text)
    except (yaml.YAMLError, json.JSONDecodeError) as exc:
        raise ScenarioError(f"cannot parse scenario file {p}: {exc}") from None
    return scenario_from_dict(data)
