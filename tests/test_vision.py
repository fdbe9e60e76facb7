import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from visuomotor.camera.pinhole import project_points
from visuomotor.spatial import inverse, pose_from_vector, thetau_from_rotation
from visuomotor.vision import PoseEstimationError, estimate_pose, homography_pose

TAG = np.array([[-0.06, -0.06, 0], [0.06, -0.06, 0], [0.06, 0.06, 0], [-0.06, 0.06, 0]], dtype=float)
pose_st = st.tuples(st.floats(-0.2, 0.2), st.floats(-0.15, 0.15), st.floats(0.3, 1.5),
                    st.floats(-0.7, 0.7), st.floats(-0.7, 0.7), st.floats(-3.0, 3.0)).map(np.array)


@given(pose_st)
def test_pose_recovered_exactly_without_noise(p):
    T = pose_from_vector(p)
    s, _ = project_points(T, TAG)
    assert np.allclose(estimate_pose(s, TAG), T, atol=1e-7)
    assert np.allclose(estimate_pose(s, TAG, previous=T @ pose_from_vector([0.01, 0, 0, 0, 0.02, 0])), T, atol=1e-7)


def test_pose_error_with_pixel_noise_is_small():
    rng = np.random.default_rng(0)
    T = pose_from_vector([0.05, -0.02, 0.6, 0.2, -0.1, 0.4])
    s, _ = project_points(T, TAG)
    errs = []
    for _ in range(50):
        noisy = s + rng.normal(0, 0.5 / 600, s.shape)  # 0.5 px at 600 px focal length
        E = estimate_pose(noisy, TAG)
        errs.append(np.linalg.norm(E[:3, 3] - T[:3, 3]))
    assert np.median(errs) < 0.005


def test_homography_needs_planar_points_and_four_of_them():
    s, _ = project_points(pose_from_vector([0, 0, 1, 0, 0, 0]), TAG)
    with pytest.raises(PoseEstimationError, match="≥ 4"):
        homography_pose(s[:3], TAG[:3])
    with pytest.raises(PoseEstimationError, match="z = 0"):
        homography_pose(s, TAG + np.array([0, 0, 0.1]))
    with pytest.raises(PoseEstimationError, match="finite"):
        estimate_pose(np.full((4, 2), np.nan), TAG)


def test_miscalibration_biases_the_pose():
    """A 20 % focal-length error becomes a ~20 % depth error of the estimate (why PBVS needs calibration)."""
    T = pose_from_vector([0.0, 0.0, 0.8, 0.0, 0.0, 0.0])
    s, _ = project_points(T, TAG)
    E = estimate_pose(s * (1 / 0.8), TAG)  # pixels converted with a focal length 20 % short
    assert np.isclose(E[2, 3], 0.8 * 0.8, rtol=1e-6)
    assert np.linalg.norm(thetau_from_rotation((E @ inverse(T))[:3, :3])) < 1e-6
