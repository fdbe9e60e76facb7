import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from visuomotor.spatial import (
    exp_map,
    inverse,
    pose_from_vector,
    pose_to_vector,
    rotation_from_thetau,
    skew,
    thetau_from_rotation,
    twist_transform,
    unskew,
)

vec3 = st.lists(st.floats(-3, 3), min_size=3, max_size=3).map(np.array)
angle = st.floats(0.0, np.pi)


def _unit(v):
    n = np.linalg.norm(v)
    return v / n if n > 1e-6 else np.array([0.0, 0.0, 1.0])


@given(vec3, angle)
def test_rotation_matches_scipy(axis, theta):
    w = _unit(axis) * theta
    assert np.allclose(rotation_from_thetau(w), Rotation.from_rotvec(w).as_matrix(), atol=1e-12)


@given(vec3, angle)
def test_thetau_round_trip_including_pi(axis, theta):
    w = _unit(axis) * theta
    R = rotation_from_thetau(w)
    w2 = thetau_from_rotation(R)
    assert np.linalg.norm(w2) <= np.pi + 1e-12
    assert np.allclose(rotation_from_thetau(w2), R, atol=1e-9)
    if theta < np.pi - 1e-3:
        assert np.allclose(w2, w, atol=1e-9)


@pytest.mark.parametrize("eps", [1e-2, 1e-4, 1e-6, 1e-9, 0.0])
def test_thetau_near_pi(eps):
    w = _unit(np.array([0.3, -0.5, 0.8])) * (np.pi - eps)
    R = rotation_from_thetau(w)
    assert np.allclose(rotation_from_thetau(thetau_from_rotation(R)), R, atol=1e-9)


def test_skew_and_unskew():
    a, b = np.array([1.0, -2.0, 0.5]), np.array([0.3, 0.2, -1.0])
    assert np.allclose(skew(a) @ b, np.cross(a, b))
    assert np.allclose(unskew(skew(a)), a)


@given(st.lists(st.floats(-2, 2), min_size=6, max_size=6), st.floats(0.001, 1.0))
def test_exp_map_matches_matrix_exponential(xi, dt):
    xi = np.array(xi)
    X = np.zeros((4, 4))
    X[:3, :3] = skew(xi[3:])
    X[:3, 3] = xi[:3]
    assert np.allclose(exp_map(xi, dt), expm(X * dt), atol=1e-10)


def test_exp_map_small_rotation_branch():
    xi = np.array([0.1, 0.2, 0.3, 1e-12, 0.0, 0.0])
    assert np.allclose(exp_map(xi, 1.0)[:3, 3], xi[:3])


@given(st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_pose_vector_round_trip_and_inverse(p):
    p = np.array(p)
    T = pose_from_vector(p)
    assert np.allclose(pose_to_vector(T), p, atol=1e-9)
    assert np.allclose(T @ inverse(T), np.eye(4), atol=1e-12)


def test_pose_vector_validates_input():
    with pytest.raises(ValueError, match="pose vector"):
        pose_from_vector([0, 0, 1])
    with pytest.raises(ValueError, match="finite"):
        pose_from_vector([0, 0, np.nan, 0, 0, 0])


@given(st.lists(st.floats(-1, 1), min_size=6, max_size=6), st.lists(st.floats(-1, 1), min_size=6, max_size=6))
def test_twist_transform_maps_rigid_motion(p, v):
    """aVb v_b is the twist of the same rigid motion seen from frame a (finite differences of aMb)."""
    aMb = pose_from_vector(np.array(p))
    v_b = np.array(v)
    h = 1e-7
    # frame b moves by the body twist v_b; a point fixed to b, located at a's origin, moves with (aVb v_b)[:3]
    aMb2 = aMb @ exp_map(v_b, h)
    # motion of the rigid body expressed in a: aMb2 = exp(v_a h) aMb, v_a as a twist in frame a (at a's origin)
    D = aMb2 @ inverse(aMb)
    v_a_fd = np.concatenate([D[:3, 3], thetau_from_rotation(D[:3, :3])]) / h
    # for the spatial twist ξ = (v, ω) with D ≈ I + [ω]× h, t ≈ v h: aVb v_b gives (v + ... ) at a's origin
    v_a = twist_transform(aMb) @ v_b
    assert np.allclose(v_a_fd, v_a, atol=1e-5)
