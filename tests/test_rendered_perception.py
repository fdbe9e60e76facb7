"""Rendered perception (issue 4, first part): generated MuJoCo scene, AprilTag detection, tag pose."""

import os

import numpy as np
import pytest

os.environ.setdefault("MUJOCO_GL", "egl")

from visuomotor.camera import PinholeCamera  # noqa: E402
from visuomotor.robots import panda, ur10e  # noqa: E402
from visuomotor.spatial import inverse, pose_from_vector, thetau_from_rotation  # noqa: E402
from visuomotor.vision.apriltag import detect_tags, marker_bits, tag_pose  # noqa: E402

mujoco = pytest.importorskip("mujoco")
from visuomotor.sim.mujoco_scene import TAG_ON_FLANGE, build_two_arm_scene, make_renderer, render  # noqa: E402

CAM = PinholeCamera(600, 600, 330, 230, 640, 480)
EMC = pose_from_vector([0.05, -0.05, 0.04, 0, 0, -np.pi / 4])
TAG = 0.12


def scene_for(cMo, robot=None, q_marker=None):
    robot = robot or panda()
    q1 = robot.q_home
    wMo = robot.fk(q1) @ EMC @ cMo
    q2 = robot.q_home if q_marker is None else q_marker
    base = wMo @ inverse(robot.fk(q2) @ TAG_ON_FLANGE)
    sc = build_two_arm_scene(robot, robot, CAM, EMC, base, tag_size=TAG, tag_id=7)
    sc.set_joints(q1, q2)
    return sc, wMo


def test_generated_chain_matches_our_kinematics():
    for robot in (panda(), ur10e()):
        sc, wMo = scene_for(pose_from_vector([0, 0, 0.5, 0, 0, 0]), robot)
        q = robot.q_home + 0.2
        sc.set_joints(q, robot.q_home)
        assert np.allclose(sc.body_pose("cam_flange"), robot.fk(q), atol=1e-9)


def test_marker_bits_and_bad_id():
    b = marker_bits(7)
    assert b.shape == (8, 8) and not b[0].any() and not b[:, 0].any()  # black border
    with pytest.raises(ValueError, match="tag_id"):
        marker_bits(10_000)


@pytest.mark.parametrize("pose", [
    [0.02, -0.01, 0.5, 0.1, -0.15, 0.4],
    [-0.05, 0.04, 0.35, -0.3, 0.2, -1.2],
    [0.0, 0.0, 0.8, 0.4, 0.0, 2.5],
])
def test_rendered_tag_is_detected_at_its_projected_corners_and_pose(pose):
    cMo = pose_from_vector(pose)
    sc, _ = scene_for(cMo)
    img = render(sc, make_renderer(sc))
    dets = detect_tags(img)
    assert [d.tag_id for d in dets] == [7]
    h = TAG / 2
    P = np.array([[-h, -h, 0], [h, -h, 0], [h, h, 0], [-h, h, 0]])
    uv, _ = CAM.project(P @ cMo[:3, :3].T + cMo[:3, 3])
    err = np.linalg.norm(dets[0].corners - uv, axis=1)
    assert err.max() < 1.5  # pixels (same corner order as the model)
    T, rms = tag_pose(dets[0].corners, CAM.K, TAG)
    assert rms < 1.0
    assert np.linalg.norm(T[:3, 3] - cMo[:3, 3]) < 0.01 * cMo[2, 3]  # < 1 % of the distance
    assert np.degrees(np.linalg.norm(thetau_from_rotation(T[:3, :3] @ cMo[:3, :3].T))) < 3.0


def test_detection_input_checks_and_empty_images():
    assert detect_tags(np.zeros((48, 64, 3), np.uint8)) == []
    with pytest.raises(ValueError, match="uint8"):
        detect_tags(np.zeros((48, 64), np.float32))
    with pytest.raises(ValueError, match="shape"):
        detect_tags(np.zeros((4, 48, 64, 3), np.uint8))
    with pytest.raises(ValueError, match="tag_size"):
        tag_pose(np.zeros((4, 2)), CAM.K, -1.0)


def test_rendered_closed_loop_converges_and_reports_stages(tmp_path):
    from visuomotor.sim.loop import simulate
    from visuomotor.sim.scenario import ScenarioError, scenario_from_dict

    base = {"camera": {"px": 554.256, "py": 554.256, "u0": 320, "v0": 240}, "target": {"tag_size": 0.12},
            "robot": "panda", "initial": {"cMo": [0.05, -0.03, 0.45, 0.1, -0.1, 0.4]},
            "desired": {"cdMo": [0, 0, 0.4, 0, 0, 0]}, "method": "hdvs", "max_iterations": 600,
            "render": {"enabled": True, "video": str(tmp_path / "run.gif"), "video_every": 50}}
    s = simulate(scenario_from_dict(base)).summary
    assert s["converged"] and s["detection_rate"] == 1.0 and s["final_position_error_m"] < 0.01
    assert s["render_ms"] > 0 and s["detect_ms"] > 0 and (tmp_path / "run.gif").is_file()
    with pytest.raises(ScenarioError, match="needs a robot"):
        scenario_from_dict({**base, "robot": None})
    with pytest.raises(ScenarioError, match="tag_size"):
        scenario_from_dict({**base, "target": {"points": [[-0.1, -0.1, 0], [0.1, -0.1, 0], [0.1, 0.1, 0], [-0.1, 0.1, 0]]}})


