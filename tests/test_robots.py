"""Tests for visuomotor.robots: DH/MDH chains, Jacobians, manipulability and the manufacturers' models."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from visuomotor.robots import (
    ROBOTS,
    KinematicState,
    SerialChain,
    get_robot,
    iiwa14_r820,
    kinematic_hessian,
    manipulability_and_gradient_from_jacobian,
    manipulability_from_jacobian,
    manipulability_gradient_from_jacobian,
    panda,
    ur10e,
)
from visuomotor.spatial import pose_from_vector, thetau_from_rotation

MOUNT = pose_from_vector([0.3, -0.2, 0.75, 0.2, -0.4, 1.1])  # an arbitrary base mounting wMb


def _small_chain(convention: str) -> SerialChain:
    """A generic 3-joint chain with non-zero a, d, α and offsets (n < 6 exercises the JᵀJ branch)."""
    return SerialChain(
        name=f"test-{convention}",
        convention=convention,  # type: ignore[arg-type]
        a=np.array([0.1, 0.35, 0.25]),
        d=np.array([0.2, -0.05, 0.1]),
        alpha=np.array([0.4, -np.pi / 2, 0.7]),
        theta_offset=np.array([0.1, -0.3, 0.2]),
        q_min=np.full(3, -np.pi),
        q_max=np.full(3, np.pi),
        qd_max=np.full(3, 1.0),
        flange=pose_from_vector([0.01, 0.02, 0.05, 0.1, 0.2, -0.3]),
    )


CHAINS: dict[str, SerialChain] = {
    "panda": panda(),
    "iiwa": iiwa14_r820(),
    "ur10e": ur10e(),
    "panda_mounted": panda(base=MOUNT),
    "ur10e_mounted": ur10e(base=MOUNT),
    "small_dh": _small_chain("dh"),
    "small_mdh": _small_chain("mdh"),
}
FD_STEP = 1e-6
FAST = settings(max_examples=50, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def unit_vectors(n: int) -> st.SearchStrategy[np.ndarray]:
    return st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n).map(np.array)


def q_within_limits(chain: SerialChain, u: np.ndarray) -> np.ndarray:
    return chain.q_min + u * (chain.q_max - chain.q_min)


def _rx(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _rz(t: float) -> np.ndarray:
    c, s = np.cos(t), np.sin(t)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _tx(x: float) -> np.ndarray:
    T = np.eye(4)
    T[0, 3] = x
    return T


def _tz(z: float) -> np.ndarray:
    T = np.eye(4)
    T[2, 3] = z
    return T


def naive_fk(chain: SerialChain, q: np.ndarray) -> np.ndarray:
    """Textbook product of elementary transforms, one joint at a time (independent of the implementation)."""
    T = chain.base.copy()
    for a, d, alpha, off, qi in zip(chain.a, chain.d, chain.alpha, chain.theta_offset, q, strict=True):
        theta = qi + off
        if chain.convention == "dh":
            T = T @ _rz(theta) @ _tz(d) @ _tx(a) @ _rx(alpha)
        else:
            T = T @ _rx(alpha) @ _tx(a) @ _rz(theta) @ _tz(d)
    return T @ chain.flange


def fd_jacobians(chain: SerialChain, q: np.ndarray, h: float = FD_STEP) -> tuple[np.ndarray, np.ndarray]:
    """Central differences of fk: (world, flange) 6×n Jacobians."""
    n = chain.n
    Jw = np.zeros((6, n))
    Jf = np.zeros((6, n))
    for j in range(n):
        e = np.zeros(n)
        e[j] = h
        Tp, Tm = chain.fk(q + e), chain.fk(q - e)
        v_world = (Tp[:3, 3] - Tm[:3, 3]) / (2 * h)
        R = chain.fk(q)[:3, :3]
        Jw[:3, j] = v_world
        Jw[3:, j] = thetau_from_rotation(Tp[:3, :3] @ Tm[:3, :3].T) / (2 * h)  # ω in world axes
        Jf[:3, j] = R.T @ v_world
        Jf[3:, j] = thetau_from_rotation(Tm[:3, :3].T @ Tp[:3, :3]) / (2 * h)  # ω in flange axes
    return Jw, Jf


# ---------------------------------------------------------------------------------------------------------
# manufacturers' known values
# ---------------------------------------------------------------------------------------------------------
def test_panda_zero_pose() -> None:
    T = panda().fk(np.zeros(7))
    np.testing.assert_allclose(T[:3, 3], [0.088, 0.0, 0.926], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.diag([1.0, -1.0, -1.0]), atol=1e-12)  # flange z points down


def test_iiwa_zero_pose_is_straight_up() -> None:
    T = iiwa14_r820().fk(np.zeros(7))
    np.testing.assert_allclose(T[:3, 3], [0.0, 0.0, 1.306], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)
    T_cutter = iiwa14_r820(tool_length=0.36017).fk(np.zeros(7))
    np.testing.assert_allclose(T_cutter[:3, 3], [0.0, 0.0, 0.36 + 0.42 + 0.40 + 0.36017], atol=1e-12)


def test_ur10e_zero_pose() -> None:
    T = ur10e().fk(np.zeros(6))
    np.testing.assert_allclose(T[:3, 3], [-1.18425, -0.2907, 0.06085], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], [[1, 0, 0], [0, 0, -1], [0, 1, 0]], atol=1e-12)


@pytest.mark.parametrize(
    ("chain", "axes", "heights"),
    [
        # KUKA axis directions in the candle pose: A1, A3, A5, A7 up; A2 +y, A4 −y, A6 +y at 0.36, 0.78, 1.18 m
        (iiwa14_r820(), [[0, 0, 1], [0, 1, 0], [0, 0, 1], [0, -1, 0], [0, 0, 1], [0, 1, 0], [0, 0, 1]],
         {1: 0.36, 3: 0.78, 5: 1.18}),
        # Franka's frames at q = 0 (FCI figure): z1 up, z2 +y, z3 up, z4 −y, z5 up, z6 −y, z7 down
        (panda(), [[0, 0, 1], [0, 1, 0], [0, 0, 1], [0, -1, 0], [0, 0, 1], [0, -1, 0], [0, 0, -1]],
         {1: 0.333, 3: 0.649, 5: 1.033}),
    ],
)
def test_joint_axes_at_zero(chain: SerialChain, axes: list[list[float]], heights: dict[int, float]) -> None:
    frames = chain.fk_all(np.zeros(chain.n))
    np.testing.assert_allclose(frames[:-1, :3, 2], axes, atol=1e-12)
    for i, z in heights.items():
        assert frames[i, 2, 3] == pytest.approx(z, abs=1e-12)


@pytest.mark.parametrize("name", ["panda", "iiwa", "ur10e"])
def test_home_is_within_limits_and_well_conditioned(name: str) -> None:
    chain = get_robot(name)
    assert chain.within_limits(chain.q_home)
    assert chain.manipulability(chain.q_home) > 0.05
    assert chain.manipulability(np.zeros(chain.n)) < 1e-9  # all three are singular at q = 0


def test_limits_are_in_si_units() -> None:
    iiwa = iiwa14_r820()
    np.testing.assert_allclose(iiwa.q_max, np.deg2rad([170, 120, 170, 120, 170, 120, 175]))
    np.testing.assert_allclose(iiwa.qd_max, np.deg2rad([85, 85, 100, 75, 130, 135, 135]))
    assert panda().q_max[3] == pytest.approx(-0.0698)
    np.testing.assert_allclose(ur10e().q_min, -2 * np.pi)


# ---------------------------------------------------------------------------------------------------------
# forward kinematics
# ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("key", sorted(CHAINS))
@FAST
@given(data=st.data())
def test_fk_matches_textbook_product(key: str, data: st.DataObject) -> None:
    chain = CHAINS[key]
    q = q_within_limits(chain, data.draw(unit_vectors(chain.n)))
    np.testing.assert_allclose(chain.fk(q), naive_fk(chain, q), atol=1e-12)


@pytest.mark.parametrize("key", sorted(CHAINS))
def test_base_is_applied_in_front(key: str) -> None:
    chain = CHAINS[key]
    q = chain.q_home + 0.1
    mounted = chain.with_base(MOUNT @ chain.base)
    np.testing.assert_allclose(mounted.fk(q), MOUNT @ chain.fk(q), atol=1e-12)
    np.testing.assert_allclose(mounted.fk_all(q), MOUNT @ chain.fk_all(q), atol=1e-12)


def test_flange_is_applied_last() -> None:
    chain = panda()
    tool = pose_from_vector([0.0, 0.0, 0.1034, 0.0, 0.0, -np.pi / 4])
    q = chain.q_home
    np.testing.assert_allclose(chain.with_flange(chain.flange @ tool).fk(q), chain.fk(q) @ tool, atol=1e-12)


@pytest.mark.parametrize("key", sorted(CHAINS))
def test_fk_all_frames(key: str) -> None:
    chain = CHAINS[key]
    q = chain.q_home + 0.2
    frames = chain.fk_all(q)
    assert frames.shape == (chain.n + 1, 4, 4)
    np.testing.assert_allclose(frames[-1], chain.fk(q), atol=1e-14)
    J = chain.jacobian(q)
    np.testing.assert_allclose(frames[:-1, :3, 2].T, J[3:], atol=1e-14)  # z axes = joint axes
    for T in frames:  # all rigid
        np.testing.assert_allclose(T[:3, :3].T @ T[:3, :3], np.eye(3), atol=1e-12)
        np.testing.assert_allclose(T[3], [0, 0, 0, 1], atol=0)


def test_fk_all_origins_lie_on_joint_axes() -> None:
    """Rotating joint i alone must leave the origin of joint frame i fixed in the world."""
    for chain in CHAINS.values():
        q = chain.q_home + 0.3
        frames = chain.fk_all(q)
        for i in range(chain.n):
            dq = np.zeros(chain.n)
            dq[i] = 0.7
            moved = chain.fk_all(q + dq)
            np.testing.assert_allclose(moved[i, :3, 3], frames[i, :3, 3], atol=1e-12)
            np.testing.assert_allclose(moved[i, :3, 2], frames[i, :3, 2], atol=1e-12)


# ---------------------------------------------------------------------------------------------------------
# Jacobians
# ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("key", sorted(CHAINS))
@FAST
@given(data=st.data())
def test_jacobians_match_finite_differences(key: str, data: st.DataObject) -> None:
    chain = CHAINS[key]
    q = q_within_limits(chain, data.draw(unit_vectors(chain.n)))
    Jw_fd, Jf_fd = fd_jacobians(chain, q)
    np.testing.assert_allclose(chain.jacobian(q, "world"), Jw_fd, atol=1e-7)
    np.testing.assert_allclose(chain.jacobian(q, "flange"), Jf_fd, atol=1e-7)


@pytest.mark.parametrize("key", sorted(CHAINS))
def test_kinematics_equals_individual_calls(key: str) -> None:
    chain = CHAINS[key]
    q = chain.q_home - 0.15
    state = chain.kinematics(q)
    assert isinstance(state, KinematicState)
    np.testing.assert_array_equal(state.wMf, chain.fk(q))
    np.testing.assert_array_equal(state.J_world, chain.jacobian(q, "world"))
    np.testing.assert_allclose(state.J_flange, chain.jacobian(q, "flange"), atol=1e-15)
    # flange Jacobian = world Jacobian with both halves rotated into flange axes
    R = state.wMf[:3, :3]
    np.testing.assert_allclose(state.J_flange[:3], R.T @ state.J_world[:3], atol=1e-15)
    np.testing.assert_allclose(state.J_flange[3:], R.T @ state.J_world[3:], atol=1e-15)


def test_kinematics_accepts_lists() -> None:
    state = panda().kinematics([0.0, -0.785, 0.0, -2.356, 0.0, 1.571, 0.785])
    assert state.wMf.shape == (4, 4) and state.J_world.shape == (6, 7) and state.J_flange.shape == (6, 7)


@pytest.mark.parametrize("key", sorted(CHAINS))
@settings(max_examples=20, deadline=None)
@given(data=st.data())
def test_kinematic_hessian_matches_finite_differences(key: str, data: st.DataObject) -> None:
    chain = CHAINS[key]
    q = q_within_limits(chain, data.draw(unit_vectors(chain.n)))
    H = kinematic_hessian(chain.jacobian(q))
    assert H.shape == (chain.n, 6, chain.n)
    for j in range(chain.n):
        e = np.zeros(chain.n)
        e[j] = FD_STEP
        dJ = (chain.jacobian(q + e) - chain.jacobian(q - e)) / (2 * FD_STEP)
        np.testing.assert_allclose(H[j], dJ, atol=1e-7)


# ---------------------------------------------------------------------------------------------------------
# manipulability
# ---------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("key", sorted(CHAINS))
@FAST
@given(data=st.data())
def test_manipulability_gradient_matches_finite_differences(key: str, data: st.DataObject) -> None:
    chain = CHAINS[key]
    q = q_within_limits(chain, data.draw(unit_vectors(chain.n)))
    w = chain.manipulability(q)
    if w < 1e-4:  # w has a kink at singularities; FD is meaningless right next to one
        return
    def w_svd(qq: np.ndarray) -> float:  # product of singular values: accurate closer to singularities than det
        return float(np.prod(np.linalg.svd(chain.jacobian(qq), compute_uv=False)))

    fd = np.zeros(chain.n)
    for j in range(chain.n):
        e = np.zeros(chain.n)
        e[j] = FD_STEP
        fd[j] = (w_svd(q + e) - w_svd(q - e)) / (2 * FD_STEP)
    grad = chain.manipulability_gradient(q)
    np.testing.assert_allclose(grad, fd, rtol=1e-5, atol=1e-8)
    # the O(n) prefix-sum contraction equals the dense trace formula w·tr((JJᵀ)⁻¹ ∂J/∂q_j Jᵀ)
    J = chain.jacobian(q)
    H = kinematic_hessian(J)
    if chain.n >= 6:
        Minv = np.linalg.inv(J @ J.T)
        dense = np.array([w * np.trace(Minv @ H[j] @ J.T) for j in range(chain.n)])
    else:  # w = sqrt(det JᵀJ): ∂w/∂q_j = w·tr(J⁺ ∂J/∂q_j)
        dense = np.array([w * np.trace(np.linalg.pinv(J) @ H[j]) for j in range(chain.n)])
    np.testing.assert_allclose(grad, dense, rtol=1e-8, atol=1e-9)


@pytest.mark.parametrize("key", sorted(CHAINS))
def test_manipulability_is_frame_invariant(key: str) -> None:
    chain = CHAINS[key]
    q = chain.q_home + 0.25
    state = chain.kinematics(q)
    w = chain.manipulability(q)
    assert manipulability_from_jacobian(state.J_world) == pytest.approx(w, rel=1e-12)
    assert manipulability_from_jacobian(state.J_flange) == pytest.approx(w, rel=1e-10)
    assert chain.with_base(MOUNT).manipulability(q) == pytest.approx(w, rel=1e-10)
    # Yoshikawa w is the product of the singular values
    assert w == pytest.approx(float(np.prod(np.linalg.svd(state.J_world, compute_uv=False))), rel=1e-9)


def test_manipulability_and_gradient_pair() -> None:
    chain = panda()
    J = chain.jacobian(chain.q_home)
    w, g = manipulability_and_gradient_from_jacobian(J)
    assert w == pytest.approx(chain.manipulability(chain.q_home), rel=1e-12)
    np.testing.assert_array_equal(g, manipulability_gradient_from_jacobian(J))


@pytest.mark.parametrize("name", ["panda", "iiwa", "ur10e"])
def test_gradient_at_singularity_is_zero_not_nan(name: str) -> None:
    chain = get_robot(name)
    g = chain.manipulability_gradient(np.zeros(chain.n))  # all three are singular at q = 0
    assert np.all(np.isfinite(g))
    np.testing.assert_array_equal(g, np.zeros(chain.n))
    w, g0 = manipulability_and_gradient_from_jacobian(np.zeros((6, 7)))
    assert w == 0.0 and np.array_equal(g0, np.zeros(7))


# ---------------------------------------------------------------------------------------------------------
# limits and validation
# ---------------------------------------------------------------------------------------------------------
def test_limit_violation() -> None:
    chain = panda()
    q = chain.q_home.copy()
    np.testing.assert_array_equal(chain.limit_violation(q), np.zeros(7))
    q[3] = 0.1  # q_max[3] = -0.0698
    q[0] = -3.0  # q_min[0] = -2.8973
    v = chain.limit_violation(q)
    np.testing.assert_allclose(v, [3.0 - 2.8973, 0, 0, 0.1 + 0.0698, 0, 0, 0], atol=1e-12)
    assert not chain.within_limits(q)
    chain.check_within_limits(chain.q_home)  # no error
    chain.check_within_limits(chain.q_max)  # limits are inclusive


def test_check_within_limits_names_the_joint() -> None:
    chain = panda()
    q = chain.q_home.copy()
    q[5] = 4.0
    with pytest.raises(ValueError, match=r"joint 5 \(q\[5\]\) = 4 rad outside \[-0\.0175, 3\.7525\]"):
        chain.check_within_limits(q)


@pytest.mark.parametrize(
    "method", ["fk", "fk_all", "jacobian", "kinematics", "manipulability", "manipulability_gradient",
               "limit_violation", "check_within_limits", "validate_q"]
)
@pytest.mark.parametrize(
    ("bad", "message"),
    [(np.zeros(6), r"q must have shape \(7,\).*got \(6,\)"), (np.zeros((7, 1)), r"q must have shape \(7,\)"),
     (np.array([0, 0, np.nan, 0, 0, 0, 0]), "q must be finite"),
     (np.array([0, 0, 0, np.inf, 0, 0, 0]), "q must be finite")],
)
def test_bad_q_is_rejected(method: str, bad: np.ndarray, message: str) -> None:
    with pytest.raises(ValueError, match=message):
        getattr(panda(), method)(bad)


def test_validate_q_names_the_field() -> None:
    with pytest.raises(ValueError, match=r"q_des must have shape \(6,\)"):
        ur10e().validate_q([0.0] * 7, name="q_des")
    out = ur10e().validate_q([1, 2, 3, 4, 5, 6])
    assert out.dtype == np.float64 and out.shape == (6,)


def test_unknown_robot_name() -> None:
    with pytest.raises(ValueError, match=r"unknown robot name 'fanuc'.*iiwa, panda, ur10e"):
        get_robot("fanuc")
    assert set(ROBOTS) == {"panda", "iiwa", "ur10e"}


def test_get_robot_passes_kwargs() -> None:
    chain = get_robot("iiwa", tool_length=0.36017, base=MOUNT)
    np.testing.assert_allclose(chain.fk(np.zeros(7)), MOUNT @ _tz(1.54017), atol=1e-12)
    for name in ROBOTS:
        np.testing.assert_array_equal(get_robot(name, base=MOUNT).base, MOUNT)


def test_bad_jacobian_frame() -> None:
    with pytest.raises(ValueError, match="frame must be 'world' or 'flange'"):
        panda().jacobian(np.zeros(7), frame="camera")  # type: ignore[arg-type]


def test_bad_jacobian_shape() -> None:
    with pytest.raises(ValueError, match=r"J must have shape \(6, n\)"):
        manipulability_from_jacobian(np.zeros((3, 7)))
    with pytest.raises(ValueError, match=r"J must have shape \(6, n\)"):
        manipulability_gradient_from_jacobian(np.zeros(6))


def _chain_kwargs() -> dict[str, object]:
    return {
        "name": "x", "convention": "mdh", "a": np.zeros(2), "d": np.zeros(2), "alpha": np.zeros(2),
        "theta_offset": np.zeros(2), "q_min": -np.ones(2), "q_max": np.ones(2), "qd_max": np.ones(2),
    }


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"d": np.zeros(3)}, r"d must have shape \(2,\)"),
        ({"alpha": [0.0, np.nan]}, "alpha must be finite"),
        ({"a": np.zeros((2, 1))}, r"a must have shape \(n,\)"),
        ({"q_min": np.array([-1.0, 2.0])}, "q_min must be < q_max.*joint 1"),
        ({"qd_max": np.array([1.0, 0.0])}, "qd_max must be > 0"),
        ({"q_home": np.zeros(3)}, r"q_home must have shape \(2,\)"),
        ({"flange": np.eye(3)}, "flange must be a 4x4"),
        ({"base": 2 * np.eye(4)}, "base must be a rigid transform"),
        ({"base": np.diag([1.0, 1.0, -1.0, 1.0])}, "base must be a rigid transform"),
        ({"convention": "puma"}, "convention must be 'dh' or 'mdh'"),
    ],
)
def test_bad_chain_parameters(change: dict[str, object], message: str) -> None:
    kwargs = _chain_kwargs() | change
    with pytest.raises(ValueError, match=message):
        SerialChain(**kwargs)  # type: ignore[arg-type]


def test_chain_is_immutable() -> None:
    chain = panda()
    with pytest.raises(dataclasses.FrozenInstanceError):
        chain.name = "other"  # type: ignore[misc]
    with pytest.raises(ValueError):
        chain.a[0] = 1.0
    assert chain.n == 7 and chain.q_home.shape == (7,)
    np.testing.assert_array_equal(SerialChain(**_chain_kwargs()).q_home, np.zeros(2))  # type: ignore[arg-type]
