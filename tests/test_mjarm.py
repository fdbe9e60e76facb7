"""Arms in MuJoCo dynamics: generated inertias, torque motors, impedance controllers and limit monitoring."""

from __future__ import annotations

import numpy as np
import pytest

from visuomotor.robots import iiwa14_r820, panda, ur10e
from visuomotor.robots.dynamics import link_inertias, mass_matrix, segment_inertia
from visuomotor.sim.mjarm import ARMATURE, JOINT_DAMPING, CartesianImpedance, JointImpedance, MjArm, actuators_mjcf
from visuomotor.sim.mujoco_scene import chain_mjcf

mujoco = pytest.importorskip("mujoco")

ROBOTS = {"panda": panda, "iiwa": iiwa14_r820, "ur10e": ur10e}


def _scene(name: str, armature: float | None = None, tool_mass: float = 0.0):
    robot = ROBOTS[name]()
    tool = (f'<geom type="box" size="0.03 0.03 0.03" mass="{tool_mass}" contype="0" conaffinity="0"/>'
            if tool_mass > 0 else "")
    arm = chain_mjcf(robot, "a_", robot.base, tool, inertias=link_inertias(name, robot),
                     armature=ARMATURE[name] if armature is None else armature,
                     damping=JOINT_DAMPING[name] if armature is None else 0.0)
    xml = (f'<mujoco><compiler angle="radian"/><option timestep="0.002" integrator="implicitfast"/>'
           f"<worldbody>{arm}</worldbody><actuator>{actuators_mjcf(robot, 'a_')}</actuator></mujoco>")
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    return robot, model, data, MjArm(model, data, robot, "a_")


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_mujoco_mass_matrix_and_fk_equal_the_analytic_model(name: str) -> None:
    robot, model, data, arm = _scene(name, armature=0.0)
    rng = np.random.default_rng(1)
    for _ in range(3):
        q = rng.uniform(robot.q_min, robot.q_max) * 0.8
        arm.set_q(q)
        mujoco.mj_forward(model, data)
        assert np.allclose(data.xpos[arm.flange_body], robot.fk(q)[:3, 3], atol=1e-12)
        M = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, M)
        assert np.allclose(M, mass_matrix(robot, link_inertias(name, robot), q), atol=1e-9)


def test_segment_inertia_of_a_cylinder() -> None:
    robot = iiwa14_r820()
    links = segment_inertia(robot, [1.0] * 7, radius=0.05)
    link = links[1]  # joint-2 frame → joint-3 frame origin: 0.42 m along the upper arm
    assert np.isclose(np.linalg.norm(link.com), 0.21)
    assert np.allclose(links[2].inertia, 0.4 * 0.05**2 * np.eye(3))  # frames 3 and 4 share an origin: a sphere
    ev = np.sort(np.linalg.eigvalsh(link.inertia))
    length = 2 * np.linalg.norm(link.com)
    expected_axial = 0.5 * 0.05**2
    expected_transverse = (3 * 0.05**2 + length**2) / 12
    assert np.allclose(ev, sorted([expected_axial, expected_transverse, expected_transverse]))
    with pytest.raises(ValueError, match="masses"):
        segment_inertia(robot, [1.0] * 6)


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_gravity_compensated_joint_impedance_holds_the_home_pose(name: str) -> None:
    robot, model, data, arm = _scene(name, tool_mass=1.5)
    arm.set_q(robot.q_home)
    mujoco.mj_forward(model, data)
    ctrl = JointImpedance.for_robot(robot)
    for _ in range(500):
        arm.apply(ctrl.torque(arm, robot.q_home))
        mujoco.mj_step(model, data)
    assert np.abs(arm.q - robot.q_home).max() < 1e-6  # the bias term cancels gravity of links and tool
    assert arm.monitor.torque_saturated == 0 and arm.monitor.steps == 500


def test_declared_payload_is_compensated() -> None:
    robot, model, data, arm = _scene("iiwa", tool_mass=3.0)
    arm.set_q(robot.q_home)
    mujoco.mj_forward(model, data)
    ctrl = JointImpedance.for_robot(robot)
    # the tool mass is part of the model: declaring it as a payload as well over-compensates (arm rises)
    arm.payload_mass = 3.0
    z0 = arm.wMt()[2, 3]
    for _ in range(500):
        arm.apply(ctrl.torque(arm, robot.q_home))
        mujoco.mj_step(model, data)
    assert arm.wMt()[2, 3] > z0 + 1e-4


@pytest.mark.parametrize("name", sorted(ROBOTS))
def test_cartesian_impedance_reaches_a_pose_within_limits(name: str) -> None:
    robot, model, data, arm = _scene(name)
    arm.set_q(robot.q_home)
    mujoco.mj_forward(model, data)
    goal = arm.wMt().copy()
    goal[:3, 3] += [0.05, -0.04, -0.08]
    ctrl = CartesianImpedance()
    for _ in range(1500):
        arm.apply(ctrl.torque(arm, goal))
        mujoco.mj_step(model, data)
    assert np.linalg.norm(arm.wMt()[:3, 3] - goal[:3, 3]) < 1e-3
    mon = arm.monitor
    assert mon.torque_saturated == 0 and mon.joint_speed == 0 and mon.joint_range == 0


def test_torques_are_clipped_and_counted() -> None:
    robot, model, data, arm = _scene("panda")
    arm.set_q(robot.q_home)
    mujoco.mj_forward(model, data)
    tau = arm.apply(np.full(7, 1e3))
    assert np.allclose(np.abs(tau), robot.tau_max)
    assert np.allclose(data.ctrl[:7], tau)
    assert arm.monitor.torque_saturated == 1 and arm.monitor.max_torque_ratio > 10


def test_actuators_need_torque_limits() -> None:
    from dataclasses import replace

    with pytest.raises(ValueError, match="torque limits"):
        actuators_mjcf(replace(panda(), tau_max=None), "a_")
    with pytest.raises(ValueError, match="tau_max"):
        replace(panda(), tau_max=np.zeros(7))
