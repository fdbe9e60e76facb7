import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from visuomotor.kinematics import (
    damped_pinv,
    dls_projector,
    enforce_joint_limits,
    exact_projector,
    leakage,
    scale_joint_velocity,
)
from visuomotor.kinematics.eye_in_hand import EyeInHandController
from visuomotor.kinematics.ik import solve_ik
from visuomotor.robots import panda, ur10e
from visuomotor.spatial import exp_map, inverse, pose_from_vector, thetau_from_rotation

PANDA = panda()
q_st = st.lists(st.floats(0.05, 0.95), min_size=7, max_size=7).map(
    lambda f: PANDA.q_min + np.array(f) * (PANDA.q_max - PANDA.q_min)
)


@given(q_st, st.floats(0.001, 0.5))
def test_dls_forms_match_their_formulas(q, lam):
    J = PANDA.jacobian(q, "flange")
    assert np.allclose(damped_pinv(J, lam, "absolute_squared"), J.T @ np.linalg.inv(J @ J.T + lam**2 * np.eye(6)))
    smax = np.linalg.svd(J, compute_uv=False)[0]
    assert np.allclose(damped_pinv(J, lam, "relative_to_sigma_max"),
                       np.linalg.inv(J.T @ J + lam * smax * np.eye(7)) @ J.T, atol=1e-9)
    assert np.allclose(damped_pinv(J, 0.0, "none"), np.linalg.pinv(J), atol=1e-9)


def test_variable_damping_only_near_singularity():
    J = np.diag([1.0, 0.5, 0.2])
    assert np.allclose(damped_pinv(J, 0.1, "variable", epsilon=0.05), np.linalg.inv(J))
    Js = np.diag([1.0, 0.5, 0.001])
    Jp = damped_pinv(Js, 0.1, "variable", epsilon=0.05)
    assert abs(Jp[2, 2]) < 1.0  # bounded instead of 1000
    with pytest.raises(ValueError, match="damping mode"):
        damped_pinv(J, 0.1, "bogus")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="damping"):
        damped_pinv(J, -1.0)


@given(q_st, st.lists(st.floats(-1, 1), min_size=7, max_size=7))
def test_null_space_leakage_bound(q, qd0):
    """Exact projector: ‖J P q̇0‖ ≈ 0 (bound 1e-12‖q̇0‖); the thesis' DLS projector leaks (deviation A6)."""
    qd0 = np.array(qd0)
    J = PANDA.jacobian(q, "flange")
    assert leakage(J, exact_projector(J), qd0) <= 1e-12 * max(1.0, np.linalg.norm(qd0))
    P = dls_projector(J, 0.1)
    # analytic bound: ‖J(I − J†λ J)‖ = max σ λ²/(σ² + λ²) ≤ λ/2
    assert leakage(J, P, qd0) <= 0.05 * np.linalg.norm(qd0) + 1e-12
    # and the exact value: J(I − J†λ J) q̇0 = U diag(σ λ²/(σ² + λ²)) Vᵀ q̇0 (J = U Σ Vᵀ, λ = 0.1)
    U, sig, Vt = np.linalg.svd(J, full_matrices=False)
    expected = np.linalg.norm((sig * 0.01 / (sig**2 + 0.01)) * (Vt @ qd0))
    assert abs(leakage(J, P, qd0) - expected) <= 1e-9 * max(1.0, np.linalg.norm(qd0))


def test_dls_projector_leaks_measurably():
    q = PANDA.q_home
    J = PANDA.jacobian(q, "flange")
    u = np.linalg.svd(J)[2][-2]  # a joint direction in the row space with a small singular value
    assert leakage(J, dls_projector(J, 0.1), u) > 1e-3
    assert leakage(J, exact_projector(J), u) < 1e-12


def test_joint_velocity_scaling_and_limits():
    qd, s = scale_joint_velocity(np.array([4.0, -1.0]), np.array([2.0, 2.0]))
    assert s == 2.0 and np.allclose(qd, [2.0, -0.5])
    q, qmin, qmax = np.array([0.95, 0.0, -0.995]), -np.ones(3), np.ones(3)
    out, clamped = enforce_joint_limits(q, np.array([10.0, 1.0, -1.0]), 0.01, qmin, qmax, margin=0.01)
    assert np.all(q + out * 0.01 <= qmax - 0.01 + 1e-12) and np.all(q + out * 0.01 >= qmin + 0.01 - 1e-12 - 0.005)
    assert clamped.tolist() == [True, False, True]
    assert out[2] == 0.0  # inside the margin band, moving further out is refused …
    back, _ = enforce_joint_limits(q, np.array([0.0, 0.0, 1.0]), 0.01, qmin, qmax, margin=0.01)
    assert back[2] == 1.0  # … moving back in is allowed


