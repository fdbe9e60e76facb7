r"""The chapter-2 benchmark suites as scenario dictionaries (every number here is a scenario input).

* ``classic`` — free camera, ViSP square sq(0.1): roll about the optical axis 45°…180° for every law
  (Chaumette conundrum, S4), a PBVS field-of-view-loss case, and the ViSP tutorial S1 with constant /
  adaptive / adaptive + continuous-start gain;
* ``case1`` — thesis case 1 (Figs. 2.10–2.12): three predefined Panda scenarios with 20 % miscalibration;
* ``case2`` — thesis case 2 (Tables 2.1–2.3, Fig. 2.13): 10 random target poses × IBVS/PBVS/HVS/HDVS on the Panda,
  20 % miscalibration;
* ``case3`` — thesis case 3 (Figs. 2.17–2.19): a target held by a moving second Panda, null-space task on/off;
* ``random`` — ≥ 150 seeded random starts (CNS-style shell sampling, S15) with one-at-a-time robustness axes:
  miscalibration 0–30 %, pixel noise 0–2 px, depth (tag-size) error ×0.7 / ×1.4.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from visuomotor.spatial import inverse, pose_to_vector, rotation_from_thetau, homogeneous

#: method label → (scenario method, interaction)
LABELS: dict[str, tuple[str, str]] = {
    "ibvs_current": ("ibvs", "current"),
    "ibvs_desired": ("ibvs", "desired"),
    "ibvs_mean": ("ibvs", "mean"),
    "pbvs": ("pbvs", "current"),
    "hvs": ("hvs", "current"),
    "hdvs": ("hdvs", "current"),
    "partitioned": ("partitioned", "current"),
    "hdvs_as_coded": ("hdvs_as_coded", "current"),
}
THESIS_METHODS = ["ibvs_current", "pbvs", "hvs", "hdvs"]
ALL_METHODS = ["ibvs_current", "ibvs_desired", "ibvs_mean", "pbvs", "hvs", "hdvs", "partitioned"]
RANDOM_METHODS = ["ibvs_current", "ibvs_mean", "pbvs", "hvs", "hdvs", "partitioned"]

SQUARE_01 = [[-0.1, -0.1, 0.0], [0.1, -0.1, 0.0], [0.1, 0.1, 0.0], [-0.1, 0.1, 0.0]]
#: ideal 640×480 camera with a 60° horizontal field of view (Gazebo's default, thesis sim)
GAZEBO_CAMERA = {"px": 554.256, "py": 554.256, "u0": 320.0, "v0": 240.0, "width": 640, "height": 480}
CAMERA_600 = {"px": 600.0, "py": 600.0, "u0": 320.0, "v0": 240.0, "width": 640, "height": 480}


@dataclass
class Case:
    """One benchmark run."""

    id: str
    suite: str
    group: str  # scenario within the suite (rows of the summary tables)
    label: str  # method label (columns)
    seed: int
    scenario: dict[str, Any]
    keep_trace: bool = False
    tags: dict[str, Any] = field(default_factory=dict)


def _with_method(base: dict[str, Any], label: str) -> dict[str, Any]:
    method, interaction = LABELS[label]
    return {**base, "method": method, "interaction": interaction}


def classic_cases(quick: bool) -> list[Case]:
    cases: list[Case] = []
    rolls = [45, 90, 150, 180] if quick else [45, 90, 120, 150, 170, 179, 180]
    for roll in rolls:
        base = {
            "name": f"roll_{roll}", "preset": "visp_parity", "target": {"points": SQUARE_01},
            "initial": {"cMo": [0, 0, 1.0, 0, 0, float(np.deg2rad(roll))]}, "desired": {"cdMo": [0, 0, 1.0, 0, 0, 0]},
            "max_iterations": 1000, "pose_estimation": "pnp",
        }
        for label in ALL_METHODS:
            cases.append(Case(f"classic/roll_{roll}/{label}", "classic", f"roll_{roll}", label, 0,
                              _with_method(base, label), keep_trace=roll in (90, 180), tags={"roll_deg": roll}))
    fov = {
        "name": "pbvs_fov_loss", "preset": "visp_parity", "camera": CAMERA_600, "target": {"tag_size": 0.12},
        "initial": {"cMo": [-0.249, -0.158, 1.441, -1.093, -0.871, -0.415]}, "desired": {"cdMo": [0, 0, 0.6, 0, 0, 0]},
        "max_iterations": 1000,
    }
    for label in THESIS_METHODS + ["partitioned"]:
        cases.append(Case(f"classic/pbvs_fov_loss/{label}", "classic", "pbvs_fov_loss", label, 0,
                          _with_method(fov, label), keep_trace=True))
    s1 = {
        "name": "visp_s1", "preset": "visp_parity", "target": {"points": SQUARE_01},
        "initial": {"cMo": [0.15, -0.1, 1.0, *np.deg2rad([10.0, -10.0, 50.0]).tolist()]},
        "desired": {"cdMo": [0, 0, 0.75, 0, 0, 0]}, "method": "ibvs", "interaction": "current", "max_iterations": 1000,
    }
    for tag, extra in (
        ("constant_0.5", {"gain": 0.5}),
        ("adaptive_4_0.4_30", {"gain": {"at_zero": 4, "at_infinity": 0.4, "slope_at_zero": 30}}),
        ("adaptive_continuous_start", {"gain": {"at_zero": 4, "at_infinity": 0.4, "slope_at_zero": 30},
                                       "continuous_start": 4.0}),
    ):
        cases.append(Case(f"classic/visp_s1/{tag}", "classic", "visp_s1", tag, 0, {**s1, **extra}, keep_trace=True))
    return cases


#: desired camera pose of the robot cases: 0.4 m above the tag, looking straight at it
PANDA_GOAL = [0.0, 0.0, 0.4, 0.0, 0.0, 0.0]


def _panda_base(name: str, cMo: list[float], miscal: float = 0.2) -> dict[str, Any]:
    """Eye-in-hand Panda starting at its home pose (flange 0.48 m above the base plane, camera looking down),
    the tag lying below it near the base plane — the geometry of the disassembly cell's table."""
    return {
        "name": name, "camera": GAZEBO_CAMERA, "miscalibration": {"fraction": miscal}, "target": {"tag_size": 0.12},
        "robot": {"name": "panda"}, "initial": {"cMo": cMo}, "desired": {"cdMo": PANDA_GOAL},
        "noise": {"pixel_std": 0.5}, "max_iterations": 2000,
    }


