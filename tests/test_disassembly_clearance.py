"""The kinematic collision check of joint paths and the detour planner (visuomotor.disassembly.clearance)."""

from __future__ import annotations

from types import SimpleNamespace

import mujoco
import numpy as np
import pytest

from visuomotor.disassembly.clearance import PathChecker, plan_joint_path

# a planar two-link arm on a lift (slide z, hinge, hinge) carrying a box 0.2 m beyond its tip (welded to it), and a
# post on the floor that only the box can reach: at 90° the tip passes 1.0 m from the base, the box 1.2 m
ARM_XML = """
<mujoco>
  <worldbody>
    <geom name="post" type="box" pos="0 1.2 0" size="0.05 0.05 0.1"/>
    <body name="arm">
      <joint name="lift" type="slide" axis="0 0 1" range="0 1"/>
      <joint name="j1" type="hinge" axis="0 0 1"/>
      <geom name="link1" type="capsule" fromto="0.05 0 0 0.45 0 0" size="0.02"/>
      <body name="forearm" pos="0.5 0 0">
        <joint name="j2" type="hinge" axis="0 0 1"/>
        <geom name="link2" type="capsule" fromto="0.05 0 0 0.45 0 0" size="0.02"/>
        <body name="tip" pos="0.5 0 0"/>
      </body>
    </body>
    <body name="part" pos="1.2 0 0">
      <freejoint/>
      <geom name="box" type="box" size="0.03 0.03 0.03" mass="0.1"/>
    </body>
  </worldbody>
  <equality><weld name="held" body1="tip" body2="part"/></equality>
</mujoco>
"""


def _fake_cell(weld: bool) -> SimpleNamespace:
    m = mujoco.MjModel.from_xml_string(ARM_XML)
    d = mujoco.MjData(m)
    d.eq_active[0] = 1 if weld else 0
    mujoco.mj_forward(m, d)
    qpos_idx = np.array([m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)]
                         for j in ("lift", "j1", "j2")])
    root = int(m.body_rootid[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "arm")])
    mj = SimpleNamespace(qpos_idx=qpos_idx, robot=SimpleNamespace(n=3))
    mj.q = d.qpos[qpos_idx].copy()
    return SimpleNamespace(model=m, data=d, arms={"a": SimpleNamespace(id="a", root_body=root, mj=mj)})


Q_GOAL = np.array([0.0, np.pi, 0.0])  # the arm swung to −x, straight: the swing passes the post at +y


def test_a_carried_part_is_checked_with_the_arm() -> None:
    blocked = PathChecker(_fake_cell(weld=True), "a").check([Q_GOAL])
    assert blocked is not None
    assert blocked.own == "box" and blocked.other == "post"
    assert 0.3 < blocked.fraction < 0.5  # the box meets the post before the swing's half-way point (90°)
    # the same swing with nothing held passes: the links stay 0.15 m short of the post
    assert PathChecker(_fake_cell(weld=False), "a").check([Q_GOAL]) is None
    # held without a weld (between a gripper's fingers, by friction): named, it goes with the arm again
    cell = _fake_cell(weld=False)
    cell.arms["a"].mj.flange_body = mujoco.mj_name2id(cell.model, mujoco.mjtObj.mjOBJ_BODY, "tip")
    blocked = PathChecker(cell, "a", held=("part",)).check([Q_GOAL])
    assert blocked is not None and blocked.own == "box"
    with pytest.raises(ValueError, match="held: 'forearm' is not a free body"):
        PathChecker(cell, "a", held=("forearm",))


def test_clearance_is_a_distance_not_only_penetration() -> None:
    # the arm swung to +y with the elbow bent back by 0.3 rad: the held box stops beside the post, some 0.15 m
    # from it — clear with 1 cm or 10 cm of clearance, too close with 20 cm
    q_near = np.array([0.0, np.pi / 2, -0.3])
    assert PathChecker(_fake_cell(weld=True), "a", clearance_m=0.01).check([q_near]) is None
    assert PathChecker(_fake_cell(weld=True), "a", clearance_m=0.1).check([q_near]) is None
    blocked = PathChecker(_fake_cell(weld=True), "a", clearance_m=0.2).check([q_near])
    assert blocked is not None and blocked.own == "box" and 0.1 < blocked.distance_m < 0.2