def test_marker_lost_gives_zero_twist():
    from visuomotor.sim.loop import simulate
    from visuomotor.sim.scenario import scenario_from_dict

    # the marker arm moves the tag out of view quickly: lost frames command zero and end the run
    r = simulate(scenario_from_dict({
        "camera": {"px": 554.256, "py": 554.256, "u0": 320, "v0": 240}, "robot": "panda", "method": "hdvs",
        "target": {"tag_size": 0.12, "motion": {"type": "second_arm", "amplitude": [1.2, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                                               "frequency": 0.5}},
        "initial": {"cMo": [0, 0, 0.4, 0, 0, 0]}, "desired": {"cdMo": [0, 0, 0.4, 0, 0, 0]}, "max_iterations": 200,
        "max_lost_steps": 3, "render": {"enabled": True},
    }))
    assert r.summary["status"] == "features_lost" and r.summary["detection_rate"] < 1.0
    assert np.allclose(r.twist[-3:], 0.0)


def test_rendered_suite_pairs_kinematic_and_rendered_runs():
    from visuomotor.bench.cases import rendered_cases

    cases = rendered_cases(quick=True)
    kin = {(c.seed, c.label): c for c in cases if c.group == "kinematic"}
    ren = {(c.seed, c.label): c for c in cases if c.group == "rendered"}
    assert kin.keys() == ren.keys() and len(kin) == 9
    for key, c in ren.items():
        assert c.scenario["render"]["enabled"] and c.scenario["initial"] == kin[key].scenario["initial"]


def test_ur10e_camera_arm_variant():
    from visuomotor.sim.loop import simulate
    from visuomotor.sim.scenario import scenario_from_dict

    s = simulate(scenario_from_dict({
        "camera": {"px": 554.256, "py": 554.256, "u0": 320, "v0": 240}, "target": {"tag_size": 0.12}, "robot": "ur10e",
        "initial": {"cMo": [0.05, -0.03, 0.45, 0.1, -0.1, 0.4]}, "desired": {"cdMo": [0, 0, 0.4, 0, 0, 0]},
        "method": "hdvs", "max_iterations": 600, "render": {"enabled": True},
    })).summary
    assert s["converged"] and s["detection_rate"] == 1.0 and s["joint_limit_violations"] == 0


def test_rendering_domain_randomization_changes_the_image_not_the_detection():
    from visuomotor.sim.mujoco_scene import SceneRandomization

    cMo = pose_from_vector([0.02, -0.01, 0.5, 0.1, -0.15, 0.4])
    robot = panda()
    wMo = robot.fk(robot.q_home) @ EMC @ cMo
    base = wMo @ inverse(robot.fk(robot.q_home) @ TAG_ON_FLANGE)
    images = []
    for seed in (0, 1):
        sc = build_two_arm_scene(robot, robot, CAM, EMC, base, tag_size=TAG, tag_id=7,
                                 randomization=SceneRandomization(seed=seed, distractors=10))
        sc.set_joints(robot.q_home, robot.q_home)
        img = render(sc, make_renderer(sc))
        images.append(img)
        assert [d.tag_id for d in detect_tags(img)] == [7]
    assert np.abs(images[0].astype(int) - images[1].astype(int)).mean() > 1.0
    with pytest.raises(ValueError, match="lights"):
        SceneRandomization(lights=20)


@pytest.mark.parametrize("backend", ["bogus", "osmesa_missing"])
def test_missing_gl_gives_a_clear_error(backend):
    import subprocess
    import sys

    code = ("from visuomotor.sim.mujoco_scene import build_two_arm_scene, make_renderer\n"
            "from visuomotor.robots import panda\nfrom visuomotor.camera import PinholeCamera\nimport numpy as np\n"
            "r = panda(); sc = build_two_arm_scene(r, r, PinholeCamera(600, 600, 320, 240), np.eye(4), np.eye(4))\n"
            "make_renderer(sc)\n")
    env = {**os.environ, "MUJOCO_GL": "bogus" if backend == "bogus" else "osmesa", "PYOPENGL_PLATFORM": "osmesa"}
    if backend == "osmesa_missing":
        env["LD_LIBRARY_PATH"] = "/nonexistent"
    proc = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True)
    if proc.returncode == 0:
        pytest.skip(f"an OpenGL backend for {backend} is available here")
    assert "MUJOCO_GL" in proc.stderr and "egl" in proc.stderr