CASE1 = {
    # PBVS vs HDVS (Fig. 2.10): lateral offset with a tilt, seen with 20 % wrong intrinsics
    "c1_offset_tilt": [0.12, 0.08, 0.5, 0.35, -0.4, 0.6],
    # IBVS vs HDVS (Fig. 2.11): desired features rotated 90° about the optical axis
    "c1_roll_90": [0.0, 0.0, 0.4, 0.0, 0.0, float(np.pi / 2)],
    # HVS vs HDVS (Fig. 2.12): depth change, tilt and a large roll
    "c1_far_roll": [-0.08, 0.06, 0.45, -0.3, 0.3, -1.3],
}


def case1_cases(quick: bool) -> list[Case]:
    cases = []
    for name, cMo in CASE1.items():
        for label in THESIS_METHODS + ["hdvs_as_coded"]:
            cases.append(Case(f"case1/{name}/{label}", "case1", name, label, 0,
                              _with_method(_panda_base(name, cMo), label), keep_trace=True))
    # the joint-limit-bound case again with the joint-limit avoidance secondary task (not in the thesis)
    name = "c1_far_roll_jl_avoidance"
    for label in THESIS_METHODS:
        sc = _with_method(_panda_base(name, CASE1["c1_far_roll"]), label)
        sc["robot"] = {"name": "panda", "null_space": {"joint_limit_gain": 1.0}}
        cases.append(Case(f"case1/{name}/{label}", "case1", name, label, 0, sc, keep_trace=True))
    return cases


def random_panda_pose(rng: np.random.Generator) -> list[float]:
    """Random initial tag pose in the camera frame for case 2 (tag visible, offsets of the thesis' scale)."""
    t = [rng.uniform(-0.1, 0.1), rng.uniform(-0.08, 0.08), rng.uniform(0.3, 0.55)]
    tilt = rng.uniform(-0.35, 0.35, 2)
    roll = rng.uniform(-np.pi / 2, np.pi / 2)
    return [*t, float(tilt[0]), float(tilt[1]), float(roll)]


def _visible(cMo: list[float], camera: dict[str, float], tag: float, margin: float = 20.0) -> bool:
    from visuomotor.camera import PinholeCamera
    from visuomotor.spatial import pose_from_vector

    cam = PinholeCamera(**camera)  # type: ignore[arg-type]
    h = tag / 2
    P = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]])
    T = pose_from_vector(cMo)
    uv, Z = cam.project(P @ T[:3, :3].T + T[:3, 3])
    return bool(np.all(Z > 0.05) and np.all(cam.in_image(uv, margin)))


def goal_reachable(scenario: dict[str, Any]) -> bool:
    """Whether the desired camera pose of a robot scenario has an IK solution 0.05 rad inside the joint limits."""
    from visuomotor.sim.loop import Simulation
    from visuomotor.sim.scenario import scenario_from_dict

    sim = Simulation(scenario_from_dict(scenario))
    assert sim.robot is not None
    return sim.goal_reachable(limit_margin=0.05)


