"""The disassembly skills in the dynamic cell: each succeeds nominally (the referee agreeing), each injected fault
ends with the reason a planner can act on (or a verified recovery), and the guards and sensors they rely on.

Every trial is a real run of the cell (MuJoCo dynamics, 500 Hz); one costs 3–10 s of wall time.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from visuomotor.disassembly.cell import Cell
from visuomotor.disassembly.faults import EXPECTED_REASONS, fault_handled
from visuomotor.disassembly.motion import folds, force_guard, guarded_move, ik_tcp, move_joints
from visuomotor.disassembly.outcome import REASONS, SkillError
from visuomotor.disassembly.pack import load_pack
from visuomotor.disassembly.setups import load_setup
from visuomotor.disassembly.skills.common import over_pose
from visuomotor.disassembly.skills.cut import coverage, path_deviation
from visuomotor.disassembly.trial import TrialConfig, fault_applies, resolve, run_trial, target_pool

pytest.importorskip("mujoco")


def _run(skill: str, faults: tuple[str, ...] = (), target: str | None = None, seed: int = 0):
    res = run_trial(TrialConfig(skill=skill, target=target, seed=seed, faults={f: 1.0 for f in faults}))
    return res, res.summary()


def _no_limit_violations(s: dict) -> None:
    for arm, counts in s["limits"].items():
        bad = {k: v for k, v in counts.items() if k in ("torque_saturated", "joint_range", "joint_speed") and v}
        assert not bad, f"{arm}: {bad}"


# ------------------------------------------------------------------------------------------------------------
# nominal runs
# ------------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("skill,target", [
    ("unbolt", None),                      # an M6 bus-bar bolt with the impact wrench (UR10e)
    ("remove_part", None),                 # the front-right bus-bar cover by suction (UR10e + VG10)
    ("remove_part", "front_lh.bb04"),      # a bus bar with the Schunk gripper (iiwa)
    ("sort", None),                        # a module: servo, suction, test bed, bin of its measurement
    ("cut", None),                         # a module cover on the cutting fixture (set-up 3, iiwa + cutter)
])
def test_skill_succeeds_nominally(skill: str, target: str | None) -> None:
    res, s = _run(skill, target=target)
    assert s["success"], (s["reason"], s["message"])
    assert s["verdict_success"], s["verdict"]
    assert not s["silent_failure"]
    assert s["peak_force_n"] < s["force_limit_n"]
    _no_limit_violations(s)
    assert s["sim_time_s"] > 5.0
    assert len(res.outcome.trace["t"]) > 50 and len(res.outcome.phases) >= 4
    if skill == "unbolt":
        assert s["measurements"]["turns"] >= 0.9 * s["measurements"]["expected_turns"]
    if skill == "sort":
        assert s["measurements"]["decision"] in ("reuse", "second_life", "recycle")
        assert s["verdict"]["bin"] == s["measurements"]["decision"]
    if skill == "cut":
        v = s["verdict"]
        assert v["coverage"] >= 0.98 and v["max_deviation_m"] <= 0.0025
        # the chapter-4 force band held the pressing force most of the way
        assert s["measurements"]["band_fraction"] > 0.8


@pytest.mark.parametrize("skill", ["unbolt", "remove_part"])
def test_second_pack_runs_from_its_description_alone(skill: str) -> None:
    """The generic prismatic pack (no code of its own): its default targets are taken apart in the same cell."""
    res = run_trial(TrialConfig(pack="generic_prismatic", skill=skill, seed=0))
    s = res.summary()
    assert s["pack"] == "generic_prismatic" and s["target"].startswith("stack_")
    assert s["success"] and s["verdict_success"], (s["reason"], s["message"])


# ------------------------------------------------------------------------------------------------------------
# faults
# ------------------------------------------------------------------------------------------------------------
@pytest.mark.parametrize("skill,fault,target,reasons", [
    ("unbolt", "seized_bolt", None, ("bolt_seized",)),
    ("remove_part", "stuck_part", None, ("part_stuck",)),
    ("remove_part", "suction_leak", None, ("vacuum_low", "grasp_lost")),
    ("remove_part", "grasp_loss", "front_lh.bb04", ("grasp_lost",)),
    ("sort", "suction_leak", None, ("vacuum_low", "grasp_lost")),
])
def test_fault_ends_with_its_reason(skill: str, fault: str, target: str | None, reasons: tuple[str, ...]) -> None:
    _, s = _run(skill, (fault,), target)
    assert fault in s["faults"]
    assert not s["success"]
    assert s["reason"] in reasons, (s["reason"], s["message"])
    assert set(reasons) <= set(EXPECTED_REASONS[fault])
    assert not s["verdict_success"] and not s["silent_failure"]
    assert fault_handled([fault], s["success"], s["reason"], s["verdict_success"])
    # a guard stopped the motion before the force limit
    assert s["peak_force_n"] < s["force_limit_n"]


@pytest.mark.parametrize("skill,fault", [("unbolt", "misaligned_bolt"), ("unbolt", "pose_error"),
                                         ("remove_part", "pose_error"), ("cut", "pose_error")])
def test_recoverable_faults_are_recovered_or_reported(skill: str, fault: str) -> None:
    _, s = _run(skill, (fault,))
    assert fault in s["faults"]
    assert not s["silent_failure"]
    assert fault_handled([fault], s["success"], s["reason"], s["verdict_success"]), (s["reason"], s["message"])
    if s["success"]:
        m = s["measurements"]
        if fault == "misaligned_bolt":
            assert "spiral_search" in s["recoveries"]  # the socket landed on the head and searched its way on
        else:
            # the error was absorbed by the eye-in-hand camera: visual servoing or the local look moved the tool
            # by about the injected offset
            # by about the injected offset (a part too large for the local look tolerates the error: the cups
            # land on it anyway, and the referee confirmed the result)
            off = s["faults"]["pose_error"]["offset_m"]
            if m.get("look_correction_m") is not None:
                assert m["look_correction_m"] > 0.5 * off
            elif "servo_iterations" in m:
                assert m["servo_iterations"] > 0
            else:
                assert s["verdict_success"] and not m["local_look"]


def test_blocked_target_fails_fast_with_the_blockers() -> None:
    pack = load_pack("leaf2011")
    setup = load_setup("setup1")
    from visuomotor.disassembly.perception import SimulatedPerception
    from visuomotor.disassembly.skills import SKILLS

    cell = Cell(pack, setup, None, ["front_lh.bb04.b01"])  # nothing removed: the upper case is still on
    out = SKILLS.make("unbolt").run(cell, "front_lh.bb04.b01", SimulatedPerception(np.random.default_rng(0)))
    assert not out.success and out.reason == "blocked"
    assert "upper_case" in out.message
    assert out.sim_time_s < 0.1


def test_wrong_targets_are_rejected_before_the_simulation() -> None:
    with pytest.raises(SkillError, match="threaded fastener"):
        resolve(TrialConfig(skill="unbolt", target="front_lh.m01"))
    with pytest.raises(SkillError, match="cover"):
        resolve(TrialConfig(skill="cut", target="front_lh.m01"))
    with pytest.raises(SkillError, match="valid faults"):
        resolve(TrialConfig(skill="unbolt", faults={"gremlins": 1.0}))


def test_fault_targets_match_the_grasp() -> None:
    pack = load_pack("leaf2011")
    assert fault_applies(pack, "remove_part", "suction_leak", "front_rh.bus_bar_cover")
    assert not fault_applies(pack, "remove_part", "suction_leak", "front_lh.bb04")
    assert not fault_applies(pack, "remove_part", "grasp_loss", "front_rh.bus_bar_cover")
    assert not fault_applies(pack, "unbolt", "stuck_part", "front_lh.bb03.b01")
    assert target_pool(pack, "remove_part", "grasp_loss") == ["front_lh.bb02", "front_lh.bb04", "front_lh.bb06"]
    assert set(EXPECTED_REASONS) >= {"seized_bolt", "misaligned_bolt", "stuck_part", "suction_leak", "grasp_loss",
                                     "pose_error"}
    assert all(r in REASONS for rs in EXPECTED_REASONS.values() for r in rs)


# ------------------------------------------------------------------------------------------------------------
# guards and sensing
# ------------------------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cell() -> Cell:
    return Cell(load_pack("leaf2011"), load_setup("setup1"), None, [])


def test_wrist_force_is_compensated_for_tool_weight_and_inertia(cell: Cell) -> None:
    """A fast free-space joint move: the raw wrist reading carries the tool's weight and inertial load; the
    compensated external force stays near zero (an accelerometer-compensated F/T sensor)."""
    a = cell.arms["ur_wrench"]
    raw, comp = [], []

    def hook(c: Cell) -> None:
        d = c.data
        R = d.site_xmat[a.ft_site].reshape(3, 3)
        static = -(R @ d.sensordata[a.ft_force:a.ft_force + 3]) + np.array([0.0, 0.0, a.tool_subtree_mass * 9.81])
        raw.append(np.linalg.norm(static))
        comp.append(np.linalg.norm(c.wrench_ext("ur_wrench", noisy=False)[:3]))

    cell.step_hooks.append(hook)
    try:
        q = a.mj.q.copy()
        q[0] += 1.0
        q[1] += 0.3
        assert move_joints(cell, "ur_wrench", q, speed=0.8)
    finally:
        cell.step_hooks.remove(hook)
        move_joints(cell, "ur_wrench", a.mj.robot.q_home, speed=0.8)
    assert max(raw) > 3.0  # gravity-only compensation would see the acceleration as a contact
    assert max(comp) < 0.5


def test_force_guard_stops_a_guarded_descent_on_the_pack(cell: Cell) -> None:
    """The impact wrench comes down onto the upper case at 1 cm/s: the guard trips below the task limit and the
    contact force never exceeds it."""
    a = cell.arms["ur_wrench"]
    start = over_pose(np.array([0.33, 0.27, 0.0]) + cell.wMp()[:3, 3] + np.array([0, 0, 0.30]), 0.0)
    q = ik_tcp(a, start)
    assert q is not None
    move_joints(cell, "ur_wrench", q)
    cell.monitor.peak_force_n["ur_wrench"] = 0.0
    r = guarded_move(cell, "ur_wrench", np.array([0.0, 0.0, -1.0]), 0.3, 0.01, force_guard("ur_wrench", 20.0))
    assert not r and r.guard == "force_limit"
    assert cell.monitor.peak_force_n["ur_wrench"] < 40.0
    move_joints(cell, "ur_wrench", a.mj.robot.q_home)


def test_link_collision_is_detected(cell: Cell) -> None:
    """The suction arm's elbow driven into the floor (an elbow-down reach for a far bin): the collision
    detection trips although the wrist sensor feels nothing."""
    a = cell.arms["ur_suction"]
    q = np.array([0.6, -3.63, 1.3, 3.9, 1.57, 5.33])
    r = move_joints(cell, "ur_suction", q, speed=0.3, guard=force_guard("ur_suction", 32.0))
    assert not r and r.guard == "collision"
    assert cell.link_contact_n("ur_suction") > 0 or cell.monitor.peak_link_contact_n["ur_suction"] > 32.0
    move_joints(cell, "ur_suction", a.mj.robot.q_home, speed=0.3)


def test_ur_elbow_never_folds_through_the_upper_arm() -> None:
    from visuomotor.robots import ur10e

    ur = ur10e()
    q0 = np.array([0.0, -1.5, 2.0, 0.0, 1.57, 0.0])
    assert folds(ur, q0, q0 + np.array([0, 0, 2.46, 0, 0, 0]))  # through +π: the forearm would pass the arm
    assert not folds(ur, q0, q0 - np.array([0, 0, 3.8, 0, 0, 0]))  # through 0: the arm stretches, no fold


# ------------------------------------------------------------------------------------------------------------
# the cut's geometry
# ------------------------------------------------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(st.floats(-0.05, 0.35), st.floats(-0.01, 0.01), st.floats(0.0, 2 * math.pi))
def test_path_deviation_is_the_distance_to_the_segment(s: float, lat: float, heading: float) -> None:
    p0 = np.array([0.2, -0.1, 0.4])
    u = np.array([math.cos(heading), math.sin(heading), 0.0])
    n = np.array([-u[1], u[0], 0.0])
    p1 = p0 + 0.3 * u
    p = p0 + s * u + lat * n + np.array([0.0, 0.0, 0.002])  # 2 mm above the face: not a deviation
    arc, d = path_deviation(p[None, :], p0, p1)
    assert arc[0] == pytest.approx(s, abs=1e-12)
    beyond = max(0.0, -s, s - 0.3)
    assert d[0] == pytest.approx(math.hypot(lat, beyond), abs=1e-12)


def test_coverage_counts_bins() -> None:
    L = 0.1
    assert coverage(np.linspace(0, L, 1000), L, 0.001) == pytest.approx(1.0)
    assert coverage(np.linspace(0, L / 2, 1000), L, 0.001) == pytest.approx(0.5, abs=0.011)
    assert coverage(np.array([-0.01, 0.2]), L, 0.001) == 0.0
