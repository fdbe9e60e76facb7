"""Rigid-body mass matrix: SPD, kinetic energy against finite differences of fk_all, analytic cases, the
URDF → MDH conversion of the iiwa data, and a MuJoCo cross-check."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from visuomotor.kinematics.ik import solve_ik
from visuomotor.robots.dynamics import (
    LinkInertia,
    MassModel,
    cartesian_mass_matrix,
    com_positions,
    combine,
    fzi_inertia,
    iiwa14_inertia,
    iiwa14_urdf_link_frames,
    mass_matrix,
    mass_matrix_from_frames,
)
from visuomotor.robots.models import iiwa14_r820
from visuomotor.robots.serial import SerialChain

TOOL = 0.36017
CHAIN = iiwa14_r820(tool_length=TOOL)
IIWA = iiwa14_inertia(TOOL)
FZI = fzi_inertia(7)

q_strategy = st.lists(st.floats(-2.0, 2.0), min_size=7, max_size=7).map(np.array)
qd_strategy = st.lists(st.floats(-1.5, 1.5), min_size=7, max_size=7).map(np.array)


def _unskew(S: np.ndarray) -> np.ndarray:
    return 0.5 * np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])


def _kinetic_energy_fd(chain: SerialChain, links, q: np.ndarray, qd: np.ndarray, h: float = 1e-6) -> float:
    """Σ ½ m‖v_c‖² + ½ ωᵀ I_w ω with v_c, ω from central differences of fk_all along q̇ (independent of the
    Jacobians used by mass_matrix)."""
    Xp, Xm, X0 = chain.fk_all(q + h * qd), chain.fk_all(q - h * qd), chain.fk_all(q)
    T = 0.0
    for i, b in enumerate(links):
        cp = Xp[i, :3, :3] @ b.com + Xp[i, :3, 3]
        cm = Xm[i, :3, :3] @ b.com + Xm[i, :3, 3]
        v = (cp - cm) / (2 * h)
        R = X0[i, :3, :3]
        w = _unskew((Xp[i, :3, :3] - Xm[i, :3, :3]) / (2 * h) @ R.T)
        T += 0.5 * b.mass * v @ v + 0.5 * w @ (R @ b.inertia @ R.T) @ w
    return T


@given(q_strategy)
def test_mass_matrix_is_symmetric_positive_definite(q: np.ndarray) -> None:
    for links in (IIWA, FZI):
        H = mass_matrix(CHAIN, links, q)
        assert H.shape == (7, 7)
        np.testing.assert_allclose(H, H.T, atol=1e-14)
        assert np.linalg.eigvalsh(H)[0] > 1e-7


@given(q_strategy, qd_strategy)
def test_kinetic_energy_matches_finite_differences_of_fk(q: np.ndarray, qd: np.ndarray) -> None:
    for links in (IIWA, FZI):
        T_h = 0.5 * qd @ mass_matrix(CHAIN, links, q) @ qd
        T_fd = _kinetic_energy_fd(CHAIN, links, q, qd)
        assert T_h == pytest.approx(T_fd, rel=1e-6, abs=1e-9)


def _one_link(com, inertia, mass=2.0) -> tuple[SerialChain, list[LinkInertia]]:
    chain = SerialChain("1R", "mdh", a=[0.0], d=[0.0], alpha=[0.0], theta_offset=[0.0], q_min=[-3.0],
                        q_max=[3.0], qd_max=[1.0])
    return chain, [LinkInertia(mass, com, inertia)]


def test_single_link_point_mass_and_rotor() -> None:
    chain, links = _one_link([0.3, 0.4, 0.7], np.zeros((3, 3)))
    # a point mass at distance 0.5 m from the z axis (the offset along z does not matter): H = m r²
    assert mass_matrix(chain, links, [0.8])[0, 0] == pytest.approx(2.0 * 0.25, rel=1e-12)
    chain, links = _one_link([0.0, 0.0, 0.1], np.diag([0.2, 0.22, 0.05]))
    assert mass_matrix(chain, links, [-1.1])[0, 0] == pytest.approx(0.05, rel=1e-12)  # I_zz only


@pytest.mark.parametrize("q2", [0.0, 0.7, -2.1])
def test_planar_two_link_against_the_textbook_formula(q2: float) -> None:
    l1, l2, m1, m2 = 0.5, 0.35, 3.0, 1.5
    chain = SerialChain("2R", "mdh", a=[0.0, l1], d=[0.0, 0.0], alpha=[0.0, 0.0], theta_offset=[0.0, 0.0],
                        q_min=[-3.0, -3.0], q_max=[3.0, 3.0], qd_max=[1.0, 1.0],
                        flange=np.array([[1, 0, 0, l2], [0, 1, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]]))
    links = [LinkInertia(m1, [l1, 0, 0], np.zeros((3, 3))), LinkInertia(m2, [l2, 0, 0], np.zeros((3, 3)))]
    c = np.cos(q2)
    H_ref = np.array([[m1 * l1**2 + m2 * (l1**2 + l2**2 + 2 * l1 * l2 * c), m2 * (l2**2 + l1 * l2 * c)],
                      [m2 * (l2**2 + l1 * l2 * c), m2 * l2**2]])
    np.testing.assert_allclose(mass_matrix(chain, links, [0.4, q2]), H_ref, rtol=1e-12)


@given(q_strategy)
def test_iiwa_inertials_agree_with_the_urdf_frames_for_every_q(q: np.ndarray) -> None:
    """The URDF → MDH conversion is constant in q (same axes, same joint directions)."""
    from visuomotor.robots.dynamics import _IIWA14_URDF_LINKS

    U = iiwa14_urdf_link_frames(q)
    bare = iiwa14_inertia(TOOL, tool_mass=0.0)
    X = CHAIN.fk_all(q)
    c_mdh = com_positions(CHAIN, bare, q)
    for i, (m, com, diag) in enumerate(_IIWA14_URDF_LINKS):
        np.testing.assert_allclose(c_mdh[i], U[i, :3, :3] @ np.array(com) + U[i, :3, 3], atol=1e-12)
        I_urdf = U[i, :3, :3] @ np.diag(diag) @ U[i, :3, :3].T
        I_mdh = X[i, :3, :3] @ bare[i].inertia @ X[i, :3, :3].T
        np.testing.assert_allclose(I_mdh, I_urdf, atol=1e-12)
        assert bare[i].mass == m
        # joint axes coincide (URDF axis = +z of the link frame)
        np.testing.assert_allclose(U[i, :3, 2], X[i, :3, 2], atol=1e-12)


def test_iiwa_data_and_tool() -> None:
    masses = [b.mass for b in iiwa14_inertia(TOOL, tool_mass=0.0)]
    assert masses == [4.0, 4.0, 3.0, 2.7, 1.7, 1.8, 0.3]
    link7 = iiwa14_inertia(TOOL, tool_mass=0.5)[-1]
    assert link7.mass == pytest.approx(0.8)
    # 0.3 kg at 0.101 m above A6 and 0.5 kg at the TCP (0.36017 m): combined CoM in frame 7
    z = (0.3 * (0.101 - TOOL) + 0.5 * 0.0) / 0.8
    np.testing.assert_allclose(link7.com, [0.0, 0.0, z], atol=1e-12)
    assert link7.inertia[0, 0] == pytest.approx(0.001 + 0.3 * (0.101 - TOOL - z) ** 2 + 0.5 * z**2)
    other = iiwa14_inertia(TOOL, tool_mass=1.0, tool_com=[0.0, 0.0, -0.1], tool_inertia=np.diag([1e-3] * 3))
    assert other[-1].mass == pytest.approx(1.3)


def test_fzi_model() -> None:
    links = fzi_inertia(7)
    assert [b.mass for b in links] == [0.1] * 6 + [1.0]
    np.testing.assert_allclose(links[0].inertia, 1e-6 * np.eye(3))
    np.testing.assert_allclose(links[-1].inertia, np.eye(3))
    assert all(np.all(b.com == 0.0) for b in links)


def test_combine_parallel_axis() -> None:
    a = LinkInertia(1.0, [0.1, 0, 0], np.zeros((3, 3)))
    b = LinkInertia(1.0, [-0.1, 0, 0], np.zeros((3, 3)))
    ab = combine([a, b])
    np.testing.assert_allclose(ab.com, 0.0, atol=1e-15)
    np.testing.assert_allclose(np.diag(ab.inertia), [0.0, 0.02, 0.02], atol=1e-15)


def test_cartesian_mass_matrix_and_frames_api() -> None:
    q = CHAIN.q_home
    H = mass_matrix(CHAIN, IIWA, q)
    np.testing.assert_allclose(mass_matrix_from_frames(CHAIN.fk_all(q), MassModel.from_links(IIWA)), H)
    L = cartesian_mass_matrix(CHAIN, IIWA, q)
    J = CHAIN.jacobian(q)
    np.testing.assert_allclose(np.linalg.inv(L), J @ np.linalg.solve(H, J.T), rtol=1e-9, atol=1e-9)
    assert np.linalg.eigvalsh(L)[0] > 0.0
    # armature adds to the diagonal
    np.testing.assert_allclose(mass_matrix(CHAIN, IIWA, q, armature=0.1) - H, 0.1 * np.eye(7), atol=1e-15)


def test_effective_mass_at_the_tool_down_pose() -> None:
    T = np.diag([-1.0, 1.0, -1.0, 1.0])
    T[:3, 3] = [0.41, 0.0, 0.30]
    ik = solve_ik(CHAIN, T, q0=CHAIN.q_home)
    assert ik.success
    L = cartesian_mass_matrix(CHAIN, IIWA, ik.q)
    # several kg translational (≥ the ≈3.4 kg FDM-H stability threshold in z), ~1e-3 kg·m² about the tool axis
    assert 3.5 < L[2, 2] < 6.0 and 2.0 < L[1, 1] < 6.0 and 6.0 < L[0, 0] < 15.0
    assert L[5, 5] == pytest.approx(1e-3, rel=0.05)


def test_validation() -> None:
    with pytest.raises(ValueError, match="mass"):
        LinkInertia(-1.0, np.zeros(3), np.eye(3))
    with pytest.raises(ValueError, match="com"):
        LinkInertia(1.0, [0.0, np.nan, 0.0], np.eye(3))
    with pytest.raises(ValueError, match="symmetric"):
        LinkInertia(1.0, np.zeros(3), [[1, 0.5, 0], [0, 1, 0], [0, 0, 1]])
    with pytest.raises(ValueError, match="triangle"):
        LinkInertia(1.0, np.zeros(3), np.diag([0.1, 0.1, 1.0]))
    with pytest.raises(ValueError, match="7 links"):
        mass_matrix(CHAIN, IIWA[:6], CHAIN.q_home)
    with pytest.raises(ValueError, match="q must have shape"):
        mass_matrix(CHAIN, IIWA, np.zeros(6))
    with pytest.raises(ValueError, match="armature"):
        mass_matrix(CHAIN, IIWA, CHAIN.q_home, armature=-1.0)
    with pytest.raises(ValueError, match="tool_mass"):
        iiwa14_inertia(TOOL, tool_mass=np.nan)


def _mjcf(chain: SerialChain, links) -> str:
    assert chain.convention == "mdh" and np.all(chain.theta_offset == 0.0) and np.allclose(chain.base, np.eye(4))
    xml, close = "", ""
    for i, b in enumerate(links):
        al, a, d = chain.alpha[i], chain.a[i], chain.d[i]
        pos = f"{a:.17g} {-np.sin(al) * d:.17g} {np.cos(al) * d:.17g}"
        quat = f"{np.cos(al / 2):.17g} {np.sin(al / 2):.17g} 0 0"
        I = b.inertia
        full = " ".join(f"{v:.17g}" for v in (I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]))
        com = " ".join(f"{v:.17g}" for v in b.com)
        xml += (f'<body name="l{i + 1}" pos="{pos}" quat="{quat}"><joint name="j{i + 1}" type="hinge" '
                f'axis="0 0 1"/><inertial pos="{com}" mass="{b.mass:.17g}" fullinertia="{full}"/>')
        close += "</body>"
    return ('<mujoco><compiler inertiafromgeom="false" balanceinertia="false"/><option gravity="0 0 0"/>'
            f"<worldbody>{xml}{close}</worldbody></mujoco>")


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_matches_mujoco_full_inertia(seed: int) -> None:
    mujoco = pytest.importorskip("mujoco")
    model = mujoco.MjModel.from_xml_string(_mjcf(CHAIN, IIWA))
    data = mujoco.MjData(model)
    q = np.random.default_rng(seed).uniform(-2.0, 2.0, 7)
    data.qpos[:] = q
    mujoco.mj_forward(model, data)
    M = np.zeros((7, 7))
    try:
        mujoco.mj_fullM(model, data, M)  # MuJoCo >= 3.3 signature
    except TypeError:
        mujoco.mj_fullM(model, M, data.qM)
    # same kinematics first (the MJCF is built from the DH table)
    np.testing.assert_allclose(data.xpos[1:], CHAIN.fk_all(q)[:7, :3, 3], atol=1e-12)
    np.testing.assert_allclose(mass_matrix(CHAIN, IIWA, q), M, rtol=1e-9, atol=1e-10)