def case2_cases(quick: bool) -> list[Case]:
    """Random target poses, kept only if visible at the start and the goal is reachable by the arm (IK), as the
    thesis' ten positions were positions the marker arm could present to the camera arm."""
    rng = np.random.default_rng(2022)
    poses: list[list[float]] = []
    while len(poses) < (4 if quick else 10):
        p = random_panda_pose(rng)
        if _visible(p, GAZEBO_CAMERA, 0.12) and goal_reachable(_panda_base("probe", p)):
            poses.append(p)
    cases = []
    for i, cMo in enumerate(poses):
        for label in THESIS_METHODS:
            cases.append(Case(f"case2/pose_{i}/{label}", "case2", f"pose_{i}", label, i,
                              {**_with_method(_panda_base(f"case2_pose_{i}", cMo), label), "seed": i},
                              keep_trace=i == 0))
    return cases


def case3_cases(quick: bool) -> list[Case]:
    cases = []
    for ns in (True, False):
        base = {
            "name": "case3_dynamic", "camera": GAZEBO_CAMERA, "miscalibration": {"fraction": 0.2},
            "target": {"tag_size": 0.12, "motion": {"type": "second_arm", "robot": "panda",
                                                    "amplitude": [0.35, 0.25, 0.3, 0.3, 0.35, 0.3, 0.5],
                                                    "frequency": 0.04}},
            "robot": {"name": "panda", "null_space": {"enabled": ns}},
            "initial": {"cMo": PANDA_GOAL}, "desired": {"cdMo": PANDA_GOAL},
            "noise": {"pixel_std": 0.5}, "max_iterations": 400 if quick else 1000,
        }
        for label in THESIS_METHODS:
            g = "null_space_on" if ns else "null_space_off"
            cases.append(Case(f"case3/{g}/{label}", "case3", g, label, 0, _with_method(base, label), keep_trace=True,
                              tags={"null_space": ns}))
    return cases


def shell_start(rng: np.random.Generator) -> list[float]:
    """CNS-style start (S15): camera on a shell r ∈ [0.5, 0.9] m, elevation 30–90°, any azimuth, ±90° roll,
    ±5° look-at jitter; returned as ``cMo``."""
    r = rng.uniform(0.5, 0.9)
    el = np.deg2rad(rng.uniform(30.0, 90.0))
    az = rng.uniform(0.0, 2 * np.pi)
    p = r * np.array([np.cos(el) * np.cos(az), np.cos(el) * np.sin(az), -np.sin(el)])
    z = -p / r
    x_ref = np.array([1.0, 0.0, 0.0])
    x = x_ref - (x_ref @ z) * z
    if np.linalg.norm(x) < 1e-6:
        x = np.array([0.0, 1.0, 0.0]) - z[1] * z
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.column_stack([x, y, z])
    jitter = np.deg2rad(rng.uniform(-5.0, 5.0, 2))
    roll = np.deg2rad(rng.uniform(-90.0, 90.0))
    R = R @ rotation_from_thetau([jitter[0], jitter[1], 0.0]) @ rotation_from_thetau([0.0, 0.0, roll])
    oMc = homogeneous(R, p)
    return pose_to_vector(inverse(oMc)).tolist()


RANDOM_AXES: list[tuple[str, dict[str, Any]]] = [
    ("nominal", {}),
    ("miscal_10", {"miscalibration": {"fraction": 0.1}}),
    ("miscal_20", {"miscalibration": {"fraction": 0.2}}),
    ("miscal_30", {"miscalibration": {"fraction": 0.3}}),
    ("noise_0.5px", {"noise": {"pixel_std": 0.5}}),
    ("noise_1px", {"noise": {"pixel_std": 1.0}}),
    ("noise_2px", {"noise": {"pixel_std": 2.0}}),
    ("depth_x0.7", {"depth_scale": 0.7}),
    ("depth_x1.4", {"depth_scale": 1.4}),
]


def hdvs_nn_data_config(quick: bool) -> "Any":
    """Training data of the learned HDVS for the randomized suite's goal and start distribution (calibrated)."""
    from visuomotor.learn.hdvs_data import HDVSDataConfig

    return HDVSDataConfig(
        n_samples=12_000 if quick else 76_000, camera=dict(CAMERA_600), tag_size=0.12,
        desired_cdMo=[0.0, 0.0, 0.6, 0.0, 0.0, 0.0], depth_range=(0.35, 1.0),
        roll_max=float(np.deg2rad(100.0)), tilt_max=float(np.deg2rad(60.0)), seed=7,
    )


