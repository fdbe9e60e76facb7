"""Camera and hand-eye calibration (thesis §7.1) on rendered chessboard views."""

import os

import numpy as np
import pytest
import yaml

os.environ.setdefault("MUJOCO_GL", "egl")
pytest.importorskip("mujoco")

from visuomotor.camera import PinholeCamera  # noqa: E402
from visuomotor.cli import main  # noqa: E402
from visuomotor.robots import panda  # noqa: E402
from visuomotor.sim.calibration_scene import render_calibration_views  # noqa: E402
from visuomotor.sim.scenario import scenario_from_dict  # noqa: E402
from visuomotor.spatial import pose_from_vector, pose_to_vector, thetau_from_rotation  # noqa: E402
from visuomotor.vision.calibration import calibrate_hand_eye, calibrate_intrinsics  # noqa: E402

CAM = PinholeCamera(600, 600, 330, 230, 640, 480)
EMC = pose_from_vector([0.05, -0.05, 0.04, 0.0, 0.0, -np.pi / 4])


@pytest.fixture(scope="module")
def views():
    return render_calibration_views(panda(), CAM, EMC, n_views=12, seed=1)


def test_intrinsics_and_hand_eye_are_recovered(views):
    res = calibrate_intrinsics(views.images, (9, 6), 0.03)
    assert res.rms_px < 0.3 and len(res.used) == 12
    K = res.K
    assert abs(K[0, 0] - 600) < 1.5 and abs(K[1, 1] - 600) < 1.5
    assert abs(K[0, 2] - 330) < 1.0 and abs(K[1, 2] - 230) < 1.0
    for est, i in zip(res.cMt, res.used):
        assert np.linalg.norm(est[:3, 3] - views.cMt_true[i][:3, 3]) < 0.003
    wMe = [views.wMe[i] for i in res.used]
    for method in ("tsai", "park", "horaud", "daniilidis"):
        E = calibrate_hand_eye(wMe, res.cMt, method)
        assert np.linalg.norm(E[:3, 3] - EMC[:3, 3]) < 1e-3
        assert np.degrees(np.linalg.norm(thetau_from_rotation(E[:3, :3] @ EMC[:3, :3].T))) < 0.2


def test_calibration_input_errors(views):
    with pytest.raises(ValueError, match="at least 5 views"):
        calibrate_intrinsics(views.images[:3], (9, 6), 0.03)
    with pytest.raises(ValueError, match="found in 0"):
        calibrate_intrinsics([np.zeros((480, 640, 3), np.uint8)] * 6, (9, 6), 0.03)
    with pytest.raises(ValueError, match="at least 3 views"):
        calibrate_hand_eye(views.wMe[:2], views.cMt_true[:2])
    with pytest.raises(ValueError, match="method"):
        calibrate_hand_eye(views.wMe, views.cMt_true, "magic")


def test_cli_on_a_folder_of_images_and_poses(views, tmp_path):
    import cv2

    folder = tmp_path / "imgs"
    folder.mkdir()
    for i, img in enumerate(views.images):
        cv2.imwrite(str(folder / f"view_{i:02d}.png"), img[..., ::-1])
    poses = tmp_path / "poses.yaml"
    poses.write_text(yaml.safe_dump([pose_to_vector(T).tolist() for T in views.wMe]))
    cam_yaml, emc_yaml = tmp_path / "camera.yaml", tmp_path / "eMc.yaml"
    assert main(["calibrate", "intrinsic", "--images", str(folder), "--out", str(cam_yaml)]) == 0
    assert main(["calibrate", "handeye", "--images", str(folder), "--poses", str(poses), "--out", str(emc_yaml)]) == 0
    cam = yaml.safe_load(cam_yaml.read_text())["camera"]
    scenario_from_dict({"camera": cam, "initial": {"cMo": [0, 0, 0.5, 0, 0, 0]}, "desired": {"cdMo": [0, 0, 0.4, 0, 0, 0]}})
    eMc = yaml.safe_load(emc_yaml.read_text())["eMc"]
    assert np.linalg.norm(np.array(eMc[:3]) - EMC[:3, 3]) < 1e-3
    assert "&id" not in emc_yaml.read_text() and "*id" not in emc_yaml.read_text()  # no YAML anchors
    assert main(["calibrate", "handeye", "--images", str(folder), "--out", str(emc_yaml)]) == 2  # poses missing


def test_the_calibration_figures_the_docs_quote_hold_with_the_defaults(tmp_path):
    """docs/calibration.md quotes the defaults' figures (0.356 px RMS, px/py within 0.75 px, principal point
    within 1.07 px; eMc within 1.18-1.28 mm / 0.08°): a regression past them, with a tenth of margin, fails."""
    import yaml

    from visuomotor.cli import main

    cam, emc = tmp_path / "cam.yaml", tmp_path / "emc.yaml"
    assert main(["calibrate", "intrinsic", "--out", str(cam)]) == 0
    c = yaml.safe_load(cam.read_text())
    assert c["reprojection_rms_px"] <= 0.39 and c["views_used"] == 20
    err = c["error_vs_truth_px"]
    assert abs(err["px"]) <= 0.83 and abs(err["py"]) <= 0.83
    assert abs(err["u0"]) <= 1.18 and abs(err["v0"]) <= 1.18
    assert main(["calibrate", "handeye", "--out", str(emc)]) == 0
    for method, r in yaml.safe_load(emc.read_text())["all_methods"].items():
        assert r["translation_error_mm"] <= 1.41 and r["rotation_error_deg"] <= 0.093, method
