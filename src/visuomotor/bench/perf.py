"""Timings: µs per control step of each law on the Panda, and simulator steps per second (one core)."""

from __future__ import annotations

import time
from typing import Any

import numpy as np

from visuomotor.bench.cases import GAZEBO_CAMERA, LABELS, THESIS_METHODS, learned_models
from visuomotor.camera.pinhole import project_points
from visuomotor.servo import Measurement
from visuomotor.sim.loop import Simulation
from visuomotor.sim.scenario import scenario_from_dict
from visuomotor.spatial import pose_from_vector
from visuomotor.vision import estimate_pose


def _timeit(fn: Any, repeat: int, rounds: int = 5) -> dict[str, float]:
    """Per-call time in µs: ``rounds`` rounds of ``repeat/rounds`` calls; ``median_us`` is the lowest round median
    (robust to bursts of load from other processes on a shared machine), ``p95_us``/``mean_us`` over all calls."""
    fn()
    per_round = max(1, repeat // rounds)
    samples = np.empty((rounds, per_round))
    for r in range(rounds):
        for i in range(per_round):
            t0 = time.perf_counter()
            fn()
            samples[r, i] = time.perf_counter() - t0
    us = samples * 1e6
    return {"median_us": float(np.min(np.median(us, axis=1))), "mean_us": float(np.mean(us)),
            "p95_us": float(np.percentile(us, 95))}


def control_step_timings(repeat: int = 2000, hdvs_nn_model: str | dict[str, str] | None = None) -> dict[str, Any]:
    """Per law: time of ``Servo.compute`` + ``EyeInHandController.command`` (FK, Jacobian, DLS, null space,
    limits) on the Panda at a typical measurement; plus the pose-estimation (tracking) time. With LoLiMoT
    model(s) (a path, or ``{"thesis": path, "camera": path, "camera30": path}``) the learned HDVS laws are timed
    too (at a measurement of the goal they were trained for)."""
    from visuomotor.learn.hdvs_nn import HDVSNN
    from visuomotor.servo import AdaptiveGain, Servo

    out: dict[str, Any] = {}
    for key, path in learned_models(hdvs_nn_model).items():
        law = HDVSNN(path, zero_at_goal=True)
        s_star = law.s_star_train
        ref = Simulation(scenario_from_dict({
            "camera": GAZEBO_CAMERA, "target": {"tag_size": 0.12}, "robot": {"name": "panda"},
            "initial": {"cMo": [0.05, -0.03, 0.7, 0.2, -0.15, 0.6]}, "desired": {"cdMo": [0, 0, 0.5, 0, 0, 0]},
        }))
        m_nn = Measurement(s_star + 0.02, s_star, np.full(4, 0.6), np.full(4, 0.6))
        servo_nn, ctrl_nn = Servo(law, AdaptiveGain()), ref.controller
        assert ctrl_nn is not None
        out["hdvs_nn_zeroed" if key == "thesis" else f"hdvs_nn_{key}"] = {
            "law": _timeit(lambda: servo_nn.compute(m_nn), repeat),
            "law_plus_robot": _timeit(lambda: ctrl_nn.command(ref.q0, servo_nn.compute(m_nn).twist, 0.025), repeat),
        }
    for label in THESIS_METHODS + ["ibvs_mean", "partitioned", "hdvs_as_coded"]:
        method, interaction = LABELS[label]
        sc = scenario_from_dict({
            "camera": GAZEBO_CAMERA, "target": {"tag_size": 0.12}, "robot": {"name": "panda"},
            "initial": {"cMo": [0.05, -0.03, 0.7, 0.2, -0.15, 0.6]}, "desired": {"cdMo": [0, 0, 0.5, 0, 0, 0]},
            "method": method, "interaction": interaction,
        })
        sim = Simulation(sc)
        s, Z = project_points(sim.cMo0, sim.points)
        m = Measurement(s, sim.s_star, Z, sim.Z_star, sim.cMo0, sim.cdMo_est, sim.points)
        q = sim.q0
        servo, ctrl = sim.servo, sim.controller
        assert ctrl is not None

        def law_only() -> None:
            servo.compute(m)

        def step() -> None:
            ctrl.command(q, servo.compute(m).twist, sc.dt)

        out[label] = {"law": _timeit(law_only, repeat), "law_plus_robot": _timeit(step, repeat)}
    sim = Simulation(scenario_from_dict({
        "camera": GAZEBO_CAMERA, "target": {"tag_size": 0.12},
        "initial": {"cMo": [0.05, -0.03, 0.7, 0.2, -0.15, 0.6]}, "desired": {"cdMo": [0, 0, 0.5, 0, 0, 0]},
    }))
    s, _ = project_points(sim.cMo0, sim.points)
    # tracking as in a servo loop: the previous estimate is one control step (≈1 mm, 0.3°) away and the corners
    # carry 0.5 px of noise
    prev = sim.cMo0 @ pose_from_vector([0.001, -0.0008, 0.001, 0.004, -0.003, 0.005])
    rng = np.random.default_rng(0)
    noisy = [s + rng.normal(0.0, 0.5 / GAZEBO_CAMERA["px"], s.shape) for _ in range(64)]
    counter = iter(range(10**9))
    out["pose_estimation_tracking"] = _timeit(
        lambda: estimate_pose(noisy[next(counter) % 64], sim.points, previous=prev), repeat)
    out["pose_estimation_cold"] = _timeit(lambda: estimate_pose(s, sim.points), repeat // 4)
    return out


def simulator_throughput(steps: int = 3000, repeats: int = 5) -> dict[str, Any]:
    """Closed-loop steps per second (everything: projection, noise, pose estimation, law, integration,
    recording and the run summary); the median over ``repeats`` runs of ``steps`` steps."""
    out: dict[str, Any] = {}
    for robot in (None, "panda"):
        for label in ("ibvs_current", "hdvs"):
            for pose_est in ("pnp", "true"):
                method, interaction = LABELS[label]
                data = {
                    "camera": GAZEBO_CAMERA, "target": {"tag_size": 0.12}, "robot": robot,
                    "initial": {"cMo": [0.05, -0.03, 0.7, 0.2, -0.15, 0.6]},
                    "desired": {"cdMo": [0, 0, 0.5, 0, 0, 0]}, "method": method, "interaction": interaction,
                    "max_iterations": steps, "stop": {"error_sq_below": 1e-30}, "noise": {"pixel_std": 0.5},
                    "pose_estimation": pose_est, "dt": 0.005,
                }
                sim = Simulation(scenario_from_dict(data))
                rates = []
                for _ in range(repeats):  # median of repeated runs: this machine's timings are noisy
                    t0 = time.perf_counter()
                    res = sim.run()
                    wall = time.perf_counter() - t0
                    n = res.summary["iterations"] + 1
                    rates.append(n / wall)
                key = f"{'free_camera' if robot is None else robot}/{label}/pose_{pose_est}"
                out[key] = {"steps": n, "steps_per_s": float(np.median(rates)), "steps_per_s_best": float(max(rates)),
                            "repeats": repeats, "status": res.summary["status"]}
    return out


def rendered_loop_rate(steps: int = 200) -> dict[str, Any]:
    """Full rendered loop (render + detect + PnP + control + robot) at 640×480 and 320×240, per-stage means."""
    try:
        import visuomotor.sim.mujoco_scene  # noqa: F401  (sets the default MUJOCO_GL before MuJoCo loads)
    except ImportError:  # pragma: no cover
        return {}
    out: dict[str, Any] = {}
    for w, h, f in ((640, 480, 554.256), (320, 240, 277.128)):
        data = {
            "camera": {"px": f, "py": f, "u0": w / 2, "v0": h / 2, "width": w, "height": h},
            "target": {"tag_size": 0.12}, "robot": "panda", "method": "hdvs",
            "initial": {"cMo": [0.05, -0.03, 0.45, 0.1, -0.1, 0.4]}, "desired": {"cdMo": [0, 0, 0.4, 0, 0, 0]},
            "max_iterations": steps, "stop": {"error_sq_below": 1e-30}, "render": {"enabled": True},
        }
        sim = Simulation(scenario_from_dict(data))
        t0 = time.perf_counter()
        res = sim.run()
        wall = time.perf_counter() - t0
        n = res.summary["iterations"] + 1
        s = res.summary
        out[f"{w}x{h}"] = {"hz": n / wall, "render_ms": s["render_ms"], "detect_ms": s["detect_ms"],
                           "control_us": s["step_time_us"], "detection_rate": s["detection_rate"], "steps": n}
    return out


def detection_sweep(distances: tuple[float, ...] = (0.3, 0.5, 0.8, 1.2),
                    tilts_deg: tuple[float, ...] = (0.0, 20.0, 40.0, 60.0)) -> list[dict[str, Any]]:
    """Corner error (px) and pose error (mm, °) of the rendered AprilTag against ground truth (640×480, 0.12 m tag)."""
    try:
        from visuomotor.sim.mujoco_scene import TAG_ON_FLANGE, build_two_arm_scene, make_renderer, render
    except ImportError:  # pragma: no cover
        return []
    from visuomotor.camera import PinholeCamera
    from visuomotor.robots import panda
    from visuomotor.spatial import inverse, thetau_from_rotation
    from visuomotor.vision.apriltag import detect_tags, tag_pose

    cam = PinholeCamera(GAZEBO_CAMERA["px"], GAZEBO_CAMERA["py"], GAZEBO_CAMERA["u0"], GAZEBO_CAMERA["v0"], 640, 480)
    robot = panda()
    eMc = pose_from_vector([0.05, -0.05, 0.04, 0.0, 0.0, -np.pi / 4])
    wMc = robot.fk(robot.q_home) @ eMc
    h = 0.06
    P = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]])
    rows = []
    scene = renderer = None
    for dist in distances:
        for tilt in tilts_deg:
            cMo = pose_from_vector([0.0, 0.0, dist, float(np.deg2rad(tilt)), 0.0, 0.3])
            base = wMc @ cMo @ inverse(robot.fk(robot.q_home) @ TAG_ON_FLANGE)
            scene = build_two_arm_scene(robot, robot, cam, eMc, base, tag_size=0.12)
            renderer = make_renderer(scene)
            scene.set_joints(robot.q_home, robot.q_home)
            dets = detect_tags(render(scene, renderer))
            row: dict[str, Any] = {"distance_m": dist, "tilt_deg": tilt, "detected": bool(dets)}
            if dets:
                uv, _ = cam.project(P @ cMo[:3, :3].T + cMo[:3, 3])
                T, _ = tag_pose(dets[0].corners, cam.K, 0.12)
                row.update({
                    "corner_error_px": float(np.max(np.linalg.norm(dets[0].corners - uv, axis=1))),
                    "position_error_mm": float(1000 * np.linalg.norm(T[:3, 3] - cMo[:3, 3])),
                    "rotation_error_deg": float(np.degrees(np.linalg.norm(thetau_from_rotation(T[:3, :3] @ cMo[:3, :3].T)))),
                })
            rows.append(row)
            renderer.close()
    return rows