def learned_models(hdvs_nn_model: str | dict[str, str] | None) -> dict[str, str]:
    """The learned-law files by configuration: a single path is the thesis' network."""
    return {"thesis": hdvs_nn_model} if isinstance(hdvs_nn_model, str) else dict(hdvs_nn_model or {})


def random_cases(quick: bool, hdvs_nn_model: str | dict[str, str] | None = None,
                 learned_only: bool = False) -> list[Case]:
    """The randomized suite. ``hdvs_nn_model`` adds the learned HDVS laws: a LoLiMoT file for this goal, or
    ``{"thesis": path, "camera": path, "camera30": path}``. The thesis' network (raw-error premise, 10 models)
    runs raw (``hdvs_nn``) and with its output at the goal subtracted (``hdvs_nn_zeroed``); ours (camera premise,
    10 models: ``hdvs_nn_camera``; 30 models: ``hdvs_nn_camera30``) run zeroed. ``learned_only`` keeps only the
    learned laws (suite ``random_nn``)."""
    models = learned_models(hdvs_nn_model)
    learned = [(lab, models[key], zero) for lab, key, zero in (("hdvs_nn", "thesis", False),
                                                                ("hdvs_nn_zeroed", "thesis", True),
                                                                ("hdvs_nn_camera", "camera", True),
                                                                ("hdvs_nn_camera30", "camera30", True)) if key in models]
    n = 24 if quick else 150
    rng = np.random.default_rng(150)
    starts: list[list[float]] = []
    while len(starts) < n:
        c = shell_start(rng)
        if _visible(c, CAMERA_600, 0.12, margin=5.0):
            starts.append(c)
    axes = RANDOM_AXES if not quick else [RANDOM_AXES[i] for i in (0, 2, 5, 7)]
    cases = []
    for axis, extra in axes:
        for i, cMo in enumerate(starts):
            base = {
                "name": f"random_{i}", "preset": "visp_parity", "camera": CAMERA_600, "target": {"tag_size": 0.12},
                "initial": {"cMo": cMo}, "desired": {"cdMo": [0, 0, 0.6, 0, 0, 0]}, "max_iterations": 1000,
                "seed": i, **extra,
            }
            if "miscalibration" in extra:  # signs drawn per start so the suite covers every direction of error
                signs = np.random.default_rng(10_000 + i).choice([-1.0, 1.0], 4).tolist()
                base["miscalibration"] = {**extra["miscalibration"], "signs": signs}
            for label in [] if learned_only else RANDOM_METHODS:
                cases.append(Case(f"random/{axis}/{i}/{label}", "random", axis, label, i, _with_method(base, label),
                                  tags={"start": i}))
            for label, path, zero in learned:
                sc = {**base, "method": "hdvs_nn", "hdvs_nn": {"model": path, "zero_at_goal": zero}}
                cases.append(Case(f"random/{axis}/{i}/{label}", "random", axis, label, i, sc, tags={"start": i}))
    return cases


def random_nn_cases(quick: bool, hdvs_nn_model: str | dict[str, str] | None = None) -> list[Case]:
    """The randomized suite with the learned HDVS laws only (the analytic laws' rows come from ``random``)."""
    return random_cases(quick, hdvs_nn_model, learned_only=True)


def rendered_cases(quick: bool) -> list[Case]:
    """Case-2-style Panda starts run twice: with corners from the kinematic projection (+0.5 px noise) and with
    corners detected in rendered MuJoCo frames, so the perception gap is visible."""
    rng = np.random.default_rng(404)
    poses: list[list[float]] = []
    while len(poses) < (3 if quick else 12):
        p = random_panda_pose(rng)
        if _visible(p, GAZEBO_CAMERA, 0.12, margin=30.0) and goal_reachable(_panda_base("probe", p, 0.0)):
            poses.append(p)
    cases = []
    for i, cMo in enumerate(poses):
        for label in ("ibvs_current", "pbvs", "hdvs"):
            base = _with_method(_panda_base(f"rendered_{i}", cMo, 0.0), label)
            base["max_iterations"] = 800
            rendered = {**base, "noise": {"pixel_std": 0.0}, "render": {"enabled": True}}
            cases.append(Case(f"rendered/kinematic/{i}/{label}", "rendered", "kinematic", label, i, base, tags={"start": i}))
            cases.append(Case(f"rendered/rendered/{i}/{label}", "rendered", "rendered", label, i, rendered,
                              keep_trace=i == 0, tags={"start": i}))
    return cases


SUITES = {"classic": classic_cases, "case1": case1_cases, "case2": case2_cases, "case3": case3_cases,
          "random": random_cases, "random_nn": random_nn_cases, "rendered": rendered_cases}
# what `bench servo` runs without --suites: random_nn is left out because random includes its cases
DEFAULT_SUITES = [*(s for s in SUITES if s != "random_nn"), "lolimot", "perf"]
