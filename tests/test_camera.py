import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from visuomotor.camera import Distortion, PinholeCamera, project_points
from visuomotor.spatial import pose_from_vector

CAM = PinholeCamera(px=800, py=780, u0=320, v0=240, width=640, height=480)
xy_st = st.lists(st.tuples(st.floats(-0.4, 0.4), st.floats(-0.3, 0.3)), min_size=1, max_size=8).map(np.array)


@given(xy_st)
def test_pixel_normalized_round_trip(xy):
    assert np.allclose(CAM.pixel_to_normalized(CAM.normalized_to_pixel(xy)), xy, atol=1e-12)


@given(xy_st)
def test_opencv_distortion_round_trip(xy):
    cam = PinholeCamera(800, 800, 320, 240, distortion=Distortion("opencv", k1=-0.2, k2=0.05, p1=1e-3, p2=-5e-4, k3=0.01))
    uv = cam.normalized_to_pixel(xy)
    assert np.allclose(cam.pixel_to_normalized(uv), xy, atol=1e-8)


def test_visp_distortion_formulas():
    """Thesis eqs. 7.3–7.6: kud for metres→pixels, kdu for pixels→metres (two separate coefficients)."""
    cam = PinholeCamera(800, 700, 320, 240, distortion=Distortion("visp", kud=-0.1, kdu=0.12))
    x, y = 0.2, -0.1
    u, v = cam.normalized_to_pixel([[x, y]])[0]
    r2 = x * x + y * y
    assert np.isclose(u, 320 + x * 800 * (1 - 0.1 * r2)) and np.isclose(v, 240 + y * 700 * (1 - 0.1 * r2))
    xm, ym = cam.pixel_to_normalized([[u, v]])[0]
    rp2 = ((u - 320) / 800) ** 2 + ((v - 240) / 700) ** 2
    assert np.isclose(xm, (u - 320) * (1 + 0.12 * rp2) / 800) and np.isclose(ym, (v - 240) * (1 + 0.12 * rp2) / 700)
    # kdu ≈ −kud inverts to first order
    assert abs(xm - x) < 2e-3


def test_projection_and_visibility():
    P = np.array([[0.0, 0.0, 1.0], [0.5, 0.0, 1.0], [0.0, 0.0, -1.0]])
    uv, Z = CAM.project(P)
    assert np.allclose(uv[0], [320, 240]) and np.allclose(uv[1], [720, 240])
    assert np.all(np.isnan(uv[2])) and Z[2] == -1.0
    assert CAM.in_image(uv).tolist() == [True, False, False]
    xy, Z = project_points(pose_from_vector([0, 0, 2, 0, 0, 0]), [[0.2, 0.4, 0.0]])
    assert np.allclose(xy, [[0.1, 0.2]]) and np.allclose(Z, [2.0])


def test_miscalibration():
    b = CAM.miscalibrated(0.2)
    assert np.isclose(b.px, 640) and np.isclose(b.py, 624) and np.isclose(b.u0, 384) and np.isclose(b.v0, 288)
    assert CAM.miscalibrated(0.0) == CAM
    with pytest.raises(ValueError, match="fraction"):
        CAM.miscalibrated(1.5)
    with pytest.raises(ValueError, match="signs"):
        CAM.miscalibrated(0.1, signs=[2, 0, 0, 0])


def test_camera_validation():
    with pytest.raises(ValueError, match="camera.px"):
        PinholeCamera(px=-1, py=800, u0=320, v0=240)
    with pytest.raises(ValueError, match="camera.width"):
        PinholeCamera(px=800, py=800, u0=320, v0=240, width=0)
    with pytest.raises(ValueError, match="distortion.model"):
        Distortion(model="fisheye")  # type: ignore[arg-type]
    assert np.isclose(PinholeCamera.from_fov(640, 480, 60).px, 554.256, atol=1e-3)


def test_folding_distortion_is_rejected():
    with pytest.raises(ValueError, match="not invertible"):
        PinholeCamera(800, 800, 320, 240, distortion=Distortion("opencv", k1=-5.0))
    with pytest.raises(ValueError, match="not invertible"):
        PinholeCamera(800, 800, 320, 240, distortion=Distortion("visp", kud=-3.0, kdu=3.0))
    PinholeCamera(800, 800, 320, 240, distortion=Distortion("opencv", k1=-0.3, k2=0.1))  # a real lens is fine