def test_the_planner_lifts_over_an_obstacle_when_the_direct_move_is_blocked() -> None:
    cell = _fake_cell(weld=True)

    def raised(q: np.ndarray, h: float) -> np.ndarray:
        return np.asarray(q, dtype=float) + np.array([h, 0.0, 0.0])

    plan = plan_joint_path(PathChecker(cell, "a"), Q_GOAL, raised, lifts_m=(0.05, 0.3))
    assert plan.clear and plan.candidate == "raised 0.30 m"
    assert plan.blocked[0].startswith("direct: box within")
    assert plan.blocked[1].startswith("raised 0.05 m: box within")  # 5 cm up still meets the 0.2 m post
    np.testing.assert_allclose(plan.waypoints[-1], Q_GOAL)
    np.testing.assert_allclose(plan.waypoints[0], [0.3, 0.0, 0.0])
    # out of reach everywhere else: the direct move comes back, flagged, for the dynamic guards to judge
    plan = plan_joint_path(PathChecker(cell, "a"), Q_GOAL, lambda q, h: None)
    assert not plan.clear and len(plan.waypoints) == 1
    assert any("out of reach" in b for b in plan.blocked)


def test_the_check_does_not_change_the_running_simulation() -> None:
    cell = _fake_cell(weld=True)
    qpos, margin, aff = cell.data.qpos.copy(), cell.model.geom_margin.copy(), cell.model.geom_conaffinity.copy()
    PathChecker(cell, "a", clearance_m=0.05).check([Q_GOAL])
    np.testing.assert_array_equal(cell.data.qpos, qpos)
    np.testing.assert_array_equal(cell.model.geom_margin, margin)
    np.testing.assert_array_equal(cell.model.geom_conaffinity, aff)


@pytest.mark.parametrize("bad", [[np.nan, 0.0, 0.0], [0.0, 1.0]])
def test_bad_waypoints_are_refused_by_name(bad: list[float]) -> None:
    with pytest.raises(ValueError, match=r"waypoints\[0\] must be 3 finite joint angles"):
        PathChecker(_fake_cell(weld=False), "a").check([np.array(bad)])


def test_bad_settings_are_refused() -> None:
    with pytest.raises(ValueError, match="clearance_m"):
        PathChecker(_fake_cell(weld=False), "a", clearance_m=-0.01)
    with pytest.raises(ValueError, match="step_rad"):
        PathChecker(_fake_cell(weld=False), "a", step_rad=0.0)


def test_two_arms_of_the_cell_see_each_other() -> None:
    """The dynamic model lets two arms' links pass through each other; the check does not."""
    from visuomotor.disassembly.cell import Cell
    from visuomotor.disassembly.motion import ik_tcp
    from visuomotor.disassembly.pack import load_pack
    from visuomotor.disassembly.setups import load_setup
    from visuomotor.disassembly.skills.common import over_pose

    cell = Cell(load_pack("leaf2011"), load_setup("setup1"))
    wrench = cell.arms["ur_wrench"]
    q = ik_tcp(wrench, over_pose(np.array([0.84, 0.15, 0.85]), 0.0))  # the TCP beside the iiwa's upper arm
    assert q is not None
    blocked = PathChecker(cell, "ur_wrench").check([q])
    assert blocked is not None and blocked.own.startswith("ur_wrench/") and blocked.other.startswith("iiwa_gripper/")


def test_a_fastener_carried_past_the_iiwa_reaches_its_bin() -> None:
    """The wrench arm's way to the fastener bin passes the iiwa's upper arm; the direct joint move carried the nut
    into it (a 94 N force-limit trip), the planned path goes round."""
    from visuomotor.disassembly.trial import TrialConfig, run_trial

    s = run_trial(TrialConfig(skill="unbolt", target="front_lh.frame.n01", seed=0)).summary()
    assert s["success"], s["message"]
    assert s["measurements"]["transit_detours"] >= 1
    assert s["peak_force_n"] < 40.0
