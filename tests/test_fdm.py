"""FDM baseline (thesis eqs. 4.6–4.7, FZI loop): validation, the one-axis stability analysis against the controller itself, free-space convergence, joint/velocity limits, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from visuomotor.contact.fdm import (
    FDM_H_KP,
    FDM_KD,
    FDM_L_KP,
    FDMConfig,
    FDMController,
    axis_iteration_matrix,
    axis_spectral_radius,
    fdm_h,
    fdm_l,
)
from visuomotor.kinematics.ik import solve_ik
from visuomotor.robots.dynamics import (
    LinkInertia,
    cartesian_mass_matrix,
    iiwa14_inertia,
)
from visuomotor.robots.models import iiwa14_r820
from visuomotor.robots.serial import SerialChain

DT = 0.02  # thesis control period (50 Hz)
CHAIN = iiwa14_r820(tool_length=0.36017)
#: reflected rotor inertia assumed for the convergence tests (kg·m² per joint; not a published iiwa value)
ARMATURE = 0.05


def _tool_down_q() -> np.ndarray:
    T = np.diag([-1.0, 1.0, -1.0, 1.0])
    T[:3, 3] = [0.41, 0.0, 0.30]
    ik = solve_ik(CHAIN, T, q0=CHAIN.q_home)
    assert ik.success
    return ik.q


Q0 = _tool_down_q()


def _servo(ctrl: FDMController, q0: np.ndarray, target: np.ndarray, seconds: float) -> tuple[np.ndarray, np.ndarray]:
    """Perfect position servo: q_measured ← q_cmd. Returns translational / rotational error norms per step."""
    ctrl.reset(q0)
    q = q0.copy()
    et, er = [], []
    for _ in range(round(seconds / DT)):
        q = ctrl.command(q, target, DT)
        e = ctrl.error(q, target)
        et.append(np.linalg.norm(e[:3]))
        er.append(np.linalg.norm(e[3:]))
    return np.array(et), np.array(er)


def _target(offset) -> np.ndarray:
    T = CHAIN.fk(Q0).copy()
    T[:3, 3] += offset
    return T


def _settling_time(err: np.ndarray, tol: float = 1e-3) -> float:
    above = np.flatnonzero(err > tol)
    return 0.0 if above.size == 0 else (above[-1] + 1) * DT


# ---------------------------------------------------------------------------------------------------------
def test_presets_are_the_thesis_gains() -> None:
    np.testing.assert_array_equal(fdm_h().K_p, [100, 100, 1000, 10, 10, 10])
    np.testing.assert_array_equal(fdm_l().K_p, [10, 10, 200, 1, 1, 1])
    for c in (fdm_h(), fdm_l()):
        np.testing.assert_array_equal(c.K_d, [1, 1, 1, 0.1, 0.1, 0.1])
        assert (c.dt_int, c.iterations, c.damping, c.error_scale, c.max_distance, c.max_angle) == (
            0.02, 1, 0.9, 1.0, 1.0, 1.0)
        assert c.mass_model == "iiwa"
    assert fdm_h(mass_model="fzi", iterations=10).iterations == 10


@pytest.mark.parametrize(
    ("changes", "field"),
    [
        ({"K_p": [1.0] * 5}, "K_p"),
        ({"K_p": [100, 100, np.nan, 10, 10, 10]}, "K_p"),
        ({"K_p": [100, 100, 0.0, 10, 10, 10]}, "K_p"),
        ({"K_p": [100, -1.0, 1000, 10, 10, 10]}, "K_p"),
        ({"K_d": [1, 1, 1, 0.1, 0.1, -0.1]}, "K_d"),
        ({"K_d": np.ones((2, 3))}, "K_d"),
        ({"dt_int": 0.0}, "dt_int"),
        ({"dt_int": np.inf}, "dt_int"),
        ({"iterations": 0}, "iterations"),
        ({"iterations": 1.5}, "iterations"),
        ({"damping": 1.2}, "damping"),
        ({"damping": 0.0}, "damping"),
        ({"error_scale": -1.0}, "error_scale"),
        ({"max_distance": 0.0}, "max_distance"),
        ({"max_angle": 4.0}, "max_angle"),
        ({"mass_model": "urdf"}, "mass_model"),
        ({"tool_mass": -0.1}, "tool_mass"),
        ({"armature": -0.1}, "armature"),
    ],
)
def test_config_validation_names_the_field(changes: dict, field: str) -> None:
    with pytest.raises(ValueError, match=field):
        fdm_h(**changes)


def test_command_validation() -> None:
    ctrl = FDMController(CHAIN, fdm_h())
    T = _target([0.0, 0.0, 0.0])
    with pytest.raises(ValueError, match="q_measured"):
        ctrl.command(np.full(7, np.nan), T, DT)
    with pytest.raises(ValueError, match="q_measured"):
        ctrl.command(np.zeros(6), T, DT)
    with pytest.raises(ValueError, match="wMt_target"):
        ctrl.command(Q0, np.eye(3), DT)
    bad = T.copy()
    bad[0, 3] = np.nan
    with pytest.raises(ValueError, match="wMt_target"):
        ctrl.command(Q0, bad, DT)
    with pytest.raises(ValueError, match="wMt_target"):
        ctrl.command(Q0, 2.0 * T, DT)
    for dt in (0.0, -0.02, np.nan):
        with pytest.raises(ValueError, match="dt"):
            ctrl.command(Q0, T, dt)
    with pytest.raises(ValueError, match="armature"):
        FDMController(CHAIN, fdm_h(armature=(0.1, 0.1)))
    with pytest.raises(ValueError, match="7 links"):
        FDMController(CHAIN, fdm_h(), inertias=iiwa14_inertia()[:6])


# ---------------------------------------------------------------------------------------------------------
# stability note (contact/fdm.py docstring)
# ---------------------------------------------------------------------------------------------------------
def test_one_axis_spectral_radius_reproduces_the_stability_note() -> None:
    rho_1kg = axis_spectral_radius(1.0, 1000.0, 1.0)
    rho_5kg = axis_spectral_radius(5.0, 1000.0, 1.0)
    assert rho_1kg == pytest.approx(1.118, abs=1e-3) and rho_1kg > 1.0  # FZI 1 kg end mass: unstable
    assert rho_5kg == pytest.approx(0.984, abs=1e-3)  # ≈5 kg: stable
    assert axis_spectral_radius(3.0, 1000.0, 1.0) > 1.0 > axis_spectral_radius(4.0, 1000.0, 1.0)
    # every other thesis gain is stable on a unit mass/inertia (0.94–0.98)
    for kp_set in (FDM_H_KP, FDM_L_KP):
        for kp, kd in zip(kp_set, FDM_KD):
            if kp == 1000.0:
                continue
            assert 0.93 < axis_spectral_radius(1.0, kp, kd) < 1.0


def _one_joint(inertia_zz: float) -> tuple[SerialChain, list[LinkInertia]]:
    """A single revolute joint whose TCP lies on its axis: the z rotation error is exactly linear in q."""
    chain = SerialChain("1R", "mdh", a=[0.0], d=[0.0], alpha=[0.0], theta_offset=[0.0], q_min=[-100.0],
                        q_max=[100.0], qd_max=[1e6])
    return chain, [LinkInertia(1.0, np.zeros(3), np.diag([inertia_zz, inertia_zz, inertia_zz]))]


@pytest.mark.parametrize("inertia", [1.0, 5.0])
def test_controller_iteration_is_the_analysed_linear_map(inertia: float) -> None:
    chain, links = _one_joint(inertia)
    cfg = FDMConfig(K_p=[1, 1, 1, 1, 1, 1000.0], K_d=[1, 1, 1, 1, 1, 1.0], max_angle=np.pi)
    ctrl = FDMController(chain, cfg, inertias=links)
    theta0 = 0.05
    ctrl.reset([theta0])  # target at angle 0: x = q, e = −x
    A = axis_iteration_matrix(inertia, 1000.0, 1.0)
    s = np.array([theta0, 0.0, -theta0])  # (x, v, e_prev = e on the first iteration: no derivative kick)
    q = np.array([theta0])
    for _ in range(12):
        q = ctrl.command(q, np.eye(4), DT)
        s = A @ s
        assert q[0] == pytest.approx(s[0], rel=1e-9, abs=1e-12)
        assert ctrl.qd[0] == pytest.approx(s[1], rel=1e-9, abs=1e-10)


def test_fzi_end_mass_makes_fdm_h_unstable_on_the_iiwa_and_the_real_mass_matrix_does_not() -> None:
    target = _target([0.0, 0.0, 0.02])
    et_fzi, _ = _servo(FDMController(CHAIN, fdm_h(mass_model="fzi")), Q0, target, 10.0)
    et_iiwa, _ = _servo(FDMController(CHAIN, fdm_h(armature=ARMATURE)), Q0, target, 10.0)
    assert et_fzi[-100:].max() > 5e-3  # a sustained (velocity-limited) oscillation, no convergence
    assert et_iiwa[-100:].max() < 1e-3


def test_bare_rigid_body_model_is_unstable_about_the_tool_axis() -> None:
    """Without reflected rotor inertia the iiwa's Λ about the tool axis is ≈ 1e-3 kg·m² (link 7 + tool),
    where both thesis rotational gains are unstable; the closed loop then rings in rz."""
    lam = cartesian_mass_matrix(CHAIN, iiwa14_inertia(), Q0)[5, 5]
    assert axis_spectral_radius(lam, 10.0, 0.1) > 2.0 and axis_spectral_radius(lam, 1.0, 0.1) > 1.3
    assert axis_spectral_radius(lam + ARMATURE, 10.0, 0.1) < 1.0
    _, er = _servo(FDMController(CHAIN, fdm_h()), Q0, _target([0.02, 0.0, 0.0]), 4.0)
    assert er[-50:].max() > 0.03


# ---------------------------------------------------------------------------------------------------------
# free-space convergence (perfect joint position servo)
# ---------------------------------------------------------------------------------------------------------
OFFSETS = [np.array([0.02, 0.0, 0.0]), np.array([0.0, 0.02, 0.0]), np.array([0.0, 0.0, 0.02]),
           np.array([0.02, -0.02, 0.02]) / np.sqrt(3.0)]


def _window_max(err: np.ndarray, seconds: float) -> np.ndarray:
    n = round(seconds / DT)
    return err[: err.size // n * n].reshape(-1, n).max(axis=1)


@pytest.mark.parametrize("offset", OFFSETS, ids=["x", "y", "z", "xyz"])
def test_fdm_h_converges_to_a_2cm_target(offset: np.ndarray) -> None:
    et, er = _servo(FDMController(CHAIN, fdm_h(armature=ARMATURE)), Q0, _target(offset), 8.0)
    assert _settling_time(et) < 6.0
    assert et[-1] < 5e-4 and er[-1] < 5e-4
    env = _window_max(et, 1.0)
    big = env > 1e-5
    assert np.all(np.diff(env[big]) < 0.0)  # the 1-s error envelope decreases


@pytest.mark.parametrize("offset", OFFSETS, ids=["x", "y", "z", "xyz"])
def test_fdm_l_converges_to_a_2cm_target(offset: np.ndarray) -> None:
    et, er = _servo(FDMController(CHAIN, fdm_l(armature=ARMATURE)), Q0, _target(offset), 30.0)
    assert _settling_time(et) < 28.0  # slow: K_p,x = 10 N/m against Λ_xx ≈ 10 kg and the 0.9 damping
    assert et[-1] < 1e-3 and er[-1] < 5e-3
    env = _window_max(et, 2.0)
    assert np.all(np.diff(env) < 0.0)
    if offset[2] == 0.02:  # the stiff z axis (200 N/m) is fast
        assert _settling_time(et) < 3.0


# ---------------------------------------------------------------------------------------------------------
# limits and determinism
# ---------------------------------------------------------------------------------------------------------
def test_joint_position_and_velocity_limits_are_respected() -> None:
    ctrl = FDMController(CHAIN, fdm_h(armature=ARMATURE))
    far = _target([0.3, -0.4, 0.5])  # 0.7 m away: saturated error and speeds
    q = Q0.copy()
    ctrl.reset(q)
    saturated = 0
    for _ in range(300):
        q_cmd = ctrl.command(q, far, DT)
        step = np.abs(q_cmd - q)
        assert np.all(step <= CHAIN.qd_max * DT * (1 + 1e-12))
        saturated += bool(np.any(np.isclose(step, CHAIN.qd_max * DT, rtol=1e-9)))
        assert CHAIN.within_limits(q_cmd)
        q = q_cmd
    assert saturated > 0
    # a joint driven into its limit stays exactly at it
    q_lim = Q0.copy()
    q_lim[6] = CHAIN.q_max[6] - 1e-3
    T = CHAIN.fk(q_lim).copy()
    c, s = np.cos(0.6), np.sin(0.6)
    T[:3, :3] = T[:3, :3] @ np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])  # +0.6 rad about the tool axis
    ctrl.reset(q_lim)
    q = q_lim.copy()
    for _ in range(200):
        q = ctrl.command(q, T, DT)
        assert CHAIN.within_limits(q)
    assert q[6] == CHAIN.q_max[6]


def test_determinism() -> None:
    target = _target(OFFSETS[3])
    runs = []
    for _ in range(2):
        ctrl = FDMController(CHAIN, fdm_h(armature=ARMATURE))
        ctrl.reset(Q0)
        q, traj = Q0.copy(), []
        for _ in range(100):
            q = ctrl.command(q, target, DT)
            traj.append(q)
        runs.append(np.array(traj))
        ctrl.reset(Q0)  # reset restores the initial state exactly
        np.testing.assert_array_equal(ctrl.command(Q0, target, DT), runs[-1][0])
    np.testing.assert_array_equal(runs[0], runs[1])
