"""Every interaction matrix against finite differences of the feature under a small camera twist."""

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from visuomotor.camera.pinhole import project_points
from visuomotor.features import (
    L_omega,
    check_points,
    log_depth_interaction,
    point_interaction,
    thetau_interaction,
    translation_interaction,
)
from visuomotor.spatial import exp_map, inverse, pose_from_vector, skew, thetau_from_rotation

H = 1e-6
pose = st.tuples(
    st.floats(-0.2, 0.2), st.floats(-0.2, 0.2), st.floats(0.6, 2.0),
    st.floats(-0.8, 0.8), st.floats(-0.8, 0.8), st.floats(-2.5, 2.5),
).map(lambda p: pose_from_vector(np.array(p)))
points = st.lists(st.tuples(st.floats(-0.15, 0.15), st.floats(-0.15, 0.15), st.floats(-0.05, 0.05)),
                  min_size=1, max_size=6).map(np.array)


def _moved(cMo, k):
    v = np.zeros(6)
    v[k] = 1.0
    return exp_map(-v, H) @ cMo  # camera moved by v for H seconds: cMo ← exp(v H)⁻¹ cMo


@given(pose, points)
def test_point_interaction(cMo, P):
    xy, Z = project_points(cMo, P)
    L = point_interaction(xy, Z)
    for k in range(6):
        xy2, _ = project_points(_moved(cMo, k), P)
        assert np.allclose((xy2 - xy).ravel() / H, L[:, k], atol=2e-4)


def test_thesis_eq_2_1_sign_is_wrong():
    """Errata A1: the printed matrix is the negative of the one matching the kinematics."""
    cMo = pose_from_vector([0.05, 0.02, 1.0, 0.1, 0.1, 0.2])
    P = np.array([[0.1, -0.05, 0.0]])
    xy, Z = project_points(cMo, P)
    fd = (project_points(_moved(cMo, 0), P)[0] - xy).ravel() / H
    assert np.allclose(fd, point_interaction(xy, Z)[:, 0], atol=1e-4)
    assert not np.allclose(fd, -point_interaction(xy, Z)[:, 0], atol=1e-4)


@given(pose, points)
def test_log_depth_interaction(cMo, P):
    xy, Z = project_points(cMo, P)
    L = log_depth_interaction(xy[0, 0], xy[0, 1], Z[0])
    for k in range(6):
        _, Z2 = project_points(_moved(cMo, k), P)
        assert np.isclose((np.log(Z2[0]) - np.log(Z[0])) / H, L[0, k], atol=2e-4)


@given(pose, pose)
def test_thetau_interactions(cMo, cdMo):
    cdMc = cdMo @ inverse(cMo)
    w = thetau_from_rotation(cdMc[:3, :3])
    if np.linalg.norm(w) > np.pi - 0.05:
        return  # θu is not differentiable at θ = π (axis flips)
    wr = thetau_from_rotation(inverse(cdMc)[:3, :3])
    L, Lr = thetau_interaction(w, "cdRc"), thetau_interaction(wr, "cRcd")
    for k in range(6):
        c2 = cdMo @ inverse(_moved(cMo, k))
        fd = (thetau_from_rotation(c2[:3, :3]) - w) / H
        fdr = (thetau_from_rotation(inverse(c2)[:3, :3]) - wr) / H
        assert np.allclose(fd, L[:, k], atol=2e-4)
        assert np.allclose(fdr, Lr[:, k], atol=2e-4)


def test_thesis_eq_2_5_sign_is_wrong():
    """Errata A2: I − θ/2[u]× + … does not match finite differences for θu(c*Rc); I + θ/2[u]× + … does."""
    cMo = pose_from_vector([0.0, 0.0, 1.0, 0.3, -0.4, 0.9])
    cdMo = pose_from_vector([0.0, 0.0, 1.0, 0.0, 0.0, 0.0])
    w = thetau_from_rotation((cdMo @ inverse(cMo))[:3, :3])
    thesis = L_omega(w) - skew(w)  # flips the sign of the θ/2 [u]× term
    fd = np.column_stack([
        (thetau_from_rotation((cdMo @ inverse(_moved(cMo, k)))[:3, :3]) - w) / H for k in range(3, 6)
    ])
    assert np.allclose(fd, L_omega(w), atol=1e-4)
    assert not np.allclose(fd, thesis, atol=1e-2)


def test_L_omega_small_angle_limit():
    w = np.array([1e-9, -2e-9, 3e-9])
    assert np.allclose(L_omega(w), np.eye(3), atol=1e-8)
    w2 = np.array([1e-4, 0.0, 0.0])
    assert np.allclose(L_omega(w2), np.eye(3) + 0.5 * skew(w2) + skew(w2) @ skew(w2) / 12, atol=1e-12)


@given(pose, pose)
def test_translation_interactions(cMo, cdMo):
    cdMc = cdMo @ inverse(cMo)
    for kind, get in (
        ("cdMc", lambda cMo_: cdMo @ inverse(cMo_)),
        ("cMcd", lambda cMo_: cMo_ @ inverse(cdMo)),
        ("cMo", lambda cMo_: cMo_),
    ):
        T = get(cMo)
        L = translation_interaction(T, kind)  # type: ignore[arg-type]
        for k in range(6):
            fd = (get(_moved(cMo, k))[:3, 3] - T[:3, 3]) / H
            assert np.allclose(fd, L[:, k], atol=2e-4), kind
    assert cdMc.shape == (4, 4)


def test_bad_feature_input():
    with pytest.raises(ValueError, match=r"shape \(N, 2\)"):
        check_points(np.zeros((4, 3)))
    with pytest.raises(ValueError, match="finite"):
        check_points([[0.0, np.nan], [0.1, 0.1], [0.2, 0.0]])
    with pytest.raises(ValueError, match="> 0"):
        check_points([[0, 0], [0.1, 0], [0, 0.1]], [1.0, 0.0, 1.0])
    with pytest.raises(ValueError, match="non-collinear"):
        check_points([[0, 0], [0.1, 0.1], [0.2, 0.2]], min_points=3)
    with pytest.raises(ValueError, match="at least 3"):
        check_points([[0, 0], [0.1, 0.1]], min_points=3)
    with pytest.raises(ValueError, match="depth Z"):
        log_depth_interaction(0.0, 0.0, -1.0)
    with pytest.raises(ValueError, match="convention"):
        thetau_interaction(np.zeros(3), "bad")  # type: ignore[arg-type]