@pytest.mark.parametrize("robot_factory", [panda, ur10e])
def test_eye_in_hand_realizes_the_camera_twist(robot_factory):
    """One small step of q̇ moves the camera by the commanded camera-frame twist (undamped, no null space)."""
    robot = robot_factory()
    eMc = pose_from_vector([0.03, -0.02, 0.05, 0.1, -0.2, 0.6])
    ctrl = EyeInHandController(robot, eMc, damping=0.0, damping_mode="none", null_space_gain=0.0)
    v = np.array([0.02, -0.01, 0.03, 0.05, -0.04, 0.08])
    q = robot.q_home
    dt = 1e-6
    cmd = ctrl.command(q, v, dt=1.0)
    wMc0 = robot.fk(q) @ eMc
    wMc1 = robot.fk(q + cmd.qd * dt) @ eMc
    D = inverse(wMc0) @ wMc1  # ≈ exp(v dt) in the camera frame
    v_fd = np.concatenate([D[:3, 3], thetau_from_rotation(D[:3, :3])]) / dt
    assert np.allclose(v_fd, v, atol=1e-5)
    assert np.allclose(exp_map(v, dt), D, atol=1e-9)


def test_eye_in_hand_null_space_does_not_disturb_the_task():
    eMc = pose_from_vector([0.05, -0.05, 0.04, 0, 0, -np.pi / 4])
    q = PANDA.q_home + np.array([0.3, 0.2, -0.3, 0.1, 0.2, -0.1, 0.1])
    v = np.array([0.01, 0.0, -0.02, 0.0, 0.03, 0.0])
    base = EyeInHandController(PANDA, eMc, damping=0.1, null_space_gain=0.0).command(q, v, 0.025)
    ns = EyeInHandController(PANDA, eMc, damping=0.1, null_space_gain=20.0).command(q, v, 0.025)
    J = PANDA.jacobian(q, "flange")
    assert np.allclose(J @ ns.qd, J @ base.qd, atol=1e-9)  # same flange twist
    assert np.linalg.norm(ns.qd - base.qd) > 1e-3  # but a different joint motion
    g = PANDA.manipulability_gradient(q)
    assert g @ (ns.qd - base.qd) > 0  # that increases manipulability
    leaky = EyeInHandController(PANDA, eMc, damping=0.1, null_space_gain=20.0, projector="dls").command(q, v, 0.025)
    assert leaky.leakage > ns.leakage


def test_eye_in_hand_respects_limits():
    eMc = np.eye(4)
    ctrl = EyeInHandController(PANDA, eMc, null_space_gain=5.0)
    q = PANDA.q_max - 0.005
    q[3] = PANDA.q_max[3] - 0.005
    cmd = ctrl.command(q, np.array([5.0, -5.0, 5.0, 5.0, -5.0, 5.0]), 0.025)
    assert np.all(np.abs(cmd.qd) <= PANDA.qd_max + 1e-12)
    assert np.all(q + cmd.qd * 0.025 <= PANDA.q_max + 1e-12)


def test_ik_reaches_a_reachable_pose():
    q_goal = PANDA.q_home + np.array([0.2, -0.1, 0.15, 0.2, -0.1, 0.2, 0.1])
    res = solve_ik(PANDA, PANDA.fk(q_goal), PANDA.q_home)
    assert res.success and res.position_error_m < 1e-5
    far = PANDA.fk(PANDA.q_home) @ pose_from_vector([0, 0, 3.0, 0, 0, 0])
    assert not solve_ik(PANDA, far, PANDA.q_home, max_iterations=100).success


def test_joint_limit_avoidance_pushes_away_without_disturbing_the_task():
    from visuomotor.kinematics.limits import joint_limit_avoidance

    qmin, qmax = PANDA.q_min, PANDA.q_max
    mid = 0.5 * (qmin + qmax)
    assert np.allclose(joint_limit_avoidance(mid, qmin, qmax), 0.0)
    near = mid.copy()
    near[1] = qmin[1] + 0.02 * (qmax[1] - qmin[1])
    near[3] = qmax[3] - 0.01 * (qmax[3] - qmin[3])
    g = joint_limit_avoidance(near, qmin, qmax)
    assert g[1] > 0 and g[3] < 0 and np.count_nonzero(g) == 2
    # finite-difference check: it is −∂H/∂q
    def H(q):
        w = 0.1 * (qmax - qmin)
        return float(np.sum(((np.maximum(0, qmin + w - q) + np.maximum(0, q - qmax + w)) / w) ** 2))
    h = 1e-7
    fd = np.array([-(H(near + h * e) - H(near - h * e)) / (2 * h) for e in np.eye(7)])
    assert np.allclose(fd, g, rtol=1e-5, atol=1e-6)
    eMc = np.eye(4)
    q = PANDA.q_home.copy()
    q[0] = qmax[0] - 0.05
    v = np.array([0.01, 0.0, 0.0, 0.0, 0.0, 0.02])
    base = EyeInHandController(PANDA, eMc, null_space_gain=0.0).command(q, v, 0.025)
    jl = EyeInHandController(PANDA, eMc, null_space_gain=0.0, joint_limit_gain=1.0).command(q, v, 0.025)
    J = PANDA.jacobian(q, "flange")
    assert np.allclose(J @ jl.qd, J @ base.qd, atol=1e-9) and jl.qd[0] < base.qd[0]
    with pytest.raises(ValueError, match="band"):
        joint_limit_avoidance(mid, qmin, qmax, band=0.7)
